//! Faults of the runtime with the real binaries on loopback: a second agent for a running
//! vehicle, agents started before the router, an execution that breaks the model, and the
//! service stopped by SIGTERM mid-mission, the ground station lost for good.

mod common;

use agcvg_shared::{Phase, Plan};
use common::proxy::Proxy;
use common::{
    agent, agent_cmd, agents_complete, dir, kill_mid_mission, scenario, serve, serve_with_log,
    team_agent, wait_within, Reaper,
};
use std::io::Read;
use std::process::Stdio;
use std::time::{Duration, Instant};

fn stderr_of(c: &mut std::process::Child) -> String {
    let mut s = String::new();
    if let Some(mut e) = c.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// A second agent for a vehicle whose agent runs is refused (exit 1, with the reason); the
/// first one goes on and the mission completes.
#[test]
fn a_second_agent_for_a_running_vehicle_is_refused() {
    let d = dir("duplicate-agent");
    let record = d.join("executed.json");
    let (s, locator) = serve(
        &scenario("field-trial-small"),
        "dup",
        "tcp/127.0.0.1:0",
        &record,
        &[],
    );
    let mut reaper = Reaper(vec![s]);
    // The UAV waits at its first rendezvous for a UGV not yet started.
    reaper.0.push(agent(&locator, "dup", "uav1"));
    std::thread::sleep(Duration::from_secs(2));
    let mut second = agent_cmd(&locator, "dup", "uav1", "virtual")
        .args(["--takeover-wait", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let st = wait_within(&mut second, Duration::from_secs(30), "the second agent");
    let err = stderr_of(&mut second);
    assert_eq!(st.code(), Some(1), "{err}");
    assert!(
        err.contains("another agent already runs vehicle `uav1`"),
        "{err}"
    );
    reaper.0.push(agent(&locator, "dup", "ugv1"));
    for (i, what) in [(1, "uav1"), (2, "ugv1"), (0, "serve")] {
        let st = wait_within(&mut reaper.0[i], Duration::from_secs(60), what);
        assert!(st.success(), "{what}: {st}");
    }
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed");
}

/// Agents started before the router keep trying; once `serve` listens on their endpoint they
/// connect and the mission completes.
#[test]
fn agents_started_before_the_router_connect_once_it_listens() {
    let d = dir("agents-first");
    let record = d.join("executed.json");
    let port = common::free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut reaper = Reaper(vec![
        agent(&endpoint, "early", "uav1"),
        agent(&endpoint, "early", "ugv1"),
    ]);
    std::thread::sleep(Duration::from_secs(3));
    for (i, c) in reaper.0.iter_mut().enumerate() {
        assert!(
            c.try_wait().unwrap().is_none(),
            "agent {i} gave up before the router came"
        );
    }
    let (s, _) = serve(
        &scenario("field-trial-small"),
        "early",
        &endpoint,
        &record,
        &[],
    );
    reaper.0.push(s);
    for (i, what) in [(0, "uav1"), (1, "ugv1"), (2, "serve")] {
        let st = wait_within(&mut reaper.0[i], Duration::from_secs(60), what);
        assert!(st.success(), "{what}: {st}");
    }
    let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(r.is_valid(), "{:?}", r.violations);
}

/// An execution that breaks the model (a UGV held up beyond what the reserve can absorb) is not
/// "complete": `serve` exits non-zero and prints the violations; the record is still written.
#[test]
fn serve_refuses_to_call_an_invalid_execution_complete() {
    let d = dir("invalid-execution");
    let record = d.join("executed.json");
    let sc = scenario("field-trial-large");
    let (s, locator, tail) =
        serve_with_log(&sc, "bad", "tcp/127.0.0.1:0", &record, &["--reserve", "6"]);
    let mut reaper = Reaper(vec![s]);
    reaper.0.push(agent(&locator, "bad", "uav1"));
    reaper.0.push(
        agent_cmd(&locator, "bad", "ugv1", "virtual")
            .args(["--stall", "60:20"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(90), "serve");
    let out = tail.join().unwrap();
    assert_eq!(st.code(), Some(1), "{out}");
    assert!(
        out.contains("INVALID") && out.contains("violation: "),
        "{out}"
    );
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&sc).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(!r.is_valid(), "the record is the execution as it happened");
}

/// SIGTERM of `serve` mid-mission: it stops cleanly, writes what was executed so far marked
/// partial, and exits non-zero (the mission did not complete).
#[cfg(unix)]
#[test]
fn sigterm_of_serve_writes_a_partial_record() {
    let d = dir("sigterm-serve");
    let record = d.join("executed.json");
    let (s, locator) = serve(
        &scenario("field-trial-small"),
        "term",
        "tcp/127.0.0.1:0",
        &record,
        &[],
    );
    let pid = s.id();
    let mut reaper = Reaper(vec![s]);
    for v in ["uav1", "ugv1"] {
        reaper.0.push(
            agent_cmd(&locator, "term", v, "scaled:10")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        );
    }
    std::thread::sleep(Duration::from_secs(4));
    assert!(
        reaper.0[0].try_wait().unwrap().is_none(),
        "the mission lasts longer than 4 s"
    );
    common::signal(pid, "-TERM");
    let st = wait_within(
        &mut reaper.0[0],
        Duration::from_secs(15),
        "serve after SIGTERM",
    );
    assert_eq!(st.code(), Some(1), "{st}");
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, agcvg_station::PARTIAL);
    let points: usize = exec.vehicles.iter().map(|v| v.track.len()).sum();
    assert!(
        points > 2,
        "some of the mission was recorded: {points} points"
    );
}

/// An agent for a vehicle no mission names says so and exits 1, instead of waiting for ever.
#[test]
fn an_agent_for_an_unknown_vehicle_says_so() {
    let d = dir("unknown-vehicle");
    let record = d.join("executed.json");
    let (s, locator) = serve(
        &scenario("field-trial-small"),
        "unknown",
        "tcp/127.0.0.1:0",
        &record,
        &[],
    );
    let reaper = Reaper(vec![s]);
    let mut c = common::agent_cmd(&locator, "unknown", "uav9", "virtual")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let st = wait_within(&mut c, Duration::from_secs(30), "the agent for uav9");
    let err = stderr_of(&mut c);
    assert_eq!(st.code(), Some(1), "{err}");
    assert!(
        err.contains("no mission of this fleet names vehicle `uav9`") && err.contains("uav1, ugv1"),
        "{err}"
    );
    drop(reaper); // serve waits for a UAV that never comes: stopped here
}

/// Nothing listens where the agent is told to connect: zenoh's own warnings come as one line
/// without source paths (the agent's own lines say what happens), every line zenoh would print
/// with `RUST_LOG=zenoh=warn`.
#[test]
fn zenoh_warnings_are_summarised_in_one_line() {
    // A port nothing listens on: bound, then closed.
    let port = common::free_port();
    let run = |rust_log: Option<&str>| {
        let mut c = std::process::Command::new(common::agent_bin());
        c.args([
            "--fleet",
            "nobody",
            "--vehicle",
            "uav1",
            "--connect-timeout",
            "2.5",
            "--insecure",
        ])
        .arg("--connect")
        .arg(format!("tcp/127.0.0.1:{port}"))
        .env_remove("RUST_LOG");
        if let Some(l) = rust_log {
            c.env("RUST_LOG", l);
        }
        let o = c.output().unwrap();
        assert_eq!(o.status.code(), Some(1), "no router: an error exit");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let quiet = run(None);
    let zenoh_lines: Vec<&str> = quiet.lines().filter(|l| l.contains("zenoh warn")).collect();
    assert_eq!(zenoh_lines.len(), 1, "{quiet}");
    assert!(zenoh_lines[0].contains("RUST_LOG=zenoh=warn"), "{quiet}");
    assert!(!quiet.contains(".rs:"), "no source paths: {quiet}");
    assert!(quiet.contains("cannot open the zenoh session"), "{quiet}");
    let loud = run(Some("zenoh=warn"));
    let n = loud.lines().filter(|l| l.contains("WARN zenoh")).count();
    assert!(n >= 2, "each zenoh warning with RUST_LOG: {loud}");
}

/// A client floods the service: 20,000 well-formed states for a real vehicle, each on a
/// made-up key, and 20,000 undecodable ones. The store keeps nothing for them (a state counts
/// only on its own vehicle's key), the service's memory stays flat, and the log says so a few
/// times, not 40,000.
#[test]
fn a_state_flood_neither_grows_the_store_nor_floods_the_log() {
    let d = dir("flood");
    let record = d.join("executed.json");
    let fleet = "flood";
    let (mut s, locator, log) = serve_with_log(
        &scenario("field-trial-small"),
        fleet,
        "tcp/127.0.0.1:0",
        &record,
        &[],
    );
    let serve_pid = s.id();
    let stored = common::runtime().block_on(async {
        let z = common::client(&locator).await;
        // Once the service serves (it plans after it listens).
        let served = Instant::now();
        loop {
            assert!(served.elapsed() < Duration::from_secs(30), "never served");
            let r = z
                .get(agcvg_shared::keys::plan(fleet, "field-trial-small"))
                .await
                .unwrap();
            if r.recv_async().await.is_ok_and(|r| r.result().is_ok()) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let st = agcvg_shared::VehicleState {
            mission: "field-trial-small".into(),
            vehicle: "uav1".into(),
            completed: 0,
            point: None,
            t: 1.0,
            x: 4242.0,
            y: 4242.0,
            mode: agcvg_shared::Mode::Docked,
            battery: 48.0,
            margin: None,
            phase: agcvg_shared::Phase::Done,
            delay: 0.0,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        };
        let bytes = agcvg_shared::encode(&st);
        let enc = <agcvg_shared::VehicleState as agcvg_shared::Message>::encoding();
        let rss_before = common::rss_kib(serve_pid);
        for k in 0..20_000 {
            let key = format!("agcvg/{fleet}/vehicle/x{k}/state");
            z.put(&key, bytes.clone())
                .encoding(enc.as_str())
                .await
                .unwrap();
            let key = format!("agcvg/{fleet}/vehicle/y{k}/state");
            z.put(&key, vec![0xff, 0x00, k as u8])
                .encoding(enc.as_str())
                .await
                .unwrap();
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        let rss_after = common::rss_kib(serve_pid);
        eprintln!(
            "serve's resident memory: {} KiB before 40,000 flooding samples, {} KiB after",
            rss_before, rss_after
        );
        // The store keeps nothing of them; zenoh and the allocator may keep a few megabytes of
        // buffers (the attack this answers grew the service by a gigabyte).
        assert!(
            rss_after < rss_before + 16 * 1024,
            "serve grew from {rss_before} KiB to {rss_after} KiB under the flood"
        );
        let replies = z.get(agcvg_shared::keys::states(fleet)).await.unwrap();
        let mut n = 0;
        while let Ok(r) = replies.recv_async().await {
            n += usize::from(r.result().is_ok());
        }
        let _ = z.close().await;
        n
    });
    assert_eq!(stored, 0, "no state stored for made-up keys");
    let pid = s.id();
    std::process::Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    wait_within(&mut s, Duration::from_secs(20), "serve after SIGTERM");
    let log = log.join().unwrap();
    let dropped = log.lines().filter(|l| l.contains("dropped")).count();
    assert!(
        (1..=20).contains(&dropped),
        "{dropped} lines about dropped states:\n{log}"
    );
    // What was held back is counted in the lines that were said.
    assert!(log.contains("held_back="), "{log}");
}

/// SIGKILL of `serve` mid-mission, started again a second later (on the second address the
/// agents know), with the team link between the agents: it reads the plan from its durable
/// store (beside the record) instead of planning again, restores the record so far from the
/// store's log, the agents reconnect and finish, and the new record is the whole mission from
/// t = 0 (what it missed while it was down read from the agents' journals), and it validates.
/// (Without the team link the UAV, waiting at a rendezvous while the router is down, takes its
/// UGV's agent for dead and diverts, while the UGV, back online, finishes the planned
/// rendezvous: about 1 run in 4 never agreed again. The agents' logs are kept in
/// target/tmp/serve-restart/.)
#[cfg(unix)]
#[test]
fn a_restarted_service_records_the_whole_mission_from_the_journals() {
    let d = dir("serve-restart");
    let record = d.join("executed.json");
    let fleet = "restart";
    let (s, locator) = serve(
        &scenario("field-trial-small"),
        fleet,
        "tcp/127.0.0.1:0",
        &record,
        &[],
    );
    let mut reaper = Reaper(vec![s]);
    // The service comes back on a second address the agents also know (a ground station with
    // two interfaces): the first one's port may not be free again at once.
    let spare = free_endpoint();
    // The team link: the UAV and the UGV see each other while the service is down.
    let team = free_endpoint();
    for v in ["uav1", "ugv1"] {
        reaper.0.push(
            team_agent(&locator, fleet, v, &team, &d, "scaled:20")
                .arg("--connect")
                .arg(&spare)
                .spawn()
                .unwrap(),
        );
    }
    kill_mid_mission(&mut reaper.0[0]);
    std::thread::sleep(Duration::from_secs(1));
    let (again, _, log) = serve_with_log(
        &scenario("field-trial-small"),
        fleet,
        &locator,
        &record,
        &[],
    );
    reaper.0[0] = again;
    let start = Instant::now();
    while reaper.0[0].try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let hung = reaper.0[0].try_wait().unwrap().is_none();
    if hung {
        reaper.0[0].kill().unwrap();
    }
    let st = reaper.0[0].wait().unwrap();
    let log = log.join().unwrap();
    assert!(!hung, "the restarted serve still running after 60 s: {log}");
    assert!(st.success(), "{st}: {log}");
    assert!(log.contains("rebuilt from the vehicle's journal"), "{log}");
    // The durable store beside the record: the same plan, not planned again, and the record
    // and last states restored from its log.
    assert!(log.contains("not planning it again"), "{log}");
    assert!(log.contains("restored from the durable store"), "{log}");
    assert!(
        !log.contains("coverage paths ready"),
        "planned again: {log}"
    );
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed");
    for v in &exec.vehicles {
        assert_eq!(
            v.track.first().map(|p| p.t),
            Some(0.0),
            "{} starts at t = 0",
            v.id
        );
    }
    let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
}

/// A free loopback TCP endpoint.
fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", common::free_port())
}

/// The team link (docs/runtime.md): both agents are zenoh peers connected to the ground
/// station, the UGV's agent listens too and the UAV's connects to it, so the two negotiate
/// their rendezvous directly. SIGKILL of the ground station for good mid-mission: the team
/// finishes the mission, both agents exit 0, and their journals hold a complete, valid record.
#[test]
fn the_team_finishes_the_mission_without_its_ground_station() {
    let d = dir("ground-station-lost");
    let record = d.join("executed.json");
    let fleet = "gslost";
    let (s, locator) = serve(
        &scenario("field-trial-small"),
        fleet,
        "tcp/127.0.0.1:0",
        &record,
        &["--state", "none"],
    );
    let mut reaper = Reaper(vec![s]);
    let team = free_endpoint();
    for v in ["ugv1", "uav1"] {
        reaper.0.push(
            team_agent(&locator, fleet, v, &team, &d, "scaled:20")
                .spawn()
                .unwrap(),
        );
    }
    // Into the mission, then the ground station is gone.
    kill_mid_mission(&mut reaper.0[0]);
    agents_complete(&mut reaper.0[1..], &["ugv1", "uav1"], &d);
    // The record the journals hold: every point from t = 0 to the end, valid.
    common::check_journals(fleet, "field-trial-small");
}

/// The UGV's link to the ground station reset for 3 s (60 s of mission time) mid-mission, with
/// the team link up: the states the UGV sent meanwhile never reach the service, which reads
/// them from the UGV's journal when its agent is back; the record is the whole mission and
/// valid.
#[test]
fn a_link_reset_loses_nothing_of_the_record() {
    let d = dir("link-reset");
    let record = d.join("executed.json");
    let fleet = "linkreset";
    let (s, locator, log) = serve_with_log(
        &scenario("field-trial-small"),
        fleet,
        "tcp/127.0.0.1:0",
        &record,
        &["--state", "none"],
    );
    let mut reaper = Reaper(vec![s]);
    let proxy = Proxy::new(&locator);
    let team = free_endpoint();
    for (v, via) in [("ugv1", &proxy.endpoint), ("uav1", &locator)] {
        reaper.0.push(
            team_agent(via, fleet, v, &team, &d, "scaled:20")
                .spawn()
                .unwrap(),
        );
    }
    std::thread::sleep(Duration::from_secs(4));
    assert!(
        reaper.0[0].try_wait().unwrap().is_none(),
        "the mission lasts longer than 4 s"
    );
    proxy.cut_for(Duration::from_secs(3));
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(90), "serve");
    let log = log.join().unwrap();
    std::fs::write(d.join("serve.log"), &log).unwrap();
    assert!(st.success(), "{st}: {log}");
    // The reset was seen (the UGV's token went and came back), and the UGV's record was
    // rebuilt from its journal when it came back, not only when the mission ended.
    let gone = log
        .find("alive/ugv1 kind=Delete")
        .unwrap_or_else(|| panic!("the reset went unseen: {log}"));
    let back = gone
        + log[gone..]
            .find("alive/ugv1 kind=Put")
            .unwrap_or_else(|| panic!("the UGV never came back: {log}"));
    let filled = log[back..].find("vehicle=ugv1 states=").map(|k| back + k);
    // Before the agent's token goes at its end (the service reads every journal then too).
    let ended = log[back..]
        .find("alive/ugv1 kind=Delete")
        .map_or(log.len(), |k| back + k);
    assert!(
        filled.is_some_and(|f| f < ended),
        "no journal read when the UGV came back: {log}"
    );
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed");
    let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
    for k in [1, 2] {
        let st = wait_within(&mut reaper.0[k], Duration::from_secs(10), "an agent");
        assert!(st.success(), "agent {k}: {st}");
    }
}

/// SIGKILL of either agent about 5 s into a scaled-clock mission (about 100 s of mission time,
/// the UAV mid-sortie), the agent started again 1 s (20 s of mission time) later: the UAV's
/// failsafe leaves the sortie its battery can no longer finish (the UAV hovered all the
/// downtime, or waited for a UGV that stood still), the service plans the rest again, both
/// agents switch to it, and the mission completes: `serve` exits 0 with a valid record (the
/// UAV's battery never below zero, the area covered).
#[test]
fn an_agent_killed_mid_sortie_and_restarted_still_gives_a_valid_mission() {
    for vehicle in ["uav1", "ugv1"] {
        let fleet = format!("restart{vehicle}");
        let d = dir(&fleet);
        let record = d.join("executed.json");
        let sc = scenario("field-trial-small");
        let (s, locator, tail) = serve_with_log(
            &sc,
            &fleet,
            "tcp/127.0.0.1:0",
            &record,
            &["--state", "none"],
        );
        let mut reaper = Reaper(vec![s]);
        let start = |v: &str| {
            agent_cmd(&locator, &fleet, v, "scaled:20")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        };
        reaper.0.push(start("ugv1"));
        reaper.0.push(start("uav1"));
        std::thread::sleep(Duration::from_secs(5));
        let k = if vehicle == "ugv1" { 1 } else { 2 };
        reaper.0[k].kill().unwrap();
        let _ = reaper.0[k].wait();
        std::thread::sleep(Duration::from_secs(1));
        reaper.0[k] = start(vehicle);
        let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
        let out = tail.join().unwrap();
        assert_eq!(st.code(), Some(0), "{vehicle} killed: {out}");
        assert!(
            out.contains("planning the rest of the mission again"),
            "{out}"
        );
        let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
        let world = agcvg_planner::World::load(&sc).unwrap();
        let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
        assert!(r.is_valid(), "{vehicle} killed: {:?}", r.violations);
        assert!(exec.metrics.max_airborne <= world.file.uav.battery + 1e-6);
    }
}

/// The link-loss action: early in a sortie the UAV's agent loses both its links (to the ground
/// station and the team link, two proxies of the test's own cut at once) for 3 s of wall time
/// (60 s of mission time) with a 0.3 s link-loss timeout: it says once that the link is lost,
/// leaves its sortie for the rendezvous point (where the UGV holds), says so again once the
/// ground station is back, and the mission completes: `serve` exits 0 with a valid record (the
/// rest planned again).
#[test]
fn a_uav_that_loses_every_link_goes_to_the_rendezvous_and_the_mission_completes() {
    let d = dir("link-loss");
    let record = d.join("executed.json");
    let fleet = "linkloss";
    let (s, locator, log) = serve_with_log(
        &scenario("field-trial-small"),
        fleet,
        "tcp/127.0.0.1:0",
        &record,
        &["--state", "none", "--reserve", "12"],
    );
    let mut reaper = Reaper(vec![s]);
    let ground = Proxy::new(&locator);
    let team = free_endpoint();
    let team_proxy = Proxy::new(&team);
    reaper.0.push(
        team_agent(&locator, fleet, "ugv1", &team, &d, "scaled:20")
            .spawn()
            .unwrap(),
    );
    let _ = std::fs::remove_file(common::journal_path(fleet, "uav1"));
    reaper.0.push(
        agent_cmd(&ground.endpoint, fleet, "uav1", "scaled:20")
            .args(["--mode", "peer", "--connect", &team_proxy.endpoint])
            .args(["--link-loss-timeout", "0.3"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("uav1.log")).unwrap())
            .spawn()
            .unwrap(),
    );
    common::into_a_sortie(fleet, "uav1");
    assert!(
        reaper.0[0].try_wait().unwrap().is_none(),
        "the mission is still under way"
    );
    std::thread::scope(|s| {
        s.spawn(|| ground.cut_for(Duration::from_secs(3)));
        s.spawn(|| team_proxy.cut_for(Duration::from_secs(3)));
    });
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let log = log.join().unwrap();
    let uav = std::fs::read_to_string(d.join("uav1.log")).unwrap();
    assert!(st.success(), "{st}: {log}\n{uav}");
    assert_eq!(
        uav.matches("link lost: neither the peer nor the ground station")
            .count(),
        1,
        "logged once: {uav}"
    );
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    // Planned and checked with the reserve `serve` was given.
    let world = agcvg_station::load_world(&scenario("field-trial-small"), Some(12.0)).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
    assert!(exec.metrics.max_airborne <= world.file.uav.battery + 1e-6);
    // The UAV's first state after the landing (the one its UGV waits for before it drives on)
    // says again that the failsafe left the sortie: a UGV that heard neither the first
    // `Failsafe` (sent on the lost link) nor its repeat waits for the plan of the rest too.
    let states = agcvg_agent::journal::Journal::read(&common::journal_path(fleet, "uav1")).unwrap();
    let left = states
        .iter()
        .find_map(|st| match st.phase {
            Phase::Failsafe { index, .. } => Some(index),
            _ => None,
        })
        .expect("a failsafe in the UAV's journal");
    let landed = states
        .iter()
        .find(|st| st.completed == left + 1)
        .expect("a state after the landing");
    assert!(
        matches!(landed.phase, Phase::Failsafe { index, .. } if index == left),
        "{landed:?}"
    );
}
