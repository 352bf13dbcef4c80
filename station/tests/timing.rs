//! A timed mission: on a clock 1000 times the wall clock, 1 ms of wall time is 1 s of mission
//! time and coastline's track points are under a millisecond apart. A test binary of its own,
//! so it runs alone (beside the other `sim` tests the machine is busier).

mod common;

use common::{json_report, planner, scenario};

/// With a wall clock, agents report every track point: coastline's legs have hundreds, which once
/// filled the peer-state queue of an agent and stalled its rendezvous queries. The mission must
/// complete, validate, and its clocks (re-synced at each rendezvous) keep to the plan.
#[test]
fn a_scaled_clock_mission_with_long_legs_completes_on_time() {
    let (report, _) = json_report(planner().arg("sim").arg(scenario("coastline")).args([
        "--clock",
        "scaled:1000",
        "--progress",
        "off",
        "--json",
    ]));
    let t = &report["teams"][0];
    assert_eq!(t["valid"], true, "{}", t["violations"]);
    let err = t["clock_error"].as_f64().unwrap();
    // 1 ms of wall clock is 1 s of mission here. Measured: 0.03-0.06% (also with two busy
    // loops beside it). When an agent waited for tokio's timer at every track point (1 ms at
    // least, deadline passed or not), it fell behind by up to 60% of each leg and the error
    // left at the end was 4-5%.
    assert!(
        err.abs() < 0.01,
        "clock makespan off by {:.2}%",
        err * 100.0
    );
}
