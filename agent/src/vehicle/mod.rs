//! The vehicle backends: what the executor commands. The built-in simulated vehicle implements
//! the model exactly (it is where it is told to be, when it is told); `mavlink` guides a PX4
//! or ArduPilot autopilot and waits until the vehicle reports each point reached
//! ([`mavlink::MavlinkVehicle`], docs/vehicles.md).

use crate::clock::Clock;
use agcvg_shared::{Point, Takeover, TrackPoint};
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;

mod args;
pub mod mavlink;
mod simulated;

pub use args::VehicleArgs;

pub use simulated::SimulatedVehicle;

/// What a backend's command comes to: done, or why the vehicle could not do it (an autopilot's
/// refusal with its result code, a link gone silent, a take-over).
pub type Pending<'a, T> = Pin<Box<dyn Future<Output = Result<T, String>> + Send + 'a>>;

/// How near a point a vehicle that moves by itself gets before the point is reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Approach {
    /// Within the acceptance radius: it turns toward the next point from there.
    Near,
    /// Onto it: within the acceptance radius and past the line through it across the way it
    /// came, or stopped there. A corner of a coverage path: a vehicle that turns toward the
    /// next lane within the radius of the corner cuts it, and its footprint misses ground the
    /// plan covers there (the simulated copter, turning 0.25 m early at every lane end of
    /// field-trial-small, left 1.03% of the UAV's region uncovered).
    Onto,
}

/// A vehicle the executor drives along track points.
pub trait VehicleBackend: Send {
    /// The mission begins (or resumes): its launch point in the map frame (the first point of
    /// segment 0, where both vehicles stand at the start: `--origin` is its latitude and
    /// longitude) and the mission clock. The simulated vehicle needs neither.
    fn begin(&mut self, _launch: Point, _clock: Arc<dyn Clock>) {}
    /// Start toward `p`, the next point (planned at `p.t`), now, at `speed` m/s (the plan's;
    /// none: as fast as gets it there at `p.t`): a vehicle that moves by itself travels while
    /// the executor waits for `p.t`. Returns once the command is taken. The simulated vehicle
    /// is where it is told at once, and does nothing here. `approach` says how near `p` it must
    /// get before [`VehicleBackend::reach`] takes `p` as reached.
    fn head_for(
        &mut self,
        _p: TrackPoint,
        _speed: Option<f64>,
        _approach: Approach,
    ) -> Pending<'_, ()> {
        Box::pin(async { Ok(()) })
    }
    /// Be at `p` at mission time `p.t`, then go on in `p.mode` (the executor has waited until
    /// `p.t` on its clock). Returns the mission time from which the vehicle can go on: `p.t`
    /// when all is well, later when it was held up there or got there late (the executor
    /// then carries the delay on, and a late UGV may call for a new meeting point).
    fn reach(&mut self, p: TrackPoint) -> Pending<'_, f64>;
    /// Where the vehicle is.
    fn position(&self) -> Point;
    /// Where the vehicle reports itself (map frame), if it reports its position (an
    /// autopilot's `GLOBAL_POSITION_INT`); the simulated vehicle is where the model puts it.
    fn reported_position(&self) -> Option<Point> {
        None
    }
    /// The battery the vehicle last reported, from 0 (empty) to 1 (full), and the mission time
    /// that report came, if it reports one (an autopilot's `BATTERY_STATUS`, else
    /// `SYS_STATUS`); the simulated vehicle's battery is the model's meter.
    fn reported_battery(&self) -> Option<(f64, f64)> {
        None
    }
    /// Points reached since the last call, for progress reports.
    fn take_executed(&mut self) -> Vec<TrackPoint>;
    /// What has taken the vehicle over from the agent, while it has (an autopilot in a mode
    /// the agent did not ask for: its own failsafe, a pilot; or not heard for 3 s: its link
    /// silent); `None` once it is handed back (heard, in its guided mode again). The simulated
    /// vehicle is never taken over.
    fn taken_over(&self) -> Option<Takeover> {
        None
    }
    /// Whether the vehicle says it is in the air (`None`: it does not say; the simulated
    /// vehicle).
    fn reported_airborne(&self) -> Option<bool> {
        None
    }
    /// Handed back after a take-over: what the agent knew of the vehicle (where it was sent,
    /// whether it is armed and in the air) is read again from what it reports. Returns whether
    /// it is in the air.
    fn take_back(&mut self) -> bool {
        true
    }
}
