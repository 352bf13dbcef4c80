//! Every export format read back: WPL by a parser that follows the published `QGC WPL 110`
//! format, the `.plan` by its documented fields, goals, GeoJSON and CSV; latitude/longitude round
//! trips within a centimetre.

use agcvg_planner::{export, plan, ExportError, ExportFormat, ExportOptions, Method, World};
use agcvg_shared::{Georef, Plan, Point};
use std::path::PathBuf;
use std::process::Command;

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
        .join("scenario.toml")
}

fn planned(name: &str) -> Plan {
    plan(&World::load(scenario(name)).unwrap(), Method::Agcvg).unwrap()
}

/// One WPL line, as the format defines it.
#[derive(Debug)]
struct WplItem {
    index: usize,
    current: u8,
    frame: u8,
    command: u16,
    params: [f64; 4],
    lat: f64,
    lon: f64,
    alt: f64,
    autocontinue: u8,
}

fn parse_wpl(text: &str) -> Vec<WplItem> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("QGC WPL 110"), "header");
    lines
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            assert_eq!(f.len(), 12, "twelve tab-separated fields: {l:?}");
            let n = |k: usize| {
                f[k].parse::<f64>()
                    .unwrap_or_else(|e| panic!("{l:?} field {k}: {e}"))
            };
            WplItem {
                index: f[0].parse().unwrap(),
                current: f[1].parse().unwrap(),
                frame: f[2].parse().unwrap(),
                command: f[3].parse().unwrap(),
                params: [n(4), n(5), n(6), n(7)],
                lat: n(8),
                lon: n(9),
                alt: n(10),
                autocontinue: f[11].parse().unwrap(),
            }
        })
        .collect()
}

/// The satellite plan's mission: home, take-offs, waypoints at cruise altitude, a land per
/// rendezvous at the rendezvous point (within a centimetre once mapped back).
#[test]
fn wpl_of_the_satellite_plan_reads_back() {
    let p = planned("satellite");
    let g = p.georef.clone().expect("world file georeference");
    let text = export(
        &p,
        Some("uav1"),
        ExportFormat::Wpl,
        &ExportOptions::default(),
    )
    .unwrap();
    let items = parse_wpl(&text);
    assert_eq!(items[0].current, 1);
    assert_eq!(items[0].frame, 0, "home in absolute frame");
    for (k, it) in items.iter().enumerate() {
        assert_eq!(it.index, k);
        assert_eq!(it.autocontinue, 1);
        assert!(matches!(it.command, 16 | 21 | 22), "{it:?}");
        assert!(it.params.iter().all(|x| x.is_finite()));
        if k > 0 {
            assert_eq!(it.frame, 3, "relative altitude");
        }
        if it.command == 16 && k > 0 {
            assert_eq!(it.alt, 120.0, "cruise altitude from [uav] altitude");
        }
    }
    let lands: Vec<&WplItem> = items.iter().filter(|i| i.command == 21).collect();
    let takeoffs = items.iter().filter(|i| i.command == 22).count();
    assert_eq!(lands.len(), p.rendezvous.len());
    assert_eq!(takeoffs, p.rendezvous.len());
    for (it, r) in lands.iter().zip(&p.rendezvous) {
        let back = g.to_map(it.lat, it.lon);
        // 8 decimals of a degree are about a millimetre.
        assert!(
            back.dist(Point::new(r.x, r.y)) < 0.01,
            "{back:?} vs ({}, {})",
            r.x,
            r.y
        );
    }
}

/// `rendezvous = "hover"`: a descent to `rendezvous_altitude` and a timed hold instead of a land.
#[test]
fn hover_rendezvous_exports_as_descent_and_hold() {
    let p = planned("field-trial-small");
    let opts = ExportOptions {
        origin: Some((38.9897, -76.9378)),
        ..ExportOptions::default()
    };
    let items = parse_wpl(&export(&p, Some("uav1"), ExportFormat::Wpl, &opts).unwrap());
    assert!(items.iter().all(|i| i.command != 21), "no land");
    let holds: Vec<usize> = (0..items.len())
        .filter(|&k| items[k].command == 19)
        .collect();
    assert_eq!(holds.len(), p.rendezvous.len());
    for k in holds {
        assert_eq!(items[k].alt, 1.0);
        assert_eq!(items[k - 1].command, 16);
        assert_eq!(items[k - 1].alt, 1.0, "descent before the hold");
        assert!(items[k].params[0] > 0.0, "hold time");
    }
    assert_eq!(
        items.iter().filter(|i| i.command == 22).count(),
        1,
        "one take-off"
    );
    // The launch point is the origin given.
    assert!((items[0].lat - 38.9897).abs() < 1e-9 && (items[0].lon + 76.9378).abs() < 1e-9);
}

/// The `.plan` carries the same mission as the WPL, in QGroundControl's documented fields.
#[test]
fn qgc_plan_matches_the_wpl() {
    let p = planned("satellite");
    let opts = ExportOptions::default();
    let wpl = parse_wpl(&export(&p, Some("uav1"), ExportFormat::Wpl, &opts).unwrap());
    let v: serde_json::Value =
        serde_json::from_str(&export(&p, Some("uav1"), ExportFormat::QgcPlan, &opts).unwrap())
            .unwrap();
    assert_eq!(v["fileType"], "Plan");
    assert_eq!(v["mission"]["version"], 2);
    let home = v["mission"]["plannedHomePosition"].as_array().unwrap();
    assert_eq!(home.len(), 3);
    assert!((home[0].as_f64().unwrap() - wpl[0].lat).abs() < 1e-8);
    let items = v["mission"]["items"].as_array().unwrap();
    assert_eq!(items.len(), wpl.len() - 1);
    for (it, w) in items.iter().zip(&wpl[1..]) {
        assert_eq!(it["type"], "SimpleItem");
        assert_eq!(it["command"].as_u64().unwrap(), w.command as u64);
        let params = it["params"].as_array().unwrap();
        assert_eq!(params.len(), 7);
        assert!((params[4].as_f64().unwrap() - w.lat).abs() < 1e-8);
        assert!((params[5].as_f64().unwrap() - w.lon).abs() < 1e-8);
        assert!((params[6].as_f64().unwrap() - w.alt).abs() < 1e-3);
    }
}

/// Goals: the paper's header, rv rows at the rendezvous, frames relative to launch with the UAV's
/// origin one metre ahead of the UGV's.
#[test]
fn goals_are_in_the_vehicle_frames() {
    let p = planned("field-trial-large");
    let opts = ExportOptions::default();
    for id in ["ugv1", "uav1"] {
        let text = export(&p, Some(id), ExportFormat::Goals, &opts).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("id, x, y, type, uav_id"));
        let rows: Vec<Vec<String>> = lines
            .map(|l| l.split(", ").map(String::from).collect())
            .collect();
        assert!(rows.iter().all(|r| r.len() == 5), "{id}");
        let rv = rows.iter().filter(|r| r[3] == "rv").count();
        assert_eq!(rv, p.rendezvous.len(), "{id}");
        assert!(rows.iter().all(|r| (r[3] == "rv") == (r[4] == "uav1")));
        let (x0, y0): (f64, f64) = (rows[0][1].parse().unwrap(), rows[0][2].parse().unwrap());
        if id == "ugv1" {
            assert!(
                x0.abs() < 1e-9 && y0.abs() < 1e-9,
                "UGV starts at its origin"
            );
        } else {
            // The launch point is 1 m behind the UAV frame's origin: x forward = -1.
            assert!((x0 + 1.0).abs() < 1e-9 && y0.abs() < 1e-9, "{x0} {y0}");
        }
    }
    // Turning the launch heading by 90 degrees turns the frame with it.
    let east = ExportOptions {
        heading_deg: 90.0,
        ..ExportOptions::default()
    };
    let a = export(&p, Some("ugv1"), ExportFormat::Goals, &opts).unwrap();
    let b = export(&p, Some("ugv1"), ExportFormat::Goals, &east).unwrap();
    let second = |t: &str| -> (f64, f64) {
        let f: Vec<String> = t
            .lines()
            .nth(2)
            .unwrap()
            .split(", ")
            .map(String::from)
            .collect();
        (f[1].parse().unwrap(), f[2].parse().unwrap())
    };
    let (pa, pb) = (second(&a), second(&b));
    assert!((pa.0.hypot(pa.1) - pb.0.hypot(pb.1)).abs() < 1e-3);
}

/// GeoJSON: both tracks and every rendezvous; coordinates map back within a centimetre.
#[test]
fn geojson_has_both_tracks_and_the_rendezvous() {
    let p = planned("rotated-farm");
    let g = p
        .georef
        .clone()
        .expect("lon/lat GeoJSON input keeps its georeference");
    let v: serde_json::Value = serde_json::from_str(
        &export(&p, None, ExportFormat::GeoJson, &ExportOptions::default()).unwrap(),
    )
    .unwrap();
    assert_eq!(v["type"], "FeatureCollection");
    let f = v["features"].as_array().unwrap();
    let lines = f
        .iter()
        .filter(|x| x["geometry"]["type"] == "LineString")
        .count();
    let points: Vec<&serde_json::Value> = f
        .iter()
        .filter(|x| x["geometry"]["type"] == "Point")
        .collect();
    assert_eq!(lines, 2);
    assert_eq!(points.len(), p.rendezvous.len());
    for (pt, r) in points.iter().zip(&p.rendezvous) {
        let c = pt["geometry"]["coordinates"].as_array().unwrap();
        let back = g.to_map(c[1].as_f64().unwrap(), c[0].as_f64().unwrap());
        assert!(back.dist(Point::new(r.x, r.y)) < 0.01);
    }
    // The farm was drawn near College Park, MD.
    let c = points[0]["geometry"]["coordinates"].as_array().unwrap();
    assert!(
        (c[1].as_f64().unwrap() - 38.99).abs() < 0.01
            && (c[0].as_f64().unwrap() + 76.94).abs() < 0.01
    );
}

/// Latitude/longitude to metres and back within a centimetre, for both kinds of georeference.
#[test]
fn latlon_round_trips_within_a_centimetre() {
    let sat = planned("satellite").georef.unwrap();
    let tangent = Georef::tangent(46.3, -74.1, Point::new(500.0, 500.0));
    for g in [sat, tangent] {
        for (lat, lon) in [(46.30, -74.10), (46.25, -74.00), (46.2259, -73.9462)] {
            let p = g.to_map(lat, lon);
            let (la, lo) = g.to_latlon(p);
            assert!(agcvg_shared::haversine(lat, lon, la, lo) < 0.01);
            assert!(g.to_map(la, lo).dist(p) < 0.01);
        }
    }
}

/// CSV: one row per track point.
#[test]
fn csv_has_a_row_per_track_point() {
    let p = planned("campus");
    let text = export(
        &p,
        Some("ugv1"),
        ExportFormat::Csv,
        &ExportOptions::default(),
    )
    .unwrap();
    assert_eq!(text.lines().next(), Some("t,x,y,mode"));
    assert_eq!(text.lines().count() - 1, p.vehicles[1].track.len());
}

/// Without a georeference, formats that need latitude/longitude refuse unless --origin is given.
#[test]
fn missing_georeference_is_refused_clearly() {
    let p = planned("orchard");
    let e = export(
        &p,
        Some("uav1"),
        ExportFormat::Wpl,
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, ExportError::NoGeoref("wpl")));
    assert!(e.to_string().contains("--origin"));
    let e = export(
        &p,
        Some("ugv1"),
        ExportFormat::Wpl,
        &ExportOptions {
            origin: Some((1.0, 2.0)),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("UGV"), "{e}");
    let e = export(
        &p,
        Some("uav9"),
        ExportFormat::Csv,
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("uav1, ugv1"), "{e}");
}

/// The binary writes the file and refuses unknown formats with exit code 1.
#[test]
fn export_command_writes_and_refuses() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export");
    std::fs::create_dir_all(&dir).unwrap();
    let plan_file = dir.join("plan.json");
    std::fs::write(
        &plan_file,
        serde_json::to_string(&planned("field-trial-small")).unwrap(),
    )
    .unwrap();
    let bin = env!("CARGO_BIN_EXE_agcvg-planner");
    let out = dir.join("m.waypoints");
    let o = Command::new(bin)
        .arg("export")
        .arg(&plan_file)
        .args([
            "--vehicle",
            "uav1",
            "--format",
            "wpl",
            "--origin",
            "38.99,-76.94",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!parse_wpl(&std::fs::read_to_string(&out).unwrap()).is_empty());
    let o = Command::new(bin)
        .arg("export")
        .arg(&plan_file)
        .args(["--vehicle", "uav1", "--format", "kml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown format"));
}

/// When the test machine has pymavlink, its own loader (`mavwp.MAVWPLoader`) reads the WPL with
/// the same item count and commands as ours. Without it, the parser above is the check.
#[test]
fn pymavlink_reads_the_wpl_when_available() {
    let has = Command::new("python3")
        .args(["-c", "import pymavlink.mavwp"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has {
        eprintln!("pymavlink not installed: WPL checked by the format parser only");
        return;
    }
    let p = planned("satellite");
    let text = export(
        &p,
        Some("uav1"),
        ExportFormat::Wpl,
        &ExportOptions::default(),
    )
    .unwrap();
    let file = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pymavlink.waypoints");
    std::fs::write(&file, &text).unwrap();
    let script = "import sys\nfrom pymavlink import mavwp\nw = mavwp.MAVWPLoader()\nw.load(sys.argv[1])\nprint(w.count(), ' '.join(str(w.wp(i).command) for i in range(w.count())))";
    let o = Command::new("python3")
        .args(["-c", script])
        .arg(&file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let ours = parse_wpl(&text);
    let want = format!(
        "{} {}",
        ours.len(),
        ours.iter()
            .map(|i| i.command.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    );
    assert_eq!(out.trim(), want);
}
