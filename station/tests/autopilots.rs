//! The agents on MAVLink autopilots: `serve`, two agents with `--autopilot`, and two
//! `agcvg-vehicle-sim` processes (a copter that rides on the rover's pad between sorties, and
//! the rover), UDP on loopback. The executor follows what the vehicles report: each point is
//! reached when the vehicle says it is within the acceptance radius, and the record holds the
//! reported positions at the times they were reached.

mod common;

use common::{agent_bin, agent_cmd, dir, scenario, serve_with_log, wait_within, Reaper};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The acceptance radius, m (the plot is 6.4 m by 10 m, the UAV's footprint 1 m), and the
/// record's tolerance.
const RADIUS: &str = "0.25";

/// Seconds of battery the plan keeps back (of 48): the vehicles take what they take (an
/// arming, a climb), and a plan that uses the whole battery leaves nothing for it.
const RESERVE: &str = "4";

/// Where both simulators boot, and the mission's launch point (`--origin`).
const HOME: &str = "47.397742,8.545594";

fn sim_bin() -> PathBuf {
    agent_bin().with_file_name("agcvg-vehicle-sim")
}

/// A UDP port on loopback below the ephemeral range (a simulator's `udpout:` socket binds an
/// ephemeral one, and could take one freed by a bind to port 0).
fn udp_port() -> u16 {
    agcvg_station::ports::loopback_port().unwrap()
}

/// One simulator of `firmware` and `kind` at `scale`, its log in `log`.
fn sim(firmware: &str, kind: &str, scale: u32, link: &str, extra: &[&str], log: PathBuf) -> Child {
    Command::new(sim_bin())
        .args(["--firmware", firmware, "--kind", kind, "--fix-after", "1"])
        .args(["--home", &format!("{HOME},488")])
        .args(["--time-scale", &scale.to_string(), "--link", link])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("agcvg-vehicle-sim")
}

/// field-trial-small flown by a team on two simulated autopilots of `firmware` at
/// `scaled:<scale>` (the copter's simulator given `copter` too): `serve` exits 0 with a valid
/// record, both agents exit 0, and the record's points are where the vehicles reported
/// themselves. Returns the UAV agent's log.
fn fly(firmware: &str, scale: u32, copter: &[&str]) -> String {
    let fleet = format!("mav{firmware}");
    let d = dir(&fleet);
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    let (s, locator, log) = serve_with_log(
        &sc,
        &fleet,
        "tcp/127.0.0.1:0",
        &record,
        &[
            "--state",
            "none",
            "--tolerance",
            &format!("{RADIUS},1"),
            "--reserve",
            RESERVE,
        ],
    );
    let mut reaper = Reaper(vec![s]);
    let (uav_port, ugv_port, pad) = (udp_port(), udp_port(), udp_port());
    let clock = format!("scaled:{scale}");
    reaper.0.push(sim(
        firmware,
        "rover",
        scale,
        &format!("udpout:127.0.0.1:{ugv_port}"),
        &["--mirror", &format!("udpout:127.0.0.1:{pad}")],
        d.join("rover.log"),
    ));
    reaper.0.push(sim(
        firmware,
        "copter",
        scale,
        &format!("udpout:127.0.0.1:{uav_port}"),
        &[&["--carrier", &format!("udpin:127.0.0.1:{pad}")], copter].concat(),
        d.join("copter.log"),
    ));
    for (v, port) in [("ugv1", ugv_port), ("uav1", uav_port)] {
        let _ = std::fs::remove_file(common::journal_path(&fleet, v));
        reaper.0.push(
            agent_cmd(&locator, &fleet, v, &clock)
                .args(["--autopilot", firmware, "--origin", HOME, "--altitude", "3"])
                .args(["--acceptance-radius", RADIUS])
                .args(["--vehicle-link", &format!("udpin:127.0.0.1:{port}")])
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(d.join(format!("{v}.log"))).unwrap())
                .spawn()
                .unwrap(),
        );
    }
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(300), "serve");
    let log = log.join().unwrap();
    let agent_log = |v: &str| std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap();
    assert!(
        st.success(),
        "{firmware}: serve: {st}: {log}\nugv1: {}\nuav1: {}",
        agent_log("ugv1"),
        agent_log("uav1")
    );
    let exec: agcvg_shared::Plan =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed");
    let world = agcvg_station::load_world(&sc, Some(4.0)).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{firmware}: {:?}", report.violations);
    for k in [3, 4] {
        let st = wait_within(&mut reaper.0[k], Duration::from_secs(20), "an agent");
        assert!(st.success(), "{firmware}: agent {k}: {st}");
    }
    // Each state says where the vehicle reported itself: at a point, where it was when it
    // reached it (the plan's point is up to the acceptance radius away).
    for v in ["uav1", "ugv1"] {
        let states = agcvg_agent::journal::Journal::read(&common::journal_path(&fleet, v)).unwrap();
        let mut off: Vec<f64> = states
            .iter()
            .filter_map(|st| st.executed.last().map(|p| (p.x - st.x).hypot(p.y - st.y)))
            .collect();
        assert!(
            off.len() > 20,
            "{firmware} {v}: {} states at points",
            off.len()
        );
        off.sort_by(f64::total_cmp);
        let p90 = off[off.len() * 9 / 10];
        assert!(
            p90 < 0.02,
            "{firmware} {v}: states 90% within {p90:.3} m of the point reached"
        );
    }
    agent_log("uav1")
}

#[test]
fn a_team_on_simulated_ardupilot_autopilots_flies_its_mission() {
    fly("ardupilot", 5, &[]);
}

#[test]
fn a_team_on_simulated_px4_autopilots_flies_its_mission() {
    fly("px4", 5, &[]);
}
