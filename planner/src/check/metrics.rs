//! Metrics of a plan or an execution, computed from its tracks alone (docs/model.md):
//! the planner fills them in, the validator recomputes and compares them.

use crate::check::coverage::Sweep;
use crate::map::world::World;
use agcvg_shared::{Metrics, Mode, TrackPoint};

/// Airborne intervals of a UAV track: (start of take-off, end of landing or of the track).
/// An interval ends with its landing even when the next take-off starts at once (battery swap).
pub fn airborne_intervals(uav: &[TrackPoint]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start: Option<f64> = None;
    for w in uav.windows(2) {
        let mode = w[0].mode;
        if mode.airborne() && start.is_none() {
            start = Some(w[0].t);
        }
        if !mode.airborne() {
            if let Some(s) = start.take() {
                out.push((s, w[0].t));
            }
        }
        if mode == Mode::Landing {
            if let Some(s) = start.take() {
                out.push((s, w[1].t));
            }
        }
    }
    if let (Some(s), Some(last)) = (start, uav.last()) {
        out.push((s, last.t));
    }
    out
}

fn seg_len(w: &[TrackPoint]) -> f64 {
    w[0].pos().dist(w[1].pos())
}

/// Sum of segment lengths (or durations, with `time`) of segments whose mode passes `keep`.
fn total(track: &[TrackPoint], keep: impl Fn(Mode) -> bool, time: bool) -> f64 {
    track
        .windows(2)
        .filter(|w| keep(w[0].mode))
        .map(|w| if time { w[1].t - w[0].t } else { seg_len(w) })
        .sum()
}

/// Rendezvous overhead `(L1 - L2) / L1` and makespan of a pair of tracks, without coverage.
pub fn overhead_and_makespan(uav: &[TrackPoint], ugv: &[TrackPoint]) -> (f64, f64) {
    let l2 = total(uav, |m| m == Mode::Cover, false);
    let l1 = total(uav, Mode::airborne, false);
    let end = |t: &[TrackPoint]| t.last().map(|p| p.t).unwrap_or(0.0);
    (
        if l1 > 0.0 { (l1 - l2) / l1 } else { 0.0 },
        end(uav).max(end(ugv)),
    )
}

/// Swept coverage of a region by the `cover` segments of a track.
pub fn coverage(world: &World, track: &[TrackPoint], footprint: f64, uav: bool) -> f64 {
    let mut sweep = Sweep::new(world.grid);
    for w in track.windows(2) {
        if w[0].mode == Mode::Cover {
            sweep.segment(w[0].pos(), w[1].pos(), footprint / 2.0);
        }
    }
    sweep.ratio(if uav {
        &world.uav_region
    } else {
        &world.ugv_region
    })
}

/// Metrics of a pair of tracks; `planning_ms` is left at 0 and `t_max`, `repairs` unset.
pub fn compute(
    world: &World,
    uav: &[TrackPoint],
    ugv: &[TrackPoint],
    rendezvous: usize,
) -> Metrics {
    let l2 = total(uav, |m| m == Mode::Cover, false);
    let l1 = total(uav, Mode::airborne, false);
    // The UGV's path is done at the end of its last moving segment.
    let done = ugv
        .windows(2)
        .rev()
        .find(|w| w[0].mode != Mode::Wait && seg_len(w) > 0.0)
        .map(|w| w[1].t)
        .unwrap_or(0.0);
    let ugv_wait = ugv
        .windows(2)
        .filter(|w| w[0].mode == Mode::Wait && w[1].t <= done + 1e-9)
        .map(|w| w[1].t - w[0].t)
        .sum();
    let intervals = airborne_intervals(uav);
    let (overhead, makespan) = overhead_and_makespan(uav, ugv);
    Metrics {
        uav_coverage_length: l2,
        uav_length: l1,
        overhead,
        makespan,
        uav_hover: total(uav, |m| m == Mode::Hover, true),
        ugv_wait,
        sorties: intervals.len(),
        max_airborne: intervals.iter().map(|(a, b)| b - a).fold(0.0, f64::max),
        ugv_length: total(ugv, |_| true, false),
        uav_coverage: coverage(world, uav, world.file.uav.footprint, true),
        ugv_coverage: coverage(world, ugv, world.file.ugv.footprint, false),
        planning_ms: 0.0,
        rendezvous,
        t_max: None,
        repairs: None,
        overhead_lower_bound: None,
        makespan_lower_bound: None,
        optimal_overhead: None,
        optimal_makespan: None,
    }
}
