//! Mission clocks. Every agent reads time from one injected [`Clock`]: virtual (as fast as
//! possible: time jumps to wherever the mission next needs it, so a simulated mission runs in
//! milliseconds and gives the plan's times), scaled (wall clock times `k`), real (`k = 1`).
//!
//! A wall clock (scaled or real) counts from the mission's **start**: the wall-clock instant at
//! which mission time was 0, carried in every state the agents publish (so in the store and in
//! the journals). Mission time is always the wall time since the start, times `k`: after a
//! restart, with nobody to ask, and on both vehicles alike. It is never set back; it moves on
//! only when the agent learns that its peer started the mission earlier
//! ([`Clock::adopt_start`]).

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
    /// The mission's start on this machine's wall clock (ms since the Unix epoch): mission
    /// time is the wall time since, times [`Clock::rate`]. `None` on a virtual clock.
    fn start_ms(&self) -> Option<u64>;
    /// Takes `start_ms` as the mission's start when it is earlier than this clock's (the peer
    /// started the mission first): mission time moves on, never back. Returns how many mission
    /// seconds it moved on (0: not earlier, or a virtual clock).
    fn adopt_start(&self, start_ms: u64) -> f64;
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
    fn start_ms(&self) -> Option<u64> {
        None
    }
    fn adopt_start(&self, _start_ms: u64) -> f64 {
        0.0
    }
    fn rate(&self) -> f64 {
        0.0
    }
}

/// Wall clock times `k`, counted from the mission's start.
pub struct ScaledClock {
    /// A monotonic instant, the wall clock then (ms since the Unix epoch, to the microsecond)
    /// and the mission's start (ms since the Unix epoch): mission time is the wall time since
    /// the start, read on the monotonic clock (a wall clock stepped by NTP meanwhile does not
    /// move it).
    anchor: Mutex<Anchor>,
    k: f64,
}

#[derive(Clone, Copy)]
struct Anchor {
    at: Instant,
    wall_ms: f64,
    start_ms: u64,
}

/// The wall clock now, ms since the Unix epoch, to the microsecond.
fn wall_ms_f() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

impl ScaledClock {
    /// Mission time `t0` now (the start is `t0 / k` seconds ago), running `k` times faster
    /// than the wall clock. The start, in whole ms, is rounded down: never later than the
    /// instant it stands for, so the clock never reads before `t0` (rounded to the nearest,
    /// it read up to half a ms early, -0.5 s at `scaled:1000`, and a state at such a time is
    /// outside its mission for the ground station).
    pub fn new(t0: f64, k: f64) -> Self {
        let wall_ms = wall_ms_f();
        let start_ms = (wall_ms - t0 / k * 1000.0).max(0.0).floor() as u64;
        Self::started_at(start_ms, k)
    }

    /// The clock of a mission that started at `start_ms` (ms since the Unix epoch, this
    /// machine's wall clock), running `k` times faster than the wall clock.
    pub fn started_at(start_ms: u64, k: f64) -> Self {
        ScaledClock {
            anchor: Mutex::new(Anchor {
                at: Instant::now(),
                wall_ms: wall_ms_f(),
                start_ms,
            }),
            k,
        }
    }
}

impl Clock for ScaledClock {
    fn now(&self) -> f64 {
        let a = *self.anchor.lock().expect("clock lock");
        let wall = a.wall_ms + a.at.elapsed().as_secs_f64() * 1000.0;
        (wall - a.start_ms as f64) / 1000.0 * self.k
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
    fn start_ms(&self) -> Option<u64> {
        Some(self.anchor.lock().expect("clock lock").start_ms)
    }
    fn adopt_start(&self, start_ms: u64) -> f64 {
        let mut a = self.anchor.lock().expect("clock lock");
        if start_ms >= a.start_ms {
            return 0.0;
        }
        let moved = (a.start_ms - start_ms) as f64 / 1000.0 * self.k;
        a.start_ms = start_ms;
        moved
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
    /// The clock: a wall clock from the mission's start `start_ms` when one is given, else
    /// at mission time `t0` now (a virtual clock always at `t0`).
    pub fn build(self, t0: f64, start_ms: Option<u64>) -> Box<dyn Clock> {
        let k = match self {
            ClockSpec::Virtual => return Box::new(VirtualClock::new(t0)),
            ClockSpec::Scaled(k) => k,
            ClockSpec::Real => 1.0,
        };
        match start_ms {
            Some(start) => Box::new(ScaledClock::started_at(start, k)),
            None => Box::new(ScaledClock::new(t0, k)),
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
    fn a_wall_clock_counts_from_the_start_and_only_an_earlier_start_moves_it() {
        let wall = agcvg_shared::wall_ms();
        // Started 30 s of wall time ago, at 10 times the wall clock: 300 s of mission time.
        let c = ScaledClock::started_at(wall - 30_000, 10.0);
        let t = c.now();
        assert!((299.0..320.0).contains(&t), "{t}");
        assert_eq!(c.start_ms(), Some(wall - 30_000));
        assert_eq!(
            c.adopt_start(wall - 20_000),
            0.0,
            "a later start is not taken"
        );
        assert!(c.now() >= t, "never back");
        assert_eq!(
            c.adopt_start(wall - 40_000),
            100.0,
            "10 s earlier: 100 s on"
        );
        let t2 = c.now();
        assert!((399.0..420.0).contains(&t2), "{t2}");
        assert_eq!(c.start_ms(), Some(wall - 40_000));
    }

    #[test]
    fn a_clock_built_at_a_time_has_the_start_that_time_implies() {
        let c = ScaledClock::new(50.0, 10.0);
        let start = c.start_ms().unwrap();
        let implied = agcvg_shared::wall_ms() - 5_000;
        assert!(start.abs_diff(implied) < 1_000, "{start} vs {implied}");
        assert!((49.0..60.0).contains(&c.now()));
        let v = ClockSpec::Virtual.build(7.0, Some(start));
        assert_eq!(
            (v.now(), v.start_ms()),
            (7.0, None),
            "virtual time has no start"
        );
    }

    #[test]
    fn a_fast_clock_built_at_zero_never_reads_before_it() {
        // At scaled:1000 half a ms is half a second of mission time: a start rounded to the
        // nearest ms read below zero about every other time.
        for _ in 0..2_000 {
            let c = ScaledClock::new(0.0, 1000.0);
            let t = c.now();
            assert!(t >= 0.0, "{t}");
        }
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
