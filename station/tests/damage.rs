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

/// The store cut to half its size while `serve` is down mid-mission (killed 4 s into a
/// `scaled:10` mission, started again on the same `--state`): the store is set aside, the
/// mission planned again, and the agents, which flew on meanwhile, finish the mission they
/// were flying; the record, rebuilt from their journals, is valid.
#[test]
fn a_store_damaged_mid_mission_is_rebuilt_from_the_journals() {
    const FLEET: &str = "damagemid";
    common::forget_journals(FLEET, &["uav1", "ugv1"]);
    let d = common::dir(FLEET);
    let state = d.join("state");
    let state_arg = state.to_str().unwrap().to_string();
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    // One port for both runs of the service: the agents connect to it again.
    let port = common::free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let (s, locator, tail) = serve_with_log(&sc, FLEET, &listen, &record, &["--state", &state_arg]);
    let mut reaper = Reaper(vec![s]);
    for v in ["ugv1", "uav1"] {
        let c = common::agent_cmd(&locator, FLEET, v, "scaled:10")
            .stdout(std::process::Stdio::null())
            .stderr(std::fs::File::create(d.join(format!("{v}.log"))).unwrap())
            .spawn()
            .unwrap();
        reaper.0.push(c);
    }
    common::kill_mid_mission(&mut reaper.0[0]);
    let _ = tail.join();
    let file = state.join("agcvg.redb");
    let bytes = std::fs::read(&file).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
    let (s, _, tail) = serve_with_log(&sc, FLEET, &listen, &record, &["--state", &state_arg]);
    reaper.0[0] = s;
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let out = tail.join().unwrap();
    std::fs::write(d.join("serve.log"), &out).unwrap();
    assert!(st.success(), "{out}");
    assert!(
        out.contains("durable store damaged: set aside, a new one begun"),
        "{out}"
    );
    common::agents_complete(&mut reaper.0[1..], &["ugv1", "uav1"], &d);
    let exec: agcvg_shared::Plan =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed", "{out}");
    let world = agcvg_planner::World::load(&sc).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(r.is_valid(), "{:?}\n{out}", r.violations);
}
