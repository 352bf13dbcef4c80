//! Lanes along an edge of the skeleton: offsets of its polyline across the strip, spread over
//! its local width, extended at the strip's ends.

use super::skeleton::{smooth, Edge};
use super::*;

/// The lanes of one edge, each from its `a` end to its `b` end.
pub(super) fn lanes(
    e: &Edge,
    footprint: f64,
    ends: (bool, bool),
    region: &Mask,
) -> Vec<Vec<Point>> {
    let r = region.grid.resolution;
    let hmax = e.half.iter().copied().fold(r, f64::max);
    let hw = (e.half.iter().copied().fold(0.0, f64::max) / r)
        .round()
        .max(2.0) as usize;
    let pts = smooth(&e.points, 2);
    let m = pts.len();
    // Normals over the smoothing window: a pixel staircase must not make the lanes jitter.
    let normal = |i: usize| {
        let (a, b) = (pts[i.saturating_sub(hw)], pts[(i + hw).min(m - 1)]);
        let d = b - a;
        let l = d.norm().max(1e-12);
        Point::new(-d.y / l, d.x / l)
    };
    // How far the strip reaches on each side, along the normal (the skeleton need not sit in the
    // middle of the pixels).
    let reach = |p: Point, n: Point| {
        let limit = (4.0 * e.half.iter().copied().fold(r, f64::max) / (0.25 * r)).ceil() as usize;
        let mut d = 0.0;
        for k in 1..=limit {
            if !region.contains(p + n * (0.25 * r * k as f64)) {
                break;
            }
            d = 0.25 * r * k as f64;
        }
        d
    };
    let normals: Vec<Point> = (0..m).map(normal).collect();
    // Outer lanes half a footprint in from where the strip ends.
    let inset = 0.5 * footprint;
    let sides: Vec<(f64, f64)> = (0..m)
        .map(|i| {
            let (nl, nr) = (normals[i] * -1.0, normals[i]);
            (
                (reach(pts[i], nl) - inset).max(0.0),
                (reach(pts[i], nr) - inset).max(0.0),
            )
        })
        .collect();
    // Lanes for the width almost all of the edge has (junctions widen a few points).
    let inner = if m > 4 * hw {
        &sides[hw..m - hw]
    } else {
        &sides[..]
    };
    let mut spans: Vec<f64> = inner.iter().map(|s| s.0 + s.1).collect();
    spans.sort_by(f64::total_cmp);
    let span = spans[(spans.len() * 95 / 100).min(spans.len() - 1)];
    let n = if span > 1e-9 {
        (span / footprint - 1e-9).ceil() as usize + 1
    } else {
        1
    };
    tracing::trace!(span, n, points = m, "ribbon edge");
    (0..n)
        .map(|k| {
            let f = if n == 1 {
                0.5
            } else {
                k as f64 / (n - 1) as f64
            };
            let mut lane: Vec<Point> = (0..m)
                .map(|i| {
                    let (l, rr) = sides[i];
                    pts[i] + normals[i] * (-l + f * (l + rr))
                })
                .collect();
            // At a free end, on along the lane's direction while it is over the region.
            for (free, at_start) in [(ends.0, true), (ends.1, false)] {
                if !free || lane.len() < 2 {
                    continue;
                }
                let l = lane.len();
                let (end, inner) = if at_start {
                    (lane[0], lane[hw.min(l - 1)])
                } else {
                    (lane[l - 1], lane[l - 1 - hw.min(l - 1)])
                };
                let d = end - inner;
                let len = d.norm();
                if len <= 0.0 {
                    continue;
                }
                let step = d * (0.5 * r / len);
                let limit = (4.0 * hmax / (0.5 * r)).ceil() as usize;
                let mut q = end;
                for _ in 0..limit {
                    if !region.contains(q + step) {
                        break;
                    }
                    q = q + step;
                }
                if q.dist(end) > 0.0 {
                    if at_start {
                        lane.insert(0, q);
                    } else {
                        lane.push(q);
                    }
                }
            }
            lane
        })
        .collect()
}

/// How far the part of the map where `inside` holds reaches from `p` along the unit vector `n`,
/// in steps of `q`, at most `cap`.
pub(super) fn reach_along(
    inside: &dyn Fn(Point) -> bool,
    q: f64,
    p: Point,
    n: Point,
    cap: f64,
) -> f64 {
    let mut d = 0.0;
    for k in 1..=(cap / q).ceil() as usize {
        if !inside(p + n * (q * k as f64)) {
            break;
        }
        d = q * k as f64;
    }
    d
}

/// How far a polyline's end goes on over `region` along its direction (from the point `hw`
/// before the end), in steps of `q`, at most `cap`: the new end, or `None` when it goes nowhere.
pub(super) fn beyond_end(
    pts: &[Point],
    hw: usize,
    at_start: bool,
    region: &Mask,
    q: f64,
    cap: f64,
) -> Option<Point> {
    let l = pts.len();
    let (end, inner) = if at_start {
        (pts[0], pts[hw.min(l - 1)])
    } else {
        (pts[l - 1], pts[l - 1 - hw.min(l - 1)])
    };
    let d = end - inner;
    if d.norm() <= 0.0 {
        return None;
    }
    let dir = d * (1.0 / d.norm());
    let ext = reach_along(&|p: Point| region.contains(p), q, end, dir, cap);
    (ext > 0.0).then(|| end + dir * ext)
}
