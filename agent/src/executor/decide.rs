//! The executor's decisions, as plain functions of what the agent knows: where the vehicle
//! reaches a rendezvous, whether a late UGV must hold at a new meeting point, whether a UAV
//! whose UGV's agent is down must fly to where the UGV stands, and how a restarted agent resumes
//! after downtime. No zenoh, no clock: each is unit-tested on the case it names.

use agcvg_shared::{
    Hold, Mode, Phase, Point, Rendezvous, Segment, TrackPoint, VehicleKind, VehicleState, TIME_EPS,
};

mod resume;
pub use resume::resume_after_downtime;

/// A coverage path turns at a point by more than this (degrees) where the vehicle must get
/// onto the point, not only within its acceptance radius.
pub const CORNER_DEG: f64 = 15.0;

/// Whether track point `i` is a corner of a coverage path: ground is covered on the way into
/// it or out of it, and the track turns there (toward the next point elsewhere) by more than
/// [`CORNER_DEG`], or ends its moves there. A vehicle that takes such a point as reached
/// within its acceptance radius turns early and cuts the corner: its footprint misses ground
/// the plan covers there, a lane's end among them.
pub fn coverage_corner(track: &[TrackPoint], i: usize) -> bool {
    let Some(p) = track.get(i) else {
        return false;
    };
    let into = i.checked_sub(1).map(|k| track[k].mode);
    if p.mode != Mode::Cover && into != Some(Mode::Cover) {
        return false;
    }
    let here = p.pos();
    let apart = |q: &&TrackPoint| q.pos().dist(here) > 1e-6;
    let before = track[..i].iter().rev().find(apart);
    let Some(before) = before else {
        return false;
    };
    let Some(after) = track[i + 1..].iter().find(apart) else {
        return true;
    };
    let (ux, uy) = (here.x - before.x, here.y - before.y);
    let (vx, vy) = (after.x - here.x, after.y - here.y);
    let cos = (ux * vx + uy * vy) / (ux.hypot(uy) * vx.hypot(vy));
    cos < CORNER_DEG.to_radians().cos()
}

/// Index of the point where this vehicle reaches the rendezvous point at its planned arrival
/// (the last point when no point fits).
pub fn arrival_index(seg: &Segment, r: &Rendezvous, kind: VehicleKind) -> usize {
    let own = match kind {
        VehicleKind::Uav => r.uav_arrival,
        VehicleKind::Ugv => r.ugv_arrival,
    };
    let at = Point::new(r.x, r.y);
    seg.track
        .iter()
        .position(|p| p.pos().dist(at) <= 1e-6 && p.t >= own - 1e-6)
        .unwrap_or(seg.track.len().saturating_sub(1))
}

/// Where a UGV whose agent went silent stands (its track point, position, and since when), by
/// its last state `st` heard: where that state says. A UGV may have reached its next point and
/// died before its state from there got out; the UAV cannot tell that from a UGV that died
/// before the point (or stood at it, held up at a gate such as the wait for the UAV's
/// lift-off, which says nothing), and the last state heard is the one it knows. Counting the
/// points due by the moment the UGV's tokens went was tried: under load an agent plays its
/// points tens of milliseconds late, and it landed the UAV one point too far (chaos seed 2026
/// run 141).
pub fn where_silent_ugv_stands(st: &VehicleState) -> (u32, Point, f64) {
    (st.point.unwrap_or(0), Point::new(st.x, st.y), st.t)
}

/// Where a UGV stands while its agent drives segment `seg`, late by `delay`: at track point `i`,
/// reached at mission time `t_i`, able to go on at `ready`.
#[derive(Clone, Copy, Debug)]
pub struct UgvAt {
    /// Track point index.
    pub i: usize,
    /// Mission time it reached the point.
    pub t_i: f64,
    /// Mission time it can go on from there.
    pub ready: f64,
    /// Its delay against the plan from here.
    pub delay: f64,
}

/// Whether a UGV at `at` must hold there as a new meeting point for rendezvous `r` (whose
/// arrival point is `arrival`): it does when going on would leave the UAV no way to land in
/// time, neither at the planned rendezvous nor at the next point. The UAV's sortie started at
/// the planned take-off late by `d0` (the delay both carried from the previous rendezvous); it
/// waits at the planned point from its arrival and flies to the UGV from there. `uav_empty` is
/// the mission time the UAV's battery runs out by its own last report (mission time plus
/// battery), when the UGV has one: a UAV that was held up (its agent restarted, it hovered)
/// has less than the plan says. When it reports running out more than a [`guard`] earlier than
/// planned, its report counts, less the guard; otherwise the plan's (a plan may land its sorties with the
/// battery's last second, and a guard there would make every rendezvous a hold). With the
/// report, `lag` is kept in hand too: the mission time the decision takes to reach the UAV; where
/// to hold keeps `lag` in hand in either case.
pub fn new_meeting_point(
    seg: &Segment,
    r: &Rendezvous,
    arrival: usize,
    at: UgvAt,
    d0: f64,
    uav_empty: Option<f64>,
    lag: f64,
) -> Option<Hold> {
    let start = seg.sortie_start?;
    if seg.uav_speed <= 0.0 {
        return None;
    }
    // Up to the sortie's start the UAV is on board (it takes off late with a late UGV):
    // nothing to hold for.
    if seg.track.get(at.i).is_none_or(|p| p.t <= start + TIME_EPS) {
        return None;
    }
    let planned_empty = start + d0 + seg.battery;
    let empty = match uav_empty {
        Some(e) if e < planned_empty - guard(seg) => e - guard(seg) - lag,
        _ => planned_empty,
    };
    let a = r.uav_arrival + d0;
    let planned_point = Point::new(r.x, r.y);
    let g = seg.track[arrival].t + at.delay;
    if a.max(g) + seg.landing <= empty + TIME_EPS {
        return None;
    }
    let lands_by = |q: Point, t_q: f64| {
        let leave = a.max(t_q);
        (leave + planned_point.dist(q) / seg.uav_speed).max(t_q) + seg.landing
    };
    // Where to hold: the decision reaches the UAV `lag` later, which the hold keeps in hand
    // even when the plan's battery counts (a UGV late beyond the plan's reserve otherwise
    // drove on to the point the UAV reached with the battery's last second, and the lag took
    // it below zero). A report-based `empty` has it in already.
    let hold_empty = match uav_empty {
        Some(e) if e < planned_empty - guard(seg) => empty,
        _ => empty - lag,
    };
    let next = &seg.track[at.i + 1];
    if at.i + 1 < arrival && lands_by(next.pos(), next.t + at.delay) <= hold_empty + TIME_EPS {
        return None;
    }
    let p = &seg.track[at.i];
    Some(Hold {
        x: p.x,
        y: p.y,
        point: at.i as u32,
        planned: p.t,
        since: at.t_i,
        leave: a.max(at.t_i),
        ready: Some(at.ready),
    })
}

/// When a UAV at `a` where it learnt of hold `h` (its planned rendezvous point, or where its
/// failsafe left the sortie) leaves for the hold. In virtual time at the hold's `leave`, the
/// UAV's arrival as the UGV reckoned it (the plan decides, the same on every run). On a wall
/// clock (`now`: the mission time it is) at once: the UAV's sortie is over, and the UGV's
/// reckoning of its arrival may be later than the UAV's own (a UGV restarted at the take-off
/// point took its downtime for the UAV's delay); hovering there until then cost the battery
/// what hovering over the hold would, with the landing that much later. Before, the UAV
/// waited 13 s for it and landed 9.8 s beyond its battery (chaos seed 77777 run 99); the UGV
/// stands at the hold from `since`, where `land_at_hold` waits for it.
pub fn leave_for_hold(a: f64, h: &Hold, now: Option<f64>) -> f64 {
    match now {
        Some(now) => a.max(now),
        None => a.max(h.leave),
    }
}

/// How late a landing at `landed` is for one planned at `planned`: never below zero. A UAV
/// that lands early (its failsafe flew straight to the UGV and the rest was planned again
/// from a later start) waits on board until its planned take-off: a negative delay would send
/// it, and the UGV that takes the UAV's delay at the take-off, ahead of the plan, where no
/// peer believes an arrival (chaos seed 314159 run 28: the UGV arrived 12 s before its
/// planned arrival, the UAV refused the answer until it gave up).
pub fn late(landed: f64, planned: f64) -> f64 {
    (landed - planned).max(0.0)
}

/// The delay the UAV's sortie starts with, as the UGV at track point `i` of `seg`, late by
/// `delay`, knows it: up to the sortie's start the UAV rides on board and takes off when the
/// UGV brings it there, late by the UGV's delay at that moment; from then on what it carried
/// (`d0`: the delay both vehicles carried from the previous rendezvous, or the take-off's).
pub fn sortie_delay(seg: &Segment, i: usize, delay: f64, d0: f64) -> f64 {
    let on_board = seg
        .sortie_start
        .zip(seg.track.get(i))
        .is_some_and(|(start, p)| p.t <= start + TIME_EPS);
    if on_board {
        d0.max(delay)
    } else {
        d0
    }
}

/// Whether a UAV at `here` with `battery` seconds left must leave now for a UGV standing at
/// `ugv`: the flight there, the landing, a margin (1% of the battery, at least 0.5 s) and the
/// decision's `lag` are all it has left.
pub fn must_fly_to_ugv(here: Point, ugv: Point, battery: f64, seg: &Segment, lag: f64) -> bool {
    let need = here.dist(ugv) / seg.uav_speed.max(1e-9) + seg.landing + guard(seg) + lag;
    battery <= need
}

/// The battery a decision about the UAV's landing keeps in hand: 1% of the battery, at least
/// 0.5 s (what a decision takes to reach the other vehicle on a wall clock, and the step
/// between two checks).
pub fn guard(seg: &Segment) -> f64 {
    (0.01 * seg.battery).max(0.5)
}

/// What the UAV's failsafe knows at a moment of its sortie.
#[derive(Clone, Copy, Debug)]
pub struct Sortie {
    /// Where the UAV is.
    pub here: Point,
    /// Mission time now.
    pub now: f64,
    /// Battery left, seconds.
    pub battery: f64,
    /// The point of the rendezvous the sortie ends at.
    pub point: Point,
    /// When the UAV reaches it as planned (the plan's arrival plus its delay).
    pub planned_arrival: f64,
    /// When the UGV is expected there (the plan's arrival plus the UGV's delay as last
    /// reported, or its reported arrival).
    pub ugv_eta: f64,
}

/// The failsafe's view of a sortie: the `margin` (the battery left once the UAV has flown
/// straight to the rendezvous point, waited there for the UGV and landed: what the state
/// reports) and the `slack` (the same for the rest of the sortie as planned).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margins {
    /// Battery left after the straight flight, the wait and the landing.
    pub margin: f64,
    /// Battery left after the rest of the sortie, the wait and the landing.
    pub slack: f64,
    /// When the straight flight reaches the point.
    pub arrive: f64,
}

/// The margins of sortie `s` for segment `seg` (its speed), a landing taking `landing` s.
pub fn margins(s: &Sortie, seg: &Segment, landing: f64) -> Margins {
    let arrive = s.now + s.here.dist(s.point) / seg.uav_speed.max(1e-9);
    let lands = |at: f64| at.max(s.ugv_eta) + landing - s.now;
    Margins {
        margin: s.battery - lands(arrive),
        slack: s.battery - lands(s.planned_arrival.max(arrive)),
        arrive,
    }
}

/// Whether the failsafe leaves the sortie now for the rendezvous point: finishing it as planned
/// would leave less than `reserve` seconds of battery at the landing (the flight straight there
/// is never longer than the rest of the sortie, so it lands with more).
pub fn must_leave_sortie(m: &Margins, reserve: f64) -> bool {
    m.slack < reserve - TIME_EPS
}

/// Whether the UAV's state `st` says it stands on its UGV before its take-off in segment `seq`
/// (rendezvous `index` ends it). A UAV not in the air is on its UGV's pad (it lands nowhere
/// else), so it is on board before this take-off when its state is
/// - from an earlier segment: it has not taken off in this one yet. That is also the news of a
///   UAV whose state from the start of this segment is still on its way, or whose agent died
///   before it could send one: the UGV must not drive away under its take-off;
/// - from this segment and not past the sortie (a UAV that diverted to its UGV, or is flying
///   to it, rides on board too, but its take-off is behind it: the UGV must not wait for it to
///   lift off).
///
/// A UAV done with its mission takes off no more.
pub fn on_board_before_take_off(st: &VehicleState, seq: u32, index: Option<u32>) -> bool {
    let past_sortie = match st.phase {
        Phase::Holding { index: k, .. }
        | Phase::Diverted { index: k, .. }
        | Phase::Failsafe { index: k, .. }
        | Phase::TakenOver { index: k, .. }
        | Phase::AtRendezvous { index: k, .. } => Some(k) == index,
        _ => false,
    };
    let before = st.completed < seq || (st.completed == seq && !past_sortie);
    before && !st.mode.airborne() && st.phase != Phase::Done
}

#[cfg(test)]
mod tests {
    use super::*;
    use agcvg_shared::{Mode, TrackPoint};

    #[test]
    fn a_lane_end_is_a_corner_and_a_point_along_a_lane_is_not() {
        let p = |x: f64, y: f64, mode| TrackPoint { t: 0.0, x, y, mode };
        let track = [
            p(0.0, -1.0, Mode::Fly),
            p(1.0, 0.0, Mode::Cover),
            p(5.0, 0.0, Mode::Cover),
            p(9.0, 0.0, Mode::Cover),
            p(9.0, 1.0, Mode::Cover),
            p(1.0, 1.0, Mode::Cover),
            p(1.0, 1.0, Mode::Hover),
            p(1.0, 1.0, Mode::Fly),
            p(1.0, 5.0, Mode::Hover),
        ];
        let corners: Vec<bool> = (0..track.len())
            .map(|i| coverage_corner(&track, i))
            .collect();
        // The start (nowhere to come from), along the lane (straight on), the flight away
        // from the coverage (not a coverage point): not corners. The lane's ends, the turn
        // into the coverage, the end of the coverage where it hovers and turns: corners.
        assert_eq!(
            corners,
            [false, true, false, true, true, true, true, false, false]
        );
        // A gentle bend is flown through.
        let bend = [
            p(0.0, 0.0, Mode::Cover),
            p(5.0, 0.0, Mode::Cover),
            p(10.0, 1.0, Mode::Cover),
        ];
        assert!(!coverage_corner(&bend, 1));
        assert!(coverage_corner(&bend, 2), "where the coverage's moves end");
    }

    #[test]
    fn a_landing_is_never_early_in_the_delay_it_leaves() {
        assert_eq!(late(464.7, 476.0), 0.0);
        assert!((late(480.5, 476.0) - 4.5).abs() < 1e-9);
    }

    pub(super) fn tp(t: f64, x: f64, mode: Mode) -> TrackPoint {
        TrackPoint { t, x, y: 0.0, mode }
    }

    /// A UGV segment driving 0 -> 100 m along x at 1 m/s, meeting the UAV at x = 100 at
    /// t = 100; the UAV took off at t = 40 with a 70 s battery, arriving at the point at t = 90.
    pub(super) fn ugv_segment() -> (Segment, Rendezvous) {
        let r = Rendezvous {
            index: 2,
            x: 100.0,
            y: 0.0,
            uav_arrival: 90.0,
            ugv_arrival: 100.0,
            landed: 102.0,
            departure: 110.0,
        };
        let track = (0..=10)
            .map(|k| tp(k as f64 * 10.0, k as f64 * 10.0, Mode::Drive))
            .collect();
        let seg = Segment {
            mission: "m".into(),
            vehicle: "ugv1".into(),
            kind: VehicleKind::Ugv,
            seq: 2,
            total: 4,
            epoch: 0,
            revision: 0,
            peer: "uav1".into(),
            track,
            rendezvous: Some(r),
            landing: 2.0,
            battery: 70.0,
            recharge: 0.0,
            sortie_start: Some(40.0),
            uav_speed: 10.0,
        };
        (seg, r)
    }

    #[test]
    fn the_arrival_is_the_point_at_the_rendezvous_at_or_after_the_planned_time() {
        let (seg, r) = ugv_segment();
        assert_eq!(arrival_index(&seg, &r, VehicleKind::Ugv), 10);
        let far = Rendezvous { x: 55.0, ..r };
        assert_eq!(
            arrival_index(&seg, &far, VehicleKind::Ugv),
            10,
            "no point fits: the last"
        );
    }

    #[test]
    fn an_ugv_on_time_does_not_hold() {
        let (seg, r) = ugv_segment();
        let at = UgvAt {
            i: 5,
            t_i: 50.0,
            ready: 50.0,
            delay: 0.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0), None);
    }

    #[test]
    fn an_ugv_late_but_reachable_at_its_next_point_goes_on() {
        let (seg, r) = ugv_segment();
        // 12 s late: 112 + 2 > 110 (the battery's end) at the planned point, but the UAV can
        // still fly 40 m from there to the next point (reached at 72) and land by 96.
        let at = UgvAt {
            i: 5,
            t_i: 62.0,
            ready: 62.0,
            delay: 12.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0), None);
    }

    #[test]
    fn an_ugv_too_late_for_every_later_point_holds_where_it_is() {
        let (seg, r) = ugv_segment();
        // 30 s late at x = 80: the next point at t = 120 is past the battery's end.
        let at = UgvAt {
            i: 8,
            t_i: 110.0,
            ready: 110.0,
            delay: 30.0,
        };
        let h = new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0).expect("a hold");
        assert_eq!((h.x, h.point, h.planned, h.since), (80.0, 8, 80.0, 110.0));
        assert_eq!(h.leave, 110.0, "the UAV leaves once both are late enough");
        assert_eq!(h.ready, Some(110.0));
    }

    #[test]
    fn a_uav_at_its_planned_point_leaves_for_the_hold_at_once_on_a_wall_clock() {
        let (_, r) = ugv_segment();
        // Held at x = 50 since 85, the UGV reckoning the UAV there 13 s late (its own downtime
        // taken for the UAV's delay): to leave the planned point at 103.
        let h = Hold {
            x: 50.0,
            y: 0.0,
            point: 5,
            planned: 50.0,
            since: 85.0,
            leave: r.uav_arrival + 13.0,
            ready: Some(85.0),
        };
        // The UAV got there on time and learnt of the hold at 91: it goes then.
        assert_eq!(leave_for_hold(r.uav_arrival, &h, Some(91.0)), 91.0);
        assert_eq!(leave_for_hold(95.0, &h, Some(91.0)), 95.0);
        // In virtual time the hold's reckoning decides.
        assert_eq!(leave_for_hold(r.uav_arrival, &h, None), h.leave);
    }

    #[test]
    fn a_ugv_late_before_the_take_off_does_not_hold() {
        let (seg, r) = ugv_segment();
        // A UGV whose agent was down with the UAV on board, far behind at x = 30 (before the
        // sortie starts at 40): the UAV takes off with it, late too.
        let at = UgvAt {
            i: 3,
            t_i: 100.0,
            ready: 100.0,
            delay: 70.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0), None);
    }

    #[test]
    fn a_uav_that_took_off_late_with_its_ugv_is_not_held_for() {
        let (seg, r) = ugv_segment();
        // The UGV's agent was down for 9 s before the take-off (at x = 30, the UAV on board):
        // the UAV takes off 9 s late with it, and lands 9 s late with battery to spare (8 s of
        // reserve counted from its late take-off). Counted from the planned take-off it would
        // look 1 s short, and the UGV would hold for nothing (the UAV then flew to it).
        let d0 = sortie_delay(&seg, 3, 9.0, 0.0);
        assert_eq!(d0, 9.0);
        assert_eq!(
            sortie_delay(&seg, 5, 12.0, d0),
            9.0,
            "airborne: what it carried"
        );
        let at = UgvAt {
            i: 9,
            t_i: 99.0,
            ready: 99.0,
            delay: 9.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, d0, None, 0.0), None);
        assert!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0).is_some());
    }

    #[test]
    fn where_to_hold_keeps_the_decision_lag_in_hand() {
        let (seg, r) = ugv_segment();
        // 24 s late at x = 70: going on to x = 80 (reached at 104) lands the UAV by 108, two
        // seconds before the battery's end; a decision that takes 5 s of mission time to reach
        // the UAV makes that too late, so the UGV holds where it is.
        let at = UgvAt {
            i: 7,
            t_i: 94.0,
            ready: 94.0,
            delay: 24.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0), None);
        let h = new_meeting_point(&seg, &r, 10, at, 0.0, None, 5.0).expect("a hold");
        assert_eq!((h.x, h.point, h.since), (70.0, 7, 94.0));
    }

    #[test]
    fn a_ugv_holds_for_a_uav_whose_battery_is_lower_than_planned() {
        let (seg, r) = ugv_segment();
        // On time at x = 50: the plan's UAV (empty at 110) lands at 102 as planned; a UAV that
        // hovered 20 s while its agent was down reports that it runs out at 90 instead: landing
        // at the planned point (t = 102) or at the next point (leaving the planned point at 90,
        // 4 s of flight, landing by 96) is too late for it...
        let at = UgvAt {
            i: 5,
            t_i: 50.0,
            ready: 50.0,
            delay: 0.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0), None);
        assert_eq!(
            new_meeting_point(&seg, &r, 10, at, 0.0, Some(120.0), 0.0),
            None
        );
        assert_eq!(
            new_meeting_point(&seg, &r, 10, at, 0.0, Some(109.5), 0.0),
            None,
            "a report within the guard of the plan: the plan's battery counts"
        );
        let h = new_meeting_point(&seg, &r, 10, at, 0.0, Some(90.0), 0.0).expect("a hold");
        assert_eq!(
            (h.x, h.point),
            (50.0, 5),
            "...so the UGV stands where it is"
        );
    }

    fn sortie(battery: f64, ugv_eta: f64) -> Sortie {
        // 50 m from the point at 10 m/s (5 s straight), planned to arrive 30 s from now.
        Sortie {
            here: Point::new(50.0, 0.0),
            now: 60.0,
            battery,
            point: Point::new(100.0, 0.0),
            planned_arrival: 90.0,
            ugv_eta,
        }
    }

    #[test]
    fn the_failsafe_leaves_a_sortie_only_when_its_rest_no_longer_fits() {
        let (seg, _) = ugv_segment();
        // 30 s to the point as planned, the UGV there at 100, 2 s landing: 42 s needed.
        let m = margins(&sortie(45.0, 100.0), &seg, seg.landing);
        assert_eq!((m.slack, m.margin, m.arrive), (3.0, 3.0, 65.0));
        assert!(!must_leave_sortie(&m, 0.0));
        // The UGV expected at 92 instead: the straight flight waits less than the plan does.
        let m = margins(&sortie(45.0, 92.0), &seg, seg.landing);
        assert_eq!((m.slack, m.margin), (11.0, 11.0));
        // A restarted UAV with 20 s left: the rest of the sortie (lands at 102) does not fit,
        // the straight flight (5 s, waiting for the UGV until 70, landing) does.
        let m = margins(&sortie(20.0, 70.0), &seg, seg.landing);
        assert_eq!((m.slack, m.margin), (-12.0, 8.0));
        assert!(must_leave_sortie(&m, 0.0));
        // A reserve makes it leave earlier.
        let m = margins(&sortie(45.0, 100.0), &seg, seg.landing);
        assert!(must_leave_sortie(&m, 5.0));
    }

    #[test]
    fn a_ugv_segment_without_a_sortie_never_holds() {
        let (mut seg, r) = ugv_segment();
        seg.sortie_start = None;
        let at = UgvAt {
            i: 8,
            t_i: 110.0,
            ready: 110.0,
            delay: 30.0,
        };
        assert_eq!(new_meeting_point(&seg, &r, 10, at, 0.0, None, 0.0), None);
    }

    #[test]
    fn a_uav_leaves_for_a_silent_ugv_only_when_the_battery_is_down_to_the_trip() {
        let (seg, _) = ugv_segment();
        let (here, ugv) = (Point::new(0.0, 0.0), Point::new(100.0, 0.0));
        // 10 s of flight, 2 s of landing, 0.7 s margin.
        assert!(!must_fly_to_ugv(here, ugv, 13.0, &seg, 0.0));
        assert!(must_fly_to_ugv(here, ugv, 12.7, &seg, 0.0));
        assert!(must_fly_to_ugv(here, ugv, 5.0, &seg, 0.0));
    }

    pub(super) fn stored(kind_mode: Mode, point: Option<u32>) -> VehicleState {
        VehicleState {
            mission: "m".into(),
            vehicle: "v".into(),
            completed: 2,
            point,
            t: 33.0,
            x: 30.0,
            y: 0.0,
            mode: kind_mode,
            battery: 20.0,
            margin: None,
            phase: Phase::Executing,
            delay: 3.0,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        }
    }

    #[test]
    fn a_silent_ugv_stands_where_its_last_state_heard_says() {
        let st = stored(Mode::Drive, Some(3));
        let (k, p, since) = where_silent_ugv_stands(&st);
        assert_eq!((k, p.x, since), (3, 30.0, 33.0));
        let start = stored(Mode::Drive, None);
        assert_eq!(
            where_silent_ugv_stands(&start).0,
            0,
            "at its segment's start"
        );
    }

    #[test]
    fn a_uav_that_diverted_to_its_ugv_is_not_waiting_to_lift_off() {
        let mut st = stored(Mode::Docked, Some(1));
        assert!(on_board_before_take_off(&st, 2, Some(2)));
        assert!(
            !on_board_before_take_off(&st, 1, Some(1)),
            "a later segment: past this take-off"
        );
        // News from an earlier segment (the state from the start of this one not in yet, or
        // never sent by an agent killed at the landing; chaos seed 2026 run 100): on the pad.
        assert!(
            on_board_before_take_off(&st, 3, Some(3)),
            "an earlier segment"
        );
        st.phase = Phase::Done;
        assert!(
            !on_board_before_take_off(&st, 3, Some(3)),
            "done with its mission"
        );
        st.phase = Phase::Diverted {
            index: 2,
            landed: 40.0,
        };
        assert!(!on_board_before_take_off(&st, 2, Some(2)));
        // A landing at another rendezvous says nothing of this one.
        assert!(on_board_before_take_off(&st, 2, Some(5)));
        st.phase = Phase::Executing;
        st.mode = Mode::Cover;
        assert!(!on_board_before_take_off(&st, 2, Some(2)), "airborne");
    }
}
