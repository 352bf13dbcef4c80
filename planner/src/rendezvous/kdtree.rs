//! A static 2-d tree over a point set whose points can be switched off and on again, for the
//! geometric graph searches of the bottleneck matching: the nearest live point within a radius,
//! and "report and remove every live point within a radius" (each point is then reported once
//! per search, which bounds a breadth-first search over the implicit disc graph by
//! `O((n + visits) log n)` instead of the number of edges).
//!
//! The tree is implicit: the points are permuted so that the node of the range `lo..hi` is its
//! median `(lo + hi) / 2`, split on the wider side of the range's bounding box. Each node keeps
//! its subtree's box and live count; a subtree with nothing live is never entered.

use agcvg_shared::Point;

/// A 2-d tree with live flags.
pub struct KdTree<'p> {
    points: &'p [Point],
    /// Point index at each tree position.
    order: Vec<u32>,
    /// Tree position of each point index.
    pos: Vec<u32>,
    /// Bounding box of the subtree at each position: (min x, min y, max x, max y).
    bbox: Vec<[f64; 4]>,
    /// Live points in the subtree at each position.
    live: Vec<u32>,
    /// Whether the point at each position is live.
    on: Vec<bool>,
}

impl<'p> KdTree<'p> {
    /// A tree over `points`, all live.
    pub fn new(points: &'p [Point]) -> Self {
        let n = points.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut bbox = vec![[0.0; 4]; n];
        build(points, &mut order, 0, n, &mut bbox);
        let mut pos = vec![0u32; n];
        for (k, &i) in order.iter().enumerate() {
            pos[i as usize] = k as u32;
        }
        let mut t = KdTree {
            points,
            order,
            pos,
            bbox,
            live: vec![0; n],
            on: vec![true; n],
        };
        t.reset();
        t
    }

    /// Makes every point live again.
    pub fn reset(&mut self) {
        self.on.fill(true);
        fn count(live: &mut [u32], lo: usize, hi: usize) -> u32 {
            if lo >= hi {
                return 0;
            }
            let mid = (lo + hi) / 2;
            let c = 1 + count(live, lo, mid) + count(live, mid + 1, hi);
            live[mid] = c;
            c
        }
        let n = self.order.len();
        count(&mut self.live, 0, n);
    }

    /// Switches point `idx` off (no-op if it is off already).
    pub fn remove(&mut self, idx: u32) {
        let target = self.pos[idx as usize] as usize;
        if !self.on[target] {
            return;
        }
        self.on[target] = false;
        let (mut lo, mut hi) = (0, self.order.len());
        while lo < hi {
            let mid = (lo + hi) / 2;
            self.live[mid] -= 1;
            if mid == target {
                return;
            }
            if target < mid {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
    }

    fn box_dist2(&self, node: usize, p: Point) -> f64 {
        let b = &self.bbox[node];
        let dx = (b[0] - p.x).max(0.0).max(p.x - b[2]);
        let dy = (b[1] - p.y).max(0.0).max(p.y - b[3]);
        dx * dx + dy * dy
    }

    /// The two child ranges of the node at `mid` (of `lo..hi`), the one whose box is nearer to
    /// `p` first.
    fn children_nearest_first(
        &self,
        lo: usize,
        mid: usize,
        hi: usize,
        p: Point,
    ) -> [(usize, usize); 2] {
        let d = |a: usize, b: usize| {
            if a < b {
                self.box_dist2((a + b) / 2, p)
            } else {
                f64::INFINITY
            }
        };
        let (l, r) = ((lo, mid), (mid + 1, hi));
        if d(l.0, l.1) <= d(r.0, r.1) {
            [l, r]
        } else {
            [r, l]
        }
    }

    /// The live point nearest to `p` within `radius` (ties to the lower index), if any.
    pub fn nearest_live(&self, p: Point, radius: f64) -> Option<u32> {
        let mut best: Option<(f64, u32)> = None;
        self.nearest_in(0, self.order.len(), p, radius, &mut best);
        best.map(|b| b.1)
    }

    fn nearest_in(
        &self,
        lo: usize,
        hi: usize,
        p: Point,
        radius: f64,
        best: &mut Option<(f64, u32)>,
    ) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        if self.live[mid] == 0 {
            return;
        }
        let bound = best.map_or(radius, |b| b.0.min(radius)).powi(2);
        if self.box_dist2(mid, p) > bound * (1.0 + 1e-9) {
            return;
        }
        if self.on[mid] {
            let idx = self.order[mid];
            let d = self.points[idx as usize].dist(p);
            let better = match *best {
                None => true,
                Some((bd, bi)) => d < bd || (d == bd && idx < bi),
            };
            if d <= radius && better {
                *best = Some((d, idx));
            }
        }
        for (a, b) in self.children_nearest_first(lo, mid, hi, p) {
            self.nearest_in(a, b, p, radius, best);
        }
    }

    /// The `k` live points nearest to `p` (fewer if fewer are live), nearest first, ties to the
    /// lower index.
    pub fn k_nearest(&self, p: Point, k: usize) -> Vec<u32> {
        let mut best: Vec<(f64, u32)> = Vec::with_capacity(k + 1);
        if k > 0 {
            self.k_nearest_in(0, self.order.len(), p, k, &mut best);
        }
        best.into_iter().map(|b| b.1).collect()
    }

    fn k_nearest_in(&self, lo: usize, hi: usize, p: Point, k: usize, best: &mut Vec<(f64, u32)>) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        if self.live[mid] == 0 {
            return;
        }
        if best.len() == k {
            let worst = best[k - 1].0;
            if self.box_dist2(mid, p) > worst * worst * (1.0 + 1e-9) {
                return;
            }
        }
        if self.on[mid] {
            let idx = self.order[mid];
            let d = self.points[idx as usize].dist(p);
            let at = best.partition_point(|&(bd, bi)| bd < d || (bd == d && bi < idx));
            if at < k {
                best.insert(at, (d, idx));
                best.truncate(k);
            }
        }
        for (a, b) in self.children_nearest_first(lo, mid, hi, p) {
            self.k_nearest_in(a, b, p, k, best);
        }
    }

    /// Switches off every live point within `radius` of `p`, calling `f` with each.
    pub fn take_within(&mut self, p: Point, radius: f64, f: &mut impl FnMut(u32)) {
        let n = self.order.len();
        self.take_in(0, n, p, radius, f);
    }

    fn take_in(
        &mut self,
        lo: usize,
        hi: usize,
        p: Point,
        radius: f64,
        f: &mut impl FnMut(u32),
    ) -> u32 {
        if lo >= hi {
            return 0;
        }
        let mid = (lo + hi) / 2;
        if self.live[mid] == 0 || self.box_dist2(mid, p) > radius * radius * (1.0 + 1e-9) {
            return 0;
        }
        let mut taken = 0;
        if self.on[mid] {
            let idx = self.order[mid];
            if self.points[idx as usize].dist(p) <= radius {
                self.on[mid] = false;
                taken += 1;
                f(idx);
            }
        }
        taken += self.take_in(lo, mid, p, radius, f);
        taken += self.take_in(mid + 1, hi, p, radius, f);
        self.live[mid] -= taken;
        taken
    }
}

fn build(points: &[Point], order: &mut [u32], lo: usize, hi: usize, bbox: &mut [[f64; 4]]) {
    if lo >= hi {
        return;
    }
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for &i in &order[lo..hi] {
        let p = points[i as usize];
        b = [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)];
    }
    let mid = (lo + hi) / 2;
    let by_x = b[2] - b[0] >= b[3] - b[1];
    order[lo..hi].select_nth_unstable_by(mid - lo, |&a, &c| {
        let (pa, pc) = (points[a as usize], points[c as usize]);
        let (ka, kc) = if by_x { (pa.x, pc.x) } else { (pa.y, pc.y) };
        ka.total_cmp(&kc).then(a.cmp(&c))
    });
    bbox[mid] = b;
    build(points, order, lo, mid, bbox);
    build(points, order, mid + 1, hi, bbox);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> Vec<Point> {
        (0..200)
            .map(|k| Point::new(((k * 37) % 101) as f64 * 0.7, ((k * 53) % 89) as f64 * 1.3))
            .collect()
    }

    #[test]
    fn nearest_live_matches_a_linear_scan() {
        let pts = cloud();
        let mut t = KdTree::new(&pts);
        for k in (0..200).step_by(3) {
            t.remove(k);
        }
        for q in 0..50 {
            let p = Point::new(q as f64 * 1.9, 100.0 - q as f64 * 2.3);
            let want = (0..200u32)
                .filter(|k| k % 3 != 0 && pts[*k as usize].dist(p) <= 30.0)
                .min_by(|a, b| {
                    let (da, db) = (pts[*a as usize].dist(p), pts[*b as usize].dist(p));
                    da.total_cmp(&db).then(a.cmp(b))
                });
            assert_eq!(t.nearest_live(p, 30.0), want, "query {q}");
        }
    }

    #[test]
    fn k_nearest_matches_a_sort() {
        let pts = cloud();
        let t = KdTree::new(&pts);
        for q in 0..30 {
            let p = Point::new(q as f64 * 2.1, q as f64 * 3.7 % 90.0);
            let mut all: Vec<u32> = (0..200).collect();
            all.sort_by(|a, b| {
                let (da, db) = (pts[*a as usize].dist(p), pts[*b as usize].dist(p));
                da.total_cmp(&db).then(a.cmp(b))
            });
            assert_eq!(t.k_nearest(p, 5), all[..5].to_vec(), "query {q}");
        }
    }

    #[test]
    fn take_within_reports_each_point_once_until_reset() {
        let pts = cloud();
        let mut t = KdTree::new(&pts);
        let p = Point::new(35.0, 57.0);
        let mut got = Vec::new();
        t.take_within(p, 20.0, &mut |i| got.push(i));
        got.sort_unstable();
        let want: Vec<u32> = (0..200u32)
            .filter(|k| pts[*k as usize].dist(p) <= 20.0)
            .collect();
        assert_eq!(got, want);
        let mut again = 0;
        t.take_within(p, 20.0, &mut |_| again += 1);
        assert_eq!(again, 0);
        t.reset();
        t.take_within(p, 20.0, &mut |_| again += 1);
        assert_eq!(again, want.len());
    }
}

/// A segment tree of bounding boxes over a sequence of points (a path's waypoints): the point
/// nearest to a query among those with an index in a range, e.g. "the nearest waypoint still
/// ahead of the UGV".
pub struct PathIndex<'p> {
    points: &'p [Point],
    /// Node boxes, heap order (node 1 covers everything).
    bbox: Vec<[f64; 4]>,
    size: usize,
}

impl<'p> PathIndex<'p> {
    /// The index over `points` (in their order).
    pub fn new(points: &'p [Point]) -> Self {
        let size = points.len().next_power_of_two().max(1);
        let empty = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        let mut bbox = vec![empty; 2 * size];
        for (k, p) in points.iter().enumerate() {
            bbox[size + k] = [p.x, p.y, p.x, p.y];
        }
        for n in (1..size).rev() {
            let (a, b) = (bbox[2 * n], bbox[2 * n + 1]);
            bbox[n] = [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[2].max(b[2]),
                a[3].max(b[3]),
            ];
        }
        PathIndex { points, bbox, size }
    }

    /// The index in `lo..hi` of the point nearest to `p` (the lowest on ties), if the range is
    /// not empty.
    pub fn nearest_in(&self, p: Point, lo: usize, hi: usize) -> Option<usize> {
        let hi = hi.min(self.points.len());
        let mut best: Option<(f64, usize)> = None;
        self.search(1, 0, self.size, lo, hi, p, &mut best);
        best.map(|b| b.1)
    }

    #[allow(clippy::too_many_arguments)]
    fn search(
        &self,
        node: usize,
        n_lo: usize,
        n_hi: usize,
        lo: usize,
        hi: usize,
        p: Point,
        best: &mut Option<(f64, usize)>,
    ) {
        if n_hi <= lo || n_lo >= hi || n_lo >= self.points.len() {
            return;
        }
        let b = &self.bbox[node];
        let dx = (b[0] - p.x).max(0.0).max(p.x - b[2]);
        let dy = (b[1] - p.y).max(0.0).max(p.y - b[3]);
        if let Some((d, _)) = *best {
            if dx * dx + dy * dy > d * d * (1.0 + 1e-9) {
                return;
            }
        }
        if n_hi - n_lo == 1 {
            let d = self.points[n_lo].dist(p);
            if best.is_none_or(|(bd, bi)| d < bd || (d == bd && n_lo < bi)) {
                *best = Some((d, n_lo));
            }
            return;
        }
        let mid = (n_lo + n_hi) / 2;
        // Nearer half first.
        let near_left = {
            let (l, r) = (self.bbox[2 * node], self.bbox[2 * node + 1]);
            let d = |b: [f64; 4]| {
                let dx = (b[0] - p.x).max(0.0).max(p.x - b[2]);
                let dy = (b[1] - p.y).max(0.0).max(p.y - b[3]);
                dx * dx + dy * dy
            };
            d(l) <= d(r)
        };
        if near_left {
            self.search(2 * node, n_lo, mid, lo, hi, p, best);
            self.search(2 * node + 1, mid, n_hi, lo, hi, p, best);
        } else {
            self.search(2 * node + 1, mid, n_hi, lo, hi, p, best);
            self.search(2 * node, n_lo, mid, lo, hi, p, best);
        }
    }
}

#[cfg(test)]
mod path_index_tests {
    use super::*;

    #[test]
    fn nearest_in_a_range_matches_a_scan() {
        let pts: Vec<Point> = (0..137)
            .map(|k| Point::new(((k * 31) % 47) as f64, ((k * 17) % 29) as f64))
            .collect();
        let idx = PathIndex::new(&pts);
        for q in 0..40 {
            let p = Point::new(q as f64 * 1.3, 28.0 - q as f64 * 0.6);
            let lo = (q * 3) % 137;
            let want = (lo..137)
                .min_by(|&a, &b| pts[a].dist(p).total_cmp(&pts[b].dist(p)).then(a.cmp(&b)));
            assert_eq!(idx.nearest_in(p, lo, 137), want, "query {q}");
        }
        assert_eq!(idx.nearest_in(Point::new(0.0, 0.0), 137, 137), None);
    }
}
