//! The agents on MAVLink autopilots: `serve`, two agents with `--autopilot`, and two
//! `agcvg-vehicle-sim` processes (a copter that rides on the rover's pad between sorties, and
//! the rover), UDP on loopback. The executor follows what the vehicles report: each point is
//! reached when the vehicle says it is within the acceptance radius, and the record holds the
//! reported positions at the times they were reached.

mod common;

use common::{
    agent_bin, agent_cmd, dir, json_report, planner, scenario, serve_with_log, wait_within, Reaper,
};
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
/// `scaled:<scale>` as fleet `fleet` (the copter's simulator given the scenario's battery,
/// and `copter` too): `serve` exits 0 with a valid record, both agents exit 0, and the
/// record's points are where the vehicles reported themselves. Returns the UAV agent's log and
/// the copter simulator's.
fn fly_as(fleet: &str, firmware: &str, scale: u32, copter: &[&str]) -> (String, String) {
    let team = Team {
        copter,
        ..Team::default()
    };
    let f = fly_team(fleet, firmware, scale, &team);
    (f.uav, f.copter)
}

/// What a flight left: the UAV agent's log, the copter simulator's, the service's, and the
/// executed record.
struct Flown {
    uav: String,
    copter: String,
    serve: String,
    exec: agcvg_shared::Plan,
}

/// What differs in a team from [`fly_as`]'s.
#[derive(Default)]
struct Team<'a> {
    /// More arguments of the copter's simulator.
    copter: &'a [&'a str],
    /// More arguments of the rover's simulator.
    rover: &'a [&'a str],
    /// The UGV agent's acceptance radius, and the record's position tolerance (`RADIUS`).
    ugv_radius: Option<&'a str>,
    tolerance: Option<&'a str>,
    /// What the record's violations say, each one of these, where the rehearsal expects an
    /// invalid record (none: a valid one).
    violations: &'a [&'a str],
}

/// [`fly_as`] with `team`'s differences; also returns the service's log and the executed
/// record.
fn fly_team(fleet: &str, firmware: &str, scale: u32, team: &Team) -> Flown {
    let copter = team.copter;
    let d = dir(fleet);
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    let (s, locator, log) = serve_with_log(
        &sc,
        fleet,
        "tcp/127.0.0.1:0",
        &record,
        &[
            "--state",
            "none",
            "--tolerance",
            &format!("{},1", team.tolerance.unwrap_or(RADIUS)),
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
        &[
            &["--mirror", &format!("udpout:127.0.0.1:{pad}")][..],
            team.rover,
        ]
        .concat(),
        d.join("rover.log"),
    ));
    reaper.0.push(sim(
        firmware,
        "copter",
        scale,
        &format!("udpout:127.0.0.1:{uav_port}"),
        &[
            &["--carrier", &format!("udpin:127.0.0.1:{pad}")][..],
            &["--battery", "48", "--recharge", "0"],
            copter,
        ]
        .concat(),
        d.join("copter.log"),
    ));
    let radius = |v: &str| match (v, team.ugv_radius) {
        ("ugv1", Some(r)) => r,
        _ => RADIUS,
    };
    for (v, port) in [("ugv1", ugv_port), ("uav1", uav_port)] {
        let _ = std::fs::remove_file(common::journal_path(fleet, v));
        reaper.0.push(
            agent_cmd(&locator, fleet, v, &clock)
                .args(["--autopilot", firmware, "--origin", HOME, "--altitude", "3"])
                .args(["--acceptance-radius", radius(v)])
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
    let expect_valid = team.violations.is_empty();
    assert!(
        st.success() == expect_valid,
        "{firmware}: serve: {st}: {log}\nugv1: {}\nuav1: {}",
        agent_log("ugv1"),
        agent_log("uav1")
    );
    let exec: agcvg_shared::Plan =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed");
    let world = agcvg_station::load_world(&sc, Some(4.0)).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    if expect_valid {
        assert!(report.is_valid(), "{firmware}: {:?}", report.violations);
    } else {
        assert!(!report.violations.is_empty());
        for v in &report.violations {
            assert!(
                team.violations.iter().any(|e| v.contains(e)),
                "{firmware}: unexpected violation {v}: {:?}",
                report.violations
            );
        }
    }
    for k in [3, 4] {
        let st = wait_within(&mut reaper.0[k], Duration::from_secs(20), "an agent");
        assert!(st.success(), "{firmware}: agent {k}: {st}");
    }
    // Each state says where the vehicle reported itself: at a point, where it was when it
    // reached it (the plan's point is up to the acceptance radius away).
    for v in ["uav1", "ugv1"] {
        let states = agcvg_agent::journal::Journal::read(&common::journal_path(fleet, v)).unwrap();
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
    Flown {
        uav: agent_log("uav1"),
        copter: std::fs::read_to_string(d.join("copter.log")).unwrap(),
        serve: log,
        exec,
    }
}

/// A team without faults, on `firmware` at `scaled:5`, covers the UAV's region as planned: each
/// corner of its coverage path is reached, not cut within the acceptance radius (cut, the UAV
/// left 0.78% to 0.93% of this plot's region uncovered here, and 1.03% in one CI run, below
/// the validator's 1%). The UGV still turns within its radius (0.1% to 0.2% left here; the
/// record's check, 1%, holds). Returns the UAV agent's log and the copter simulator's.
fn covers_as_planned(firmware: &str) -> (String, String) {
    let f = fly_team(&format!("mav{firmware}"), firmware, 5, &Team::default());
    let c = f.exec.metrics.uav_coverage;
    assert!(c >= 0.999, "{firmware}: uav coverage {c:.5}: corners cut");
    (f.uav, f.copter)
}

#[test]
fn a_team_on_simulated_ardupilot_autopilots_flies_its_mission() {
    covers_as_planned("ardupilot");
}

#[test]
fn a_team_on_simulated_px4_autopilots_flies_its_mission() {
    let (uav, copter) = covers_as_planned("px4");
    // The autopilot's battery drains as the model's: compared at every landing, never the
    // one counted (its pack swapped on the pad before every take-off: PX4 disarmed by the
    // agent), and never low enough for the autopilot's own failsafe.
    assert!(uav.contains("battery as the landing begins"), "{uav}");
    assert!(
        !uav.contains("the failsafe counts the autopilot's"),
        "{uav}"
    );
    assert!(!copter.contains("Battery critical"), "{copter}");
}

/// A copter whose battery drains 1.1 times as fast as the model's from 30 s after boot on (the
/// simulator's `drain` fault: an old pack, a cold day): the agent's failsafe counts the
/// autopilot's battery, which reads lower than the model's meter, and leaves its sorties in
/// time (the ground station plans the rest again), so the copter's own battery failsafe never
/// has to land it; the mission completes with a valid record.
#[test]
fn a_battery_that_drains_faster_than_the_model_is_counted_from_the_autopilot() {
    let (uav, copter) = fly_as("mavdrain", "ardupilot", 5, &["--fault", "drain@30:1.1"]);
    assert!(uav.contains("the failsafe counts the autopilot's"), "{uav}");
    assert!(uav.contains("battery_from=\"autopilot\""), "{uav}");
    for said in ["Battery critical", "Battery empty"] {
        assert!(!copter.contains(said), "{said}: {copter}");
    }
}

/// Docking for real: a rover that stops short of its targets by its waypoint radius (1 m: as
/// ArduPilot Rover's `WP_RADIUS` does; its agent takes a point within 1.2 m), so the UGV stands
/// up to a metre off each rendezvous point. The UAV lands where the UGV reports itself, not
/// where the plan says the UGV should be: every landing of the record within 0.35 m of the
/// UGV's position at that rendezvous (the UAV's acceptance radius and the rover's braking),
/// while the UGV stood over half a metre off the planned point at some rendezvous. Such a
/// rover also turns a metre before every lane's end: the record's one violation is the UGV's
/// coverage (the validator sees what a waypoint radius costs; docs/vehicles.md says to keep it
/// below the acceptance radius and the footprint).
#[test]
fn the_uav_lands_where_its_ugv_reports_itself() {
    let team = Team {
        rover: &["--wp-radius", "1"],
        ugv_radius: Some("1.2"),
        tolerance: Some("1.5"),
        violations: &["ugv coverage"],
        ..Team::default()
    };
    let Flown { uav, exec, .. } = fly_team("mavdock", "ardupilot", 5, &team);
    assert!(
        uav.contains("landing on the UGV where it reports itself"),
        "{uav}"
    );
    let track = |k: agcvg_shared::VehicleKind| {
        &exec
            .vehicles
            .iter()
            .find(|v| v.kind == k)
            .expect("both vehicles in the record")
            .track
    };
    let uav_track = track(agcvg_shared::VehicleKind::Uav);
    let ugv_track = track(agcvg_shared::VehicleKind::Ugv);
    let mut farthest_off_plan: f64 = 0.0;
    let mut landings = 0;
    for r in &exec.rendezvous {
        // The UGV's point at the rendezvous: the last it reached before the landing began.
        let Some(ugv) = ugv_track
            .iter()
            .rev()
            .find(|p| p.t <= r.landed - 1e-6 && p.t >= r.ugv_arrival - 1e-6)
        else {
            continue;
        };
        // The UAV's descent: the last point before it is docked (at its arrival, the planned
        // point, it may have begun a landing there too).
        let Some(docked) = uav_track
            .iter()
            .position(|p| p.mode == agcvg_shared::Mode::Docked && p.t >= r.uav_arrival - 1e-6)
        else {
            continue;
        };
        let landing = &uav_track[docked - 1];
        assert_eq!(landing.mode, agcvg_shared::Mode::Landing, "{landing:?}");
        landings += 1;
        farthest_off_plan = farthest_off_plan.max((ugv.x - r.x).hypot(ugv.y - r.y));
        let apart = (landing.x - ugv.x).hypot(landing.y - ugv.y);
        assert!(
            apart < 0.35,
            "rendezvous {}: the UAV landed {apart:.2} m from the UGV at ({:.2}, {:.2})",
            r.index,
            ugv.x,
            ugv.y
        );
    }
    assert!(landings >= 3, "{landings} landings checked");
    assert!(
        farthest_off_plan > 0.5,
        "the UGV stood at most {farthest_off_plan:.2} m off the planned points: nothing tested"
    );
}

/// A pilot takes the copter over in flight (the simulator's `pilot` fault: ArduPilot ALT_HOLD
/// 52 s after boot, about 8 s into the first sortie, for 8 s; 10 s held 25 s into the sortie
/// left too little of this 48 s battery to fly back on) and hands it back (GUIDED): the
/// agent's repositions, sent without the change-mode flag, are refused in the pilot's mode
/// (never switching it back before the heartbeat shows it), the agent stops
/// commanding it, says `TakenOver` (by a pilot) until the hand-back, the ground station plans
/// the rest as soon as it reads it, and once handed back the UAV leaves the sortie for its
/// UGV as its failsafe does: a valid record, both agents exit 0. Before, the take-over was an
/// error that ended the UAV's agent in mid-air.
#[test]
fn a_pilot_who_takes_over_and_hands_back_is_waited_for_and_the_rest_is_planned() {
    let f = taken_over_and_handed_back("mavpilot", "pilot@52:8", agcvg_shared::Takeover::Pilot);
    assert!(
        f.copter.contains("Pilot took over: ALT_HOLD"),
        "{}",
        f.copter
    );
    assert!(
        !f.copter
            .contains("from=\"ALT_HOLD\" to=\"GUIDED\" why=\"reposition\""),
        "a reposition took the copter back from the pilot: {}",
        f.copter
    );
}

/// The UAV of an ArduPilot team taken over in flight by `fault` (the copter simulator's) as
/// `by`, and handed back in the air: the UAV agent says so, and leaves the sortie once handed
/// back; the ground station plans the rest when the take-over is read; the journal holds
/// `TakenOver` states by `by`, all in the air; the record is valid ([`fly_team`]).
fn taken_over_and_handed_back(fleet: &str, fault: &str, by: agcvg_shared::Takeover) -> Flown {
    let team = Team {
        copter: &["--fault", fault],
        ..Team::default()
    };
    let f = fly_team(fleet, "ardupilot", 5, &team);
    let named = format!("by=\"{}\"", by.name());
    for said in [
        "the autopilot took the vehicle over",
        named.as_str(),
        "the autopilot was handed back: the agent commands it again",
        "failsafe: its autopilot took it over: leaving it",
    ] {
        assert!(f.uav.contains(said), "{said}: {}", f.uav);
    }
    assert!(
        f.serve.contains("the UAV's autopilot took over its sortie"),
        "{}",
        f.serve
    );
    assert!(f.serve.contains("planned again and served"), "{}", f.serve);
    let states = agcvg_agent::journal::Journal::read(&common::journal_path(fleet, "uav1")).unwrap();
    let taken: Vec<_> = states
        .iter()
        .filter(|st| matches!(st.phase, agcvg_shared::Phase::TakenOver { by: b, .. } if b == by))
        .collect();
    assert!(
        !taken.is_empty(),
        "no TakenOver state by {named} in the journal"
    );
    assert!(taken.iter().all(|st| st.mode.airborne()), "{taken:?}");
    f
}

/// The copter's link goes silent in flight (the simulator's `silent` fault: ArduPilot, 52 s
/// after boot, about 8 s into the first sortie, for 17 s of its time: 3.4 s of wall time, past
/// the agent's 3 s; the copter hovers at its last target meanwhile, and a longer silence in
/// this 48 s battery empties it: 25 s did) and comes back: the agent says `TakenOver` (by
/// `silent`) until it hears the autopilot in its guided mode again, the ground station plans the rest as soon as it reads
/// it, and the UAV then leaves the sortie for its UGV: a valid record, both agents exit 0.
/// Before, a silent link was an error that ended the UAV's agent in mid-air.
#[test]
fn a_link_that_goes_silent_in_flight_is_waited_for_and_the_rest_is_planned() {
    let f = taken_over_and_handed_back("mavsilent", "silent@52:17", agcvg_shared::Takeover::Silent);
    assert!(
        f.uav.contains("no heartbeat from the autopilot for"),
        "{}",
        f.uav
    );
    assert!(f.copter.contains("the link goes silent"), "{}", f.copter);
}

/// A pack that drains 1.25 times as fast as the model's from 30 s after boot on: the failsafe
/// leaves a sortie on the autopilot's battery and says the pack it measured (`pack` in its
/// `Failsafe` state), the ground station plans the rest with it, and the rest's sorties fit:
/// a valid record with at most two failsafes, the copter's own battery failsafe never reached.
/// Before, each rest was planned with the model's battery and every one of its sorties failed:
/// 31 sorties flown where the plan had 9, and the mission still going.
#[test]
fn a_weak_pack_is_planned_around_with_what_the_autopilot_measured() {
    let (uav, copter) = fly_as("mavweak", "ardupilot", 5, &["--fault", "drain@30:1.25"]);
    assert!(
        uav.contains("the ground station is to plan the rest with it"),
        "{uav}"
    );
    let failsafes = uav
        .matches("leaving it, flying straight to the UGV")
        .count();
    assert!((1..=2).contains(&failsafes), "{failsafes} failsafes: {uav}");
    for said in ["Battery critical", "Battery empty"] {
        assert!(!copter.contains(said), "{said}: {copter}");
    }
}

/// `sim --vehicles mavlink`: the same mission, the simulators and the agents on them started by
/// the product's own command. The team completes with a valid record within the acceptance
/// radius, the record holds where the vehicles reported themselves (off the plan's points, as a
/// vehicle that stops within the radius is), each simulator's log says which firmware and
/// vehicle it played, and none is left running.
#[test]
fn sim_flies_its_teams_on_simulated_autopilots() {
    let d = dir("sim-mavlink");
    let sc = scenario("field-trial-small");
    let (report, stderr) = json_report(
        planner()
            .arg("sim")
            .arg(&sc)
            .args(["--vehicles", "mavlink", "--firmware", "ardupilot"])
            .args(["--clock", "scaled:5", "--reserve", RESERVE])
            .args(["--acceptance-radius", RADIUS, "--altitude", "3"])
            .arg("--record-dir")
            .arg(&d)
            .arg("--json"),
    );
    assert_eq!(report["ok"], true, "{stderr}");
    let t = &report["teams"][0];
    assert_eq!(t["valid"], true, "{}", t["violations"]);
    assert_eq!(t["executed_rendezvous"], t["planned_rendezvous"]);
    let exec: agcvg_shared::Plan =
        serde_json::from_str(&std::fs::read_to_string(d.join("field-trial-small.json")).unwrap())
            .unwrap();
    let tol = exec
        .tolerance
        .expect("a record of autopilots says its tolerance");
    assert_eq!(tol.position_m, 0.25);
    let world = agcvg_station::load_world(&sc, Some(4.0)).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
    let plan =
        agcvg_station::sim::plan_teams(&[sc.clone()], agcvg_planner::Method::Agcvg, Some(4.0))
            .unwrap()
            .remove(0)
            .plan;
    for (executed, off) in exec.vehicles.iter().zip(exec.farthest_from(&plan)) {
        assert!(
            off > 1e-3 && off < 5.0,
            "{}: the executed points are up to {off:.4} m from the plan's",
            executed.id
        );
    }
    for (v, kind) in [("uav1", "Copter"), ("ugv1", "Rover")] {
        let log = std::fs::read_to_string(d.join(format!("field-trial-small-{v}.autopilot.log")))
            .unwrap();
        assert!(
            log.contains("simulated autopilot up")
                && log.contains("Ardupilot")
                && log.contains(kind),
            "{v}: {log}"
        );
    }
    // Every simulator the run started ("simulated autopilot started ... pid=N") is gone (a
    // zombie not yet reaped by init counts as gone).
    let pids: Vec<u32> = stderr
        .lines()
        .filter(|l| l.contains("simulated autopilot started"))
        .filter_map(|l| {
            l.split("pid=")
                .nth(1)?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .collect();
    assert_eq!(pids.len(), 2, "{stderr}");
    let running = |pid: &u32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            s.rsplit(')')
                .next()
                .and_then(|r| r.split_whitespace().next())
                != Some("Z")
        })
    };
    let left: Vec<&u32> = pids.iter().filter(|p| running(p)).collect();
    assert!(left.is_empty(), "simulators left running: {left:?}");
}
