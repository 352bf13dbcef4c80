//! A UGV that falls behind: the planned rendezvous would leave the UAV without battery, so the
//! UGV holds at a new meeting point, the UAV (asking at the planned point) flies there, lands,
//! and rides on board to the planned point. Real zenoh sessions on loopback; the UGV's simulated
//! vehicle is held up (stalled) during a sortie. Plans keep a battery reserve for this.

use agcvg_agent::{ClockSpec, SimulatedVehicle};
use agcvg_planner::{validate, Method, ValidateOptions, World};
use agcvg_shared::{Plan, Point, VehicleKind};
use agcvg_tests::{Agent, Service};
use std::path::PathBuf;

fn world(reserve: f64) -> World {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/field-trial-large/scenario.toml");
    let mut w = World::load(path).unwrap();
    w.file.uav.reserve = Some(reserve);
    w
}

/// Mission time late in the UGV's drive to rendezvous `k` (the last tenth of the drive from the
/// previous rendezvous), where the runtime's hold at a new meeting point is within the reserve's
/// reach (a hold-up early in a long drive is beyond it: see ARCHITECTURE.md, agent).
fn stall_time(plan: &Plan, k: usize) -> f64 {
    let r = plan.rendezvous[k];
    let left = if k == 0 {
        0.0
    } else {
        plan.rendezvous[k - 1].departure
    };
    r.ugv_arrival - 0.1 * (r.ugv_arrival - left)
}

/// The rendezvous with the longest UGV drive before it, among those `keep` accepts: where a
/// hold-up late in the drive leaves the UAV waiting beyond its reserve.
fn longest_drive(plan: &Plan, keep: impl Fn(&agcvg_shared::Rendezvous) -> bool) -> usize {
    (1..plan.rendezvous.len())
        .filter(|&k| keep(&plan.rendezvous[k]))
        .max_by(|&a, &b| {
            let d = |k: usize| plan.rendezvous[k].ugv_arrival - plan.rendezvous[k - 1].departure;
            d(a).total_cmp(&d(b)).then(b.cmp(&a))
        })
        .expect("a rendezvous after the first")
}

/// The plan the tests fly (planned exactly as the service plans it).
fn planned(reserve: f64) -> Plan {
    agcvg_planner::plan(&world(reserve), Method::Agcvg).unwrap()
}

async fn fly(reserve: f64, k: usize, stall: f64, clock: ClockSpec, fleet: &str) -> (Plan, Plan) {
    let w = world(reserve);
    let service = Service::start_world(w, Method::Agcvg, fleet).await.unwrap();
    let plan = service.plan.clone();
    let at = stall_time(&plan, k);
    let mut agents = Vec::new();
    for v in &plan.vehicles {
        let mut backend = SimulatedVehicle::at(Point::default());
        if v.kind == VehicleKind::Ugv {
            backend = backend.with_stall(at, stall);
        }
        agents.push(
            Agent::start_with(&service.locator, fleet, &v.id, clock, backend)
                .await
                .unwrap(),
        );
    }
    for a in agents {
        a.finish().await.unwrap();
    }
    let exec = service.finish().await.unwrap();
    (plan, exec)
}

fn check_valid(exec: &Plan, reserve: f64) {
    let r = validate(exec, &world(reserve), ValidateOptions::default());
    assert!(r.is_valid(), "{:?}", r.violations);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_ugv_late_beyond_the_battery_gets_the_uav_at_a_new_meeting_point() {
    let (reserve, stall) = (6.0, 30.0);
    let k = longest_drive(&planned(reserve), |_| true);
    let (plan, exec) = fly(reserve, k, stall, ClockSpec::Virtual, "divert").await;
    // The plan keeps the reserve.
    assert!(plan.metrics.max_airborne <= 60.0 - reserve + 1e-6);
    // The execution is valid: the UAV's battery never ran out, it landed on a still UGV, and
    // while on board it was where the UGV was.
    check_valid(&exec, reserve);
    assert!(exec.metrics.max_airborne <= 60.0 + 1e-6);
    assert_eq!(exec.rendezvous.len(), plan.rendezvous.len());
    let (p, e) = (plan.rendezvous[k], exec.rendezvous[k]);
    let moved = Point::new(p.x, p.y).dist(Point::new(e.x, e.y));
    assert!(moved > 0.1, "rendezvous {k} was not moved (at {moved} m)");
    for j in (0..plan.rendezvous.len()).filter(|&j| j != k) {
        let (p, e) = (plan.rendezvous[j], exec.rendezvous[j]);
        assert!(Point::new(p.x, p.y).dist(Point::new(e.x, e.y)) < 1e-6);
    }
    // Without the hold the UAV would have waited the whole stall at the planned point.
    assert!(exec.metrics.makespan > plan.metrics.makespan);
    assert!(exec.metrics.makespan <= plan.metrics.makespan + stall + 1e-6);

    // Faults in virtual time are deterministic too.
    let (_, again) = fly(reserve, k, stall, ClockSpec::Virtual, "divert2").await;
    assert_eq!(format!("{exec:?}"), format!("{again:?}"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_delay_within_the_reserve_is_waited_out_at_the_planned_point() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .try_init();
    // A rendezvous where the UAV is there first: the UGV's delay makes it hover longer.
    let (reserve, stall) = (6.0, 3.0);
    let k = longest_drive(&planned(reserve), |r| {
        r.uav_arrival < r.ugv_arrival + stall - 0.5
    });
    let (plan, exec) = fly(reserve, k, stall, ClockSpec::Virtual, "short").await;
    check_valid(&exec, reserve);
    for (p, e) in plan.rendezvous.iter().zip(&exec.rendezvous) {
        assert!(Point::new(p.x, p.y).dist(Point::new(e.x, e.y)) < 1e-6);
    }
    assert!(exec.metrics.uav_hover > plan.metrics.uav_hover);
}

/// The same with the wall clock (times 50): the UAV learns of the hold while it waits.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_new_meeting_point_works_on_a_scaled_clock() {
    let (reserve, stall) = (6.0, 30.0);
    let k = longest_drive(&planned(reserve), |_| true);
    let (plan, exec) = fly(reserve, k, stall, ClockSpec::Scaled(50.0), "scaled-divert").await;
    check_valid(&exec, reserve);
    let (p, e) = (plan.rendezvous[k], exec.rendezvous[k]);
    assert!(Point::new(p.x, p.y).dist(Point::new(e.x, e.y)) > 0.1);
}

/// The UGV's agent dies close to a rendezvous and comes back later, on a wall clock (times 50):
/// the UGV stands still meanwhile; the UAV, with nobody answering and its battery running down,
/// flies to where the UGV stands and lands; the restarted UGV learns the mission time from the
/// UAV, sees the UAV on board, and goes on. The execution passes the validator.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_uav_lands_on_a_ugv_whose_agent_is_down_and_the_mission_completes() {
    use agcvg_shared::keys;
    use agcvg_shared::{decode, Phase, VehicleState};
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_test_writer()
        .try_init();
    let reserve = 6.0;
    // The rendezvous with the longest drive to it: the UGV is killed on its way, well short of
    // the point, and the UAV must come to where it stands.
    let k = longest_drive(&planned(reserve), |_| true);
    let fleet = "down";
    let clock = ClockSpec::Scaled(50.0);
    let service = Service::start_world(world(reserve), Method::Agcvg, fleet)
        .await
        .unwrap();
    let plan = service.plan.clone();
    let r = plan.rendezvous[k];
    let ids = |kind| plan.vehicle(kind).unwrap().id.clone();
    let (uav, ugv) = (ids(VehicleKind::Uav), ids(VehicleKind::Ugv));
    let watch = service
        .session
        .declare_subscriber(keys::states(fleet))
        .await
        .unwrap();
    let a = Agent::start(&service.locator, fleet, &uav, clock)
        .await
        .unwrap();
    let g = Agent::start(&service.locator, fleet, &ugv, clock)
        .await
        .unwrap();
    // Wait for the UGV driving its segment k within 1.5 m of the rendezvous point, before it
    // arrives; kill its agent there.
    let near = Point::new(r.x, r.y);
    let next_state = || async {
        let s = agcvg_tests::within("a state", watch.recv_async())
            .await
            .unwrap()
            .unwrap();
        decode::<VehicleState>(&s.encoding().to_string(), &s.payload().to_bytes()).unwrap()
    };
    loop {
        let st = next_state().await;
        if st.vehicle == ugv
            && st.completed == k as u32
            && st.phase == Phase::Executing
            && Point::new(st.x, st.y).dist(near) < 1.5
            && st.t < r.ugv_arrival
        {
            break;
        }
    }
    g.kill().await;
    // The UAV comes to the UGV that stands still, and lands on it.
    loop {
        let st = next_state().await;
        if st.vehicle == uav
            && matches!(st.phase, Phase::Diverted { index, .. } if index == k as u32)
        {
            break;
        }
    }
    // Stop listening: an unread subscriber queue on the router's session would stall it.
    drop(watch);
    let g = Agent::start(&service.locator, fleet, &ugv, clock)
        .await
        .unwrap();
    let report = g.finish().await.unwrap();
    assert!(report.resumed);
    a.finish().await.unwrap();
    let exec = service.finish().await.unwrap();
    check_valid(&exec, reserve);
    let e = exec.rendezvous[k];
    assert!(
        Point::new(e.x, e.y).dist(near) > 1e-3,
        "rendezvous {k} was not moved"
    );
    assert!(exec.metrics.max_airborne <= 60.0 + 1e-6);
}
