//! What the peer says, checked against what the plan allows before it is used: a decoded
//! message is finite and plausible (the wire's own checks), but a peer's answer must also fit
//! the rendezvous it is about. An answer that does not is logged (rate-limited) and ignored:
//! the agent goes on asking, as if it had not come. It never moves the vehicle off its plan.

use agcvg_shared::{Hold, Point, Rendezvous, Segment, TrackPoint, VehicleKind, VehicleState};

/// Mission time beyond a segment's last planned point that any peer time may reach: a day.
/// A vehicle held up longer than that is a mission to replan, not one to negotiate.
pub const HORIZON: f64 = 86_400.0;

/// How much earlier than planned a peer may say it reached a point: clocks of two agents agree
/// to a fraction of a second, and no vehicle runs ahead of its plan.
fn early(planned: f64) -> f64 {
    1.0 + 0.01 * planned.abs()
}

/// Warnings about answers refused: at most one a second.
static REFUSED: crate::session::Throttle = crate::session::Throttle::new();

/// Logs a refused answer (rate-limited).
fn refused(me: &str, what: &str, why: &str) {
    if let Some(held) = REFUSED.allow() {
        tracing::warn!(
            vehicle = me,
            what,
            why,
            held_back = held,
            "peer's answer refused"
        );
    }
}

/// `value` when `verdict` (a check's outcome, `None` when there was nothing to check against)
/// lets it through; otherwise the refusal is logged (rate-limited) and `None` returned.
pub fn kept<T>(me: &str, what: &str, value: T, verdict: Option<Result<(), String>>) -> Option<T> {
    match verdict {
        Some(Err(why)) => {
            refused(me, what, &why);
            None
        }
        _ => Some(value),
    }
}

/// The checks for one rendezvous: what this vehicle knows of it.
pub struct PeerCheck<'a> {
    /// The rendezvous, as planned.
    pub rv: &'a Rendezvous,
    /// The kind of the peer.
    pub peer: VehicleKind,
    /// The peer's planned segment to this rendezvous, when known (a UAV fetches its UGV's).
    pub peer_track: Option<&'a [TrackPoint]>,
    /// The latest mission time any answer may name.
    pub horizon: f64,
    /// How far from the planned point a new meeting point may be (the UAV's range on a full
    /// battery).
    pub reach: f64,
    /// The planned take-off of the UAV's sortie to this rendezvous, when known.
    pub sortie_start: Option<f64>,
    /// This agent's clock, on a wall clock (virtual clocks jump, so two agents' virtual times
    /// say nothing of each other): no peer arrives later than now on it, less the slack.
    pub clock: Option<&'a dyn crate::clock::Clock>,
}

impl<'a> PeerCheck<'a> {
    /// The checks of `seg`'s rendezvous (none for a last segment).
    pub fn of(seg: &'a Segment, peer_track: Option<&'a [TrackPoint]>) -> Option<PeerCheck<'a>> {
        let rv = seg.rendezvous.as_ref()?;
        let last = seg.track.last().map_or(0.0, |p| p.t);
        Some(PeerCheck {
            rv,
            peer: match seg.kind {
                VehicleKind::Uav => VehicleKind::Ugv,
                VehicleKind::Ugv => VehicleKind::Uav,
            },
            peer_track,
            horizon: last.max(rv.departure) + HORIZON,
            reach: seg.battery * seg.uav_speed,
            sortie_start: seg.sortie_start,
            clock: None,
        })
    }

    /// The same checks, with this agent's clock to check arrivals against (a wall clock only).
    pub fn on_clock(mut self, clock: &'a dyn crate::clock::Clock) -> PeerCheck<'a> {
        self.clock = (!clock.is_virtual()).then_some(clock);
        self
    }

    /// A mission time the peer names (`what`) that cannot be before `planned` (less the
    /// clocks' slack) nor past the horizon.
    pub fn time(&self, what: &str, t: f64, planned: f64) -> Result<(), String> {
        if t < planned - early(planned) {
            return Err(format!(
                "{what} {t:.3} is before the planned {planned:.3}: no vehicle runs ahead of its plan"
            ));
        }
        if t > self.horizon {
            return Err(format!(
                "{what} {t:.3} is past the mission's horizon {:.3}",
                self.horizon
            ));
        }
        Ok(())
    }

    /// The peer's arrival at the planned point: a UGV's not before its planned arrival; a
    /// UAV's not before its planned take-off (its failsafe may leave a sortie early and fly
    /// straight to the point).
    pub fn arrival(&self, t: f64) -> Result<(), String> {
        let planned = match self.peer {
            VehicleKind::Ugv => self.rv.ugv_arrival,
            VehicleKind::Uav => self.sortie_start.unwrap_or(self.rv.uav_arrival),
        };
        self.time("arrival", t, planned)?;
        if let Some(clock) = self.clock {
            // An arrival is news of the past: the peer's clock agrees with this one to the
            // clocks' slack and the time a message takes (in mission time on a fast clock).
            let now = clock.now();
            let latest = now + early(now) + 2.0 * crate::clock::lag(clock);
            if t > latest {
                return Err(format!(
                    "arrival {t:.3} is {:.3} s ahead of this agent's clock ({now:.3}): no vehicle reports an arrival that has not happened yet",
                    t - now
                ));
            }
        }
        Ok(())
    }

    /// A UGV's new meeting point: one of its planned track points (position and planned time
    /// as in its segment, when this agent has it), within the UAV's reach of the planned point,
    /// its times within the horizon and not before the point's planned time.
    pub fn hold(&self, h: &Hold) -> Result<(), String> {
        let at = Point::new(h.x, h.y);
        let planned_point = Point::new(self.rv.x, self.rv.y);
        if at.dist(planned_point) > self.reach {
            return Err(format!(
                "the new meeting point ({:.1}, {:.1}) is {:.0} m from the planned one, beyond the UAV's reach of {:.0} m",
                h.x,
                h.y,
                at.dist(planned_point),
                self.reach
            ));
        }
        if let Some(track) = self.peer_track {
            let Some(p) = track.get(h.point as usize) else {
                return Err(format!(
                    "the new meeting point names point {} of a {}-point track",
                    h.point,
                    track.len()
                ));
            };
            if p.pos().dist(at) > 1.0 || (p.t - h.planned).abs() > 1e-3 {
                return Err(format!(
                    "the new meeting point ({:.3}, {:.3}) planned at {:.3} is not point {} of the UGV's plan ({:.3}, {:.3}) at {:.3}",
                    h.x, h.y, h.planned, h.point, p.x, p.y, p.t
                ));
            }
        }
        self.time("hold.since", h.since, h.planned)?;
        self.time("hold.leave", h.leave, 0.0)?;
        if let Some(r) = h.ready {
            self.time("hold.ready", r, h.planned)?;
        }
        Ok(())
    }
}

/// A stored state of this vehicle, as the planner service returns it to a restarted agent:
/// it must be within the mission (`completed` below the number of segments), its battery at
/// most a full one, its time not negative.
pub fn stored_state(st: &VehicleState, first: &Segment) -> Result<(), String> {
    if st.completed >= first.total {
        return Err(format!(
            "`completed` = {} of a {}-segment mission",
            st.completed, first.total
        ));
    }
    if st.battery > first.battery + 1e-6 {
        return Err(format!(
            "battery {:.3} s above the full {:.3} s",
            st.battery, first.battery
        ));
    }
    if st.t < 0.0 {
        return Err(format!("mission time {} is negative", st.t));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use agcvg_shared::Mode;

    fn rv() -> Rendezvous {
        Rendezvous {
            index: 0,
            x: 100.0,
            y: 0.0,
            uav_arrival: 90.0,
            ugv_arrival: 100.0,
            landed: 110.0,
            departure: 150.0,
        }
    }

    fn track() -> Vec<TrackPoint> {
        (0..=10)
            .map(|i| TrackPoint {
                t: 10.0 * f64::from(i),
                x: 10.0 * f64::from(i),
                y: 0.0,
                mode: Mode::Drive,
            })
            .collect()
    }

    fn check<'a>(rv: &'a Rendezvous, track: &'a [TrackPoint]) -> PeerCheck<'a> {
        PeerCheck {
            rv,
            peer: VehicleKind::Ugv,
            peer_track: Some(track),
            horizon: 150.0 + HORIZON,
            reach: 500.0,
            sortie_start: None,
            clock: None,
        }
    }

    #[test]
    fn an_arrival_before_the_plan_or_past_the_horizon_is_refused() {
        let (r, t) = (rv(), track());
        let c = check(&r, &t);
        assert!(c.arrival(100.0).is_ok());
        assert!(c.arrival(99.5).is_ok());
        assert!(c.arrival(250.0).is_ok());
        assert!(c.arrival(0.0).unwrap_err().contains("before the planned"));
        assert!(c.arrival(1e8).unwrap_err().contains("horizon"));
    }

    /// On a wall clock an arrival ahead of the asker's clock (beyond the slack) is a lie: a
    /// peer saying it arrived 300 s from now would have the UAV set its clock ahead and count
    /// its battery out. A virtual clock says nothing of the peer's time.
    #[test]
    fn an_arrival_ahead_of_the_askers_clock_is_refused() {
        let (r, t) = (rv(), track());
        let real = crate::clock::ScaledClock::new(100.0, 1.0);
        let c = check(&r, &t).on_clock(&real);
        assert!(c.arrival(100.0).is_ok());
        assert!(c.arrival(101.5).is_ok(), "within the clocks' slack");
        assert!(c
            .arrival(400.0)
            .unwrap_err()
            .contains("ahead of this agent's clock"));
        let virt = crate::clock::VirtualClock::new(100.0);
        assert!(check(&r, &t).on_clock(&virt).arrival(400.0).is_ok());
    }

    #[test]
    fn stored_progress_beyond_the_mission_is_refused() {
        let first = Segment {
            mission: "m".into(),
            vehicle: "uav1".into(),
            kind: VehicleKind::Uav,
            seq: 0,
            total: 5,
            epoch: 0,
            revision: 0,
            peer: "ugv1".into(),
            track: track(),
            rendezvous: Some(rv()),
            landing: 5.0,
            battery: 48.0,
            recharge: 10.0,
            sortie_start: Some(0.0),
            uav_speed: 2.0,
        };
        let st = VehicleState {
            mission: "m".into(),
            vehicle: "uav1".into(),
            completed: 2,
            point: None,
            t: 40.0,
            x: 0.0,
            y: 0.0,
            mode: Mode::Docked,
            battery: 48.0,
            margin: None,
            phase: agcvg_shared::Phase::Executing,
            delay: 0.0,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        };
        assert!(stored_state(&st, &first).is_ok());
        let forged = VehicleState {
            completed: 14,
            ..st.clone()
        };
        assert!(stored_state(&forged, &first)
            .unwrap_err()
            .contains("5-segment"));
        let overfull = VehicleState {
            battery: 480.0,
            margin: None,
            ..st
        };
        assert!(stored_state(&overfull, &first).is_err());
    }

    #[test]
    fn a_new_meeting_point_must_be_on_the_ugvs_plan() {
        let (r, t) = (rv(), track());
        let c = check(&r, &t);
        let good = Hold {
            x: 80.0,
            y: 0.0,
            point: 8,
            planned: 80.0,
            since: 95.0,
            leave: 95.0,
            ready: Some(95.0),
        };
        assert!(c.hold(&good).is_ok());
        let off = Hold { y: 3.0, ..good };
        assert!(c.hold(&off).unwrap_err().contains("not point 8"));
        let far = Hold {
            x: 1e6,
            y: 1e6,
            ..good
        };
        assert!(c.hold(&far).unwrap_err().contains("reach"));
        let beyond = Hold { point: 40, ..good };
        assert!(c.hold(&beyond).unwrap_err().contains("11-point"));
        let early = Hold {
            since: 10.0,
            ..good
        };
        assert!(c.hold(&early).is_err());
    }
}
