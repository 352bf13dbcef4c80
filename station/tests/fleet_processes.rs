//! A real deployment in miniature: `agcvg-planner serve` and one `agcvg-agent` process per
//! vehicle on loopback. An agent killed with SIGKILL while it waits at a rendezvous is started
//! again, resumes from its stored progress, and the recorded execution matches the plan.

use agcvg_shared::{decode, keys, Phase, Plan, VehicleState};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn agent_bin() -> PathBuf {
    // Both binaries are built into the same target folder.
    PathBuf::from(env!("CARGO_BIN_EXE_agcvg-planner")).with_file_name("agcvg-agent")
}

struct Reaper(Vec<Child>);
impl Drop for Reaper {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn agent(locator: &str, fleet: &str, vehicle: &str) -> Child {
    Command::new(agent_bin())
        .args([
            "--fleet",
            fleet,
            "--vehicle",
            vehicle,
            "--clock",
            "virtual",
            "--patience",
            "60",
            "--connect",
            locator,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("agcvg-agent")
}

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
    let mut serve = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("serve")
        .arg("--mission")
        .arg(&scenario)
        .args([
            "--fleet",
            fleet,
            "--listen",
            "tcp/127.0.0.1:0",
            "--exit-when-done",
            "--record",
        ])
        .arg(&record)
        .stderr(Stdio::piped())
        .spawn()
        .expect("agcvg-planner serve");
    let stderr = serve.stderr.take().unwrap();
    let mut reaper = Reaper(vec![serve]);
    // The service says where it listens.
    let mut lines = BufReader::new(stderr).lines();
    let locator = loop {
        let line = lines.next().expect("service output").unwrap();
        if let Some(rest) = line.strip_prefix("planner service listening on ") {
            break rest
                .split(", ")
                .find(|l| l.starts_with("tcp/127.0.0.1:"))
                .expect("a loopback locator")
                .to_string();
        }
    };
    std::thread::spawn(move || for _ in lines {});

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let watcher = rt.block_on(async {
        let mut c = zenoh::Config::default();
        c.insert_json5("mode", "\"client\"").unwrap();
        c.insert_json5("connect/endpoints", &format!("[\"{locator}\"]"))
            .unwrap();
        c.insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        zenoh::open(c).await.unwrap()
    });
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
