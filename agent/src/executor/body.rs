//! The vehicle body: the backend the executor commands and the UAV's battery meter, moved
//! together by one [`Body::go_to`].

use super::battery::{self, Reports};
use super::AgentError;
use crate::vehicle::{Approach, VehicleBackend};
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
        // The landing's end (not a second point of it: a landing reached late, or held).
        if seg.kind == VehicleKind::Uav
            && self.mode == Mode::Landing
            && p.mode != Mode::Landing
            && seg.recharge <= 0.0
        {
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
    /// A full battery, seconds of flight (the segment's at the last point; 0: not a UAV yet).
    full: f64,
    /// Whether this flight was said to count the autopilot's battery.
    said_autopilot: bool,
    /// The autopilot's battery reports of this flight.
    reports: Reports,
    /// The longest landing the vehicle took (from the rendezvous point, over the pad where
    /// its UGV stood off the point, to the autopilot saying it is down), seconds; 0 before the
    /// first.
    landing_taken: f64,
    /// The seconds the landing under way took to get from its hover at the rendezvous point
    /// over the pad (the UGV stood off the point): part of the landing as the failsafe counts it.
    to_pad: f64,
}

impl Body {
    /// A body on `backend` with `meter`.
    pub fn new(backend: Box<dyn VehicleBackend>, meter: Meter) -> Body {
        Body {
            backend,
            meter,
            empty: None,
            full: 0.0,
            said_autopilot: false,
            reports: Reports::default(),
            landing_taken: 0.0,
            to_pad: 0.0,
        }
    }

    /// Seconds a landing takes, as the failsafe counts it: the model's `modelled` (the
    /// segment's), or the longest the vehicle took, where that is longer (an autopilot descends
    /// at its own speed: PX4 `MPC_LAND_SPEED`, ArduPilot `LAND_SPEED`). Before, the failsafe
    /// counted the model's alone, and on a plan without a reserve (campus) three sorties of
    /// the record were airborne 0.6 to 0.8 s beyond the battery.
    pub fn landing(&self, modelled: f64) -> f64 {
        modelled.max(self.landing_taken)
    }

    /// Seconds of flight left as the executor decides on them (its failsafe, its published
    /// state): the model's meter, or the autopilot's battery where that reads lower
    /// ([`battery::counted`]).
    pub fn battery(&self) -> f64 {
        battery::counted(self.meter.battery, self.autopilot_battery(), self.full)
    }

    /// The autopilot's battery in seconds of flight at the rate it drains, at the meter's time
    /// ([`Reports::left`]), while airborne, if the vehicle has reported one since it went up.
    pub fn autopilot_battery(&self) -> Option<f64> {
        let report = self.backend.reported_battery();
        self.reports.left(self.full, report, self.meter.last_t)
    }

    /// The full battery, seconds of flight, as the autopilot measured it in this flight: the
    /// segment's full battery over the slowest rate its readings allow
    /// ([`Reports::rate_floor`]), where that is faster than the model's by more than
    /// [`battery::BATTERY_GUARD`]; `None` otherwise (and without an autopilot).
    pub fn measured_pack(&self) -> Option<f64> {
        let rate = self
            .reports
            .rate_floor(self.full, self.backend.reported_battery()?)?;
        (rate > 1.0 + battery::BATTERY_GUARD).then(|| self.full / rate)
    }

    /// Says when the autopilot's battery begins to count in a flight, and compares the two as
    /// each landing begins (`was`: the mode before `p`).
    fn compare_batteries(&mut self, seg: &Segment, p: &TrackPoint, was: Mode) {
        if seg.kind != VehicleKind::Uav {
            return;
        }
        let Some(autopilot) = self.autopilot_battery() else {
            self.said_autopilot = false;
            return;
        };
        let model = self.meter.battery;
        if !self.said_autopilot && battery::counted(model, Some(autopilot), self.full) < model {
            self.said_autopilot = true;
            tracing::warn!(
                vehicle = %seg.vehicle,
                t = p.t,
                model_s = model,
                autopilot_s = autopilot,
                "the autopilot's battery reads lower than the model's meter: the failsafe counts the autopilot's"
            );
        }
        if p.mode == Mode::Landing && was != Mode::Landing {
            tracing::info!(
                vehicle = %seg.vehicle,
                t = p.t,
                model_s = model,
                autopilot_s = autopilot,
                "battery as the landing begins: the model's meter and the autopilot's"
            );
        }
    }

    /// Start toward `p`, the next point, at `speed` m/s (the plan's), while the executor waits
    /// for `p.t` (a vehicle that moves by itself; the simulated one does nothing).
    pub async fn head_for(
        &mut self,
        p: TrackPoint,
        speed: Option<f64>,
        approach: Approach,
    ) -> Result<(), AgentError> {
        self.backend
            .head_for(p, speed, approach)
            .await
            .map_err(AgentError::Vehicle)
    }

    /// Be at `p` (the clock is at `p.t`): the meter counts the time since the last point, the
    /// backend goes there. Returns when the vehicle can go on (later than `p.t` if it was held
    /// up there or got there late).
    pub async fn go_to(&mut self, seg: &Segment, p: TrackPoint) -> Result<f64, AgentError> {
        let was = self.meter.mode;
        let began = self.meter.last_t;
        self.meter.advance(seg, &p);
        if seg.kind == VehicleKind::Uav {
            self.full = seg.battery;
        }
        self.reports.airborne(p.mode.airborne().then_some(p.t));
        self.reports.report(self.backend.reported_battery());
        self.meter.last_t = self.meter.last_t.max(p.t);
        self.compare_batteries(seg, &p, was);
        self.check_empty(seg, p.t);
        let ready = self.backend.reach(p).await.map_err(AgentError::Vehicle)?;
        if ready > self.meter.last_t {
            // Held up getting there: that time counts in the mode it was getting there in
            // (flying on to a point it reached late, still descending at a landing that ended
            // late, on the pad while an arming took its time). Before, it was not counted at
            // all: a copter that reached its rendezvous point 6 s late hovered those 6 s off
            // the meter, which then read 7 s more than the autopilot's battery at the landing.
            self.meter.mode = was;
            self.meter.advance(seg, &TrackPoint { t: ready, ..p });
            self.check_empty(seg, ready);
            self.meter.last_t = ready;
        }
        if p.mode == Mode::Landing {
            // From the hover at the rendezvous point over the pad: every second of it is
            // battery that the landing needs. Before, the failsafe counted the descent alone,
            // and a UAV whose UGV stood a metre off the point (docking test) flew that metre at
            // its 0.5 m/s and was airborne 0.09 s beyond its battery.
            self.to_pad = match was {
                Mode::Hover => (ready - p.t).max(0.0),
                _ => 0.0,
            };
        }
        if was == Mode::Landing && p.mode == Mode::Docked {
            let took = ready.max(p.t) - began + std::mem::take(&mut self.to_pad);
            if took > self.landing(seg.landing) + agcvg_shared::TIME_EPS {
                tracing::info!(
                    vehicle = %seg.vehicle,
                    took_s = took,
                    model_s = seg.landing,
                    "the vehicle's landing took longer than the model's: the failsafe counts it from here on"
                );
            }
            self.landing_taken = self.landing_taken.max(took);
        }
        Ok(ready)
    }

    /// Remembers (and says, the first time) a UAV's battery below zero at mission time `t`.
    fn check_empty(&mut self, seg: &Segment, t: f64) {
        if seg.kind != VehicleKind::Uav || self.meter.battery >= -agcvg_shared::TIME_EPS {
            return;
        }
        match &mut self.empty {
            None => {
                tracing::error!(
                    vehicle = %seg.vehicle,
                    t,
                    battery = self.meter.battery,
                    "the UAV's battery is empty: it would have fallen out of the sky"
                );
                self.empty = Some((t, self.meter.battery));
            }
            Some((_, lowest)) => *lowest = lowest.min(self.meter.battery),
        }
    }

    /// When the UAV's battery first went below zero, and the lowest it went (seconds).
    pub fn emptied(&self) -> Option<(f64, f64)> {
        self.empty
    }

    /// What has taken the vehicle over from the agent, while it has
    /// ([`VehicleBackend::taken_over`]).
    pub fn taken_over(&self) -> Option<agcvg_shared::Takeover> {
        self.backend.taken_over()
    }

    /// Counts the time from the last point to mission time `t` in the mode the vehicle was in
    /// (a take-over: the agent reached no point while the autopilot had the vehicle, and the
    /// battery drained all the same).
    pub fn count_until(&mut self, seg: &Segment, t: f64) {
        if t <= self.meter.last_t {
            return;
        }
        let mode = self.meter.mode;
        let here = self.position();
        self.meter.advance(
            seg,
            &TrackPoint {
                t,
                x: here.x,
                y: here.y,
                mode,
            },
        );
        self.meter.last_t = t;
        self.check_empty(seg, t);
    }

    /// [`Body::taken_over`], looking for up to `wait` of wall time: a command an autopilot
    /// refused because a pilot or its own failsafe took it over shows as a take-over only with
    /// its next heartbeat (once a second).
    pub async fn taken_over_within(
        &mut self,
        wait: std::time::Duration,
    ) -> Option<agcvg_shared::Takeover> {
        let began = tokio::time::Instant::now();
        loop {
            if let Some(by) = self.backend.taken_over() {
                return Some(by);
            }
            if began.elapsed() >= wait {
                return None;
            }
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
    }

    /// Whether the vehicle says it is in the air ([`VehicleBackend::reported_airborne`]).
    pub fn reported_airborne(&self) -> Option<bool> {
        self.backend.reported_airborne()
    }

    /// Handed back: whether it is in the air ([`VehicleBackend::take_back`]).
    pub fn take_back(&mut self) -> bool {
        self.backend.take_back()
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
    fn time_held_up_getting_to_a_point_is_counted_in_the_mode_it_was_got_there_in() {
        let s = seg(0.0);
        let meter = Meter {
            battery: 60.0,
            mode: Mode::Docked,
            last_t: 0.0,
        };
        // Held up 5 s at the first moving point at or after 10 s.
        let v = crate::vehicle::SimulatedVehicle::default().with_stall(10.0, 5.0);
        let mut b = Body::new(Box::new(v), meter);
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let go = |b: &mut Body, t, mode| rt.block_on(b.go_to(&s, at(t, mode))).unwrap();
        go(&mut b, 0.0, Mode::Takeoff);
        go(&mut b, 4.0, Mode::Fly);
        assert_eq!(go(&mut b, 10.0, Mode::Cover), 15.0, "held up 5 s");
        assert_eq!(b.meter.battery, 45.0, "the 5 s airborne counted");
        assert_eq!((b.meter.mode, b.meter.last_t), (Mode::Cover, 15.0));
        go(&mut b, 20.0, Mode::Landing);
        assert_eq!(b.meter.battery, 40.0);
        // No autopilot: the model's meter is the battery.
        assert_eq!((b.battery(), b.autopilot_battery()), (40.0, None));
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
