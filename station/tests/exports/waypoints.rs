//! The MAVLink formats: WPL read back by a parser that follows the published `QGC WPL 110`
//! format and by pymavlink's own loader, the `.plan` by its documented fields, and the timing
//! the missions fly.

use super::*;

/// One WPL line, as the format defines it.
#[derive(Debug)]
pub(crate) struct WplItem {
    index: usize,
    current: u8,
    pub(crate) frame: u8,
    command: u16,
    params: [f64; 4],
    pub(crate) lat: f64,
    pub(crate) lon: f64,
    pub(crate) alt: f64,
    autocontinue: u8,
}

pub(crate) fn parse_wpl(text: &str) -> Vec<WplItem> {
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

/// The satellite plan's missions (land style): one file per sortie, each home at the take-off
/// point, take-off, the planned speed, waypoints at cruise altitude, an optional wait, and a land
/// at the rendezvous point (within a centimetre once mapped back).
#[test]
fn wpl_of_the_satellite_plan_reads_back() {
    let p = planned("satellite");
    let g = p.georef.clone().expect("world file georeference");
    let files = per_sortie(&p, ExportFormat::Wpl, &ExportOptions::default());
    assert_eq!(files.len(), p.rendezvous.len());
    for (text, r) in files.iter().zip(&p.rendezvous) {
        let items = parse_wpl(text);
        assert_eq!(items[0].current, 1);
        assert_eq!(items[0].frame, 0, "home in absolute frame");
        assert_eq!(items[1].command, 22, "take-off first");
        assert_eq!((items[1].lat, items[1].lon), (items[0].lat, items[0].lon));
        assert_eq!(items[2].command, 178, "speed after take-off");
        assert_eq!(items[2].params[1], p.params.uav.speed);
        for (k, it) in items.iter().enumerate() {
            assert_eq!(it.index, k);
            assert_eq!(it.autocontinue, 1);
            assert!(matches!(it.command, 16 | 19 | 21 | 22 | 178), "{it:?}");
            assert!(it.params.iter().all(|x| x.is_finite()));
            if k > 0 && it.command != 178 {
                assert_eq!(it.frame, 3, "relative altitude");
            }
            if it.command == 16 && k > 0 {
                assert_eq!(it.alt, 120.0, "cruise altitude from [uav] altitude");
            }
        }
        assert_eq!(items.iter().filter(|i| i.command == 22).count(), 1);
        let land = items.last().unwrap();
        assert_eq!(land.command, 21, "ends with its landing");
        let back = g.to_map(land.lat, land.lon);
        // 8 decimals of a degree are about a millimetre.
        assert!(
            back.dist(Point::new(r.x, r.y)) < 0.01,
            "{back:?} vs ({}, {})",
            r.x,
            r.y
        );
    }
}

/// `rendezvous = "hover"`: one mission, one take-off; at each rendezvous a descent to
/// `rendezvous_altitude` and, while the UGV carries the UAV on, waypoints at the UGV's speed.
#[test]
fn hover_rendezvous_exports_as_descent_and_hold() {
    let p = planned("field-trial-small");
    let opts = ExportOptions {
        origin: Some((38.9897, -76.9378)),
        ..ExportOptions::default()
    };
    let items = parse_wpl(&one(&p, Some("uav1"), ExportFormat::Wpl, &opts));
    assert!(items.iter().all(|i| i.command != 21), "no land");
    let descents = (1..items.len())
        .filter(|&k| items[k].command == 16 && items[k].alt == 1.0 && items[k - 1].alt == 3.0)
        .count();
    assert_eq!(descents, p.rendezvous.len());
    assert_eq!(
        items.iter().filter(|i| i.command == 22).count(),
        1,
        "one take-off"
    );
    // The UAV starts where its first sortie takes off, on the UGV.
    let g = agcvg_shared::Georef::tangent(
        38.9897,
        -76.9378,
        Point::new(p.params.launch.x, p.params.launch.y),
    );
    let first = &p.vehicles[0].track[sorties(&p.vehicles[0].track)[0].start];
    assert!(g.to_map(items[0].lat, items[0].lon).dist(first.pos()) < 0.01);
}

/// Planned times of one sortie (and, in hover style, of the time aboard after it).
#[derive(Debug, Default, Clone, Copy)]
struct Timing {
    /// Flying (transit and coverage), s.
    fly: f64,
    /// Hovering for the UGV, s.
    wait: f64,
    /// Carried on by the driving UGV (hover style), s.
    ride: f64,
    /// Held over the standing UGV (hover style), s.
    hold: f64,
}

/// The plan's timing per sortie, from the UAV's track.
fn plan_timing(p: &Plan) -> Vec<Timing> {
    let track = &p.vehicles.iter().find(|v| v.id == "uav1").unwrap().track;
    let spans = sorties(track);
    spans
        .iter()
        .enumerate()
        .map(|(n, s)| {
            let mut t = Timing::default();
            let end = spans.get(n + 1).map_or(track.len() - 1, |x| x.start);
            for k in s.start..end {
                let (a, b) = (&track[k], &track[k + 1]);
                let dt = b.t - a.t;
                match a.mode {
                    Mode::Fly | Mode::Cover => t.fly += dt,
                    Mode::Hover => t.wait += dt,
                    Mode::Docked if k > s.landing && a.pos().dist(b.pos()) > 1e-6 => t.ride += dt,
                    Mode::Docked if k > s.landing => t.hold += dt,
                    _ => {}
                }
            }
            t
        })
        .collect()
}

/// What a mission's items make the autopilot do, per sortie: legs at the commanded speed,
/// loiters for their time. A sortie ends at its landing, or (hover style) its descent, after
/// which legs and loiters are the time aboard.
fn mission_timing(items: &[WplItem], g: &agcvg_shared::Georef, cruise: f64) -> Vec<Timing> {
    let mut out = Vec::new();
    let mut t = Timing::default();
    let (mut pos, mut speed, mut aboard) = (None::<Point>, f64::NAN, false);
    for it in &items[1..] {
        let at = g.to_map(it.lat, it.lon);
        match it.command {
            22 => pos = Some(at),
            178 => speed = it.params[1],
            16 => {
                if aboard && it.alt == cruise {
                    out.push(t);
                    t = Timing::default();
                    aboard = false;
                } else if !aboard && it.alt != cruise {
                    aboard = true;
                }
                let d = pos.expect("a waypoint after the take-off").dist(at);
                assert!(speed > 0.0, "a speed before the first leg");
                if aboard {
                    t.ride += d / speed;
                } else {
                    t.fly += d / speed;
                }
                pos = Some(at);
            }
            19 => {
                assert!(pos.unwrap().dist(at) < 0.01, "loiter where the UAV is");
                if aboard {
                    t.hold += it.params[0];
                } else {
                    t.wait += it.params[0];
                }
            }
            21 => assert!(pos.unwrap().dist(at) < 0.01, "land where the UAV is"),
            c => panic!("unexpected command {c}"),
        }
    }
    out.push(t);
    out
}

fn within_1pct(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 0.01 * want + 0.01,
        "{what}: mission {got:.3} s, plan {want:.3} s"
    );
}

/// Every sortie's flight and waits, as an autopilot would fly the exported mission, match the
/// plan within 1%: land style (satellite, one file per sortie) and hover style (campus made a
/// hover mission, with rides on the UGV).
#[test]
fn exported_missions_keep_the_planned_timing() {
    let sat = planned("satellite");
    let g = sat.georef.clone().unwrap();
    let want = plan_timing(&sat);
    let files = per_sortie(&sat, ExportFormat::Wpl, &ExportOptions::default());
    assert_eq!(files.len(), want.len());
    let waits = want.iter().filter(|t| t.wait > 0.0).count();
    assert!(waits > 0, "the satellite plan has waits to export");
    for (k, (f, w)) in files.iter().zip(&want).enumerate() {
        let got = mission_timing(&parse_wpl(f), &g, 120.0);
        assert_eq!(got.len(), 1);
        within_1pct(&format!("sortie {} flight", k + 1), got[0].fly, w.fly);
        within_1pct(&format!("sortie {} wait", k + 1), got[0].wait, w.wait);
    }
    let mut campus = planned("campus");
    campus.params.uav.rendezvous = Some(RendezvousStyle::Hover);
    let opts = ExportOptions {
        origin: Some((45.5, -73.6)),
        ..ExportOptions::default()
    };
    let g = agcvg_shared::Georef::tangent(
        45.5,
        -73.6,
        Point::new(campus.params.launch.x, campus.params.launch.y),
    );
    let want = plan_timing(&campus);
    let cruise = campus.params.uav.altitude.unwrap_or(3.0);
    let got = mission_timing(
        &parse_wpl(&one(&campus, Some("uav1"), ExportFormat::Wpl, &opts)),
        &g,
        cruise,
    );
    assert_eq!(got.len(), want.len());
    assert!(want.iter().any(|t| t.ride > 0.0) && want.iter().any(|t| t.hold > 0.0));
    for (k, (a, b)) in got.iter().zip(&want).enumerate() {
        within_1pct(&format!("sortie {} flight", k + 1), a.fly, b.fly);
        within_1pct(&format!("sortie {} wait", k + 1), a.wait, b.wait);
        within_1pct(&format!("sortie {} ride", k + 1), a.ride, b.ride);
        within_1pct(&format!("sortie {} hold", k + 1), a.hold, b.hold);
    }
}

/// The `.plan` carries the same missions as the WPL, in QGroundControl's documented fields, for
/// the autopilot asked for.
#[test]
fn qgc_plan_matches_the_wpl() {
    let p = planned("satellite");
    let opts = ExportOptions::default();
    let wpls = per_sortie(&p, ExportFormat::Wpl, &opts);
    let plans = per_sortie(&p, ExportFormat::QgcPlan, &opts);
    assert_eq!(wpls.len(), plans.len());
    for (w, q) in wpls.iter().zip(&plans) {
        let wpl = parse_wpl(w);
        let v: serde_json::Value = serde_json::from_str(q).unwrap();
        assert_eq!(v["fileType"], "Plan");
        assert_eq!(v["mission"]["version"], 2);
        assert_eq!(v["mission"]["firmwareType"], 12, "PX4 by default");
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
            if w.command == 178 {
                assert_eq!(params[1].as_f64(), Some(w.params[1]), "speed");
                assert_eq!(params[3].as_f64(), Some(0.0), "absolute speed, not a yaw");
            }
            assert!((params[4].as_f64().unwrap() - w.lat).abs() < 1e-8);
            assert!((params[5].as_f64().unwrap() - w.lon).abs() < 1e-8);
            assert!((params[6].as_f64().unwrap() - w.alt).abs() < 1e-3);
        }
    }
    for (firmware, code) in [
        (agcvg_planner::Firmware::ArduPilot, 3),
        (agcvg_planner::Firmware::Generic, 0),
    ] {
        let o = ExportOptions {
            firmware,
            ..ExportOptions::default()
        };
        let v: serde_json::Value =
            serde_json::from_str(&per_sortie(&p, ExportFormat::QgcPlan, &o)[0]).unwrap();
        assert_eq!(v["mission"]["firmwareType"], code);
    }
}

/// pymavlink's own loader (`mavwp.MAVWPLoader`) reads the missions the binary writes (one file
/// per sortie of the satellite plan, `--out DIR`; the hover mission of field-trial-small), and
/// the missions it reads fly each sortie's planned flight and waits within 1%.
#[test]
fn pymavlink_reads_every_sortie_with_the_planned_timing() {
    if !common::python_has(&["pymavlink.mavwp"]) {
        return;
    }
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pymavlink");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sat = planned("satellite");
    let plan_file = dir.join("satellite.json");
    std::fs::write(&plan_file, serde_json::to_string(&sat).unwrap()).unwrap();
    let bin = env!("CARGO_BIN_EXE_agcvg-planner");
    let out = dir.join("sorties");
    let o = Command::new(bin)
        .arg("export")
        .arg(&plan_file)
        .args(["--vehicle", "uav1", "--format", "wpl", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files: Vec<PathBuf> = (1..=sat.rendezvous.len())
        .map(|k| out.join(format!("uav1-sortie-{k:02}.waypoints")))
        .collect();
    assert!(!out
        .join(format!("uav1-sortie-{:02}.waypoints", files.len() + 1))
        .exists());
    let script = r#"
import json, sys
from pymavlink import mavwp
missions = []
for path in sys.argv[1:]:
    w = mavwp.MAVWPLoader()
    n = w.load(path)
    assert n == w.count(), (n, w.count())
    missions.append([[m.command, m.frame, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z]
                     for m in (w.wp(i) for i in range(w.count()))])
print(json.dumps(missions))
"#;
    let read = |paths: &[PathBuf]| -> Vec<Vec<WplItem>> {
        let o = Command::new("python3")
            .args(["-c", script])
            .args(paths)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: Vec<Vec<Vec<f64>>> = serde_json::from_slice(&o.stdout).unwrap();
        v.into_iter()
            .map(|m| {
                m.into_iter()
                    .enumerate()
                    .map(|(k, f)| WplItem {
                        index: k,
                        current: u8::from(k == 0),
                        frame: f[1] as u8,
                        command: f[0] as u16,
                        params: [f[2], f[3], f[4], f[5]],
                        lat: f[6],
                        lon: f[7],
                        alt: f[8],
                        autocontinue: 1,
                    })
                    .collect()
            })
            .collect()
    };
    let g = sat.georef.clone().unwrap();
    let want = plan_timing(&sat);
    let missions = read(&files);
    assert_eq!(missions.len(), want.len());
    for (k, (m, w)) in missions.iter().zip(&want).enumerate() {
        let ours = parse_wpl(&std::fs::read_to_string(&files[k]).unwrap());
        assert_eq!(
            m.len(),
            ours.len(),
            "sortie {}: pymavlink's item count",
            k + 1
        );
        // pymavlink holds positions as 32-bit floats: about 1e-7 degrees, centimetres.
        let got = mission_timing(m, &g, 120.0);
        assert_eq!(got.len(), 1);
        within_1pct(&format!("sortie {} flight", k + 1), got[0].fly, w.fly);
        within_1pct(&format!("sortie {} wait", k + 1), got[0].wait, w.wait);
    }
    // Hover style: one file, through stdout.
    let fts = planned("field-trial-small");
    let fts_file = dir.join("fts.json");
    std::fs::write(&fts_file, serde_json::to_string(&fts).unwrap()).unwrap();
    let o = Command::new(bin)
        .arg("export")
        .arg(&fts_file)
        .args([
            "--vehicle",
            "uav1",
            "--format",
            "wpl",
            "--origin",
            "38.9897,-76.9378",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let hover = dir.join("fts.waypoints");
    std::fs::write(&hover, &o.stdout).unwrap();
    let m = read(&[hover]);
    let g = Georef::tangent(
        38.9897,
        -76.9378,
        Point::new(fts.params.launch.x, fts.params.launch.y),
    );
    let got = mission_timing(&m[0], &g, 3.0);
    let want = plan_timing(&fts);
    assert_eq!(got.len(), want.len());
    for (k, (a, b)) in got.iter().zip(&want).enumerate() {
        within_1pct(&format!("hover sortie {} flight", k + 1), a.fly, b.fly);
        within_1pct(&format!("hover sortie {} wait", k + 1), a.wait, b.wait);
    }
}
