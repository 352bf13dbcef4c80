//! The other formats: the field stack's goals, GeoJSON, CSV; latitude/longitude round trips;
//! refusals, and the `export` command.

use super::waypoints::parse_wpl;
use super::*;

/// The field stack's goal parsers, as they read the files: the first line skipped, each other
/// non-empty line split on commas, x and y as floats, the type stripped, and (UGV) a fifth
/// field, if there is one, as an integer. Prints the goals as JSON.
const STACK_PARSER: &str = r#"
import json, sys
goals = []
with open(sys.argv[1]) as f:
    for line in f.readlines()[1:]:
        line = line.strip()
        if line:
            parts = line.split(',')
            goal = [float(parts[1]), float(parts[2]), parts[3].strip()]
            if sys.argv[2] == 'ugv':
                goal.append(int(parts[4].strip()) if len(parts) > 4 else None)
            goals.append(goal)
print(json.dumps(goals))
"#;

/// Reads a goal file with the stack's rules: (x, y, type, UAV number).
fn stack_reads(text: &str, kind: &str) -> Vec<(f64, f64, String, Option<i64>)> {
    let file = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("goals-{kind}.txt"));
    std::fs::write(&file, text).unwrap();
    let o = Command::new("python3")
        .args(["-c", STACK_PARSER])
        .arg(&file)
        .arg(kind)
        .output()
        .expect("python3");
    assert!(
        o.status.success(),
        "the stack's parser refuses the {kind} file: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    rows.iter()
        .map(|r| {
            (
                r[0].as_f64().unwrap(),
                r[1].as_f64().unwrap(),
                r[2].as_str().unwrap().to_string(),
                r.get(3).and_then(|n| n.as_i64()),
            )
        })
        .collect()
}

/// Goals: rows exactly as the field stack's parsers read them, in REP-103 frames by default
/// (UGV odom: x forward, y left from its start; UAV ENU from its start); the rendezvous where
/// the plan has them; the paper's frames and the y bias as options.
#[test]
fn goals_are_what_the_field_stack_reads() {
    let p = planned("field-trial-large");
    let ugv_track = &p.vehicles.iter().find(|v| v.id == "ugv1").unwrap().track;
    let uav_track = &p.vehicles.iter().find(|v| v.id == "uav1").unwrap().track;
    let heading = 30.0_f64;
    let opts = ExportOptions {
        heading_deg: heading,
        ..ExportOptions::default()
    };
    let ugv_text = one(&p, Some("ugv1"), ExportFormat::Goals, &opts);
    for line in ugv_text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert!(f.len() == 4 || f.len() == 5, "{line:?}");
        assert!(
            f.iter().all(|x| !x.trim().is_empty()),
            "no empty field: {line:?}"
        );
        assert_eq!(f.len() == 5, f[3].trim() == "rv", "{line:?}");
    }
    let ugv = stack_reads(&ugv_text, "ugv");
    let rv: Vec<_> = ugv.iter().filter(|g| g.2 == "rv").collect();
    assert_eq!(rv.len(), p.rendezvous.len());
    assert!(
        rv.iter().all(|g| g.3 == Some(1)),
        "UAV number 1 from `uav1`"
    );
    assert!(ugv.iter().all(|g| g.2 == "rv" || g.2 == "wp"));
    // Back to the map: x forward (along the heading), y left.
    let h = heading.to_radians();
    let (fwd, left) = (Point::new(h.sin(), h.cos()), Point::new(-h.cos(), h.sin()));
    let start = ugv_track[0].pos();
    for (g, r) in rv.iter().zip(&p.rendezvous) {
        let at = start + fwd * g.0 + left * g.1;
        assert!(at.dist(Point::new(r.x, r.y)) < 2e-3, "{at:?} vs {r:?}");
    }
    assert!(
        ugv[0].0.abs() < 1e-9 && ugv[0].1.abs() < 1e-9,
        "odom origin at the UGV's start"
    );
    let uav = stack_reads(&one(&p, Some("uav1"), ExportFormat::Goals, &opts), "uav");
    let lands: Vec<_> = uav.iter().filter(|g| g.2 == "rv").collect();
    assert_eq!(lands.len(), p.rendezvous.len());
    let uav_start = uav_track[0].pos();
    for (g, r) in lands.iter().zip(&p.rendezvous) {
        // ENU: x east, y north, whatever the heading.
        let at = uav_start + Point::new(g.0, g.1);
        assert!(at.dist(Point::new(r.x, r.y)) < 2e-3, "{at:?} vs {r:?}");
    }
    // The y bias is taken off, for a stack that adds it back; the UAV number can be set.
    let biased = ExportOptions {
        ugv_y_bias: 3.0,
        uav_number: Some(2),
        ..opts.clone()
    };
    let b = stack_reads(&one(&p, Some("ugv1"), ExportFormat::Goals, &biased), "ugv");
    for (a, b) in ugv.iter().zip(&b) {
        assert!((a.1 - 3.0 - b.1).abs() < 2e-3 && (a.0 - b.0).abs() < 1e-9);
    }
    assert!(b.iter().filter(|g| g.2 == "rv").all(|g| g.3 == Some(2)));
    // The paper's frames: UGV x left, y forward; UAV 1 m ahead, x forward, y right.
    let paper = ExportOptions {
        frames: FramePreset::Paper.frames(),
        ..ExportOptions::default()
    };
    let pu = stack_reads(&one(&p, Some("ugv1"), ExportFormat::Goals, &paper), "ugv");
    let pa = stack_reads(&one(&p, Some("uav1"), ExportFormat::Goals, &paper), "uav");
    let north = ExportOptions::default();
    let ru = stack_reads(&one(&p, Some("ugv1"), ExportFormat::Goals, &north), "ugv");
    for (a, b) in pu.iter().zip(&ru) {
        // Heading north: paper (left, forward) = REP-103 (forward, left) swapped.
        assert!((a.0 - b.1).abs() < 2e-3 && (a.1 - b.0).abs() < 2e-3);
    }
    assert!(
        (pa[0].0 + 1.0).abs() < 1e-9 && pa[0].1.abs() < 1e-9,
        "{:?}",
        pa[0]
    );
}

/// A UAV whose id has no number needs --uav-number for the UGV's rv rows.
#[test]
fn goals_need_a_uav_number() {
    let mut p = planned("field-trial-small");
    for v in &mut p.vehicles {
        if v.id == "uav1" {
            v.id = "drone".into();
        }
    }
    let e = export(
        &p,
        Some("ugv1"),
        ExportFormat::Goals,
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, ExportError::NoUavNumber(_)), "{e}");
    assert!(e.to_string().contains("--uav-number"), "{e}");
}

/// GeoJSON: both tracks and every rendezvous; coordinates map back within a centimetre.
#[test]
fn geojson_has_both_tracks_and_the_rendezvous() {
    let p = planned("rotated-farm");
    let g = p
        .georef
        .clone()
        .expect("lon/lat GeoJSON input keeps its georeference");
    let v: serde_json::Value = serde_json::from_str(&one(
        &p,
        None,
        ExportFormat::GeoJson,
        &ExportOptions::default(),
    ))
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
    let text = one(
        &p,
        Some("ugv1"),
        ExportFormat::Csv,
        &ExportOptions::default(),
    );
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
    assert_eq!(
        o.status.code(),
        Some(2),
        "a format the command line cannot take: usage"
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown format"));
}
