//! What a vehicle says of its mission time: never earlier than what it said last.

use agcvg_shared::Mode;

/// A state's mission time and battery: `t`, the moment of what it says, or the last state's
/// `stated` when that is later; an airborne UAV's `battery` at `t` then has the seconds between
/// spent (it drains a second per second in the air).
pub(super) fn monotonic(t: f64, stated: f64, battery: f64, mode: Mode) -> (f64, f64) {
    if t >= stated {
        return (t, battery);
    }
    let spent = if mode.airborne() { stated - t } else { 0.0 };
    (stated, battery - spent)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_never_goes_back_and_an_airborne_uav_pays_for_the_difference() {
        // Later than the last state: as it is.
        assert_eq!(monotonic(12.0, 10.0, 30.0, Mode::Cover), (12.0, 30.0));
        // Earlier (a point due before the last state went out): at the last state's time;
        // in the air the battery is 0.5 s lower, docked or on the ground it is not.
        assert_eq!(monotonic(50.0, 50.5, 30.0, Mode::Fly), (50.5, 29.5));
        assert_eq!(monotonic(50.0, 50.5, 30.0, Mode::Docked), (50.5, 30.0));
        assert_eq!(monotonic(50.0, 50.5, 60.0, Mode::Wait), (50.5, 60.0));
        // The first state of a run.
        assert_eq!(
            monotonic(0.0, f64::NEG_INFINITY, 60.0, Mode::Wait),
            (0.0, 60.0)
        );
    }
}
