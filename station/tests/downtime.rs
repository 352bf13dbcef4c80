//! Downtime on a wall clock counted with nobody to ask the time: both agents killed together
//! mid-sortie and started again 2.5 s later (50 s of a scaled:20 mission). Each restarted agent
//! counts mission time from the mission's start, which its last state carries (the same start
//! for both), not from its peer's clock (which restarted too): the record holds the 50 s, and a
//! UAV that was airborne
//! through them ran out of battery in the record as it would have in the air. Real processes,
//! real zenoh sessions on loopback.

mod common;

use agcvg_shared::Plan;
use common::{
    agent_cmd, dir, forget_journals, into_a_sortie, scenario, serve_with_log, signal, wait_within,
    Reaper,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The `down_from` and `now` of the restarted agent's "was down" line in `log`.
fn downtime_said(log: &str) -> Option<(f64, f64)> {
    let line = log.lines().find(|l| l.contains("was down:"))?;
    let field = |name: &str| -> Option<f64> {
        let at = line.find(&format!(" {name}="))? + name.len() + 2;
        line[at..].split_whitespace().next()?.parse().ok()
    };
    Some((field("down_from")?, field("now")?))
}

/// field-trial-small served to `fleet` with no store (journals of an earlier run forgotten):
/// the run's folder, its record, the scenario, the router's locator, `serve` and its log.
fn served(fleet: &str) -> (PathBuf, PathBuf, PathBuf, String, Child, JoinHandle<String>) {
    served_on(fleet, "field-trial-small")
}

/// [`served`] with scenario `name`.
fn served_on(
    fleet: &str,
    name: &str,
) -> (PathBuf, PathBuf, PathBuf, String, Child, JoinHandle<String>) {
    let d = dir(fleet);
    let record = d.join("executed.json");
    let sc = scenario(name);
    forget_journals(fleet, &["uav1", "ugv1"]);
    let (s, locator, tail) =
        serve_with_log(&sc, fleet, "tcp/127.0.0.1:0", &record, &["--state", "none"]);
    (d, record, sc, locator, s, tail)
}

/// The agent of `vehicle` in `fleet` on `clock`, its log in `d`/`log`.
fn agent(d: &Path, locator: &str, fleet: &str, vehicle: &str, clock: &str, log: &str) -> Child {
    let log = std::fs::File::create(d.join(log)).unwrap();
    agent_cmd(locator, fleet, vehicle, clock)
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap()
}

#[test]
fn both_agents_killed_together_count_their_downtime_from_the_mission_start() {
    let fleet = "downboth";
    let (d, record, sc, locator, s, tail) = served(fleet);
    let mut reaper = Reaper(vec![s]);
    let start = |v: &str, round: usize| -> Child {
        agent(
            &d,
            &locator,
            fleet,
            v,
            "scaled:20",
            &format!("{v}-{round}.log"),
        )
    };
    reaper.0.push(start("ugv1", 0));
    reaper.0.push(start("uav1", 0));
    // The UAV airborne in a sortie: both agents killed at once.
    into_a_sortie(fleet, "uav1");
    for c in &mut reaper.0[1..] {
        c.kill().unwrap();
        c.wait().unwrap();
    }
    let killed = Instant::now();
    // The UAV's last state before it died: on its way from a point of the sortie to the next.
    let journal = common::journal_path(fleet, "uav1");
    let last = agcvg_agent::journal::Journal::read(&journal)
        .unwrap()
        .pop()
        .expect("a journaled state");
    std::thread::sleep(Duration::from_millis(2500));
    reaper.0[1] = start("ugv1", 1);
    reaper.0[2] = start("uav1", 1);
    let gap = killed.elapsed().as_secs_f64() * 20.0;
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let out = tail.join().unwrap();
    let uav = std::fs::read_to_string(d.join("uav1-1.log")).unwrap();
    let ugv = std::fs::read_to_string(d.join("ugv1-1.log")).unwrap();
    // Each counted at least the 50 s it was down (from its last state on, so a little more),
    // from the mission's start its last state carried: the same start for both.
    let start_of = |log: &str| -> String {
        let line = log.lines().find(|l| l.contains("was down")).unwrap_or("");
        let at = line
            .find("start_ms=Some(")
            .map(|i| i + 14)
            .unwrap_or(line.len());
        line[at..].split(')').next().unwrap_or("").to_string()
    };
    assert!(!start_of(&uav).is_empty(), "no mission start: {uav}");
    assert_eq!(start_of(&uav), start_of(&ugv), "one start for the fleet");
    for (v, log) in [("uav1", &uav), ("ugv1", &ugv)] {
        let (from, now) = downtime_said(log).unwrap_or_else(|| panic!("{v}: no downtime: {log}"));
        assert!(
            now - from >= gap - 1.0,
            "{v}: counted {} s of {gap} s: {log}",
            now - from
        );
        assert!(
            now - from < gap + 60.0,
            "{v}: counted {} s of {gap} s: {log}",
            now - from
        );
    }
    // The UAV hovered all of it on a 48 s battery: the record says the battery ran out (an
    // honest invalid record; a valid one would be of a mission that did not happen).
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&sc).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(
        !r.is_valid(),
        "a valid record of 50 s hovered on a 48 s battery: {out}"
    );
    assert!(
        r.violations
            .iter()
            .all(|v| v.contains("battery") || v.contains("airborne")),
        "{:?}",
        r.violations
    );
    assert!(
        exec.metrics.max_airborne > world.file.uav.battery,
        "{:?}",
        exec.metrics
    );
    // Where it was meanwhile: killed on its way to the next point, it went on there at the
    // plan's speed and hovered there (before, it hovered where it last reported and flew the
    // leg after the downtime, charged twice).
    assert!(
        last.phase == agcvg_shared::Phase::Executing
            && last.point.is_some()
            && matches!(
                last.mode,
                agcvg_shared::Mode::Fly | agcvg_shared::Mode::Cover
            ),
        "killed on its way: {last:?}"
    );
    assert!(uav.contains("went on there"), "{uav}");
    let track = &exec.vehicles.iter().find(|v| v.id == "uav1").unwrap().track;
    let next = track
        .iter()
        .find(|p| p.t > last.t + 1e-6)
        .expect("a point after the kill");
    assert_eq!(
        next.mode,
        agcvg_shared::Mode::Hover,
        "{next:?} after {last:?}"
    );
    let flown = next.pos().dist(agcvg_shared::Point::new(last.x, last.y));
    let speed = flown / (next.t - last.t);
    assert!(
        flown > 1e-3 && (speed - world.file.uav.speed).abs() < 0.05 * world.file.uav.speed,
        "went on at the plan's speed: {flown} m in {} s, to {next:?} from {last:?}",
        next.t - last.t
    );
    assert!(!st.success(), "serve calls the mission invalid: {out}");
    assert!(out.contains("execution INVALID"), "{out}");
}

/// The ground station (the router both agents are clients of) stopped with SIGSTOP for 20 s
/// while the UAV is in a sortie (200 s of a scaled:10 mission), then continued. Nothing
/// reaches anyone meanwhile; the mission time it took is in the record: before, the agents set
/// their clocks back at the next rendezvous and the record's makespan was the plan's. The
/// UAV hovered at the rendezvous point through most of it on a 48 s battery, so the record may
/// honestly say its battery ran out; it must not be a valid record of the plan's times.
#[test]
fn a_ground_station_stopped_for_20_s_is_20_s_of_wall_time_in_the_record() {
    let fleet = "gsstopped";
    let (d, record, sc, locator, s, tail) = served(fleet);
    let serve = s.id();
    let mut reaper = Reaper(vec![s]);
    for v in ["ugv1", "uav1"] {
        let log = format!("{v}.log");
        reaper
            .0
            .push(agent(&d, &locator, fleet, v, "scaled:10", &log));
    }
    into_a_sortie(fleet, "uav1");
    signal(serve, "-STOP");
    let stopped = Instant::now();
    std::thread::sleep(Duration::from_secs(20));
    signal(serve, "-CONT");
    let gap = stopped.elapsed().as_secs_f64() * 10.0;
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(240), "serve");
    let out = tail.join().unwrap();
    let logs: String = ["uav1", "ugv1"]
        .iter()
        .map(|v| std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap())
        .collect();
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&sc).unwrap();
    let plan = agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    eprintln!(
        "planned makespan {:.1} s, executed {:.1} s, stopped {gap:.1} s of mission time; valid: {}; {:?}",
        plan.metrics.makespan,
        exec.metrics.makespan,
        r.is_valid(),
        r.violations
    );
    // Most of the 200 s are in the record (the UAV lands once it learns the link is lost, 15 s
    // of wall time into the stop, or when the station runs again).
    assert!(
        exec.metrics.makespan >= plan.metrics.makespan + 0.5 * gap,
        "executed {} s against planned {} s, {gap} s stopped: {out}\n{logs}",
        exec.metrics.makespan,
        plan.metrics.makespan
    );
    // Valid, or invalid only because the battery could not last the stop.
    assert!(
        r.violations
            .iter()
            .all(|v| v.contains("battery") || v.contains("airborne")),
        "{:?}\n{logs}",
        r.violations
    );
    assert_eq!(
        st.success(),
        r.is_valid(),
        "serve's verdict is the record's: {out}"
    );
}

/// The UAV's agent started 3 s after the UGV's (60 s of a scaled:20 mission, past the UAV's
/// 48 s battery): the team starts together. The UGV stands at the start, the UAV on board,
/// until the UAV's agent is heard from; both are late by as much from there on, and the record
/// is valid. Before, the UGV drove away under the UAV, whose agent then took the UGV's earlier
/// start, skipped through its ride and "hovered" the difference at the first rendezvous
/// (chaos seed 424242 run 15: the UAV's first query of the store dropped by zenoh, 5 s late at
/// scaled:45, its battery 95 s below empty in the record).
#[test]
fn an_agent_started_late_finds_its_peer_at_the_start() {
    let fleet = "latestart";
    let (d, record, sc, locator, s, tail) = served(fleet);
    let mut reaper = Reaper(vec![s]);
    let start = |v: &str| agent(&d, &locator, fleet, v, "scaled:20", &format!("{v}.log"));
    reaper.0.push(start("ugv1"));
    let first = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    reaper.0.push(start("uav1"));
    let gap = first.elapsed().as_secs_f64() * 20.0;
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let out = tail.join().unwrap();
    let log = |v: &str| std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap();
    let (uav, ugv) = (log("uav1"), log("ugv1"));
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&sc).unwrap();
    let plan = agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    eprintln!(
        "planned makespan {:.1} s, executed {:.1} s, started {gap:.1} s of mission time apart; max airborne {:.1} s; valid: {}",
        plan.metrics.makespan,
        exec.metrics.makespan,
        exec.metrics.max_airborne,
        r.is_valid()
    );
    assert!(
        r.is_valid(),
        "{:?}\n{out}\nUAV:\n{uav}\nUGV:\n{ugv}",
        r.violations
    );
    assert!(st.success(), "{out}");
    assert!(
        ugv.contains("waiting for the peer's agent to be heard from"),
        "{ugv}"
    );
    // Late by the gap (less the moments each agent took to come up), and the UAV's battery
    // never counted it as flight. The validator's tolerance (1e-6 s): a sortie planned to end
    // its battery exactly sums to 48.00000000000003 s (CI, stop 41).
    assert!(
        exec.metrics.makespan >= plan.metrics.makespan + gap - 20.0,
        "executed {} s against planned {} s, started {gap} s apart",
        exec.metrics.makespan,
        plan.metrics.makespan
    );
    assert!(
        exec.metrics.max_airborne <= world.file.uav.battery + 1e-6,
        "{:?}",
        exec.metrics
    );
}

/// The UGV's agent killed while its UAV takes off from it for its fourth sortie of
/// field-trial-large (the UGV's last state at the take-off point, the UAV's take-off under way)
/// and started again 13 s of mission time later (scaled:20).
/// The UAV's sortie began on time: the restarted UGV, late by its downtime, must not take that
/// delay for the UAV's (a battery 13 s longer than it is). Before, it did: it held at a new
/// meeting point where it stood and told the UAV to leave the planned point only at the UAV's
/// arrival as it believed it, 13 s after the UAV got there, and the UAV landed 9.8 s beyond its
/// battery (chaos seed 77777 run 99, field-trial-large).
#[test]
fn a_ugv_killed_while_its_uav_takes_off_does_not_take_its_downtime_for_the_uavs() {
    let fleet = "downtakeoff";
    let (d, record, sc, locator, s, tail) = served_on(fleet, "field-trial-large");
    let world = agcvg_planner::World::load(&sc).unwrap();
    let mut reaper = Reaper(vec![s]);
    let start = |v: &str, round: usize| -> Child {
        let log = format!("{v}-{round}.log");
        agent(&d, &locator, fleet, v, "scaled:20", &log)
    };
    reaper.0.push(start("ugv1", 0));
    reaper.0.push(start("uav1", 0));
    // The fourth take-off, as soon as the UAV journals it.
    let read = |v: &str| {
        agcvg_agent::journal::Journal::read(&common::journal_path(fleet, v)).unwrap_or_default()
    };
    let begun = Instant::now();
    let takeoff = loop {
        let states = read("uav1");
        let mut takeoffs = states.windows(2).filter(|w| {
            w[1].mode == agcvg_shared::Mode::Takeoff && w[0].mode != agcvg_shared::Mode::Takeoff
        });
        if let Some(w) = takeoffs.nth(3) {
            break w[1].clone();
        }
        assert!(
            begun.elapsed() < Duration::from_secs(60),
            "no fourth take-off"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    reaper.0[1].kill().unwrap();
    reaper.0[1].wait().unwrap();
    let last = read("ugv1").pop().expect("a journaled UGV state");
    // The UGV died before it went on from the take-off point (its next point is the take-off's
    // end): the case under test.
    assert!(
        last.t < takeoff.t + world.file.uav.takeoff - 1e-3,
        "the UGV went on before it was killed: {last:?} after the take-off {takeoff:?}"
    );
    std::thread::sleep(Duration::from_millis(650));
    reaper.0[1] = start("ugv1", 1);
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let out = tail.join().unwrap();
    let ugv = std::fs::read_to_string(d.join("ugv1-1.log")).unwrap();
    let uav = std::fs::read_to_string(d.join("uav1-0.log")).unwrap();
    assert!(ugv.contains("was down"), "{ugv}");
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(
        r.is_valid(),
        "{:?}\n{out}\nUAV:\n{uav}\nUGV:\n{ugv}",
        r.violations
    );
    assert!(st.success(), "{out}");
}
