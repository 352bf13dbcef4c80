//! A timed mission: on a clock 1000 times the wall clock, 1 ms of wall time is 1 s of mission
//! time, so the clocks' agreement measured here is only as good as the machine is quiet. A
//! test binary of its own: it runs alone, not beside the other `sim` tests (which once took
//! its error from 4% to 6.5% on this 2-core machine).

mod common;

use common::{planner, scenario};

/// With a wall clock, agents report every track point: coastline's legs have hundreds, which once
/// filled the peer-state queue of an agent and stalled its rendezvous queries. The mission must
/// complete, validate, and its clocks (re-synced at each rendezvous) keep to the plan.
#[test]
fn a_scaled_clock_mission_with_long_legs_completes_on_time() {
    let out = planner()
        .arg("sim")
        .arg(scenario("coastline"))
        .args(["--clock", "scaled:1000", "--progress", "off", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let t = &report["teams"][0];
    assert_eq!(t["valid"], true, "{}", t["violations"]);
    let err = t["clock_error"].as_f64().unwrap();
    // 1 ms of wall clock is 1 s of mission here: a gross check that the clocks do not drift
    // apart (the 1% bar is measured at K = 10 and 100, see README.md).
    assert!(
        err.abs() < 0.05,
        "clock makespan off by {:.2}%",
        err * 100.0
    );
}
