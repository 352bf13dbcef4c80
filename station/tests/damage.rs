//! A durable store damaged on disk (cut to half its size): `serve --state` sets it aside,
//! begins a new one and runs the mission, where it exited 1 and left the agents without their
//! router. Real processes, real zenoh sessions on loopback.

mod common;

use common::{agent, scenario, serve_with_log, wait_within, Reaper};
use std::path::PathBuf;
use std::time::Duration;

#[test]
fn serve_sets_a_damaged_store_aside_and_runs_the_mission() {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("damaged-store");
    let _ = std::fs::remove_dir_all(&d);
    let state = d.join("state");
    std::fs::create_dir_all(&state).unwrap();
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    let state_arg = state.to_str().unwrap().to_string();
    let run = |fleet: &str| {
        let (s, locator, tail) = serve_with_log(
            &sc,
            fleet,
            "tcp/127.0.0.1:0",
            &record,
            &["--state", &state_arg],
        );
        let mut reaper = Reaper(vec![s]);
        reaper.0.push(agent(&locator, fleet, "uav1"));
        reaper.0.push(agent(&locator, fleet, "ugv1"));
        let st = wait_within(&mut reaper.0[0], Duration::from_secs(60), "serve");
        (st, tail.join().unwrap())
    };
    // A first mission leaves a store behind; then it is cut to half its size.
    let (st, out) = run("damage1");
    assert!(st.success(), "{out}");
    let file = state.join("agcvg.redb");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
    let (st, out) = run("damage2");
    assert!(st.success(), "{out}");
    assert!(
        out.contains("durable store damaged: set aside, a new one begun"),
        "{out}"
    );
    assert!(out.contains("execution valid"), "{out}");
    let aside: Vec<PathBuf> = std::fs::read_dir(&state)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains("agcvg.redb.damaged-"))
        .collect();
    assert_eq!(aside.len(), 1, "{aside:?}");
    assert_eq!(std::fs::read(&aside[0]).unwrap(), &bytes[..bytes.len() / 2]);
    let _ = std::fs::remove_dir_all(&d);
}
