//! The harness on the MAVLink backend: the planner service and both agents in this process
//! (real zenoh sessions on loopback), each agent guiding an `agcvg-vehicle-sim` process over
//! UDP (PX4 and ArduPilot, at 5 simulated seconds a wall second). The executions are the
//! vehicles' reported telemetry and validate against the scenario with the record's tolerance
//! (the acceptance radius, and 1 s on a take-off's or a landing's duration).

use agcvg_agent::ClockSpec;
use agcvg_planner::{validate, Method, ValidateOptions, World};
use agcvg_shared::autopilot::Firmware;
use agcvg_shared::{Tolerance, VehicleKind};
use agcvg_tests::{autopilots, Agent, Service};
use std::path::PathBuf;

/// The acceptance radius, m (the field's UAV footprint is 1 m).
const RADIUS: f64 = 0.25;

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap()
}

/// field-trial-small flown on simulated autopilots of `firmware` through the harness.
fn fly(firmware: Firmware) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios/field-trial-small/scenario.toml");
    let mut world = World::load(&path).unwrap();
    // The vehicles take what they take (an arming, a climb): 4 s of the 48 s battery kept back.
    world.file.uav.reserve = Some(4.0);
    let (battery, recharge) = (world.file.uav.battery, world.file.uav.recharge);
    let logs =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("harness-{}", firmware.name()));
    let _ = std::fs::remove_dir_all(&logs);
    std::fs::create_dir_all(&logs).unwrap();
    let fleet = format!("harness{}", firmware.name());
    let clock = ClockSpec::Scaled(5.0);
    rt().block_on(async {
        let (rover, copter) =
            autopilots::team(firmware, 5.0, (battery, recharge), &[], &[], &logs).unwrap();
        let tolerance = Tolerance {
            position_m: RADIUS,
            time_s: 1.0,
        };
        let service =
            Service::start_recording(world.clone(), Method::Agcvg, &fleet, Some(tolerance))
                .await
                .unwrap();
        // Every autopilot found and ready before the first agent starts the mission's clock
        // (as each agent process does before it joins): finding one waits for its heartbeat,
        // a wall second, which is 5 s of mission.
        let mut backends = Vec::new();
        for v in &service.plan.vehicles {
            let (sim, altitude) = match v.kind {
                VehicleKind::Uav => (&copter, 3.0),
                VehicleKind::Ugv => (&rover, 10.0),
            };
            let backend = autopilots::backend(sim, firmware, altitude, RADIUS, &clock)
                .await
                .unwrap();
            backends.push((v.id.clone(), backend));
        }
        let mut agents = Vec::new();
        for (id, backend) in backends {
            agents.push(
                Agent::start_on(&service.locator, &fleet, &id, clock.clone(), backend)
                    .await
                    .unwrap(),
            );
        }
        // About 60 wall seconds of mission at 5 simulated seconds a second.
        let limit = std::time::Duration::from_secs(300);
        for a in agents {
            a.finish_within(limit).await.unwrap();
        }
        let plan = service.plan.clone();
        let exec = service.finish_within(limit).await.unwrap();
        assert_eq!(exec.tolerance, Some(tolerance));
        let report = validate(&exec, &world, ValidateOptions::default());
        assert!(
            report.is_valid(),
            "{}: {:?}, the records' first points {:?} (simulator logs in {})",
            firmware.name(),
            report.violations,
            exec.vehicles
                .iter()
                .map(|v| v.track.first())
                .collect::<Vec<_>>(),
            logs.display()
        );
        // The record is what the vehicles reported: off the plan's points (a vehicle stops
        // within the radius; a docked UAV where its UGV stands), never further than twice it.
        for (done, off) in exec.vehicles.iter().zip(exec.farthest_from(&plan)) {
            assert!(
                off > 1e-3 && off <= 2.0 * RADIUS + 1e-6,
                "{}: {} recorded {off:.3} m from its plan",
                firmware.name(),
                done.id
            );
        }
    });
}

#[test]
fn the_harness_flies_a_team_on_simulated_px4_autopilots() {
    fly(Firmware::Px4);
}

#[test]
fn the_harness_flies_a_team_on_simulated_ardupilot_autopilots() {
    fly(Firmware::Ardupilot);
}
