//! Mission clocks. Every agent reads time from one injected [`Clock`]: virtual (as fast as
//! possible: time jumps to wherever the mission next needs it, so a simulated mission runs in
//! milliseconds and gives the plan's times), scaled (wall clock times `k`), real (`k = 1`).

use std::future::Future;
use std::pin::Pin;
use std::str::FromStr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Mission time, seconds.
pub trait Clock: Send + Sync {
    /// The current mission time.
    fn now(&self) -> f64;
    /// Returns once mission time `t` has come.
    fn sleep_until(&self, t: f64) -> Pin<Box<dyn Future<Output = ()> + Send + '_>>;
    /// Whether time only moves when the mission moves it.
    fn is_virtual(&self) -> bool;
    /// Sets the clock to mission time `t` now: after waiting at a rendezvous for a peer that
    /// arrived at `t` on its clock, both clocks agree again (wall-clock drift and start-up
    /// offsets between agents do not add up over a mission). Virtual clocks agree already.
    fn sync(&self, t: f64);
    /// Mission seconds per wall-clock second (0 for a virtual clock, where no message takes
    /// mission time).
    fn rate(&self) -> f64;
}

/// Wall-clock time a decision takes to reach the other agent and be acted on (a query round,
/// a state through the router, a busy machine): decisions about a landing keep this much in
/// hand, in mission time ([`lag`]).
pub const DECISION_LAG: Duration = Duration::from_millis(150);

/// [`DECISION_LAG`] in mission seconds on `clock`.
pub fn lag(clock: &dyn Clock) -> f64 {
    DECISION_LAG.as_secs_f64() * clock.rate()
}

/// Virtual time: `sleep_until(t)` moves time to `t` at once.
pub struct VirtualClock(Mutex<f64>);

impl VirtualClock {
    /// A virtual clock at `t0`.
    pub fn new(t0: f64) -> Self {
        VirtualClock(Mutex::new(t0))
    }
}

impl Clock for VirtualClock {
    fn now(&self) -> f64 {
        *self.0.lock().expect("clock lock")
    }
    fn sleep_until(&self, t: f64) -> Pin<Box<dyn Future<Output = ()> + Send + '_>> {
        let mut now = self.0.lock().expect("clock lock");
        if t > *now {
            *now = t;
        }
        Box::pin(std::future::ready(()))
    }
    fn is_virtual(&self) -> bool {
        true
    }
    fn sync(&self, _t: f64) {}
    fn rate(&self) -> f64 {
        0.0
    }
}

/// Wall clock times `k`, starting at mission time `t0`.
pub struct ScaledClock {
    /// The wall-clock instant at which mission time was `.1`.
    anchor: Mutex<(Instant, f64)>,
    k: f64,
}

impl ScaledClock {
    /// Mission time `t0` now, running `k` times faster than the wall clock.
    pub fn new(t0: f64, k: f64) -> Self {
        ScaledClock {
            anchor: Mutex::new((Instant::now(), t0)),
            k,
        }
    }
}

impl Clock for ScaledClock {
    fn now(&self) -> f64 {
        let (start, t0) = *self.anchor.lock().expect("clock lock");
        t0 + start.elapsed().as_secs_f64() * self.k
    }
    fn sleep_until(&self, t: f64) -> Pin<Box<dyn Future<Output = ()> + Send + '_>> {
        // NaN waits not at all (`max` drops it); a wait too long for a Duration is a day (a
        // message that asks for more has been refused before it gets here).
        let wait = ((t - self.now()) / self.k).max(0.0);
        if wait == 0.0 {
            // Already due: no timer. tokio's timer fires on its next millisecond tick at the
            // earliest, even for a deadline that has passed, and on a clock 1000 times the
            // wall clock (track points under a millisecond apart) that cost a millisecond per
            // point: agents fell behind their plan by more than half of each leg.
            return Box::pin(std::future::ready(()));
        }
        let wait = Duration::try_from_secs_f64(wait).unwrap_or(Duration::from_secs(86_400));
        Box::pin(tokio::time::sleep(wait))
    }
    fn is_virtual(&self) -> bool {
        false
    }
    fn sync(&self, t: f64) {
        *self.anchor.lock().expect("clock lock") = (Instant::now(), t);
    }
    fn rate(&self) -> f64 {
        self.k
    }
}

/// The wall clock: a [`ScaledClock`] with `k = 1`.
pub type RealClock = ScaledClock;

/// A clock chosen on the command line: `virtual`, `scaled:K` or `real`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClockSpec {
    /// As fast as possible.
    Virtual,
    /// Wall clock times `K`.
    Scaled(f64),
    /// Wall clock.
    Real,
}

impl FromStr for ClockSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "virtual" => Ok(ClockSpec::Virtual),
            "real" => Ok(ClockSpec::Real),
            _ => {
                let k = s
                    .strip_prefix("scaled:")
                    .and_then(|k| k.parse::<f64>().ok())
                    .filter(|k| k.is_finite() && *k > 0.0)
                    .ok_or_else(|| {
                        format!("clock must be virtual, real or scaled:K with K > 0, got `{s}`")
                    })?;
                Ok(ClockSpec::Scaled(k))
            }
        }
    }
}

/// The command-line form, as [`FromStr`] reads it back.
impl std::fmt::Display for ClockSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClockSpec::Virtual => write!(f, "virtual"),
            ClockSpec::Real => write!(f, "real"),
            ClockSpec::Scaled(k) => write!(f, "scaled:{k}"),
        }
    }
}

impl ClockSpec {
    /// The clock, at mission time `t0`.
    pub fn build(self, t0: f64) -> Box<dyn Clock> {
        match self {
            ClockSpec::Virtual => Box::new(VirtualClock::new(t0)),
            ClockSpec::Scaled(k) => Box::new(ScaledClock::new(t0, k)),
            ClockSpec::Real => Box::new(ScaledClock::new(t0, 1.0)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_time_jumps_and_never_goes_back() {
        let c = VirtualClock::new(5.0);
        drop(c.sleep_until(100.0));
        assert_eq!(c.now(), 100.0);
        drop(c.sleep_until(50.0));
        assert_eq!(c.now(), 100.0);
    }

    #[test]
    fn a_synced_scaled_clock_reads_the_peer_time() {
        let c = ScaledClock::new(0.0, 1000.0);
        c.sync(500.0);
        let t = c.now();
        // Within a second of wall time of the sync, times 1000.
        assert!((500.0..1500.0).contains(&t), "{t}");
        c.sync(10.0);
        assert!(c.now() < 500.0, "a clock ahead of its peer is set back");
    }

    #[test]
    fn a_scaled_clock_past_a_deadline_does_not_wait_for_a_timer() {
        // No runtime here: a tokio sleep would panic when polled, so a ready future is the
        // only way this passes.
        let c = ScaledClock::new(100.0, 1000.0);
        let mut due = c.sleep_until(50.0);
        let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
        assert!(due.as_mut().poll(&mut cx).is_ready());
    }

    #[test]
    fn clock_specs_parse() {
        assert_eq!("virtual".parse::<ClockSpec>(), Ok(ClockSpec::Virtual));
        assert_eq!(
            "scaled:10".parse::<ClockSpec>(),
            Ok(ClockSpec::Scaled(10.0))
        );
        assert!("scaled:-1".parse::<ClockSpec>().is_err());
        assert!("fast".parse::<ClockSpec>().is_err());
        for c in [ClockSpec::Virtual, ClockSpec::Real, ClockSpec::Scaled(12.5)] {
            assert_eq!(c.to_string().parse::<ClockSpec>(), Ok(c));
        }
    }
}
