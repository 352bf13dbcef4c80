//! The chaos campaign as CI runs it: one seeded run of each kind of fault (an agent or the
//! service SIGKILLed and started again, the service gone for good, a link cut, a link
//! black-holed, the UGV stalled, the UAV cut off from everyone), each a real mission with `serve` and both agents as processes
//! and a TCP proxy on every link. Every run must end by itself, every process exit 0, every
//! record validate, and the UAV's battery never go below zero.

mod common;

use std::process::Command;

#[test]
fn one_seeded_run_of_each_fault_ends_with_a_valid_record() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("chaos");
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("chaos")
        .arg(common::scenario("field-trial-small"))
        .args(["--runs", "8", "--seed", "11", "--jobs", "2", "--json"])
        .arg("--agent")
        .arg(common::agent_bin())
        .arg("--dir")
        .arg(&dir)
        .output()
        .expect("agcvg-planner chaos");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON report ({e}): {stderr}"));
    let runs = report["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 8, "{stderr}");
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
            "uav-isolated"
        ]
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
    let again = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("chaos")
        .arg(common::scenario("field-trial-small"))
        .args(["--runs", "8", "--seed", "11", "--run", "6", "--json"])
        .arg("--agent")
        .arg(common::agent_bin())
        .arg("--dir")
        .arg(dir.join("again"))
        .output()
        .unwrap();
    let replay: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(replay["runs"][0]["fault"], runs[6]["fault"]);
}
