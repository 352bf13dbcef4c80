//! A hung agent that wakes: the UGV's agent stopped (SIGSTOP) mid-mission for longer than its
//! session's lease, a second agent for the UGV takes the vehicle over (the first one's token
//! gone) and resumes from the same journal, then the first is continued (SIGCONT). The woken
//! agent notices that it did not run, finds the second one's states further on than its own
//! last, and stops itself without publishing or journaling anything more; the second one and
//! the UAV finish the mission. Real processes, real zenoh sessions on loopback; the agents'
//! lease is 1 s (a configuration file of the test's own) so that the takeover comes quickly.

mod common;

use agcvg_shared::Plan;
use common::{
    agent_cmd, dir, forget_journals, journal_path, scenario, serve_with_log, signal, wait_within,
    Reaper,
};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

#[test]
fn an_agent_that_wakes_beside_the_one_that_took_its_vehicle_over_stops_itself() {
    let fleet = "twin";
    let d = dir(fleet);
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    forget_journals(fleet, &["uav1", "ugv1"]);
    let config = d.join("agent.json5");
    std::fs::write(
        &config,
        r#"{ mode: "client",
             scouting: { multicast: { enabled: false }, gossip: { enabled: false }, delay: 0 },
             connect: { retry: { period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2 } },
             transport: { link: { tx: { lease: 1000, keep_alive: 4 } } } }"#,
    )
    .unwrap();
    let (s, locator, tail) =
        serve_with_log(&sc, fleet, "tcp/127.0.0.1:0", &record, &["--state", "none"]);
    let mut reaper = Reaper(vec![s]);
    let start = |v: &str, round: usize| -> Child {
        let log = std::fs::File::create(d.join(format!("{v}-{round}.log"))).unwrap();
        agent_cmd(&locator, fleet, v, "scaled:10")
            .arg("--config")
            .arg(&config)
            .args(["--takeover-wait", "30"])
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap()
    };
    reaper.0.push(start("ugv1", 0));
    reaper.0.push(start("uav1", 0));
    // Some way into the mission: the UGV's agent stopped.
    let journal = journal_path(fleet, "ugv1");
    let read = || agcvg_agent::journal::Journal::read(&journal).unwrap_or_default();
    let began = Instant::now();
    while read().len() < 8 {
        assert!(
            began.elapsed() < Duration::from_secs(30),
            "the UGV never got going"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(reaper.0[1].id(), "-STOP");
    let stopped_with = read().len();
    // A second agent for the UGV, on the same journal: it waits for the first one's token to
    // go, resumes, and says something (its journal grows).
    reaper.0.push(start("ugv1", 1));
    let began = Instant::now();
    while read().len() <= stopped_with {
        assert!(
            began.elapsed() < Duration::from_secs(40),
            "the second agent never took over: {}",
            std::fs::read_to_string(d.join("ugv1-1.log")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let before_wake = read();
    signal(reaper.0[1].id(), "-CONT");
    let woken = wait_within(&mut reaper.0[1], Duration::from_secs(20), "the woken agent");
    let log0 = std::fs::read_to_string(d.join("ugv1-0.log")).unwrap();
    assert!(!woken.success(), "the woken agent ran on: {log0}");
    assert!(
        log0.contains("another agent took this vehicle over"),
        "the woken agent did not say why it stopped: {log0}"
    );
    // It journaled nothing after it woke: every frame it could have written would be a state
    // behind the second agent's (the journal only grows at its end, by the second agent).
    let after = read();
    assert_eq!(after[..before_wake.len()], before_wake[..]);
    let key = |s: &agcvg_shared::VehicleState| (s.completed, s.point.map_or(-1, i64::from));
    for w in after[before_wake.len() - 1..].windows(2) {
        assert!(
            key(&w[1]) >= key(&w[0]),
            "a state behind the mission's progress was journaled after the wake: {:?} after {:?}",
            w[1],
            w[0]
        );
    }
    // The second agent and the UAV finish; serve records the mission.
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(180), "serve");
    let out = tail.join().unwrap();
    for (k, v) in [(3, "ugv1-1"), (2, "uav1-0")] {
        let s = wait_within(&mut reaper.0[k], Duration::from_secs(30), v);
        assert!(
            s.success(),
            "{v}: {s}: {}",
            std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap_or_default()
        );
    }
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&sc).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    // The UGV stood still while neither agent ran it: the record holds that downtime (valid, or
    // invalid only for the battery a UAV spent meanwhile), never two UGVs' tracks.
    assert!(
        r.is_valid()
            || r.violations
                .iter()
                .all(|v| v.contains("battery") || v.contains("airborne")),
        "{:?}\n{out}",
        r.violations
    );
    assert!(st.success() || !r.is_valid(), "serve: {st}: {out}");
}
