//! The simulated vehicle: where the plan says, when the plan says, held up by injected stalls.

use super::{Pending, VehicleBackend};
use agcvg_shared::{Mode, Point, TrackPoint};

/// The simulated vehicle: records every point it reaches. Faults can be injected: a stall
/// holds it where it is for a while (a UGV stuck in mud, waiting at a gate).
#[derive(Default)]
pub struct SimulatedVehicle {
    at: Point,
    last: Option<TrackPoint>,
    pending: Vec<TrackPoint>,
    /// (mission time, seconds): at the first moving point reached at or after the time, stand
    /// still that long. Each fires once.
    stalls: Vec<(f64, f64)>,
}

impl SimulatedVehicle {
    /// A vehicle standing at `p`.
    pub fn at(p: Point) -> Self {
        SimulatedVehicle {
            at: p,
            ..SimulatedVehicle::default()
        }
    }

    /// The same vehicle, held up for `seconds` at the first point it reaches, driving or
    /// flying on, at or after mission time `t`.
    pub fn with_stall(mut self, t: f64, seconds: f64) -> Self {
        self.stalls.push((t, seconds));
        self
    }
}

impl VehicleBackend for SimulatedVehicle {
    fn reach(&mut self, p: TrackPoint) -> Pending<'_, f64> {
        let ready = self.arrive(p);
        Box::pin(async move { Ok(ready) })
    }

    fn position(&self) -> Point {
        self.at
    }

    fn take_executed(&mut self) -> Vec<TrackPoint> {
        std::mem::take(&mut self.pending)
    }
}

impl SimulatedVehicle {
    /// At `p` (after a stall due there): when it can go on.
    fn arrive(&mut self, p: TrackPoint) -> f64 {
        let moving = matches!(p.mode, Mode::Cover | Mode::Drive | Mode::Fly);
        if let Some(k) = self
            .stalls
            .iter()
            .position(|&(t, d)| moving && d > 0.0 && p.t >= t)
        {
            let (_, d) = self.stalls.remove(k);
            self.place(TrackPoint {
                mode: Mode::Wait,
                ..p
            });
            let go = TrackPoint { t: p.t + d, ..p };
            self.place(go);
            return go.t;
        }
        self.place(p);
        p.t
    }

    fn place(&mut self, p: TrackPoint) {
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
}
