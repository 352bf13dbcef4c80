//! `agcvg-planner sim` at the size the issue names: 300 teams, 601 processes on this 2-core
//! machine. A test binary of its own, so that it runs alone (cargo runs test binaries one after
//! the other; the tests of one binary at once), and its load does not slow the timed missions
//! of `sim.rs`.

mod common;

use common::{json_report, planner, scenario};

/// 300 teams, 601 processes on this machine (the fault: at 250 to 300 teams an agent's
/// first connect ended in "early eof" and, not retrying, stopped the whole simulation). Every
/// agent must connect (retrying as long as it takes) and every team's execution validate.
///
/// Under that load the router (the planner service) answers in seconds at times: with zenoh's
/// defaults a starved client lost its transport (10 s lease) or its handshake (10 s, at most
/// 100 pending), or its interests went unanswered for 10 s (its discovery then stays
/// incomplete: its states and queries went nowhere, and its UGV gave up at rendezvous 0).
/// `sim` now gives its router and agents timings for that load: this failed about one run in
/// two before, and passes (about 55 s here).
#[test]
fn three_hundred_teams_connect_and_every_execution_validates() {
    let teams = 300;
    let (report, _) = json_report(
        planner()
            .arg("sim")
            .args(std::iter::repeat_n(scenario("field-trial-small"), teams))
            .args(["--progress", "off", "--json"]),
    );
    assert_eq!(report["ok"], true);
    assert_eq!(report["processes"], 2 * teams + 1);
    let rows = report["teams"].as_array().unwrap();
    assert_eq!(rows.len(), teams);
    for t in rows {
        assert_eq!(t["valid"], true, "{}: {}", t["team"], t["violations"]);
        assert_eq!(t["executed_rendezvous"], t["planned_rendezvous"]);
    }
}
