//! The mission clocks' offset between this agent and its peer, measured on every rendezvous
//! query: the peer's reply says its mission time, this agent reads its own before asking and
//! when the reply came. Both count from the same mission start, so what is left is the two
//! machines' wall-clock offset (times the clock's rate) within half the round trip.

use crate::clock::Clock;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// An offset beyond this much wall time (beyond the measurement's own uncertainty) is warned
/// about: decisions about a landing keep [`crate::clock::DECISION_LAG`] in hand, and clocks
/// further apart than that are a machine whose wall clock is not synchronised.
pub const OFFSET_BOUND: Duration = Duration::from_millis(100);

/// One measurement: the peer's mission time minus this agent's at the same instant, and
/// half the round trip it was measured in (mission seconds).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Offset {
    /// Peer minus this agent, mission seconds.
    pub offset: f64,
    /// Within this much either way.
    pub within: f64,
}

/// The measurements so far: the tightest one is kept.
#[derive(Default)]
pub struct OffsetMeter {
    clock: Option<Arc<dyn Clock>>,
    best: Mutex<Option<Offset>>,
    warned: Mutex<Option<tokio::time::Instant>>,
}

impl OffsetMeter {
    /// Measures on `clock` from now on (a virtual clock has no offset to measure).
    pub fn set_clock(&mut self, clock: Arc<dyn Clock>) {
        if !clock.is_virtual() {
            self.clock = Some(clock);
        }
    }

    /// This agent's mission time now, when there is an offset to measure.
    pub fn now(&self) -> Option<f64> {
        self.clock.as_ref().map(|c| c.now())
    }

    /// The peer said its mission time was `peer_now` in a reply asked at `asked` and taken in
    /// at `came` (this agent's mission times).
    pub fn sample(&self, me: &str, peer: &str, peer_now: f64, asked: f64, came: f64) {
        let Some(clock) = &self.clock else {
            return;
        };
        let m = Offset {
            offset: peer_now - (asked + came) / 2.0,
            within: ((came - asked) / 2.0).max(0.0),
        };
        let mut best = self.best.lock().unwrap_or_else(|e| e.into_inner());
        let first = best.is_none();
        if best.is_none_or(|b| m.within < b.within) {
            *best = Some(m);
        }
        let bound = OFFSET_BOUND.as_secs_f64() * clock.rate();
        if first {
            tracing::info!(
                vehicle = me,
                peer,
                offset_s = m.offset,
                within_s = m.within,
                "mission clock offset to the peer measured"
            );
        }
        if m.offset.abs() > m.within + bound {
            let mut warned = self.warned.lock().unwrap_or_else(|e| e.into_inner());
            if warned.is_none_or(|w| w.elapsed() > Duration::from_secs(60)) {
                *warned = Some(tokio::time::Instant::now());
                tracing::warn!(
                    vehicle = me,
                    peer,
                    offset_s = m.offset,
                    within_s = m.within,
                    bound_s = bound,
                    "the peer's mission clock is off this one's by more than the bound: are both machines' wall clocks synchronised (NTP)?"
                );
            }
        }
    }

    /// The tightest measurement so far.
    pub fn best(&self) -> Option<Offset> {
        *self.best.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tightest_measurement_is_kept() {
        let mut m = OffsetMeter::default();
        m.sample("uav1", "ugv1", 10.0, 9.0, 9.5);
        assert_eq!(m.best(), None, "no clock: nothing measured");
        m.set_clock(Arc::new(crate::clock::ScaledClock::new(0.0, 1.0)));
        m.sample("uav1", "ugv1", 10.0, 9.0, 10.0);
        assert_eq!(
            m.best(),
            Some(Offset {
                offset: 0.5,
                within: 0.5
            })
        );
        m.sample("uav1", "ugv1", 20.0, 20.1, 20.3);
        let b = m.best().unwrap();
        assert!(
            (b.offset + 0.2).abs() < 1e-9 && (b.within - 0.1).abs() < 1e-9,
            "{b:?}"
        );
        m.sample("uav1", "ugv1", 30.0, 25.0, 35.0);
        assert!(
            (m.best().unwrap().within - 0.1).abs() < 1e-9,
            "a looser one is not kept"
        );
    }
}
