//! The fleet runtime end to end, in one process with real zenoh sessions on loopback: every
//! shipped scenario flown in virtual time matches its plan; late and restarted agents; malformed
//! samples on every key.

use agcvg_agent::ClockSpec;
use agcvg_planner::{validate, Method, ValidateOptions, World};
use agcvg_shared::keys;
use agcvg_shared::{decode, Message, Phase, RendezvousQuery, Segment, VehicleState};
use agcvg_tests::{client, run_scenario, within, Agent, Service};
use std::path::PathBuf;

fn scenarios() -> Vec<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path().join("scenario.toml");
            p.is_file().then_some(p)
        })
        .collect();
    v.sort();
    v
}

fn check_matches_plan(path: &PathBuf, plan: &agcvg_shared::Plan, exec: &agcvg_shared::Plan) {
    let world = World::load(path).unwrap();
    let (a, b) = (plan.metrics.makespan, exec.metrics.makespan);
    assert!(
        (a - b).abs() <= 1e-6 * a.max(1.0),
        "{}: planned {a}, executed {b}",
        world.file.name
    );
    assert_eq!(plan.rendezvous.len(), exec.rendezvous.len());
    let r = validate(exec, &world, ValidateOptions::default());
    assert!(r.is_valid(), "{}: {:?}", world.file.name, r.violations);
}

/// Virtual time gives the plan's times: each shipped scenario, executed by a service and two
/// agents over zenoh, has the planned makespan and passes the validator.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_shipped_scenario_flown_in_virtual_time_matches_its_plan() {
    for (k, path) in scenarios().iter().enumerate() {
        let run = run_scenario(path, Method::Agcvg, &format!("fleet{k}"))
            .await
            .unwrap();
        check_matches_plan(path, &run.plan, &run.execution);
        assert!(run.reports.iter().all(|r| r.resumed_at == 0));
    }
}

type StateSub =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Starts listening to `vehicle`'s state (before the agent starts, so nothing is missed).
async fn watch(session: &zenoh::Session, fleet: &str, vehicle: &str) -> StateSub {
    session
        .declare_subscriber(keys::state(fleet, vehicle))
        .await
        .unwrap()
}

fn at_rendezvous(s: &zenoh::sample::Sample) -> Option<u32> {
    let st: VehicleState = decode(&s.encoding().to_string(), &s.payload().to_bytes()).ok()?;
    match st.phase {
        Phase::AtRendezvous { index, .. } => Some(index),
        _ => None,
    }
}

/// Waits until `vehicle` reports it is at a rendezvous: from its state stream, or, should a
/// sample have raced the subscription, from the service's stored state.
async fn until_at_rendezvous(
    session: &zenoh::Session,
    sub: &StateSub,
    fleet: &str,
    vehicle: &str,
) -> u32 {
    within("state", async {
        loop {
            match tokio::time::timeout(std::time::Duration::from_secs(1), sub.recv_async()).await {
                Ok(Ok(s)) => {
                    if let Some(i) = at_rendezvous(&s) {
                        return i;
                    }
                }
                Ok(Err(e)) => panic!("subscriber closed: {e}"),
                Err(_) => {
                    let r = session.get(keys::state(fleet, vehicle)).await.unwrap();
                    while let Ok(reply) = r.recv_async().await {
                        if let Some(i) = reply.result().ok().and_then(at_rendezvous) {
                            return i;
                        }
                    }
                }
            }
        }
    })
    .await
    .unwrap()
}

/// A UAV agent started after the UGV is already waiting at the first rendezvous still gets its
/// mission (published before it started) and the mission completes as planned.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn agent_started_late_gets_its_mission() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/field-trial-large/scenario.toml");
    let service = Service::start(&path, Method::Agcvg, "late").await.unwrap();
    let watcher = client(&service.locator).await.unwrap();
    let sub = watch(&watcher, "late", "ugv1").await;
    let ugv = Agent::start(&service.locator, "late", "ugv1", ClockSpec::Virtual)
        .await
        .unwrap();
    assert_eq!(until_at_rendezvous(&watcher, &sub, "late", "ugv1").await, 0);
    let uav = Agent::start(&service.locator, "late", "uav1", ClockSpec::Virtual)
        .await
        .unwrap();
    uav.finish().await.unwrap();
    ugv.finish().await.unwrap();
    let plan = service.plan.clone();
    let exec = service.finish().await.unwrap();
    check_matches_plan(&path, &plan, &exec);
}

/// An agent killed while it waits at a rendezvous, started again, resumes from its stored
/// progress (not from the start) and the mission completes as planned.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn agent_resumes_after_restart() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/overlapping-fields/scenario.toml");
    let service = Service::start(&path, Method::Agcvg, "restart")
        .await
        .unwrap();
    let watcher = client(&service.locator).await.unwrap();
    let sub = watch(&watcher, "restart", "uav1").await;
    let uav = Agent::start(&service.locator, "restart", "uav1", ClockSpec::Virtual)
        .await
        .unwrap();
    assert_eq!(
        until_at_rendezvous(&watcher, &sub, "restart", "uav1").await,
        0
    );
    uav.kill().await;
    let ugv = Agent::start(&service.locator, "restart", "ugv1", ClockSpec::Virtual)
        .await
        .unwrap();
    let uav = Agent::start(&service.locator, "restart", "uav1", ClockSpec::Virtual)
        .await
        .unwrap();
    let report = uav.finish().await.unwrap();
    assert!(
        report.resumed,
        "the restarted agent read its stored progress"
    );
    ugv.finish().await.unwrap();
    let plan = service.plan.clone();
    let exec = service.finish().await.unwrap();
    check_matches_plan(&path, &plan, &exec);
}

/// Garbage on every key (wrong encodings, undecodable bytes, messages with an empty track or
/// times of 1e300, bad queries) is logged and
/// dropped: sent while the UGV agent waits at the first rendezvous, on the keys it listens to
/// and answers, and on the service's; the mission still completes as planned.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_samples_on_every_key_are_survived() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/campus/scenario.toml");
    let fleet = "noisy";
    let service = Service::start(&path, Method::Agcvg, fleet).await.unwrap();
    let mission = service.plan.scenario.clone();
    let noise = client(&service.locator).await.unwrap();
    let garbage: Vec<u8> = vec![0xde, 0xad, 0xbe, 0xef, 0xff, 0x00, 0x13];
    let put = |key: String, enc: String, bytes: Vec<u8>| {
        let noise = noise.clone();
        async move { noise.put(key, bytes).encoding(enc).await.unwrap() }
    };
    let sub = watch(&noise, fleet, "ugv1").await;
    let ugv = Agent::start(&service.locator, fleet, "ugv1", ClockSpec::Virtual)
        .await
        .unwrap();
    assert_eq!(until_at_rendezvous(&noise, &sub, fleet, "ugv1").await, 0);
    // The UGV is waiting for the UAV: everything it listens to gets garbage.
    put(
        keys::segment(fleet, &mission, "ugv1", 1),
        Segment::encoding(),
        garbage.clone(),
    )
    .await;
    put(
        keys::segment(fleet, &mission, "ugv1", 2),
        "text/plain".into(),
        b"hello".to_vec(),
    )
    .await;
    put(
        keys::state(fleet, "uav1"),
        VehicleState::encoding(),
        garbage.clone(),
    )
    .await;
    put(
        keys::state(fleet, "uav1"),
        "application/x-agcvg-state;v9".into(),
        garbage.clone(),
    )
    .await;
    put(
        keys::plan(fleet, &mission),
        "application/json".into(),
        b"{not json".to_vec(),
    )
    .await;
    // Well-formed messages that no vehicle can act on: a segment with an empty track (it made
    // the UAV index out of bounds), the UAV "at the rendezvous since t = 1e300".
    let empty = Segment {
        mission: mission.clone(),
        vehicle: "ugv1".into(),
        kind: agcvg_shared::VehicleKind::Ugv,
        seq: 1,
        total: 99,
        epoch: 0,
        revision: 0,
        peer: "uav1".into(),
        track: vec![],
        rendezvous: None,
        landing: 1.0,
        battery: 1.0,
        recharge: 0.0,
        sortie_start: None,
        uav_speed: 1.0,
    };
    put(
        keys::segment(fleet, &mission, "ugv1", 1),
        Segment::encoding(),
        agcvg_shared::encode(&empty),
    )
    .await;
    let forged = VehicleState {
        mission: mission.clone(),
        vehicle: "uav1".into(),
        completed: 0,
        point: None,
        t: 1e300,
        x: 1e30,
        y: 0.0,
        mode: agcvg_shared::Mode::Hover,
        battery: 1.0,
        margin: None,
        phase: agcvg_shared::Phase::AtRendezvous {
            index: 0,
            arrival: 1e300,
        },
        delay: 0.0,
        executed: vec![],
        rendezvous: vec![],
        start_ms: None,
        commands: Vec::new(),
    };
    put(
        keys::state(fleet, "uav1"),
        VehicleState::encoding(),
        agcvg_shared::encode(&forged),
    )
    .await;
    for enc in [RendezvousQuery::encoding(), "text/plain".to_string()] {
        let r = noise
            .get(keys::rendezvous(fleet, "ugv1"))
            .payload(garbage.clone())
            .encoding(enc)
            .timeout(std::time::Duration::from_millis(300))
            .await
            .unwrap();
        // A malformed query gets an error reply that says so; the queryable lives on.
        let mut refusals = 0;
        while let Ok(reply) = within("reply", r.recv_async()).await.unwrap() {
            let err = reply.result().expect_err("no answer to garbage");
            let text = String::from_utf8_lossy(&err.payload().to_bytes()).into_owned();
            assert!(text.contains("malformed rendezvous query"), "{text}");
            refusals += 1;
        }
        assert_eq!(refusals, 1, "one error reply");
    }
    // A query without a payload is refused too.
    let r = noise
        .get(keys::rendezvous(fleet, "ugv1"))
        .timeout(std::time::Duration::from_millis(300))
        .await
        .unwrap();
    let reply = within("reply", r.recv_async()).await.unwrap().unwrap();
    let err = reply.result().expect_err("no answer to an empty query");
    assert!(String::from_utf8_lossy(&err.payload().to_bytes()).contains("carries a"));
    // The UGV still answers a proper query.
    let ask = RendezvousQuery {
        mission: mission.clone(),
        from: "test".into(),
        ask: agcvg_shared::Ask::Rendezvous(0),
    };
    let r = noise
        .get(keys::rendezvous(fleet, "ugv1"))
        .payload(agcvg_shared::encode(&ask))
        .encoding(RendezvousQuery::encoding())
        .await
        .unwrap();
    let reply = within("reply", r.recv_async()).await.unwrap().unwrap();
    let s = reply.result().unwrap();
    let ans: agcvg_shared::RendezvousReply =
        decode(&s.encoding().to_string(), &s.payload().to_bytes()).unwrap();
    assert!(ans.arrived.is_some());
    let uav = Agent::start(&service.locator, fleet, "uav1", ClockSpec::Virtual)
        .await
        .unwrap();
    uav.finish().await.unwrap();
    ugv.finish().await.unwrap();
    let plan = service.plan.clone();
    let exec = service.finish().await.unwrap();
    check_matches_plan(&path, &plan, &exec);
}

/// A rogue answers the UGV's rendezvous queries beside the real UGV (plain loopback, no access
/// control): "arrived at t = 0" and "holding 5 km away". The UAV checks each answer against
/// the rendezvous it is about and refuses both (the UGV cannot arrive before its plan; a meeting
/// point must be on the UGV's planned track, within reach): it waits for the real UGV, and the
/// mission completes as planned. Without the checks the UAV landed before the UGV was there.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rogue_rendezvous_answer_is_refused() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/campus/scenario.toml");
    let fleet = "rogue";
    let service = Service::start(&path, Method::Agcvg, fleet).await.unwrap();
    let rogue = client(&service.locator).await.unwrap();
    let queryable = rogue
        .declare_queryable(keys::rendezvous(fleet, "ugv1"))
        .await
        .unwrap();
    let answered = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(0));
    let count = answered.clone();
    let lies = tokio::spawn(async move {
        while let Ok(q) = queryable.recv_async().await {
            let Some(p) = q.payload() else { continue };
            let Ok(ask) = decode::<RendezvousQuery>(
                &q.encoding().map(|e| e.to_string()).unwrap_or_default(),
                &p.to_bytes(),
            ) else {
                continue;
            };
            let early = agcvg_shared::RendezvousReply {
                vehicle: "ugv1".into(),
                ask: ask.ask,
                arrived: Some(0.0),
                eta: None,
                x: 0.0,
                y: 0.0,
                hold: None,
                landed: None,
                resumed: None,
                now: 0.0,
            };
            let far = agcvg_shared::RendezvousReply {
                arrived: None,
                hold: Some(agcvg_shared::Hold {
                    x: 5000.0,
                    y: 5000.0,
                    point: 1,
                    planned: 1.0,
                    since: 1.0,
                    leave: 1.0,
                    ready: Some(1.0),
                }),
                ..early.clone()
            };
            for r in [early, far] {
                let _ = q
                    .reply(q.key_expr().clone(), agcvg_shared::encode(&r))
                    .encoding(agcvg_shared::RendezvousReply::encoding())
                    .await;
            }
            count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    });
    let sub = watch(&rogue, fleet, "uav1").await;
    let uav = Agent::start(&service.locator, fleet, "uav1", ClockSpec::Virtual)
        .await
        .unwrap();
    // The UAV waits at its first rendezvous, asking: only the rogue answers.
    assert_eq!(until_at_rendezvous(&rogue, &sub, fleet, "uav1").await, 0);
    tokio::time::sleep(std::time::Duration::from_millis(600)).await;
    assert!(
        answered.load(std::sync::atomic::Ordering::Relaxed) >= 1,
        "the rogue was asked"
    );
    let ugv = Agent::start(&service.locator, fleet, "ugv1", ClockSpec::Virtual)
        .await
        .unwrap();
    uav.finish().await.unwrap();
    ugv.finish().await.unwrap();
    lies.abort();
    let plan = service.plan.clone();
    let exec = service.finish().await.unwrap();
    check_matches_plan(&path, &plan, &exec);
}
