//! The worst-case rendezvous cost `t_max` (AG-Cvg step 2): the bottleneck of a min-max matching
//! between the UAV path's waypoints and the UGV path's waypoints that saturates the UAV side.
//!
//! Each UGV waypoint takes one UAV waypoint, or `ceil(n_a / n_g)` when there are fewer UGV
//! waypoints. The bottleneck is found by bisection on a distance threshold; each threshold is
//! tested by a maximum matching (a greedy start, hardest waypoints first, then breadth-first
//! augmenting paths, i.e. a maximum flow with unit capacities on the UAV side) over the edges no
//! longer than the threshold. Edges are never enumerated: a 2-d tree whose points are switched off
//! once reached gives each search every UGV waypoint at most once, so a test costs
//! `O((n_a + n_g) log n_g)` per augmenting search instead of the number of edges (which is
//! `n_a x n_g` on a lake whose centre is far from the shore). The search starts at the largest
//! nearest-neighbour distance (a lower bound) and warm-starts each test from the last feasible
//! matching.

use crate::rendezvous::kdtree::KdTree;
use agcvg_shared::Point;
use std::collections::VecDeque;

/// Bucket grid over a point set (the UGV waypoints), for range and nearest queries.
pub(crate) struct Buckets {
    origin: Point,
    size: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    pub(crate) fn new(points: &[Point], size: f64) -> Self {
        let (mut lo, mut hi) = (
            Point::new(f64::MAX, f64::MAX),
            Point::new(f64::MIN, f64::MIN),
        );
        for p in points {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        let nx = (((hi.x - lo.x) / size).floor() as usize + 1).min(4096);
        let ny = (((hi.y - lo.y) / size).floor() as usize + 1).min(4096);
        let size = size
            .max((hi.x - lo.x) / nx as f64)
            .max((hi.y - lo.y) / ny as f64)
            * 1.000001;
        let key = |p: &Point| -> usize {
            let i = (((p.x - lo.x) / size) as usize).min(nx - 1);
            let j = (((p.y - lo.y) / size) as usize).min(ny - 1);
            j * nx + i
        };
        let mut count = vec![0u32; nx * ny + 1];
        for p in points {
            count[key(p) + 1] += 1;
        }
        for k in 1..count.len() {
            count[k] += count[k - 1];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; points.len()];
        for (idx, p) in points.iter().enumerate() {
            let k = key(p);
            items[fill[k] as usize] = idx as u32;
            fill[k] += 1;
        }
        Buckets {
            origin: lo,
            size,
            nx,
            ny,
            start: count,
            items,
        }
    }

    /// Calls `f` with every point index in buckets meeting the disc (p, radius).
    fn around(&self, p: Point, radius: f64, mut f: impl FnMut(u32) -> bool) -> bool {
        let cell = |v: f64, o: f64, n: usize| -> i64 {
            (((v - o) / self.size).floor() as i64).clamp(-1, n as i64)
        };
        let i0 = cell(p.x - radius, self.origin.x, self.nx).max(0);
        let i1 = cell(p.x + radius, self.origin.x, self.nx).min(self.nx as i64 - 1);
        let j0 = cell(p.y - radius, self.origin.y, self.ny).max(0);
        let j1 = cell(p.y + radius, self.origin.y, self.ny).min(self.ny as i64 - 1);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let k = j as usize * self.nx + i as usize;
                for &idx in &self.items[self.start[k] as usize..self.start[k + 1] as usize] {
                    if !f(idx) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Distance from `p` to the nearest point, by growing rings of buckets.
    pub(crate) fn nearest(&self, points: &[Point], p: Point) -> f64 {
        let mut radius = self.size;
        loop {
            let mut best = f64::INFINITY;
            self.around(p, radius, |idx| {
                best = best.min(points[idx as usize].dist(p));
                true
            });
            // A hit within the searched radius is final; beyond it, a closer one may hide.
            if best <= radius {
                return best;
            }
            radius *= 2.0;
        }
    }
}

/// The result of the bottleneck search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bottleneck {
    /// Longest matched distance, metres.
    pub distance: f64,
    /// Largest nearest-neighbour distance (a lower bound of `distance`), metres.
    pub lower_bound: f64,
    /// Thresholds tested.
    pub tests: usize,
}

/// A b-matching of UAV waypoints to UGV waypoints.
#[derive(Clone)]
struct Matching {
    of_a: Vec<u32>,
    members: Vec<Vec<u32>>,
}

const FREE: u32 = u32::MAX;

/// Search state shared by the threshold tests: two trees over the UGV waypoints (those with
/// spare capacity, and those not yet reached by the current search) and the greedy order.
struct Search<'p> {
    uav: &'p [Point],
    cap: usize,
    spare: KdTree<'p>,
    unseen: KdTree<'p>,
    /// UAV waypoints, farthest from the UGV path first: the hardest to place go first.
    hardest_first: Vec<u32>,
    parent_g: Vec<u32>,
}

/// The min-max distance at which every UAV waypoint is matched to a UGV waypoint.
pub fn bottleneck(uav: &[Point], ugv: &[Point]) -> Bottleneck {
    if uav.is_empty() || ugv.is_empty() {
        return Bottleneck {
            distance: 0.0,
            lower_bound: 0.0,
            tests: 0,
        };
    }
    let cap = uav.len().div_ceil(ugv.len());
    let all = KdTree::new(ugv);
    let nearest: Vec<f64> = uav
        .iter()
        .map(|&a| {
            let g = all
                .nearest_live(a, f64::INFINITY)
                .expect("the UGV side is not empty");
            a.dist(ugv[g as usize])
        })
        .collect();
    let lower = nearest.iter().copied().fold(0.0, f64::max);
    let mut hardest_first: Vec<u32> = (0..uav.len() as u32).collect();
    hardest_first.sort_by(|&a, &b| {
        nearest[b as usize]
            .total_cmp(&nearest[a as usize])
            .then(a.cmp(&b))
    });
    let mut search = Search {
        uav,
        cap,
        spare: KdTree::new(ugv),
        unseen: all,
        hardest_first,
        parent_g: vec![FREE; ugv.len()],
    };
    let spacing = ugv
        .windows(2)
        .map(|w| w[0].dist(w[1]))
        .fold(0.0, f64::max)
        .max(1e-6);
    let mut tests = 0;
    let mut m = Matching {
        of_a: vec![FREE; uav.len()],
        members: vec![Vec::new(); ugv.len()],
    };
    // Find a feasible threshold by growing from the lower bound.
    let mut hi = lower.max(spacing * 1e-3);
    loop {
        tests += 1;
        if search.augment_all(hi, &mut m) {
            break;
        }
        hi *= 1.5;
    }
    let mut best = m.clone();
    let mut lo = lower;
    let longest = |m: &Matching| {
        m.of_a
            .iter()
            .enumerate()
            .map(|(a, &g)| uav[a].dist(ugv[g as usize]))
            .fold(0.0, f64::max)
    };
    hi = hi.min(longest(&best));
    // Bisect down to a relative width of 1e-4.
    while hi - lo > 1e-4 * hi.max(1e-9) {
        let mid = 0.5 * (lo + hi);
        tests += 1;
        let mut trial = best.clone();
        trial.drop_longer(uav, ugv, mid);
        if search.augment_all(mid, &mut trial) {
            hi = longest(&trial);
            best = trial;
        } else {
            lo = mid;
        }
    }
    // Close the last gap exactly: drop the longest matched edge while a matching survives.
    let mut distance = longest(&best);
    for _ in 0..64 {
        let below = distance * (1.0 - 1e-12) - 1e-12;
        if below <= lo {
            break;
        }
        tests += 1;
        let mut trial = best.clone();
        trial.drop_longer(uav, ugv, below);
        if !search.augment_all(below, &mut trial) {
            break;
        }
        best = trial;
        distance = longest(&best);
    }
    Bottleneck {
        distance,
        lower_bound: lower,
        tests,
    }
}

impl Matching {
    /// Unmatches every UAV waypoint whose edge is longer than `tau`.
    fn drop_longer(&mut self, uav: &[Point], ugv: &[Point], tau: f64) {
        for a in 0..uav.len() {
            let g = self.of_a[a];
            if g != FREE && uav[a].dist(ugv[g as usize]) > tau {
                self.of_a[a] = FREE;
                self.members[g as usize].retain(|&x| x != a as u32);
            }
        }
    }
}

impl Search<'_> {
    /// Extends `m` to saturate the UAV side using edges no longer than `tau`; false if
    /// impossible.
    fn augment_all(&mut self, tau: f64, m: &mut Matching) -> bool {
        let (uav, cap) = (self.uav, self.cap);
        // Greedy: each free UAV waypoint, hardest first, takes the nearest UGV waypoint in range
        // with spare capacity.
        self.spare.reset();
        for (g, members) in m.members.iter().enumerate() {
            if members.len() >= cap {
                self.spare.remove(g as u32);
            }
        }
        for &a in &self.hardest_first {
            if m.of_a[a as usize] != FREE {
                continue;
            }
            if let Some(g) = self.spare.nearest_live(uav[a as usize], tau) {
                m.of_a[a as usize] = g;
                m.members[g as usize].push(a);
                if m.members[g as usize].len() >= cap {
                    self.spare.remove(g);
                }
            }
        }
        // Augmenting paths for the rest; a free vertex without one proves infeasibility. Each
        // search reaches every UGV waypoint at most once (the tree of unseen ones shrinks).
        let mut reached: Vec<u32> = Vec::new();
        for a0 in 0..uav.len() {
            if m.of_a[a0] != FREE {
                continue;
            }
            self.unseen.reset();
            let mut queue = VecDeque::from([a0 as u32]);
            let mut end = FREE;
            'search: while let Some(a) = queue.pop_front() {
                reached.clear();
                self.unseen
                    .take_within(uav[a as usize], tau, &mut |g| reached.push(g));
                reached.sort_unstable();
                for &g in &reached {
                    self.parent_g[g as usize] = a;
                    if m.members[g as usize].len() < cap {
                        end = g;
                        break 'search;
                    }
                    queue.extend(m.members[g as usize].iter().copied());
                }
            }
            if end == FREE {
                return false;
            }
            // Flip the path: g takes its parent a, which leaves its old g, and so on.
            let mut g = end;
            loop {
                let a = self.parent_g[g as usize];
                let old = m.of_a[a as usize];
                m.of_a[a as usize] = g;
                m.members[g as usize].push(a);
                if old == FREE {
                    break;
                }
                m.members[old as usize].retain(|&x| x != a);
                g = old;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_uav_points_competing_for_one_close_ugv_point() {
        // Both UAV points are nearest to g0; one must take g1, 10 m away.
        let uav = [Point::new(0.0, 1.0), Point::new(0.0, -1.0)];
        let ugv = [Point::new(0.0, 0.0), Point::new(10.0, 0.0)];
        let b = bottleneck(&uav, &ugv);
        assert!((b.lower_bound - 1.0).abs() < 1e-9);
        assert!((b.distance - 101f64.sqrt()).abs() < 1e-9, "{b:?}");
    }

    #[test]
    fn fewer_ugv_points_take_several_uav_points() {
        let uav = [
            Point::new(0.0, 1.0),
            Point::new(0.0, 2.0),
            Point::new(0.0, 3.0),
        ];
        let ugv = [Point::new(0.0, 0.0)];
        let b = bottleneck(&uav, &ugv);
        assert!((b.distance - 3.0).abs() < 1e-9);
    }

    #[test]
    fn bottleneck_matches_brute_force_on_a_small_case() {
        let uav: Vec<Point> = (0..6)
            .map(|k| Point::new(k as f64 * 1.7, (k * k % 5) as f64))
            .collect();
        let ugv: Vec<Point> = (0..7)
            .map(|k| Point::new(k as f64 * 1.3 + 0.4, -1.0 + (k % 3) as f64))
            .collect();
        // Brute force: smallest threshold admitting a perfect matching of the UAV side.
        let mut dists: Vec<f64> = uav
            .iter()
            .flat_map(|a| ugv.iter().map(move |g| a.dist(*g)))
            .collect();
        dists.sort_by(f64::total_cmp);
        let feasible = |t: f64| -> bool {
            fn go(a: usize, uav: &[Point], ugv: &[Point], used: &mut Vec<bool>, t: f64) -> bool {
                if a == uav.len() {
                    return true;
                }
                for g in 0..ugv.len() {
                    if !used[g] && uav[a].dist(ugv[g]) <= t {
                        used[g] = true;
                        if go(a + 1, uav, ugv, used, t) {
                            return true;
                        }
                        used[g] = false;
                    }
                }
                false
            }
            go(0, &uav, &ugv, &mut vec![false; ugv.len()], t)
        };
        let exact = dists.into_iter().find(|&t| feasible(t)).unwrap();
        let b = bottleneck(&uav, &ugv);
        assert!(
            (b.distance - exact).abs() < 1e-9,
            "{} vs {exact}",
            b.distance
        );
    }
}
