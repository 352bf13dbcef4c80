//! The vehicle backend: what the executor commands. The built-in simulated vehicle implements
//! the model exactly (it is where it is told to be, when it is told); a real vehicle is another
//! implementation of the same trait.

use agcvg_shared::{Point, TrackPoint};

/// A vehicle the executor drives along track points.
pub trait VehicleBackend: Send {
    /// Be at `p` at mission time `p.t`, then go on in `p.mode` (the executor has waited until
    /// `p.t` on its clock).
    fn reach(&mut self, p: TrackPoint);
    /// Where the vehicle is.
    fn position(&self) -> Point;
    /// Points reached since the last call, for progress reports.
    fn take_executed(&mut self) -> Vec<TrackPoint>;
}

/// The simulated vehicle: records every point it reaches.
#[derive(Default)]
pub struct SimulatedVehicle {
    at: Point,
    last: Option<TrackPoint>,
    pending: Vec<TrackPoint>,
}

impl SimulatedVehicle {
    /// A vehicle standing at `p`.
    pub fn at(p: Point) -> Self {
        SimulatedVehicle {
            at: p,
            ..SimulatedVehicle::default()
        }
    }
}

impl VehicleBackend for SimulatedVehicle {
    fn reach(&mut self, p: TrackPoint) {
        // A point repeated at the same time and place only changes what happens next.
        if let Some(last) = self.last {
            if (last.t - p.t).abs() <= 1e-9 && last.pos().dist(p.pos()) <= 1e-9 {
                self.last = Some(p);
                match self.pending.last_mut() {
                    Some(q) if (q.t - p.t).abs() <= 1e-9 => *q = p,
                    _ => self.pending.push(p),
                }
                return;
            }
        }
        self.at = p.pos();
        self.last = Some(p);
        self.pending.push(p);
    }

    fn position(&self) -> Point {
        self.at
    }

    fn take_executed(&mut self) -> Vec<TrackPoint> {
        std::mem::take(&mut self.pending)
    }
}
