//! The `.plan`'s geofence, rally points and altitude reference: an inclusion polygon that holds
//! every point of both tracks at least the margin inside it, a rally point at each rendezvous,
//! altitudes relative to home by default or above mean sea level when asked (the WPL too); and
//! lane ends kept inside the region when asked.

use super::*;

/// The distance from `p` to the polygon's boundary, and whether `p` is inside (map frame).
fn inside_by(poly: &[Point], p: Point) -> (bool, f64) {
    let mut inside = false;
    let mut d = f64::INFINITY;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y) {
            inside = !inside;
        }
        let (ab, ap) = ((b.x - a.x, b.y - a.y), (p.x - a.x, p.y - a.y));
        let len2 = ab.0 * ab.0 + ab.1 * ab.1;
        let s = ((ap.0 * ab.0 + ap.1 * ab.1) / len2).clamp(0.0, 1.0);
        d = d.min((p.x - a.x - s * ab.0).hypot(p.y - a.y - s * ab.1));
    }
    (inside, d)
}

#[test]
fn the_plan_file_fences_both_tracks_and_rallies_at_each_rendezvous() {
    let p = planned("satellite");
    let g = p.georef.clone().unwrap();
    for margin in [5.0, 0.0] {
        let opts = ExportOptions {
            fence_margin: margin,
            ..ExportOptions::default()
        };
        let q = &per_sortie(&p, ExportFormat::QgcPlan, &opts)[0];
        let v: serde_json::Value = serde_json::from_str(q).unwrap();
        let polygons = v["geoFence"]["polygons"].as_array().unwrap();
        assert_eq!(polygons.len(), 1, "{}", v["geoFence"]);
        assert_eq!(polygons[0]["inclusion"], true);
        assert_eq!(polygons[0]["version"], 1);
        let fence: Vec<Point> = polygons[0]["polygon"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| g.to_map(c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
            .collect();
        assert!(fence.len() >= 3);
        for veh in &p.vehicles {
            for t in &veh.track {
                let (inside, d) = inside_by(&fence, t.pos());
                assert!(
                    inside || d < 1e-3,
                    "margin {margin}: {} at ({}, {}) is outside the fence",
                    veh.id,
                    t.x,
                    t.y
                );
                assert!(
                    d >= 0.98 * margin - 1e-3,
                    "margin {margin}: {} at ({}, {}) is {d} m from the fence",
                    veh.id,
                    t.x,
                    t.y
                );
            }
        }
        let rally = v["rallyPoints"]["points"].as_array().unwrap();
        assert_eq!(v["rallyPoints"]["version"], 2);
        assert_eq!(rally.len(), p.rendezvous.len());
        for (r, point) in p.rendezvous.iter().zip(rally) {
            let at = g.to_map(point[0].as_f64().unwrap(), point[1].as_f64().unwrap());
            assert!(
                at.dist(Point::new(r.x, r.y)) < 0.01,
                "{point} against {r:?}"
            );
            assert!(
                point[2].as_f64().unwrap() > 0.0,
                "rally altitude above home"
            );
        }
    }
}

/// `home_amsl`: every positioned item in MAV_FRAME_GLOBAL at the relative altitude plus home's,
/// home at that altitude; the `.plan` says AMSL (altitude mode 2) where it said relative (1).
#[test]
fn altitudes_above_mean_sea_level_when_asked() {
    let p = planned("satellite");
    let rel = ExportOptions::default();
    let amsl = ExportOptions {
        home_amsl: Some(120.0),
        ..ExportOptions::default()
    };
    let (w0, w1) = (
        &per_sortie(&p, ExportFormat::Wpl, &rel)[0],
        &per_sortie(&p, ExportFormat::Wpl, &amsl)[0],
    );
    let (a, b) = (
        super::waypoints::parse_wpl(w0),
        super::waypoints::parse_wpl(w1),
    );
    assert_eq!(a.len(), b.len());
    assert_eq!((a[0].alt, b[0].alt), (0.0, 120.0), "home");
    for (x, y) in a.iter().zip(&b).skip(1) {
        match x.frame {
            3 => {
                assert_eq!(y.frame, 0);
                assert!((y.alt - x.alt - 120.0).abs() < 1e-3, "{x:?} {y:?}");
            }
            f => assert_eq!((y.frame, y.alt), (f, x.alt), "{x:?} {y:?}"),
        }
    }
    for (opts, mode, home) in [(&rel, 1, 0.0), (&amsl, 2, 120.0)] {
        let q = &per_sortie(&p, ExportFormat::QgcPlan, opts)[0];
        let v: serde_json::Value = serde_json::from_str(q).unwrap();
        assert_eq!(v["mission"]["globalPlanAltitudeMode"], mode);
        assert_eq!(v["mission"]["plannedHomePosition"][2].as_f64(), Some(home));
        for it in v["mission"]["items"].as_array().unwrap() {
            assert_eq!(it["AltitudeMode"], mode, "{it}");
        }
    }
}

/// The command line: `--home-amsl` and `--fence-margin` only where they mean something, and
/// only plausible values.
#[test]
fn altitude_and_fence_flags_are_refused_where_they_mean_nothing() {
    let dir = common::dir("exports-fence");
    let plan_file = dir.join("plan.json");
    std::fs::write(
        &plan_file,
        serde_json::to_string(&planned("satellite")).unwrap(),
    )
    .unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
            .arg("export")
            .arg(&plan_file)
            .args(args)
            .output()
            .unwrap()
    };
    for (args, code, why) in [
        (
            vec!["--format", "geojson", "--home-amsl", "100"],
            1,
            "wpl and qgc-plan only",
        ),
        (
            vec![
                "--format",
                "wpl",
                "--vehicle",
                "uav1",
                "--sortie",
                "1",
                "--fence-margin",
                "3",
            ],
            1,
            "qgc-plan only",
        ),
        (
            vec![
                "--format",
                "qgc-plan",
                "--vehicle",
                "uav1",
                "--sortie",
                "1",
                "--fence-margin=-1",
            ],
            2,
            "0 to 10000",
        ),
        (
            vec![
                "--format",
                "wpl",
                "--vehicle",
                "uav1",
                "--sortie",
                "1",
                "--home-amsl",
                "20000",
            ],
            2,
            "-500 to 9000",
        ),
    ] {
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(why), "{args:?}: {err}");
    }
    let o = run(&[
        "--format",
        "qgc-plan",
        "--vehicle",
        "uav1",
        "--sortie",
        "1",
        "--home-amsl",
        "35.5",
        "--fence-margin",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["mission"]["plannedHomePosition"][2].as_f64(), Some(35.5));
}

/// `--inside`: rotated-farm's lanes overhang the farm; with the region kept, every UAV
/// coverage point lies in the UAV region, each moved at most a few metres, every other point
/// and every time as planned; the command line says how many moved.
#[test]
fn lane_ends_are_kept_inside_the_region_when_asked() {
    use agcvg_shared::VehicleKind;
    let world = World::load(scenario("rotated-farm")).unwrap();
    let p = plan(&world, Method::Agcvg).unwrap();
    let uav = |p: &Plan| {
        p.vehicles
            .iter()
            .find(|v| v.kind == VehicleKind::Uav)
            .unwrap()
            .clone()
    };
    let outside = uav(&p)
        .track
        .iter()
        .filter(|t| t.mode == Mode::Cover && !world.uav_region.contains(t.pos()))
        .count();
    assert!(outside > 0, "rotated-farm's lanes overhang its region");
    let (q, moved) = agcvg_planner::keep_inside(&p, &world.uav_region);
    assert_eq!((moved.points, moved.left), (outside, 0), "{moved:?}");
    // A lane overhangs the region by less than the footprint's radius (it sweeps the edge
    // from beyond), and the nearest pixel centre is at most a pixel's diagonal further.
    let bound = world.file.uav.footprint / 2.0 + world.grid.resolution * 2f64.sqrt();
    assert!(
        moved.farthest_m > 0.0 && moved.farthest_m < bound,
        "{moved:?}, bound {bound} m"
    );
    for (a, b) in uav(&p).track.iter().zip(&uav(&q).track) {
        assert_eq!((a.t, a.mode), (b.t, b.mode));
        if a.mode == Mode::Cover {
            assert!(world.uav_region.contains(b.pos()), "{b:?}");
        } else {
            assert_eq!(a, b);
        }
    }
    let ugv = |p: &Plan| {
        p.vehicles
            .iter()
            .find(|v| v.kind == VehicleKind::Ugv)
            .unwrap()
            .clone()
    };
    assert_eq!(ugv(&p).track, ugv(&q).track);
    let dir = common::dir("exports-inside");
    let plan_file = dir.join("plan.json");
    std::fs::write(&plan_file, serde_json::to_string(&p).unwrap()).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("export")
        .arg(&plan_file)
        .args(["--format", "csv", "--vehicle", "uav1", "--inside"])
        .arg(scenario("rotated-farm"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains(&format!(
            "{outside} coverage points moved onto the UAV region"
        )),
        "{err}"
    );
    let rows = String::from_utf8_lossy(&o.stdout).into_owned();
    for line in rows.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let at = Point::new(f[1].parse().unwrap(), f[2].parse().unwrap());
        if f[3] == "cover" {
            assert!(world.uav_region.contains(at), "{line}");
        }
    }
}
