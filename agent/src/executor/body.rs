//! The vehicle body: the backend the executor commands and the UAV's battery meter, moved
//! together by one [`Body::go_to`].

use super::AgentError;
use crate::vehicle::VehicleBackend;
use agcvg_shared::{Mode, Point, Segment, TrackPoint, VehicleKind};

/// The UAV's battery, counted along the points reached (the UGV's is not tracked).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Meter {
    /// Seconds of flight left.
    pub battery: f64,
    /// The mode the vehicle is in since the last point.
    pub mode: Mode,
    /// Mission time of the last point (when the vehicle could go on from it).
    pub last_t: f64,
}

impl Meter {
    /// The battery at mission time `p.t`, after the time since the last point in the mode the
    /// vehicle was in: airborne drains, docked recharges (to full at once without a recharge
    /// time, as does the end of a landing then). The mode becomes `p.mode`.
    pub fn advance(&mut self, seg: &Segment, p: &TrackPoint) {
        let dt = p.t - self.last_t;
        if seg.kind == VehicleKind::Uav && dt > 0.0 {
            self.battery = if self.mode.airborne() {
                self.battery - dt
            } else if seg.recharge <= 0.0 {
                seg.battery
            } else {
                (self.battery + dt * seg.battery / seg.recharge).min(seg.battery)
            };
        }
        if seg.kind == VehicleKind::Uav && self.mode == Mode::Landing && seg.recharge <= 0.0 {
            self.battery = seg.battery;
        }
        self.mode = p.mode;
    }
}

/// The vehicle as the executor moves it.
pub struct Body {
    backend: Box<dyn VehicleBackend>,
    /// Its battery and mode.
    pub meter: Meter,
    /// The first moment the UAV's battery went below zero, and the lowest it went.
    empty: Option<(f64, f64)>,
}

impl Body {
    /// A body on `backend` with `meter`.
    pub fn new(backend: Box<dyn VehicleBackend>, meter: Meter) -> Body {
        Body {
            backend,
            meter,
            empty: None,
        }
    }

    /// Start toward `p`, the next point, at `speed` m/s (the plan's), while the executor waits
    /// for `p.t` (a vehicle that moves by itself; the simulated one does nothing).
    pub async fn head_for(&mut self, p: TrackPoint, speed: Option<f64>) -> Result<(), AgentError> {
        self.backend
            .head_for(p, speed)
            .await
            .map_err(AgentError::Vehicle)
    }

    /// Be at `p` (the clock is at `p.t`): the meter counts the time since the last point, the
    /// backend goes there. Returns when the vehicle can go on (later than `p.t` if it was held
    /// up there or got there late).
    pub async fn go_to(&mut self, seg: &Segment, p: TrackPoint) -> Result<f64, AgentError> {
        self.meter.advance(seg, &p);
        if seg.kind == VehicleKind::Uav && self.meter.battery < -agcvg_shared::TIME_EPS {
            match &mut self.empty {
                None => {
                    tracing::error!(
                        vehicle = %seg.vehicle,
                        t = p.t,
                        battery = self.meter.battery,
                        "the UAV's battery is empty: it would have fallen out of the sky"
                    );
                    self.empty = Some((p.t, self.meter.battery));
                }
                Some((_, lowest)) => *lowest = lowest.min(self.meter.battery),
            }
        }
        let ready = self.backend.reach(p).await.map_err(AgentError::Vehicle)?;
        self.meter.last_t = self.meter.last_t.max(ready);
        Ok(ready)
    }

    /// When the UAV's battery first went below zero, and the lowest it went (seconds).
    pub fn emptied(&self) -> Option<(f64, f64)> {
        self.empty
    }

    /// Where the vehicle is.
    pub fn position(&self) -> Point {
        self.backend.position()
    }

    /// Where the vehicle reports itself, if it does (an autopilot).
    pub fn reported_position(&self) -> Option<Point> {
        self.backend.reported_position()
    }

    /// Points reached since the last call.
    pub fn take_executed(&mut self) -> Vec<TrackPoint> {
        self.backend.take_executed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(recharge: f64) -> Segment {
        Segment {
            mission: "m".into(),
            vehicle: "uav1".into(),
            kind: VehicleKind::Uav,
            seq: 0,
            total: 1,
            epoch: 0,
            revision: 0,
            peer: "ugv1".into(),
            track: vec![],
            rendezvous: None,
            landing: 2.0,
            battery: 60.0,
            recharge,
            sortie_start: None,
            uav_speed: 5.0,
        }
    }

    fn at(t: f64, mode: Mode) -> TrackPoint {
        TrackPoint {
            t,
            x: 0.0,
            y: 0.0,
            mode,
        }
    }

    #[test]
    fn flight_drains_and_docking_recharges_at_the_model_rate() {
        let s = seg(120.0);
        let mut m = Meter {
            battery: 60.0,
            mode: Mode::Takeoff,
            last_t: 0.0,
        };
        m.advance(&s, &at(20.0, Mode::Landing));
        assert_eq!((m.battery, m.mode), (40.0, Mode::Landing));
        m.last_t = 20.0;
        m.advance(&s, &at(22.0, Mode::Docked));
        assert_eq!(m.battery, 38.0, "landing is airborne");
        m.last_t = 22.0;
        m.advance(&s, &at(42.0, Mode::Docked));
        assert_eq!(m.battery, 48.0, "20 s docked: half a battery per minute");
        m.last_t = 42.0;
        m.advance(&s, &at(142.0, Mode::Takeoff));
        assert_eq!(m.battery, 60.0, "never above full");
    }

    #[test]
    fn without_a_recharge_time_the_battery_is_full_after_a_landing() {
        let s = seg(0.0);
        let mut m = Meter {
            battery: 10.0,
            mode: Mode::Landing,
            last_t: 0.0,
        };
        m.advance(&s, &at(0.0, Mode::Docked));
        assert_eq!(m.battery, 60.0);
    }

    #[test]
    fn a_battery_below_zero_is_remembered_with_its_lowest() {
        let s = seg(120.0);
        let meter = Meter {
            battery: 5.0,
            mode: Mode::Fly,
            last_t: 0.0,
        };
        let mut b = Body::new(Box::new(crate::vehicle::SimulatedVehicle::default()), meter);
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let go = |b: &mut Body, t, mode| rt.block_on(b.go_to(&s, at(t, mode))).unwrap();
        go(&mut b, 4.0, Mode::Fly);
        assert_eq!(b.emptied(), None);
        go(&mut b, 8.0, Mode::Fly);
        go(&mut b, 12.0, Mode::Landing);
        assert_eq!(
            b.emptied(),
            Some((8.0, -7.0)),
            "first below zero at 8 s, down to -7 s"
        );
    }

    #[test]
    fn a_ugv_has_no_battery_to_count() {
        let mut s = seg(120.0);
        s.kind = VehicleKind::Ugv;
        let mut m = Meter {
            battery: 60.0,
            mode: Mode::Drive,
            last_t: 0.0,
        };
        m.advance(&s, &at(30.0, Mode::Wait));
        assert_eq!((m.battery, m.mode), (60.0, Mode::Wait));
    }
}
