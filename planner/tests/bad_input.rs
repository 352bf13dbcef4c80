//! Bad scenarios are refused with an error that names the file and the field, never a panic.

use agcvg_planner::{plan, Method, World};
use std::path::{Path, PathBuf};

/// A fresh folder for one case.
fn case_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("bad_input")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn png(dir: &Path, name: &str, w: u32, h: u32, f: impl Fn(u32, u32) -> bool) {
    image::GrayImage::from_fn(w, h, |x, y| image::Luma([if f(x, y) { 255 } else { 0 }]))
        .save(dir.join(name))
        .unwrap();
}

const UAV: &str = "footprint = 4.0\nspeed = 5.0\nbattery = 300.0\ntakeoff = 10.0\nlanding = 10.0\nrecharge = 60.0\n";
const UGV: &str = "footprint = 2.0\nspeed = 1.0\n";

fn toml(uav_region: &str, ugv_region: &str, extra_uav: &str, extra: &str) -> String {
    format!(
        "name = \"bad\"\n[map]\nresolution = 1.0\n[uav]\nregion = \"{uav_region}\"\n{UAV}{extra_uav}[ugv]\nregion = \"{ugv_region}\"\n{UGV}{extra}"
    )
}

/// Writes the scenario and expects `World::load` (then planning) to fail with all of `needles`.
fn check(dir: &Path, scenario: &str, needles: &[&str]) {
    let p = dir.join("scenario.toml");
    std::fs::write(&p, scenario).unwrap();
    let err = match World::load(&p) {
        Err(e) => e.to_string(),
        Ok(w) => match plan(&w, Method::Agcvg) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{}: accepted", dir.display()),
        },
    };
    for n in needles {
        assert!(err.contains(n), "error {err:?} lacks {n:?}");
    }
}

fn square(dir: &Path) {
    png(dir, "a.png", 40, 30, |_, _| true);
    png(dir, "g.png", 40, 30, |_, y| y > 20);
}

/// A missing scenario file names itself.
#[test]
fn missing_scenario_file_is_named() {
    let e = World::load("/nonexistent/scenario.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/scenario.toml"), "{e}");
}

/// A mask that is not there names the field that points at it.
#[test]
fn missing_mask_names_file_and_field() {
    let d = case_dir("missing_mask");
    png(&d, "a.png", 10, 10, |_, _| true);
    check(
        &d,
        &toml("a.png", "nope.png", "", ""),
        &["nope.png", "ugv.region"],
    );
}

/// Malformed TOML gives the parser's line.
#[test]
fn malformed_toml_is_refused() {
    let d = case_dir("malformed_toml");
    check(
        &d,
        "name = \"x\"\n[map\nresolution = 1",
        &["scenario.toml", "line"],
    );
}

/// A typo is not silently ignored.
#[test]
fn unknown_key_is_refused() {
    let d = case_dir("unknown_key");
    square(&d);
    check(
        &d,
        &toml("a.png", "g.png", "footprnt = 3.0\n", ""),
        &["scenario.toml", "footprnt"],
    );
}

/// Masks of different sizes name the one at fault and both sizes.
#[test]
fn masks_of_different_sizes_are_refused() {
    let d = case_dir("size_mismatch");
    png(&d, "a.png", 40, 30, |_, _| true);
    png(&d, "g.png", 41, 30, |_, _| true);
    check(
        &d,
        &toml("a.png", "g.png", "", ""),
        &["g.png", "ugv.region", "(41, 30)", "(40, 30)"],
    );
}

/// An all-black region has nothing to cover.
#[test]
fn empty_region_is_refused() {
    let d = case_dir("empty_region");
    png(&d, "a.png", 40, 30, |_, _| false);
    png(&d, "g.png", 40, 30, |_, _| true);
    check(
        &d,
        &toml("a.png", "g.png", "", ""),
        &["uav.region", "empty"],
    );
}

/// Two separate patches of UGV ground with nothing to drive between them.
#[test]
fn unreachable_ugv_region_is_refused() {
    let d = case_dir("unreachable");
    png(&d, "a.png", 40, 30, |_, _| true);
    png(&d, "g.png", 40, 30, |x, _| !(18..22).contains(&x));
    check(
        &d,
        &toml("a.png", "g.png", "", ""),
        &["ugv.region", "cannot be reached"],
    );
}

/// Take-off and landing alone exceed the battery.
#[test]
fn battery_without_flight_time_is_refused() {
    let d = case_dir("battery_tiny");
    square(&d);
    let s = toml("a.png", "g.png", "", "").replace("battery = 300.0", "battery = 15.0");
    check(&d, &s, &["uav.battery", "take-off"]);
}

/// A battery that cannot pay for twice the worst rendezvous cost: no sortie can cover anything.
#[test]
fn battery_below_twice_t_max_is_refused() {
    let d = case_dir("battery_t_max");
    png(&d, "a.png", 200, 20, |x, _| x > 190);
    png(&d, "g.png", 200, 20, |x, _| x < 5);
    png(&d, "t.png", 200, 20, |x, _| x < 5);
    let s = toml("a.png", "g.png", "", "traversable = \"t.png\"\n")
        .replace("battery = 300.0", "battery = 40.0");
    check(&d, &s, &["uav.battery", "t_max"]);
}

/// Speeds and footprints must be positive.
#[test]
fn non_positive_numbers_are_refused() {
    let d = case_dir("numbers");
    square(&d);
    let s = toml("a.png", "g.png", "", "").replace("speed = 1.0", "speed = -1.0");
    check(&d, &s, &["ugv.speed", "positive"]);
    let s = toml("a.png", "g.png", "", "").replace("footprint = 4.0", "footprint = 0.0");
    check(&d, &s, &["uav.footprint", "positive"]);
}

/// Broken GeoJSON names its file.
#[test]
fn malformed_geojson_is_refused() {
    let d = case_dir("geojson");
    std::fs::write(
        d.join("a.geojson"),
        "{\"type\": \"Feature\", \"geometry\": ",
    )
    .unwrap();
    std::fs::write(
        d.join("g.geojson"),
        r#"{"type":"Polygon","coordinates":[[[0,0],[5,0],[5,5],[0,0]]]}"#,
    )
    .unwrap();
    let s = toml("a.geojson", "g.geojson", "", "").replace(
        "[map]\nresolution = 1.0",
        "[map]\nresolution = 1.0\ncrs = \"local\"",
    );
    check(&d, &s, &["a.geojson", "uav.region", "GeoJSON"]);
}

/// A file that is not an image.
#[test]
fn unreadable_image_is_refused() {
    let d = case_dir("not_png");
    std::fs::write(d.join("a.png"), b"definitely not a png").unwrap();
    png(&d, "g.png", 10, 10, |_, _| true);
    check(
        &d,
        &toml("a.png", "g.png", "", ""),
        &["a.png", "uav.region", "image"],
    );
}

/// A launch point in an obstacle.
#[test]
fn launch_off_traversable_ground_is_refused() {
    let d = case_dir("launch");
    square(&d);
    let s = toml("a.png", "g.png", "", "[launch]\nx = 1.0\ny = 25.0\n");
    check(&d, &s, &["launch", "traversable"]);
}

/// Raster masks need a scale.
#[test]
fn raster_without_resolution_is_refused() {
    let d = case_dir("no_resolution");
    square(&d);
    let s = toml("a.png", "g.png", "", "").replace("resolution = 1.0\n", "");
    check(&d, &s, &["map.resolution"]);
}

/// A reserve of the whole battery (or a negative one) is refused with the field named.
#[test]
fn a_reserve_of_the_whole_battery_is_refused() {
    let d = case_dir("reserve");
    square(&d);
    check(
        &d,
        &toml("a.png", "g.png", "reserve = 300.0\n", ""),
        &["scenario.toml", "uav.reserve", "less than uav.battery"],
    );
    check(
        &d,
        &toml("a.png", "g.png", "reserve = -1.0\n", ""),
        &["uav.reserve", "zero or positive"],
    );
}

/// A reserve shortens every planned sortie (without one, the field trial's plan uses the whole
/// battery) and the plan still validates against the full battery.
#[test]
fn a_reserve_shortens_every_sortie() {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/field-trial-large/scenario.toml");
    let mut w = World::load(&p).unwrap();
    let full = plan(&w, Method::Agcvg).unwrap();
    assert!(full.metrics.max_airborne > 54.0 + 1e-6);
    w.set_reserve(6.0).unwrap();
    let pl = plan(&w, Method::Agcvg).unwrap();
    assert!(
        pl.metrics.max_airborne <= 54.0 + 1e-6,
        "{}",
        pl.metrics.max_airborne
    );
    let r = agcvg_planner::validate(&pl, &w, agcvg_planner::ValidateOptions::default());
    assert!(r.is_valid(), "{:?}", r.violations);
    assert!(w.set_reserve(60.0).is_err());
}

/// A small file must not make a huge map: a PNG of 5000 x 5000 pixels (a few kilobytes), a
/// GeoJSON square of 10 km at 0.5 m, a polygon reaching 1e300 m: each refused at once, naming the
/// field, before anything is allocated for it.
#[test]
fn small_files_that_ask_for_huge_maps_are_refused() {
    let d = case_dir("huge_png");
    png(&d, "a.png", 5000, 5000, |_, _| true);
    png(&d, "g.png", 40, 30, |_, _| true);
    assert!(std::fs::metadata(d.join("a.png")).unwrap().len() < 200_000);
    check(
        &d,
        &toml("a.png", "g.png", "", ""),
        &["a.png", "uav.region", "5000 x 5000", "at most"],
    );
    let square = |side: f64| {
        format!(
            r#"{{"type":"Polygon","coordinates":[[[0,0],[{side},0],[{side},{side}],[0,{side}],[0,0]]]}}"#
        )
    };
    for (name, side, resolution) in [("geo_10km", 10_000.0, 0.5), ("geo_1e300", 1e300, 1.0)] {
        let d = case_dir(name);
        std::fs::write(d.join("a.geojson"), square(side)).unwrap();
        std::fs::write(d.join("g.geojson"), square(side)).unwrap();
        let s = toml("a.geojson", "g.geojson", "", "").replace(
            "[map]\nresolution = 1.0",
            &format!("[map]\nresolution = {resolution}\ncrs = \"local\""),
        );
        check(&d, &s, &["map.resolution", "coarser"]);
    }
}

/// A footprint narrower than a map cell is refused by name (1e-9 m asked for billions of lanes).
#[test]
fn a_footprint_narrower_than_a_cell_is_refused() {
    let d = case_dir("tiny_footprint");
    square(&d);
    let s = toml("a.png", "g.png", "", "").replace("footprint = 4.0", "footprint = 1e-9");
    check(&d, &s, &["uav.footprint", "narrower than a map cell"]);
}

/// A scenario names only its own files: no absolute path, no `..` out of its folder, no link
/// that points out of it; `map.image` must be a PNG or JPEG.
#[test]
fn a_scenario_names_only_its_own_files() {
    let d = case_dir("confined");
    square(&d);
    std::fs::create_dir_all(d.join("sub")).unwrap();
    png(&d.join("sub"), "b.png", 40, 30, |_, _| true);
    let outside = case_dir("confined_outside");
    png(&outside, "x.png", 40, 30, |_, _| true);
    for rel in [
        "/etc/passwd",
        "../confined_outside/x.png",
        "sub/../../confined_outside/x.png",
    ] {
        check(
            &d,
            &toml(rel, "g.png", "", ""),
            &["uav.region", "inside the scenario's folder"],
        );
    }
    std::os::unix::fs::symlink(outside.join("x.png"), d.join("link.png")).unwrap();
    check(
        &d,
        &toml("link.png", "g.png", "", ""),
        &["uav.region", "inside the scenario's folder"],
    );
    // Inside is fine, subfolders and `..` that stays inside included.
    let p = d.join("scenario.toml");
    std::fs::write(&p, toml("sub/../sub/b.png", "g.png", "", "")).unwrap();
    World::load(&p).unwrap();
    // Outside only when asked (`--allow-outside`).
    std::fs::write(&p, toml("../confined_outside/x.png", "g.png", "", "")).unwrap();
    assert!(World::load(&p).is_err());
    World::load_with(&p, true).unwrap();
    // A text file as the backdrop.
    std::fs::write(d.join("notes.txt"), "not a picture").unwrap();
    let s = toml("a.png", "g.png", "", "").replace("[map]\n", "[map]\nimage = \"notes.txt\"\n");
    check(&d, &s, &["map.image", "PNG or JPEG"]);
}
