//! `agcvg-planner sim` and `status` as an operator runs them: real processes (the planner
//! service and one `agcvg-agent` per vehicle) on loopback. Teams complete and validate; an agent
//! that dies is reported by name and exit status; Ctrl-C and even a SIGKILL of the supervisor
//! leave no process behind; `status` reads a running fleet from zenoh.

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, ChildStderr, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod common;
use common::{json_report, planner, scenario};

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Kills the child if the test ends early (a failed assertion must not leave a fleet running).
struct Guard(Option<Child>);
impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Whether process `pid` still exists (a zombie not yet reaped by init counts as gone).
fn running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            let state = stat
                .rsplit(')')
                .next()
                .and_then(|r| r.split_whitespace().next());
            state != Some("Z")
        }
        Err(_) => false,
    }
}

/// Waits (at most `limit`) for every pid to be gone.
fn all_gone(pids: &[u32], limit: Duration) -> Vec<u32> {
    let end = Instant::now() + limit;
    loop {
        let left: Vec<u32> = pids.iter().copied().filter(|p| running(*p)).collect();
        if left.is_empty() || Instant::now() > end {
            return left;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Reads the supervisor's log lines on a thread; the test takes them with a deadline.
fn lines(err: ChildStderr) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits for `n` "agent started" lines and returns (vehicle, pid) of each, plus the router's
/// locator.
fn started(rx: &mpsc::Receiver<String>, n: usize) -> (String, Vec<(String, u32)>) {
    started_secure(rx, n).0
}

/// [`started`], with the operator's configuration file the supervisor names for a secure run.
fn started_secure(
    rx: &mpsc::Receiver<String>,
    n: usize,
) -> ((String, Vec<(String, u32)>), Option<String>) {
    let mut operator = None;
    let mut locator = String::new();
    let mut agents = Vec::new();
    let end = Instant::now() + Duration::from_secs(120);
    while agents.len() < n {
        let left = end.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .expect("the supervisor did not start its agents in time");
        if let Some(rest) = line.split("locator=").nth(1) {
            locator = rest.split_whitespace().next().unwrap().to_string();
        }
        if let Some(rest) = line.split("operator=").nth(1) {
            operator = Some(rest.split_whitespace().next().unwrap().to_string());
        }
        if line.contains("agent started") {
            let field = |k: &str| {
                line.split(&format!("{k}="))
                    .nth(1)
                    .unwrap()
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .trim_matches('"')
                    .to_string()
            };
            agents.push((field("vehicle"), field("pid").parse().unwrap()));
        }
    }
    ((locator, agents), operator)
}

fn wait_with_limit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let end = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < end, "the supervisor did not stop in time");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn two_teams_in_virtual_time_complete_validate_and_are_recorded() {
    let dir = tmp("sim-virtual");
    // Spread over two endpoints, one agent coming up at a time: each starts once the router
    // has seen the one before up (a window that never sees anyone up stalls 20 s per agent
    // and says so).
    let (report, stderr) = json_report(
        planner()
            .arg("sim")
            .arg(scenario("field-trial-small"))
            .arg(scenario("field-trial-large"))
            .arg(scenario("field-trial-small"))
            .args(["--listeners", "2", "--start-window", "1"])
            .arg("--record-dir")
            .arg(&dir)
            .arg("--json"),
    );
    assert_eq!(report["ok"], true);
    assert_eq!(report["processes"], 7, "the service and six agents");
    assert_eq!(
        report["listeners"], 2,
        "the agents spread over two endpoints"
    );
    assert!(!stderr.contains("no agent came up"), "{stderr}");
    assert!(
        stderr.contains("every agent started agents=6 up=") && stderr.contains("window=1"),
        "{stderr}"
    );
    let teams = report["teams"].as_array().unwrap();
    let names: Vec<&str> = teams.iter().map(|t| t["team"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "field-trial-small",
            "field-trial-large",
            "field-trial-small-2"
        ]
    );
    let mut ids: Vec<String> = teams
        .iter()
        .flat_map(|t| t["vehicles"].as_array().unwrap().iter())
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert!(
        ids.contains(&"field-trial-small-2-uav1".to_string()),
        "{ids:?}"
    );
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 6, "vehicle ids are unique in the fleet");
    for t in teams {
        let planned = t["planned_makespan"].as_f64().unwrap();
        let executed = t["executed_makespan"].as_f64().unwrap();
        assert!(
            ((executed - planned) / planned).abs() < 1e-6,
            "{}: executed {executed} planned {planned}",
            t["team"]
        );
        assert_eq!(t["valid"], true, "{}", t["violations"]);
        assert_eq!(t["executed_rendezvous"], t["planned_rendezvous"]);
        assert!(t["battery_margin"].as_f64().unwrap() >= -1e-6);
        // The record is a plan file the validator accepts.
        let team = t["team"].as_str().unwrap();
        let record = dir.join(format!("{team}.json"));
        let svg = std::fs::read_to_string(dir.join(format!("{team}.svg"))).unwrap();
        assert!(svg.contains("planned") && svg.contains("executed"));
        let scen = if team.starts_with("field-trial-small") {
            scenario("field-trial-small")
        } else {
            scenario("field-trial-large")
        };
        let v = planner()
            .arg("validate")
            .arg(&scen)
            .arg(&record)
            .output()
            .unwrap();
        assert!(
            v.status.success(),
            "{team}: {}",
            String::from_utf8_lossy(&v.stdout)
        );
    }
    assert!(dir.join("report.json").is_file());
}

#[test]
fn a_dead_agent_is_reported_and_nothing_is_left_running() {
    let mut child = planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--clock", "scaled:10", "--progress", "off", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines(child.stderr.take().unwrap());
    let mut stdout = child.stdout.take().unwrap();
    let mut guard = Guard(Some(child));
    let (_, agents) = started(&rx, 2);
    let (victim, pid) = agents
        .iter()
        .find(|(v, _)| v.ends_with("ugv1"))
        .cloned()
        .unwrap();
    common::signal(pid, "-KILL");
    let status = wait_with_limit(guard.0.as_mut().unwrap(), Duration::from_secs(60));
    assert!(!status.success(), "a failed simulation exits non-zero");
    let mut json = String::new();
    stdout.read_to_string(&mut json).unwrap();
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(report["ok"], false);
    let failures = report["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 1, "{failures:?}");
    assert_eq!(failures[0]["name"], victim.as_str());
    assert_eq!(failures[0]["pid"], pid);
    assert!(
        failures[0]["status"]
            .as_str()
            .unwrap()
            .contains("signal: 9"),
        "{}",
        failures[0]["status"]
    );
    let pids: Vec<u32> = agents.iter().map(|a| a.1).collect();
    assert_eq!(
        all_gone(&pids, Duration::ZERO),
        Vec::<u32>::new(),
        "agents still running after sim returned"
    );
}

#[test]
fn status_reads_a_running_fleet_and_ctrl_c_stops_everything() {
    // `status` reports each vehicle's segment count: one per rendezvous of the plan, and one.
    let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
    let plan = agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap();
    let segments = plan.rendezvous.len() + 1;
    let records = tmp("sim-interrupted");
    let mut child = planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args([
            "--clock",
            "scaled:5",
            "--progress",
            "plain",
            "--fleet",
            "ops",
        ])
        .arg("--record-dir")
        .arg(&records)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines(child.stderr.take().unwrap());
    let sim_pid = child.id();
    let mut guard = Guard(Some(child));
    // A secure run (the default): the router on quic/, `status` with the operator's file.
    let ((locator, agents), operator) = started_secure(&rx, 2);
    assert!(locator.starts_with("quic/127.0.0.1:"), "{locator}");
    let operator = operator.expect("the supervisor names the operator's configuration");
    // Wait until both vehicles have reported (a progress line each), then ask the fleet.
    let end = Instant::now() + Duration::from_secs(60);
    let mut seen = std::collections::BTreeSet::new();
    while seen.len() < 2 {
        let line = rx
            .recv_timeout(end.saturating_duration_since(Instant::now()))
            .expect("no progress lines");
        for (v, _) in &agents {
            if line.starts_with(v.as_str()) && line.contains("segment") {
                seen.insert(v.clone());
            }
        }
    }
    let out = planner()
        .args(["status", "--connect", &locator, "--fleet", "ops", "--json"])
        .args(["--config", &operator])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let st: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(st["planner_alive"], true);
    let vehicles = st["vehicles"].as_array().unwrap();
    for (v, _) in &agents {
        let row = vehicles
            .iter()
            .find(|r| r["vehicle"] == v.as_str())
            .unwrap_or_else(|| panic!("{v} missing from {vehicles:?}"));
        assert_eq!(row["alive"], true);
        assert_eq!(row["mission"], "field-trial-small");
        assert_eq!(row["total"], segments);
    }
    // The table form names every vehicle too.
    let out = planner()
        .args(["status", "--connect", &locator, "--fleet", "ops"])
        .args(["--config", &operator])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("planner service up"), "{table}");
    for (v, _) in &agents {
        assert!(table.contains(v.as_str()), "{table}");
    }
    // Ctrl-C: the supervisor stops its agents and exits.
    common::signal(sim_pid, "-INT");
    let status = wait_with_limit(guard.0.as_mut().unwrap(), Duration::from_secs(30));
    assert!(
        !status.success(),
        "an interrupted simulation exits non-zero"
    );
    let pids: Vec<u32> = agents.iter().map(|a| a.1).collect();
    assert_eq!(all_gone(&pids, Duration::ZERO), Vec::<u32>::new());
    // What was executed before the interruption is recorded, marked partial.
    let record = records.join("field-trial-small.json");
    let text = std::fs::read_to_string(&record)
        .unwrap_or_else(|e| panic!("{}: no partial record: {e}", record.display()));
    let exec: agcvg_shared::Plan = serde_json::from_str(&text).unwrap();
    assert_eq!(exec.method, agcvg_station::record::PARTIAL);
    assert!(
        exec.vehicles.iter().any(|v| !v.track.is_empty()),
        "the partial record holds what was executed"
    );
}

/// A simulation under way ([`under_way`]).
struct UnderWay {
    guard: Guard,
    /// Its log lines, read on (a reader gone would leave the supervisor blocked on a full pipe).
    _log: mpsc::Receiver<String>,
    agents: Vec<(String, u32)>,
    record: PathBuf,
}

/// `sim` of field-trial-small at `scaled:5` (plus `extra`), recording into a fresh folder named
/// `name`, once both agents run and the first checkpoint of the record is on disk (the mission
/// lasts about 70 s here).
fn under_way(name: &str, extra: &[&str]) -> UnderWay {
    let records = tmp(name);
    let mut child = planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--clock", "scaled:5", "--progress", "off"])
        .args(extra)
        .arg("--record-dir")
        .arg(&records)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines(child.stderr.take().unwrap());
    let guard = Guard(Some(child));
    let (_, agents) = started(&rx, 2);
    let record = records.join("field-trial-small.json");
    let end = Instant::now() + Duration::from_secs(30);
    while !record.is_file() {
        assert!(
            Instant::now() < end,
            "no partial record while the mission runs"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    UnderWay {
        guard,
        _log: rx,
        agents,
        record,
    }
}

/// SIGKILL of `sim`: no clean-up code runs, yet no agent outlives it, and the record of what was
/// executed is on disk, marked partial (the service checkpoints it every 3 s while the mission
/// runs), from the mission's start.
#[test]
fn agents_do_not_outlive_a_killed_supervisor() {
    let UnderWay {
        mut guard,
        _log,
        agents,
        record,
    } = under_way("sim-killed", &[]);
    std::thread::sleep(Duration::from_millis(500));
    let sup = guard.0.as_mut().unwrap();
    sup.kill().unwrap(); // SIGKILL: no clean-up code of the supervisor runs
    sup.wait().unwrap();
    let text = std::fs::read_to_string(&record).unwrap();
    let exec: agcvg_shared::Plan = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{}: not a whole record: {e}", record.display()));
    assert_eq!(exec.method, agcvg_station::record::PARTIAL);
    for v in &exec.vehicles {
        let first = v
            .track
            .first()
            .unwrap_or_else(|| panic!("{}: empty track", v.id));
        assert!(first.t.abs() < 1e-9, "{} starts at t = {}", v.id, first.t);
    }
    let pids: Vec<u32> = agents.iter().map(|a| a.1).collect();
    // The agents notice their closed standard input and exit on their own.
    assert_eq!(
        all_gone(&pids, Duration::from_secs(20)),
        Vec::<u32>::new(),
        "orphaned agents"
    );
}

#[test]
fn sim_and_status_refuse_bad_input_with_a_named_error() {
    let out = planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--agent", "/nonexistent/agcvg-agent"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/agcvg-agent"), "{err}");

    let out = planner()
        .args(["sim", "no/such/scenario.toml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/scenario.toml"));

    let out = planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--clock", "fast"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("scaled:K"));

    // Simulated autopilots: what cannot work with them is refused by name, before anything
    // runs.
    let mavlink = |extra: &[&str]| {
        let out = planner()
            .arg("sim")
            .arg(scenario("field-trial-small"))
            .args(["--vehicles", "mavlink"])
            .args(extra)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{extra:?}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = mavlink(&[]);
    assert!(
        err.contains("--vehicles mavlink needs a scaled or real clock"),
        "{err}"
    );
    let err = mavlink(&[
        "--clock",
        "scaled:5",
        "--stall",
        "field-trial-small-ugv1=10:5",
    ]);
    assert!(err.contains("--stall") && err.contains("--fault"), "{err}");
    let err = mavlink(&["--clock", "scaled:5", "--wind", "north"]);
    assert!(
        err.contains("--wind must be SPEED,TOWARD") && err.contains("north"),
        "{err}"
    );
    let err = mavlink(&["--clock", "scaled:5", "--vehicle-sim", "/nonexistent/sim"]);
    assert!(err.contains("/nonexistent/sim"), "{err}");
    let err = mavlink(&["--clock", "scaled:5", "--firmware", "inav"]);
    assert!(err.contains("inav"), "{err}");

    let out = planner().args(["status", "--fleet", "x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--connect"));
}

/// A rehearsal with an injected fault: the UGV is held up 30 s near the end of its leg in a
/// sortie (12 s before it reaches rendezvous 2), the plan keeps a 6 s reserve; the UGV calls the
/// UAV to a new meeting point and every process still finishes with a valid execution, later
/// than planned.
#[test]
fn a_stalled_ugv_in_a_simulation_still_gives_a_valid_execution() {
    let mut world = agcvg_planner::World::load(scenario("field-trial-large")).unwrap();
    world.set_reserve(6.0).unwrap();
    let plan = agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap();
    let stall = format!(
        "field-trial-large-ugv1={:.1}:30",
        plan.rendezvous[2].ugv_arrival - 12.0
    );
    let (report, stderr) = json_report(
        planner()
            .arg("sim")
            .arg(scenario("field-trial-large"))
            .args([
                "--reserve",
                "6",
                "--stall",
                &stall,
                "--json",
                "--agent-log",
                "info",
            ]),
    );
    assert!(
        stderr.contains("holding at a new meeting point"),
        "{stderr}"
    );
    let t = &report["teams"][0];
    assert_eq!(t["valid"], true, "{}", t["violations"]);
    assert!(t["executed_makespan"].as_f64().unwrap() > t["planned_makespan"].as_f64().unwrap());
    assert!(t["battery_margin"].as_f64().unwrap() >= 0.0);
    let out = planner()
        .arg("sim")
        .arg(scenario("field-trial-large"))
        .args(["--stall", "nobody=1:2"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no vehicle `nobody`"));
}

/// SIGTERM while every agent is frozen (SIGSTOP: it reads nothing, not even its closed input):
/// `sim` still ends, kills what does not stop, reaps it, and writes its report and the partial
/// record, the report saying it was interrupted.
#[test]
fn sigterm_ends_sim_with_its_report_even_with_frozen_agents() {
    let UnderWay {
        mut guard,
        _log,
        agents,
        record,
    } = under_way("sim-frozen-term", &["--insecure"]);
    let sim_pid = guard.0.as_ref().unwrap().id();
    for (_, pid) in &agents {
        common::signal(*pid, "-STOP");
    }
    common::signal(sim_pid, "-TERM");
    let status = wait_with_limit(guard.0.as_mut().unwrap(), Duration::from_secs(90));
    assert!(
        !status.success(),
        "an interrupted simulation exits non-zero"
    );
    let pids: Vec<u32> = agents.iter().map(|a| a.1).collect();
    assert_eq!(all_gone(&pids, Duration::from_secs(5)), Vec::<u32>::new());
    let report = record.with_file_name("report.json");
    let text = std::fs::read_to_string(&report)
        .unwrap_or_else(|e| panic!("{}: no report: {e}", report.display()));
    let report: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(report["ok"], false, "{report}");
    assert_eq!(report["stopped"], "interrupted", "{report}");
    let exec: agcvg_shared::Plan =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, agcvg_station::record::PARTIAL);
}

/// A second signal while `sim` stops (its agents frozen, so the stop takes its 3 s): it exits at
/// once with status 130, as docs/runtime.md lists it, without the report.
#[test]
fn a_second_signal_while_sim_stops_exits_130() {
    let UnderWay {
        mut guard,
        _log,
        agents,
        record,
    } = under_way("sim-twice", &["--insecure"]);
    let sim_pid = guard.0.as_ref().unwrap().id();
    for (_, pid) in &agents {
        common::signal(*pid, "-STOP");
    }
    common::signal(sim_pid, "-INT");
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        guard.0.as_mut().unwrap().try_wait().unwrap().is_none(),
        "sim still stopping its frozen agents"
    );
    common::signal(sim_pid, "-INT");
    let status = wait_with_limit(guard.0.as_mut().unwrap(), Duration::from_secs(10));
    // The frozen agents are this test's to end.
    for (_, pid) in &agents {
        let _ = std::process::Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status();
    }
    assert_eq!(status.code(), Some(130), "{status}");
    assert!(
        !record.with_file_name("report.json").exists(),
        "no report after the second signal"
    );
}

/// `sim --http --http-stay`: the report comes out when the simulation ends, the page stays up
/// with the mission's verdict until SIGTERM, and `sim` then exits with the simulation's status.
#[test]
fn the_page_stays_up_after_the_simulation_until_the_user_quits() {
    let mut reaper = common::Reaper(vec![planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--http", "127.0.0.1:0", "--http-stay", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()]);
    let child = &mut reaper.0[0];
    let rx = lines(child.stderr.take().unwrap());
    let url = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(120))
            .expect("sim says its page stays up");
        if let Some(rest) = line.split("stays up at ").nth(1) {
            break rest.split(' ').next().unwrap().to_string();
        }
    };
    let addr = url
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    // The simulation is over, the page is not: the mission's end is there, with its verdict.
    std::thread::sleep(Duration::from_millis(300));
    assert!(child.try_wait().unwrap().is_none(), "sim exited");
    let missions = common::http_get_json(&addr, "/api/missions");
    assert_eq!(missions[0]["end"]["valid"], true, "{missions}");
    let vehicles = common::http_get_json(&addr, "/api/vehicles");
    assert!(vehicles
        .as_array()
        .unwrap()
        .iter()
        .all(|v| v["state"]["phase"] == "Done"));
    common::signal(child.id(), "-TERM");
    let st = wait_with_limit(child, Duration::from_secs(30));
    assert_eq!(st.code(), Some(0));
    let mut out = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["ok"], true);
    assert_eq!(report["web"], url.as_str());
    let rest: Vec<String> = rx.try_iter().collect();
    assert!(
        !rest.iter().any(|l| l.contains("interrupted")),
        "a signal after the end is not an interruption: {rest:?}"
    );
}
