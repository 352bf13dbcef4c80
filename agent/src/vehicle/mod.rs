//! The vehicle backends: what the executor commands. The built-in simulated vehicle implements
//! the model exactly (it is where it is told to be, when it is told); `mavlink` talks to a PX4
//! or ArduPilot autopilot (its link, telemetry and guidance commands; not yet driven by the
//! executor: docs/vehicles.md).

use agcvg_shared::{Point, TrackPoint};

pub mod mavlink;
mod simulated;

pub use simulated::SimulatedVehicle;

/// A vehicle the executor drives along track points.
pub trait VehicleBackend: Send {
    /// Be at `p` at mission time `p.t`, then go on in `p.mode` (the executor has waited until
    /// `p.t` on its clock). Returns the mission time from which the vehicle can go on: `p.t`
    /// when all is well, later when it was held up there (the executor then carries the delay
    /// on, and a late UGV may call for a new meeting point).
    fn reach(&mut self, p: TrackPoint) -> f64;
    /// Where the vehicle is.
    fn position(&self) -> Point;
    /// Points reached since the last call, for progress reports.
    fn take_executed(&mut self) -> Vec<TrackPoint>;
}
