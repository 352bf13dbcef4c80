//! The chaos campaign as CI runs it: one seeded run of each kind of fault (an agent or the
//! service SIGKILLed and started again, the service gone for good, a link cut, a link
//! black-holed, the UGV stalled, the UAV cut off from everyone, either agent frozen, both agents
//! killed together, the service frozen, the service's store damaged), each a
//! real mission with `serve` and both agents as processes and a TCP proxy on every link. Every
//! run must end by itself, every process exit 0, every record validate, and the UAV's battery
//! never go below zero. The same on simulated MAVLink autopilots, with their own faults.

mod common;

use agcvg_station::chaos::FaultKind;
use std::process::Command;

#[test]
fn one_seeded_run_of_each_fault_ends_with_a_valid_record() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chaos");
    let _ = std::fs::remove_dir_all(&dir);
    // disk-full needs a tmpfs of serve's own (root): where it cannot be, the campaign leaves
    // it out and says so.
    let disk = agcvg_station::chaos::default_kinds(false).contains(&FaultKind::DiskFull);
    let runs = if disk { 14 } else { 13 };
    if !disk {
        eprintln!(
            "disk-full not run: this machine cannot give serve a tmpfs of its own (not root)"
        );
    }
    let runs_arg = runs.to_string();
    let (out, report, stderr) = campaign(
        "field-trial-small",
        &["--runs", &runs_arg, "--seed", "11", "--jobs", "2"],
        &dir,
    );
    let drawn = runs;
    let runs = report["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), drawn, "{stderr}");
    let kinds: Vec<&str> = runs
        .iter()
        .map(|r| r["fault"]["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        [
            "uav-killed",
            "ugv-killed",
            "service-killed",
            "service-lost",
            "link-cut",
            "black-hole",
            "ugv-stall",
            "uav-isolated",
            "uav-frozen",
            "ugv-frozen",
            "both-killed",
            "service-frozen",
            "store-damaged",
            "disk-full"
        ][..drawn]
    );
    for r in runs {
        let what = format!(
            "run {} ({}): {}",
            r["run"], r["fault"]["kind"], r["problems"]
        );
        assert_eq!(r["hung"], false, "{what}");
        assert_eq!(r["valid"], true, "{what}");
        assert!(r["battery_margin"].as_f64().unwrap() >= -1e-6, "{what}");
        assert_eq!(r["passed"], true, "{what}");
    }
    assert_eq!(
        runs.iter()
            .filter(|r| r["record_from"] == "journals")
            .count(),
        1,
        "the service-lost run's record comes from the journals"
    );
    assert!(out.status.success(), "{stderr}");
    // The same seed draws the same faults.
    let (_, replay, _) = campaign(
        "field-trial-small",
        &["--runs", "13", "--seed", "11", "--run", "6"],
        &dir.join("again"),
    );
    assert_eq!(replay["runs"][0]["fault"], runs[6]["fault"]);
}

/// The pids of the processes whose command line names `dir` (the campaign's runs: `serve` and
/// the agents all get paths under it).
fn processes_under(dir: &std::path::Path) -> Vec<u32> {
    let needle = dir.to_string_lossy().into_owned();
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        if String::from_utf8_lossy(&cmd).contains(&needle) && alive(pid) {
            pids.push(pid);
        }
    }
    pids
}

/// Whether `pid` runs (a zombie does not).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().next())
            != Some("Z")
    })
}

/// SIGTERM of the campaign mid-run: it stops its runs (their `serve` and agents do not outlive
/// it), says so, and exits non-zero.
#[test]
fn a_terminated_campaign_leaves_no_process_behind() {
    use std::time::{Duration, Instant};
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chaos-term");
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("chaos")
        .arg(common::scenario("field-trial-small"))
        .args(["--runs", "2", "--seed", "3", "--jobs", "2"])
        .arg("--agent")
        .arg(common::agent_bin())
        .arg("--dir")
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Both runs under way: a service and two agents each.
    let end = Instant::now() + Duration::from_secs(60);
    let running = loop {
        let mut pids = processes_under(&dir);
        pids.retain(|p| *p != child.id());
        if pids.len() >= 6 {
            break pids;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("the runs did not start: {pids:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    common::signal(child.id(), "-TERM");
    let end = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("the campaign did not stop on SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(!status.success(), "a stopped campaign exits non-zero");
    assert!(stderr.contains("stopped by a signal"), "{stderr}");
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        let left: Vec<u32> = running.iter().copied().filter(|p| alive(*p)).collect();
        if left.is_empty() {
            break;
        }
        assert!(
            Instant::now() < end,
            "processes outlived the campaign: {left:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The team link black-holed (connections up, nothing through) for 5 s of wall time, 1335 s of
/// mission time at scaled:267, across the UAV's arrival at a rendezvous and its landing: the
/// UGV learns both from the ground station's copy of the UAV's state, which by then says only
/// that the UAV is docked in its next segment (the state of its arrival is gone from it), and
/// the UAV learns the UGV's arrival there too. Before, the UGV waited for the arrival's own
/// state until the link came back and the UAV hovered 321 s on a 250 s battery.
#[test]
fn a_team_link_black_holed_across_a_rendezvous_is_bridged_by_the_ground_station() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chaos-black-hole");
    let _ = std::fs::remove_dir_all(&dir);
    let (_, report, stderr) = campaign(
        "lake-and-shore",
        &["--runs", "26", "--seed", "4242", "--run", "5"],
        &dir,
    );
    let r = &report["runs"][0];
    assert_eq!(r["fault"]["kind"], "black-hole", "{stderr}");
    assert_eq!(r["fault"]["link"], "team", "{r}");
    let what = format!("{}", r["problems"]);
    assert_eq!(r["valid"], true, "{what}");
    assert!(r["battery_margin"].as_f64().unwrap() >= -1e-6, "{what}");
    assert_eq!(r["passed"], true, "{what}");
}

/// A UAV whose agent was killed mid-sortie comes back short of battery: its failsafe flies
/// straight to the UGV and the ground station plans the rest again from a later start, so the
/// UAV lands earlier than the new plan says. Its delay was then negative: it took off early,
/// the UGV took that delay at the take-off and ran ahead of its plan, and the UAV refused the
/// UGV's arrival 12 s before the planned one until it gave up (chaos seed 314159, run 28). A
/// delay is never negative now: the UAV waits on board until its planned take-off.
#[test]
fn a_uav_that_lands_early_after_its_failsafe_waits_for_its_planned_take_off() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chaos-early-landing");
    let _ = std::fs::remove_dir_all(&dir);
    let (_, report, stderr) = campaign(
        "field-trial-small",
        &[
            "--runs",
            "100",
            "--seed",
            "314159",
            "--run",
            "28",
            "--fault",
            "uav-killed",
        ],
        &dir,
    );
    let r = &report["runs"][0];
    assert_eq!(r["fault"]["kind"], "uav-killed", "{stderr}");
    assert_eq!(r["fault"]["at"], 459.9, "{r}");
    let what = format!("{}", r["problems"]);
    assert_eq!(r["completed"], true, "{what}");
    assert_eq!(r["valid"], true, "{what}");
    assert_eq!(r["passed"], true, "{what}");
}

/// The campaign on simulated ArduPilot autopilots (`--vehicles mavlink`): one seeded run of each
/// of the autopilot's own faults (its link silent, a pilot's take-over, a pack that drains
/// faster than the model, a gust), each with `serve`, both agents and both vehicle simulators
/// as processes. Every run must end by itself with every process exiting 0, its record (the
/// autopilots' telemetry, within their tolerance) valid and the battery never below zero.
#[test]
fn one_seeded_run_of_each_autopilot_fault_ends_with_a_valid_record() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chaos-mavlink");
    let _ = std::fs::remove_dir_all(&dir);
    let (out, report, stderr) = campaign(
        "field-trial-small",
        &[
            "--runs",
            "4",
            "--seed",
            "20261224",
            "--jobs",
            "2",
            "--vehicles",
            "mavlink",
            "--firmware",
            "ardupilot",
            "--fault",
            "autopilot-silent",
            "--fault",
            "pilot",
            "--fault",
            "weak-pack",
            "--fault",
            "gust",
        ],
        &dir,
    );
    let runs = report["runs"].as_array().expect("runs");
    let kinds: Vec<&str> = runs
        .iter()
        .map(|r| r["fault"]["kind"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        ["autopilot-silent", "pilot", "weak-pack", "gust"],
        "{stderr}"
    );
    for r in runs {
        let what = format!("run {} ({}): {}", r["run"], r["fault"], r["problems"]);
        assert!(
            r["fault"]["autopilot"]
                .as_str()
                .is_some_and(|f| f.contains('@')),
            "the simulator's fault: {what}"
        );
        assert!(r["fault"]["scale"].as_f64().unwrap() <= 4.0, "{what}");
        assert_eq!(r["hung"], false, "{what}");
        assert_eq!(r["valid"], true, "{what}");
        assert!(r["battery_margin"].as_f64().unwrap() >= -1e-6, "{what}");
        assert_eq!(r["passed"], true, "{what}");
    }
    assert!(out.status.success(), "{stderr}");
    // An autopilot's fault without autopilots is refused by name.
    let o = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("chaos")
        .arg(common::scenario("field-trial-small"))
        .args(["--runs", "1", "--fault", "pilot"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("pilot") && err.contains("--vehicles mavlink"),
        "{err}"
    );
}

/// `agcvg-planner chaos SCENARIO ARGS... --json` with the agent next to the test and its runs
/// under `dir`: its output, its JSON report and its standard error.
fn campaign(
    scenario: &str,
    args: &[&str],
    dir: &std::path::Path,
) -> (std::process::Output, serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("chaos")
        .arg(common::scenario(scenario))
        .args(args)
        .arg("--json")
        .arg("--agent")
        .arg(common::agent_bin())
        .arg("--dir")
        .arg(dir)
        .output()
        .expect("agcvg-planner chaos");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let report: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON report ({e}): {stderr}"));
    (out, report, stderr)
}
