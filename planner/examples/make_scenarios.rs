//! Writes the shipped scenarios' masks, GeoJSON files and TOML files under `scenarios/`.
//! Deterministic: running it again reproduces the same files. The satellite scenario's data is
//! copied from shared/data (see scenarios/satellite/NOTICE.md) and not written here.
//!
//! Run from the workspace root: `cargo run -p agcvg-planner --example make_scenarios`.

use std::f64::consts::PI;
use std::fs;
use std::path::Path;

/// A raster being drawn: `f(x, y)` in metres decides each pixel.
fn mask(w: usize, h: usize, r: f64, f: impl Fn(f64, f64) -> bool) -> image::GrayImage {
    image::GrayImage::from_fn(w as u32, h as u32, |col, row| {
        let x = (col as f64 + 0.5) * r;
        let y = (h as f64 - row as f64 - 0.5) * r;
        image::Luma([if f(x, y) { 255 } else { 0 }])
    })
}

fn save(dir: &Path, name: &str, img: &image::GrayImage) {
    img.save(dir.join(name)).expect("write mask");
}

fn write(dir: &Path, name: &str, text: &str) {
    fs::write(dir.join(name), text).expect("write file");
}

fn ellipse(x: f64, y: f64, cx: f64, cy: f64, rx: f64, ry: f64) -> bool {
    ((x - cx) / rx).powi(2) + ((y - cy) / ry).powi(2) <= 1.0
}

fn main() {
    let root = Path::new("scenarios");

    // The paper's first field trial: 6.4 m x 10 m, UAV over the whole plot, UGV on its lower part.
    let d = root.join("field-trial-small");
    fs::create_dir_all(&d).unwrap();
    save(&d, "uav.png", &mask(128, 200, 0.05, |_, _| true));
    save(&d, "ugv.png", &mask(128, 200, 0.05, |_, y| y < 6.0));
    save(&d, "drive.png", &mask(128, 200, 0.05, |_, _| true));
    write(
        &d,
        "scenario.toml",
        r#"name = "field-trial-small"
description = "The paper's first field trial: a 6.4 m x 10 m plot; the battery gives at least three rendezvous"
[map]
resolution = 0.05
[uav]
region = "uav.png"
footprint = 1.0
speed = 0.5
battery = 48.0
takeoff = 4.0
landing = 4.0
recharge = 0.0
altitude = 3.0
rendezvous = "hover"
rendezvous_altitude = 1.0
[ugv]
region = "ugv.png"
traversable = "drive.png"
footprint = 0.6
speed = 0.25
[launch]
x = 0.3
y = 0.3
"#,
    );

    // The second field trial: 10 m x 25 m.
    let d = root.join("field-trial-large");
    fs::create_dir_all(&d).unwrap();
    save(&d, "uav.png", &mask(200, 500, 0.05, |_, _| true));
    save(
        &d,
        "ugv.png",
        &mask(200, 500, 0.05, |x, _| x > 3.0 && x < 7.0),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "field-trial-large"
description = "The paper's second field trial: a 10 m x 25 m plot; the battery gives at least four rendezvous"
[map]
resolution = 0.05
[uav]
region = "uav.png"
footprint = 1.5
speed = 0.8
battery = 60.0
takeoff = 4.0
landing = 4.0
recharge = 0.0
altitude = 3.0
[ugv]
region = "ugv.png"
footprint = 0.8
speed = 0.3
"#,
    );

    // A lake covered from the air, its shore from the ground.
    let d = root.join("lake-and-shore");
    fs::create_dir_all(&d).unwrap();
    let lake = |x: f64, y: f64| {
        ellipse(
            x,
            y,
            200.0,
            150.0,
            120.0 + 15.0 * (3.0 * x / 60.0).sin(),
            80.0,
        )
    };
    save(&d, "lake.png", &mask(400, 300, 1.0, lake));
    save(
        &d,
        "shore.png",
        &mask(400, 300, 1.0, |x, y| {
            !lake(x, y) && ellipse(x, y, 200.0, 150.0, 160.0, 120.0)
        }),
    );
    save(&d, "land.png", &mask(400, 300, 1.0, |x, y| !lake(x, y)));
    write(
        &d,
        "scenario.toml",
        r#"name = "lake-and-shore"
description = "A lake surveyed by the UAV while the UGV sweeps the shore around it"
[map]
resolution = 1.0
[uav]
region = "lake.png"
footprint = 12.0
speed = 6.0
battery = 250.0
takeoff = 15.0
landing = 15.0
recharge = 120.0
[ugv]
region = "shore.png"
traversable = "land.png"
footprint = 5.0
speed = 1.5
"#,
    );

    // A river across the map: the UAV covers the water, the UGV both banks, over one bridge.
    let d = root.join("river");
    fs::create_dir_all(&d).unwrap();
    let centre = |x: f64| 150.0 + 40.0 * (2.0 * PI * x / 250.0).sin();
    let water = move |x: f64, y: f64| (y - centre(x)).abs() < 25.0;
    let bridge = |x: f64, _y: f64| (x - 240.0).abs() < 4.0;
    save(&d, "water.png", &mask(500, 300, 1.0, water));
    save(
        &d,
        "banks.png",
        &mask(500, 300, 1.0, move |x, y| {
            let dist = (y - centre(x)).abs();
            dist >= 25.0 && dist < 55.0
        }),
    );
    save(
        &d,
        "ground.png",
        &mask(500, 300, 1.0, move |x, y| !water(x, y) || bridge(x, y)),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "river"
description = "A winding river: the UAV covers the water, the UGV both banks, crossing on one bridge"
[map]
resolution = 1.0
[uav]
region = "water.png"
footprint = 10.0
speed = 5.0
battery = 300.0
takeoff = 10.0
landing = 10.0
recharge = 60.0
[ugv]
region = "banks.png"
traversable = "ground.png"
footprint = 6.0
speed = 2.0
[launch]
x = 5.0
y = 60.0
"#,
    );

    // Separate ponds for the UAV, a road grid for the UGV.
    let d = root.join("disconnected-ponds");
    fs::create_dir_all(&d).unwrap();
    let ponds = [
        (70.0, 70.0, 35.0),
        (230.0, 90.0, 45.0),
        (120.0, 230.0, 40.0),
        (300.0, 250.0, 30.0),
        (330.0, 130.0, 25.0),
    ];
    save(
        &d,
        "ponds.png",
        &mask(400, 320, 1.0, |x, y| {
            ponds
                .iter()
                .any(|&(cx, cy, r)| ellipse(x, y, cx, cy, r, r * 0.8))
        }),
    );
    let road = |x: f64, y: f64| {
        let near = |v: f64, step: f64| (v.rem_euclid(step) - step / 2.0).abs() < 4.0;
        (near(x, 160.0) || near(y, 160.0)) && x > 8.0 && y > 8.0 && x < 392.0 && y < 312.0
    };
    save(&d, "roads.png", &mask(400, 320, 1.0, road));
    write(
        &d,
        "scenario.toml",
        r#"name = "disconnected-ponds"
description = "Five separate ponds for the UAV; the UGV sweeps a grid of farm roads"
[map]
resolution = 1.0
[uav]
region = "ponds.png"
footprint = 10.0
speed = 6.0
battery = 250.0
takeoff = 10.0
landing = 10.0
recharge = 100.0
[ugv]
region = "roads.png"
footprint = 8.0
speed = 1.0
"#,
    );

    // Overlapping regions: a field shared by both, each with a part of its own.
    let d = root.join("overlapping-fields");
    fs::create_dir_all(&d).unwrap();
    save(
        &d,
        "air.png",
        &mask(300, 200, 1.0, |x, y| {
            x > 20.0 && x < 200.0 && y > 20.0 && y < 180.0
        }),
    );
    save(
        &d,
        "ground.png",
        &mask(300, 200, 1.0, |x, y| {
            x > 120.0 && x < 280.0 && y > 40.0 && y < 160.0
        }),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "overlapping-fields"
description = "Two rectangular fields that overlap: the UAV and the UGV both cover the shared part"
[map]
resolution = 1.0
[uav]
region = "air.png"
footprint = 8.0
speed = 5.0
battery = 300.0
takeoff = 8.0
landing = 8.0
recharge = 60.0
[ugv]
region = "ground.png"
footprint = 4.0
speed = 1.2
"#,
    );

    // An orchard: tree rows are obstacles for the UGV, not for the UAV (GeoJSON, local metres).
    let d = root.join("orchard");
    fs::create_dir_all(&d).unwrap();
    let mut holes = String::new();
    for k in 0..6 {
        let x0 = 30.0 + k as f64 * 25.0;
        holes.push_str(&format!(
            ",[[{x0},30],[{x1},30],[{x1},150],[{x0},150],[{x0},30]]",
            x1 = x0 + 6.0
        ));
    }
    write(
        &d,
        "ground.geojson",
        &format!(
            r#"{{"type":"Feature","properties":{{"name":"orchard floor"}},"geometry":{{"type":"Polygon","coordinates":[[[5,5],[195,5],[195,175],[5,175],[5,5]]{holes}]}}}}"#
        ),
    );
    write(
        &d,
        "canopy.geojson",
        r#"{"type":"Feature","properties":{"name":"canopy"},"geometry":{"type":"Polygon","coordinates":[[[20,20],[190,20],[190,160],[20,160],[20,20]]]}}"#,
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "orchard"
description = "Tree rows: obstacles for the UGV between them, a canopy for the UAV above (GeoJSON polygons with holes)"
[map]
resolution = 0.5
crs = "local"
[uav]
region = "canopy.geojson"
footprint = 8.0
speed = 4.0
battery = 360.0
takeoff = 10.0
landing = 10.0
recharge = 90.0
[ugv]
region = "ground.geojson"
footprint = 3.0
speed = 1.0
[launch]
x = 6.0
y = 6.0
"#,
    );

    // An L-shaped farm turned by 30 degrees, in longitude/latitude (near College Park, MD).
    let d = root.join("rotated-farm");
    fs::create_dir_all(&d).unwrap();
    let ll = |pts: &[(f64, f64)]| -> String {
        let (lat0, lon0) = (38.9900f64, -76.9400f64);
        let rot = 30f64.to_radians();
        let coords: Vec<String> = pts
            .iter()
            .chain(std::iter::once(&pts[0]))
            .map(|&(x, y)| {
                let (xr, yr) = (x * rot.cos() - y * rot.sin(), x * rot.sin() + y * rot.cos());
                let lat = lat0 + (yr / 6_371_008.8).to_degrees();
                let lon = lon0 + (xr / (6_371_008.8 * lat0.to_radians().cos())).to_degrees();
                format!("[{lon:.9},{lat:.9}]")
            })
            .collect();
        format!("[{}]", coords.join(","))
    };
    let l_shape = [
        (100.0, 0.0),
        (300.0, 0.0),
        (300.0, 80.0),
        (180.0, 80.0),
        (180.0, 220.0),
        (100.0, 220.0),
    ];
    let strip = [(90.0, -10.0), (310.0, -10.0), (310.0, 40.0), (90.0, 40.0)];
    write(
        &d,
        "farm.geojson",
        &format!(
            r#"{{"type":"FeatureCollection","features":[{{"type":"Feature","properties":{{}},"geometry":{{"type":"Polygon","coordinates":[{}]}}}}]}}"#,
            ll(&l_shape)
        ),
    );
    write(
        &d,
        "track.geojson",
        &format!(
            r#"{{"type":"Feature","properties":{{}},"geometry":{{"type":"Polygon","coordinates":[{}]}}}}"#,
            ll(&strip)
        ),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "rotated-farm"
description = "An L-shaped farm turned 30 degrees, given in longitude/latitude; the UGV sweeps a farm track along its southern edge"
[map]
resolution = 1.0
[uav]
region = "farm.geojson"
footprint = 10.0
speed = 5.0
battery = 240.0
takeoff = 10.0
landing = 10.0
recharge = 60.0
[ugv]
region = "track.geojson"
footprint = 4.0
speed = 1.0
"#,
    );

    // A campus: buildings are holes for the UGV, roofs are covered from the air.
    let d = root.join("campus");
    fs::create_dir_all(&d).unwrap();
    let buildings = [
        (40.0, 40.0, 60.0, 30.0),
        (150.0, 30.0, 40.0, 70.0),
        (60.0, 130.0, 90.0, 25.0),
        (200.0, 140.0, 35.0, 35.0),
    ];
    let in_building = move |x: f64, y: f64| {
        buildings
            .iter()
            .any(|&(bx, by, bw, bh)| x > bx && x < bx + bw && y > by && y < by + bh)
    };
    save(
        &d,
        "all.png",
        &mask(260, 200, 1.0, |x, y| {
            x > 5.0 && y > 5.0 && x < 255.0 && y < 195.0
        }),
    );
    save(
        &d,
        "open.png",
        &mask(260, 200, 1.0, move |x, y| {
            x > 5.0 && y > 5.0 && x < 255.0 && y < 195.0 && !in_building(x, y)
        }),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "campus"
description = "A campus: the UAV covers everything, roofs included; the UGV the open ground around four buildings"
[map]
resolution = 1.0
[uav]
region = "all.png"
footprint = 15.0
speed = 6.0
battery = 300.0
takeoff = 10.0
landing = 10.0
recharge = 60.0
[ugv]
region = "open.png"
footprint = 6.0
speed = 1.5
"#,
    );

    // A coastline: the sea strip from the air, the beach from the ground.
    let d = root.join("coastline");
    fs::create_dir_all(&d).unwrap();
    let coast = |x: f64| 120.0 + 30.0 * (x / 70.0).sin() + 15.0 * (x / 23.0).cos();
    save(
        &d,
        "sea.png",
        &mask(600, 260, 1.0, move |x, y| {
            y > coast(x) && y < coast(x) + 70.0
        }),
    );
    save(
        &d,
        "beach.png",
        &mask(600, 260, 1.0, move |x, y| {
            y <= coast(x) && y > coast(x) - 30.0
        }),
    );
    save(
        &d,
        "land.png",
        &mask(600, 260, 1.0, move |x, y| y <= coast(x)),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "coastline"
description = "A wavy coastline: the UAV surveys a strip of sea, the UGV the beach along it"
[map]
resolution = 1.0
[uav]
region = "sea.png"
footprint = 10.0
speed = 8.0
battery = 240.0
takeoff = 12.0
landing = 12.0
recharge = 90.0
[ugv]
region = "beach.png"
traversable = "land.png"
footprint = 5.0
speed = 1.5
"#,
    );

    // A large farm with irrigation ponds as obstacles for the UGV (scale).
    let d = root.join("large-farm");
    fs::create_dir_all(&d).unwrap();
    let pond = |x: f64, y: f64| {
        ellipse(x, y, 300.0, 420.0, 60.0, 40.0) || ellipse(x, y, 620.0, 250.0, 50.0, 70.0)
    };
    save(
        &d,
        "fields.png",
        &mask(800, 600, 1.0, |x, y| {
            x > 10.0 && y > 10.0 && x < 790.0 && y < 590.0
        }),
    );
    save(
        &d,
        "tracks.png",
        &mask(800, 600, 1.0, move |x, y| {
            !pond(x, y)
                && x > 10.0
                && y > 10.0
                && x < 790.0
                && y < 590.0
                && ((x - 400.0).abs() < 60.0 || (y - 300.0).abs() < 40.0)
        }),
    );
    save(
        &d,
        "drive.png",
        &mask(800, 600, 1.0, move |x, y| !pond(x, y)),
    );
    write(
        &d,
        "scenario.toml",
        r#"name = "large-farm"
description = "An 800 m x 600 m farm surveyed from the air; the UGV sweeps a cross of farm tracks and drives around two ponds"
[map]
resolution = 1.0
[uav]
region = "fields.png"
footprint = 20.0
speed = 10.0
battery = 400.0
takeoff = 20.0
landing = 20.0
recharge = 300.0
[ugv]
region = "tracks.png"
traversable = "drive.png"
footprint = 6.0
speed = 2.0
"#,
    );

    // The satellite scenario's UGV region: the open ground of the real mask within a central band.
    let d = root.join("satellite");
    let src = image::open(d.join("img.map.png"))
        .expect("satellite mask")
        .to_rgba8();
    let band = image::GrayImage::from_fn(src.width(), src.height(), |c, r| {
        let open = src.get_pixel(c, r).0[..3].iter().any(|v| *v > 127);
        image::Luma([
            if open && (260..=420).contains(&r) && (120..=980).contains(&c) {
                255
            } else {
                0
            },
        ])
    });
    band.save(d.join("ugv.png")).expect("write ugv mask");
    println!("scenarios written under {}", root.display());
}
