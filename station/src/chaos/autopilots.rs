//! A run on simulated MAVLink autopilots (`chaos --vehicles mavlink`): the team's two
//! `agcvg-vehicle-sim` processes as `sim --vehicles mavlink` starts them, the UAV's simulator
//! given the run's autopilot fault (`--fault`), the agents pointed at them, and the record
//! judged with the autopilots' tolerance.

use super::run::Setup;
use super::ChaosOptions;
use crate::sim::{Autopilots, Simulators, Team, TIME_TOLERANCE_S};
use agcvg_shared::Tolerance;

/// The record's tolerance on autopilots (the acceptance radius, an autopilot's own climb and
/// descent), none on the built-in vehicle.
pub(super) fn tolerance(opts: &ChaosOptions) -> Option<Tolerance> {
    opts.autopilots.as_ref().map(|a| Tolerance {
        position_m: a.acceptance_radius,
        time_s: TIME_TOLERANCE_S,
    })
}

/// Starts the run's simulators (none on the built-in vehicle) and puts each agent's arguments
/// in `s`; their logs go to the run's folder (`<vehicle>.autopilot.log`).
pub(super) fn start(s: &mut Setup<'_>) -> Result<Option<Simulators>, String> {
    let Some(a) = &s.opts.autopilots else {
        return Ok(None);
    };
    let a = Autopilots {
        uav_faults: s.fault.autopilot.iter().cloned().collect(),
        ..a.clone()
    };
    let team = Team {
        name: s.mission.world.file.name.clone(),
        scenario: s.mission.path.clone(),
        world: s.mission.world.clone(),
        plan: s.mission.plan.clone(),
    };
    let sims = Simulators::start(&a, &[team], s.fault.scale, &s.dir).map_err(|e| e.to_string())?;
    s.autopilot_args = sims.agent_args.clone();
    Ok(Some(sims))
}
