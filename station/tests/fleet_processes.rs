//! A real deployment in miniature: `agcvg-planner serve` and one `agcvg-agent` process per
//! vehicle on loopback. An agent killed with SIGKILL while it waits at a rendezvous is started
//! again, resumes from its stored progress, and the recorded execution matches the plan.

mod common;

use agcvg_shared::{decode, keys, Phase, Plan, VehicleState};
use common::{agent, serve, Reaper};
use std::path::PathBuf;
use std::time::Duration;

/// SIGKILL, restart, resume: the mission completes as planned.
#[test]
fn agent_killed_with_sigkill_resumes_after_restart() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fleet");
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("executed.json");
    let _ = std::fs::remove_file(&record);
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/field-trial-large/scenario.toml");
    let fleet = "sigkill";
    let (serve, locator) = serve(&scenario, fleet, "tcp/127.0.0.1:0", &record, &[]);
    let mut reaper = Reaper(vec![serve]);

    let rt = common::runtime();
    let watcher = rt.block_on(common::client(&locator));
    let sub = rt.block_on(async {
        watcher
            .declare_subscriber(keys::state(fleet, "uav1"))
            .await
            .unwrap()
    });
    let uav = agent(&locator, fleet, "uav1");
    reaper.0.push(uav);
    // Wait until the UAV waits at the first rendezvous (its peer is not started yet): from its
    // state stream, or from the service's stored state should a sample race the subscription.
    let at_rv = |s: &zenoh::sample::Sample| {
        decode::<VehicleState>(&s.encoding().to_string(), &s.payload().to_bytes())
            .is_ok_and(|st| matches!(st.phase, Phase::AtRendezvous { index: 0, .. }))
    };
    rt.block_on(async {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
        loop {
            assert!(
                tokio::time::Instant::now() < deadline,
                "the UAV never reached rendezvous 0"
            );
            match tokio::time::timeout(Duration::from_secs(1), sub.recv_async()).await {
                Ok(Ok(s)) if at_rv(&s) => break,
                Ok(_) => {}
                Err(_) => {
                    let r = watcher.get(keys::state(fleet, "uav1")).await.unwrap();
                    let mut found = false;
                    while let Ok(reply) = r.recv_async().await {
                        found |= reply.result().is_ok_and(at_rv);
                    }
                    if found {
                        break;
                    }
                }
            }
        }
    });
    // SIGKILL.
    let mut killed = reaper.0.pop().unwrap();
    killed.kill().unwrap();
    let status = killed.wait().unwrap();
    assert!(!status.success());
    let ugv = agent(&locator, fleet, "ugv1");
    let uav = agent(&locator, fleet, "uav1");
    reaper.0.push(ugv);
    reaper.0.push(uav);
    for i in [1, 2] {
        let st = reaper.0[i].wait().unwrap();
        assert!(st.success(), "agent {i}: {st}");
    }
    let st = reaper.0[0].wait().unwrap();
    assert!(st.success(), "serve: {st}");
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let world = agcvg_planner::World::load(&scenario).unwrap();
    let plan = agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap();
    assert!((exec.metrics.makespan - plan.metrics.makespan).abs() <= 1e-6 * plan.metrics.makespan);
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(r.is_valid(), "{:?}", r.violations);
    rt.block_on(async { watcher.close().await.unwrap() });
}
