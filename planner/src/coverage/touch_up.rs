//! Touching up a coverage path that misses a few patches of its region (a ragged edge beside a
//! lane, the corners of a junction): each uncovered patch is visited by a there-and-back
//! excursion from the nearest vertex of the path (straight for the UAV, driven on traversable
//! ground for the UGV), largest patches first and only as many as the coverage target needs, for
//! a few rounds. A patch the path passes over without covering (a vertex of a transit, a lane
//! one pixel long that came out as no segment at all) has no excursion to make: the path's
//! segment from that vertex covers its first stretch instead.

use crate::check::coverage::Sweep;
use crate::coverage::coverage_path::Coverer;
use crate::coverage::path::Path;
use crate::map::grid::Mask;
use crate::rendezvous::kdtree::KdTree;
use agcvg_shared::{Mode, Point};

/// Rounds of excursions at most.
const ROUNDS: usize = 3;

fn swept(path: &Path, region: &Mask, footprint: f64) -> Mask {
    let mut sweep = Sweep::new(region.grid);
    for (w, m) in path.points.windows(2).zip(&path.modes) {
        if *m == Mode::Cover {
            sweep.segment(w[0], w[1], footprint / 2.0);
        }
    }
    sweep.mask()
}

/// The uncovered patches of `region` (8-connected), each as one pixel centre near its middle and
/// its size in pixels, largest first.
fn patches(region: &Mask, covered: &Mask) -> Vec<(Point, usize)> {
    let g = region.grid;
    let (w, h) = (g.width, g.height);
    let mut seen = vec![false; w * h];
    let mut out = Vec::new();
    for start in 0..w * h {
        if seen[start] || !region.bits()[start] || covered.bits()[start] {
            continue;
        }
        let mut stack = vec![start];
        seen[start] = true;
        let mut members = Vec::new();
        while let Some(k) = stack.pop() {
            members.push(k);
            let (i, j) = ((k % w) as i64, (k / w) as i64);
            for dj in -1..=1 {
                for di in -1..=1 {
                    let (x, y) = (i + di, j + dj);
                    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                        continue;
                    }
                    let n = y as usize * w + x as usize;
                    if !seen[n] && region.bits()[n] && !covered.bits()[n] {
                        seen[n] = true;
                        stack.push(n);
                    }
                }
            }
        }
        // The member nearest the patch's mean stands for it.
        let c = members
            .iter()
            .fold(Point::new(0.0, 0.0), |a, &k| a + g.center(k % w, k / w))
            * (1.0 / members.len() as f64);
        let rep = members
            .iter()
            .copied()
            .min_by(|&a, &b| {
                let (pa, pb) = (g.center(a % w, a / w), g.center(b % w, b / w));
                pa.dist(c).total_cmp(&pb.dist(c)).then(a.cmp(&b))
            })
            .expect("a patch has members");
        out.push((g.center(rep % w, rep / w), members.len()));
    }
    out.sort_by(|a, b| {
        b.1.cmp(&a.1)
            .then(a.0.x.total_cmp(&b.0.x))
            .then(a.0.y.total_cmp(&b.0.y))
    });
    out
}

/// `path` (which sweeps `before` of `region`) touched up toward the coverage target, with its
/// coverage, when that covers more; `None` otherwise.
pub(crate) fn to_target(
    path: &Path,
    before: f64,
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
) -> Option<(Path, f64)> {
    use crate::coverage::coverage_path::{swept_ratio, COVERAGE_TARGET};
    let path = touch_up(path, region, footprint, coverer, COVERAGE_TARGET + 0.001)?;
    let coverage = swept_ratio(region, &path, footprint);
    tracing::debug!(
        before,
        after = coverage,
        length = path.length(),
        "touched up"
    );
    (coverage > before).then_some((path, coverage))
}

/// `path` with excursions to the patches of `region` it leaves uncovered; `None` when one
/// cannot be reached (the caller keeps the path as it was).
/// Patches are visited, largest first, only until at most `1 - target` of the region is left
/// uncovered.
pub fn touch_up(
    path: &Path,
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    target: f64,
) -> Option<Path> {
    let mut path = path.clone();
    let mut router = coverer.router();
    let allowed = ((1.0 - target) * region.count() as f64).floor() as usize;
    for _ in 0..ROUNDS {
        let all = patches(region, &swept(&path, region, footprint));
        let missing: usize = all.iter().map(|p| p.1).sum();
        if missing <= allowed {
            break;
        }
        let mut need = missing - allowed;
        let todo: Vec<(Point, usize)> = all
            .into_iter()
            .take_while(|p| {
                let take = need > 0;
                need = need.saturating_sub(p.1);
                take
            })
            .collect();
        let tree = KdTree::new(&path.points);
        // Excursions grouped by the vertex they leave from, in path order.
        let mut at: Vec<(usize, Vec<Point>)> = Vec::new();
        // Segments (by index) to cover a first (or, for the path's last vertex, a last)
        // stretch of: their vertex stands on a patch.
        let mut from_start = std::collections::BTreeSet::new();
        let mut to_end = std::collections::BTreeSet::new();
        for (p, _) in &todo {
            let k = tree.k_nearest(*p, 1).first().copied()? as usize;
            let from = path.points[k];
            if from.dist(*p) <= 1e-9 {
                // No excursion has any length here (`line_to` drops it).
                if k < path.modes.len() {
                    from_start.insert(k);
                } else if k > 0 {
                    to_end.insert(k - 1);
                }
                continue;
            }
            let out: Vec<Point> = match (coverer, router.as_mut()) {
                (Coverer::Ugv { .. }, Some(r)) => r.route(from, *p)?,
                _ => vec![from, *p],
            };
            let mut trip = out.clone();
            trip.extend(out.iter().rev().skip(1).copied());
            at.push((k, trip));
        }
        at.sort_by_key(|a| a.0);
        // The stretch covered: half a pixel (the vertex's pixel centre is then inside the
        // swept disc at the segment's end), at most the segment.
        let stretch = 0.5 * region.grid.resolution;
        let mut next = Path::start(path.points[0]);
        let mut t = 0;
        for k in 0..path.points.len() {
            if k > 0 {
                let (a, b, m) = (path.points[k - 1], path.points[k], path.modes[k - 1]);
                let len = a.dist(b);
                let covered = m == Mode::Cover || len <= stretch;
                if !covered && from_start.contains(&(k - 1)) {
                    next.line_to(a + (b - a) * (stretch / len), Mode::Cover);
                    next.line_to(b, m);
                } else if !covered && to_end.contains(&(k - 1)) {
                    next.line_to(b + (a - b) * (stretch / len), m);
                    next.line_to(b, Mode::Cover);
                } else if from_start.contains(&(k - 1)) || to_end.contains(&(k - 1)) {
                    next.line_to(b, Mode::Cover);
                } else {
                    next.line_to(b, m);
                }
            }
            while t < at.len() && at[t].0 == k {
                for &q in &at[t].1[1..] {
                    next.line_to(q, Mode::Cover);
                }
                t += 1;
            }
        }
        path = next;
    }
    Some(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::Grid;

    #[test]
    fn a_missed_corner_gets_an_excursion() {
        let g = Grid {
            width: 30,
            height: 10,
            resolution: 1.0,
        };
        let region = Mask::from_bits(g, vec![true; 300]);
        // One lane along the middle misses the top and bottom rows beyond its reach.
        let mut p = Path::start(Point::new(0.5, 5.0));
        p.line_to(Point::new(29.5, 5.0), Mode::Cover);
        let before = swept(&p, &region, 6.0);
        let fixed = touch_up(&p, &region, 6.0, &Coverer::Uav, 1.0).unwrap();
        let after = swept(&fixed, &region, 6.0);
        assert!(after.count() > before.count());
        assert!(fixed.length() > p.length());
    }

    #[test]
    fn a_patch_under_a_transit_vertex_is_covered_by_the_segment_from_it() {
        let g = Grid {
            width: 10,
            height: 3,
            resolution: 1.0,
        };
        // A region of one pixel, at a vertex the path drives through without covering.
        let mut bits = vec![false; 30];
        bits[14] = true;
        let region = Mask::from_bits(g, bits);
        let at = g.center(4, 1);
        let mut p = Path::start(Point::new(0.5, 1.5));
        p.line_to(at, Mode::Drive);
        p.line_to(Point::new(9.5, 1.5), Mode::Drive);
        let covered = |p: &Path| swept(p, &region, 2.0).bits()[14];
        assert!(!covered(&p));
        let fixed = touch_up(&p, &region, 2.0, &Coverer::Uav, 1.0).unwrap();
        assert!(covered(&fixed), "{fixed:?}");
        // The same way, only a first stretch of the segment covers.
        assert!(fixed.length_in(Mode::Cover) <= 0.5 + 1e-9, "{fixed:?}");
        assert!((fixed.length() - p.length()).abs() < 1e-9);
        // At the path's last vertex, the segment's last stretch covers.
        let mut p = Path::start(Point::new(0.5, 1.5));
        p.line_to(at, Mode::Drive);
        let fixed = touch_up(&p, &region, 2.0, &Coverer::Uav, 1.0).unwrap();
        assert!(covered(&fixed), "{fixed:?}");
    }
}
