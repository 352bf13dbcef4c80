//! The autopilot's battery as the executor counts it: the fraction an autopilot reports, as
//! seconds of flight at the rate it is draining, set against the model's meter.

/// How far below the model's meter the autopilot's battery must read before the executor
/// counts it, as a fraction of a full battery: a vehicle that drains as the model says still
/// reads a little apart from it (whole percents in `BATTERY_STATUS`, reports a second apart,
/// and a take-off and landing that take what they take, where the model counts fixed times).
pub const BATTERY_GUARD: f64 = 0.05;

/// Mission seconds between the first report of a flight and a later one before the rate the
/// pack drains at is measured from the two (shorter, whole-percent steps make it noise), at
/// least: see [`baseline`].
pub const RATE_BASELINE: f64 = 10.0;

/// The step of an autopilot's battery reading, as a fraction: `BATTERY_STATUS` and
/// `SYS_STATUS` say whole percents (each reading rounded, so two readings are at most one step
/// off what the pack drained between them).
pub const READING_STEP: f64 = 0.01;

/// Mission seconds of flight over which a pack of `full` seconds is measured: long enough that
/// one [`READING_STEP`] of it is within [`BATTERY_GUARD`] of the drain (60 s for a 300 s pack),
/// and at least [`RATE_BASELINE`]. Before, 10 s of a 300 s pack read in whole percents (3 s
/// each) gave rates of 1.2 for a pack that drained as the model says, and campus' failsafe left
/// its first sortie 5 s after the take-off, on a battery read as 237 s where it held 284 s.
pub fn baseline(full: f64) -> f64 {
    RATE_BASELINE.max(READING_STEP * full / BATTERY_GUARD)
}

/// The autopilot's reports in one flight.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reports {
    /// Mission time the vehicle went up (none: on the ground).
    since: Option<f64>,
    /// The first report after that: fraction, mission time.
    first: Option<(f64, f64)>,
}

impl Reports {
    /// The vehicle is in the air from mission time `t` (kept from the first call of a flight),
    /// or on the ground (`None`: the next flight starts afresh).
    pub fn airborne(&mut self, t: Option<f64>) {
        match (self.since, t) {
            (_, None) => *self = Reports::default(),
            (None, Some(t)) => self.since = Some(t),
            (Some(_), Some(_)) => {}
        }
    }

    /// Takes in the latest report (fraction, mission time it came): the flight's first one
    /// after the vehicle went up is kept as the base the drain rate is measured from.
    pub fn report(&mut self, r: Option<(f64, f64)>) {
        if let (Some(since), None, Some((f, t))) = (self.since, self.first, r) {
            if t > since {
                self.first = Some((f, t));
            }
        }
    }

    /// Seconds of flight left at mission time `at` by the autopilot's report `r` (fraction,
    /// mission time), of a full battery of `full` s: what it reads, at the rate it has drained
    /// since the flight's first report when that is faster than the model's one second a
    /// second (a pack that drains 1.25 times as fast has 20 s of flight in 25 s of reading),
    /// less the flight from the report to `at` (a report a second old at `scaled:5` is 5 s of
    /// flight old), or plus the flight from `at` to a later report (the executor's meter is at
    /// its last point, a report may be newer). `None` on the ground, or without a report since
    /// the vehicle went up (one from before is of the pack before its swap or its charge on the
    /// pad, which the model counts full at once).
    pub fn left(&self, full: f64, r: Option<(f64, f64)>, at: f64) -> Option<f64> {
        let since = self.since?;
        let (f, t) = r?;
        if t <= since || full <= 0.0 {
            return None;
        }
        let reads = f.clamp(0.0, 1.0) * full;
        let rate = self.rate(full, (f, t)).unwrap_or(1.0).max(1.0);
        Some(reads / rate - (at - t))
    }

    /// The rate the pack drains at, in model seconds a second (1: as the model says), from the
    /// flight's first report to `r` (fraction, mission time), once they are [`baseline`]
    /// apart; `None` before that, or on the ground.
    pub fn rate(&self, full: f64, (f, t): (f64, f64)) -> Option<f64> {
        self.since?;
        let (f0, t0) = self.first?;
        (t - t0 >= baseline(full) && full > 0.0).then(|| (f0 - f) * full / (t - t0))
    }

    /// The slowest rate the readings allow ([`Reports::rate`] less one [`READING_STEP`] of
    /// the drain between them): what a pack is said to hold for the rest's plan is measured,
    /// not noise.
    pub fn rate_floor(&self, full: f64, (f, t): (f64, f64)) -> Option<f64> {
        self.rate(full, (f, t))?;
        let (f0, t0) = self.first?;
        Some(((f0 - f - READING_STEP).max(0.0)) * full / (t - t0))
    }
}

/// The battery the executor decides on: the model's meter `model`, or the autopilot's `left`
/// when that is lower by more than [`BATTERY_GUARD`] of a `full` battery (a pack that drains
/// faster than the model: wind, age, cold). Where the autopilot reads more, the model holds:
/// the plan and the record's validator count the model's battery.
pub fn counted(model: f64, autopilot: Option<f64>, full: f64) -> f64 {
    match autopilot {
        Some(b) if b < model - BATTERY_GUARD * full => b,
        _ => model,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_report_from_before_the_take_off_does_not_count() {
        let mut r = Reports::default();
        assert_eq!(r.left(48.0, Some((0.2, 90.0)), 90.0), None, "on the ground");
        r.airborne(Some(100.0));
        r.report(Some((0.2, 99.0)));
        assert_eq!(
            r.left(48.0, Some((0.2, 99.0)), 100.0),
            None,
            "the pack before the swap"
        );
        r.report(Some((1.0, 101.0)));
        assert_eq!(r.left(48.0, Some((1.0, 101.0)), 101.0), Some(48.0));
        r.airborne(None);
        assert_eq!(r.left(48.0, Some((1.0, 101.0)), 101.0), None);
    }

    #[test]
    fn a_pack_draining_faster_than_the_model_has_less_flight_than_it_reads() {
        let mut r = Reports::default();
        r.airborne(Some(0.0));
        r.report(Some((1.0, 2.0)));
        r.airborne(Some(5.0));
        // 5 s later it drained 12.5% of 48 s (6 s): too short a baseline to say a rate.
        assert_eq!(r.left(48.0, Some((0.875, 7.0)), 7.0), Some(42.0));
        // 20 s later 25 s of reading gone (1.25 times as fast): 23 s read, 18.4 s of flight.
        let left = r.left(48.0, Some((23.0 / 48.0, 22.0)), 22.0).unwrap();
        assert!((left - 18.4).abs() < 1e-9, "{left}");
        // Draining slower than the model gives no more than it reads.
        let left = r.left(48.0, Some((30.0 / 48.0, 22.0)), 22.0).unwrap();
        assert!((left - 30.0).abs() < 1e-9, "{left}");
    }

    #[test]
    fn the_rate_a_pack_drains_at_is_measured_over_the_baseline() {
        let mut r = Reports::default();
        assert_eq!(r.rate(48.0, (0.5, 30.0)), None, "on the ground");
        r.airborne(Some(0.0));
        r.report(Some((1.0, 2.0)));
        assert_eq!(r.rate(48.0, (0.9, 7.0)), None, "5 s: too short");
        let rate = r.rate(48.0, (23.0 / 48.0, 22.0)).unwrap();
        assert!((rate - 1.25).abs() < 1e-9, "{rate}");
        // Of that, one percent of 48 s may be the readings' rounding: 24.52 s in 20 s.
        let floor = r.rate_floor(48.0, (23.0 / 48.0, 22.0)).unwrap();
        assert!((floor - 1.226).abs() < 1e-9, "{floor}");
    }

    #[test]
    fn whole_percent_readings_of_a_pack_that_drains_as_the_model_says_are_no_weaker_pack() {
        // A 300 s pack, 10 s of flight: 3.3% drained, read as 4% (100% rounded from 99.6%,
        // 96% from 96.3%): a rate of 1.2, were it measured over 10 s. Over the baseline (60 s
        // for this pack) 20.33% drained reads at most 21%, a rate of 1.05, and the floor 1.0.
        let mut r = Reports::default();
        r.airborne(Some(0.0));
        r.report(Some((1.0, 1.0)));
        assert_eq!(r.rate(300.0, (0.96, 11.0)), None, "too short a baseline");
        assert_eq!(baseline(300.0), 60.0);
        assert_eq!(baseline(48.0), RATE_BASELINE);
        let late = (0.79, 62.0);
        assert!(r.rate(300.0, late).unwrap() <= 1.0 + BATTERY_GUARD);
        assert!(r.rate_floor(300.0, late).unwrap() <= 1.0);
    }

    #[test]
    fn a_report_is_brought_to_the_meters_time() {
        let mut r = Reports::default();
        r.airborne(Some(0.0));
        r.report(Some((1.0, 1.0)));
        // Read 24 s at 25 s (as fast as the model): 19 s of flight left at 30 s, 28 s at 21 s.
        assert_eq!(r.left(48.0, Some((0.5, 25.0)), 30.0), Some(19.0));
        assert_eq!(r.left(48.0, Some((0.5, 25.0)), 21.0), Some(28.0));
    }

    #[test]
    fn the_autopilot_counts_only_where_it_reads_lower_by_more_than_the_guard() {
        assert_eq!(counted(20.0, None, 48.0), 20.0);
        assert_eq!(counted(20.0, Some(18.0), 48.0), 20.0, "within 2.4 s");
        assert_eq!(counted(20.0, Some(17.0), 48.0), 17.0);
        assert_eq!(
            counted(20.0, Some(30.0), 48.0),
            20.0,
            "more: the model holds"
        );
    }
}
