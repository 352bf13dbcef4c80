//! Sweeping a ribbon across (the UAV): lanes along the skeleton's normals, each edge over the
//! territory of the region nearest it.

use super::skeleton::{neighbours, skeleton, smooth, Edge, Graph};
use super::*;

/// Each pixel of `region` given to the skeleton edge nearest it over the region (a breadth-first
/// geodesic partition from the edges' chains); `u32::MAX` where no edge reaches.
pub(super) fn territories(region: &Mask, graph: &Graph) -> Vec<u32> {
    let g = region.grid;
    let (w, h) = (g.width, g.height);
    let mut owner = vec![u32::MAX; w * h];
    let mut queue = std::collections::VecDeque::new();
    for (k, e) in graph.edges.iter().enumerate() {
        for p in &e.points {
            if let Some((i, j)) = g.pixel_of(*p) {
                let at = j * w + i;
                if owner[at] == u32::MAX && region.bits()[at] {
                    owner[at] = k as u32;
                    queue.push_back(at);
                }
            }
        }
    }
    while let Some(at) = queue.pop_front() {
        for m in neighbours(at, w, h) {
            if owner[m] == u32::MAX && region.bits()[m] {
                owner[m] = owner[at];
                queue.push_back(m);
            }
        }
    }
    owner
}

/// An edge's smoothed centre line with its unit normals and half-widths, extended at its free
/// ends along its direction to where the strip ends; `arc` is the length along it at each point.
pub(super) struct Axis {
    pub(super) points: Vec<Point>,
    pub(super) normals: Vec<Point>,
    pub(super) half: Vec<f64>,
    pub(super) arc: Vec<f64>,
}

impl Axis {
    fn new(e: &Edge, ends: (bool, bool), region: &Mask) -> Option<Axis> {
        let r = region.grid.resolution;
        let hmax = e.half.iter().copied().fold(r, f64::max);
        let hw = (hmax / r).round().max(2.0) as usize;
        let mut points = smooth(&e.points, 2);
        let mut half = e.half.clone();
        // Thinning bends a free end towards a corner of the strip's end: cut the last half-width
        // of it, and let the extension below carry the edge's direction on to the end.
        let mut sorted = e.half.clone();
        sorted.sort_by(f64::total_cmp);
        let hmed = sorted[sorted.len() / 2];
        let total: f64 = points.windows(2).map(|w| w[0].dist(w[1])).sum();
        let trim = hmed.min(0.3 * total);
        for (free, at_start) in [(ends.0, true), (ends.1, false)] {
            if !free {
                continue;
            }
            let mut run = 0.0;
            while points.len() > 2 {
                let l = points.len();
                let (x, y) = if at_start {
                    (points[0], points[1])
                } else {
                    (points[l - 1], points[l - 2])
                };
                run += x.dist(y);
                if run > trim {
                    break;
                }
                if at_start {
                    points.remove(0);
                    half.remove(0);
                } else {
                    points.pop();
                    half.pop();
                }
            }
        }
        let m = points.len();
        if m < 2 {
            return None;
        }
        let normal_at = |pts: &[Point], i: usize| {
            let (a, b) = (pts[i.saturating_sub(hw)], pts[(i + hw).min(pts.len() - 1)]);
            let d = b - a;
            let l = d.norm().max(1e-12);
            Point::new(-d.y / l, d.x / l)
        };
        let mut normals: Vec<Point> = (0..m).map(|i| normal_at(&points, i)).collect();
        // On past a free end while the strip goes on (the skeleton stops about a half-width short).
        for (free, at_start) in [(ends.0, true), (ends.1, false)] {
            if !free {
                continue;
            }
            let l = points.len();
            let Some(q) = beyond_end(&points, hw, at_start, region, 0.25 * r, 4.0 * hmax) else {
                continue;
            };
            if at_start {
                points.insert(0, q);
                normals.insert(0, normals[0]);
                half.insert(0, half[0]);
            } else {
                points.push(q);
                normals.push(normals[l - 1]);
                half.push(half[l - 1]);
            }
        }
        let mut arc = vec![0.0];
        for w in points.windows(2) {
            arc.push(arc.last().copied().unwrap_or(0.0) + w[0].dist(w[1]));
        }
        Some(Axis {
            points,
            normals,
            half,
            arc,
        })
    }

    fn length(&self) -> f64 {
        self.arc.last().copied().unwrap_or(0.0)
    }

    /// Point, unit normal and half-width at arc length `t`.
    fn at(&self, t: f64) -> (Point, Point, f64) {
        let k = self
            .arc
            .partition_point(|&a| a <= t)
            .clamp(1, self.arc.len() - 1);
        let (a0, a1) = (self.arc[k - 1], self.arc[k]);
        let f = if a1 > a0 {
            ((t - a0) / (a1 - a0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p = self.points[k - 1].lerp(self.points[k], f);
        let n = self.normals[k - 1].lerp(self.normals[k], f);
        let n = n * (1.0 / n.norm().max(1e-12));
        let h = self.half[k - 1] + f * (self.half[k] - self.half[k - 1]);
        (p, n, h)
    }
}

/// Largest distance between neighbouring lanes across a ribbon, in footprints.
pub(super) const GAP: f64 = 0.98;

/// Which gaps beside a lane's end its neighbours' step-overs leave open: `(forward, backward)`
/// along the edge. Lane `i` runs from its `A` end to its `B` end when `i` is even, so the
/// step-over after it is at `B` for even `i` and at `A` for odd `i`; the first and the last lane
/// have open strip ends behind and before them.
pub(super) fn open_gaps(i: usize, side_a: bool, first: bool, last: bool) -> (bool, bool) {
    let forward = side_a != (i % 2 == 1);
    (forward || last, !forward || first)
}

/// The lane across the strip at arc length `t` (lane number `i`): its two ends, `A` on the
/// right of the edge's direction and `B` on its left. At a step-over an end may stop half a
/// footprint short of the deepest pixel centre of the territory there (the step-over sweeps the
/// rest); where the gap beside it is open the disc round the end must reach each pixel centre
/// of that gap itself, up to the middle between the lanes.
pub(super) fn across(
    axis: &Axis,
    t: f64,
    footprint: f64,
    land: &Land,
    i: usize,
    (first, last): (bool, bool),
) -> (Point, Point) {
    let (p, n, h) = axis.at(t);
    let tangent = Point::new(n.y, -n.x);
    // A normal through a junction would run on along the other branch: at most 1.5 half-widths.
    let cap = 1.5 * h + footprint;
    let g = land.region.grid;
    let r = g.resolution;
    let inside = |q: Point| land.inside(q);
    let radius = 0.5 * footprint;
    let half_gap = 0.5 * GAP * footprint;
    let end = |side: f64| {
        let dir = n * side;
        let reach = reach_along(&inside, 0.25 * r, p, dir, cap);
        let (open_fwd, open_bwd) = open_gaps(i, side < 0.0, first, last);
        let tip = p + dir * reach;
        let span = (radius / r).ceil() as i64 + 1;
        let Some((ci, cj)) = g.pixel_of(tip) else {
            return (reach - radius).max(0.0);
        };
        let mut need = (reach - radius).max(0.0);
        for dj in -span..=span {
            for di in -span..=span {
                let (x, y) = (ci as i64 + di, cj as i64 + dj);
                if x < 0 || y < 0 || x >= g.width as i64 || y >= g.height as i64 {
                    continue;
                }
                let c = g.center(x as usize, y as usize);
                if !land.inside(c) {
                    continue;
                }
                let v = c - p;
                let depth = v.x * dir.x + v.y * dir.y;
                if depth > reach + r {
                    continue;
                }
                let along = v.x * tangent.x + v.y * tangent.y;
                let open = if along >= 0.0 { open_fwd } else { open_bwd };
                let a = along.abs();
                let short = if open {
                    if a > half_gap {
                        continue;
                    }
                    (radius * radius - a * a).sqrt()
                } else {
                    if a > radius {
                        continue;
                    }
                    radius
                };
                need = need.max(depth - short);
            }
        }
        need.clamp(0.0, reach)
    };
    let (left, right) = (end(-1.0), end(1.0));
    (p - n * left, p + n * right)
}

/// The territory of one skeleton edge: the pixels of the region nearer it than any other edge.
pub(super) struct Land<'a> {
    pub(super) region: &'a Mask,
    pub(super) owner: &'a [u32],
    pub(super) edge: u32,
}

impl Land<'_> {
    fn inside(&self, p: Point) -> bool {
        let g = self.region.grid;
        g.pixel_of(p)
            .is_some_and(|(i, j)| self.owner[j * g.width + i] == self.edge)
    }
}

/// Distance of `q` from the line through `a` and `b` (from `a` when they coincide).
pub(super) fn off_line(q: Point, a: Point, b: Point) -> f64 {
    let d = b - a;
    let l = d.norm();
    if l < 1e-9 {
        return q.dist(a);
    }
    ((q - a).x * d.y - (q - a).y * d.x).abs() / l
}

/// Lanes across one edge from its `a` end to its `b` end, each as its two ends, spaced so that
/// neighbours are at most a footprint apart at both ends and in the middle (closer on the
/// outside of a bend).
pub(super) fn cross_lanes(
    axis: &Axis,
    footprint: f64,
    ends: (bool, bool),
    land: &Land,
) -> Vec<(Point, Point)> {
    let len = axis.length();
    let gap = GAP * footprint;
    let t0 = if ends.0 {
        (0.5 * footprint).min(0.5 * len)
    } else {
        0.0
    };
    let t1 = if ends.1 {
        (len - 0.5 * footprint).max(t0)
    } else {
        len
    };
    let mut t = t0;
    let mut lanes = vec![across(axis, t, footprint, land, 0, (true, t >= t1 - 1e-9))];
    while t < t1 - 1e-9 {
        let (a, b) = *lanes.last().expect("a lane");
        let i = lanes.len();
        let lane_at = |d: f64| {
            let tn = (t + d).min(t1);
            let (c, e) = across(axis, tn, footprint, land, i, (false, tn >= t1 - 1e-9));
            let mid = c.lerp(e, 0.5);
            let sep = off_line(c, a, b)
                .max(off_line(e, a, b))
                .max(off_line(mid, a, b));
            (tn, (c, e), sep <= gap)
        };
        // The longest step (to a hundredth of a footprint) whose lane is close enough.
        let mut next = lane_at(gap);
        if !next.2 {
            let (mut lo, mut hi) = (0.2 * footprint, gap);
            next = lane_at(lo);
            while hi - lo > 0.01 * footprint {
                let m = 0.5 * (lo + hi);
                let c = lane_at(m);
                if c.2 {
                    lo = m;
                    next = c;
                } else {
                    hi = m;
                }
            }
        }
        t = next.0;
        lanes.push(next.1);
    }
    lanes
}

/// The ribbon swept across: lanes across the strip, spaced a footprint along its skeleton, so
/// that a strip a few footprints wide costs its area over the footprint plus the turns, whatever
/// its width does (lanes along it pay for a whole lane where the width needs a fraction of one).
/// A depth-first walk sweeps each edge away from the node it is reached from, its largest
/// subtree last, and comes back along the centre line of every edge but those on the way to
/// where the walk ends. UAV only: a UGV would turn every footprint.
pub fn cross_ribbon_path(region: &Mask, footprint: f64, start: Point) -> Option<CoveragePath> {
    let graph = skeleton(region, footprint)?;
    let g = region.grid;
    let nn = graph.nodes.len();
    let deg = graph.degrees();
    let axes: Vec<Option<Axis>> = graph
        .edges
        .iter()
        .map(|e| Axis::new(e, (deg[e.a] == 1, deg[e.b] == 1), region))
        .collect();
    let owner = territories(region, &graph);
    let lanes: Vec<Vec<(Point, Point)>> = graph
        .edges
        .iter()
        .zip(&axes)
        .enumerate()
        .map(|(k, (e, a))| match a {
            Some(a) => {
                let land = Land {
                    region,
                    owner: &owner,
                    edge: k as u32,
                };
                cross_lanes(a, footprint, (deg[e.a] == 1, deg[e.b] == 1), &land)
            }
            None => Vec::new(),
        })
        .collect();
    let weight: Vec<f64> = axes
        .iter()
        .map(|a| a.as_ref().map_or(0.0, Axis::length))
        .collect();
    let at_node = graph.incident();
    let node_pos = |n: usize| graph.node_pos(g, n);
    let other = |k: usize, n: usize| {
        let e = &graph.edges[k];
        if e.a == n {
            e.b
        } else {
            e.a
        }
    };
    let mut visited = vec![false; nn];
    let mut pieces: Vec<(Vec<Point>, Mode)> = Vec::new();
    let mut here = start;
    loop {
        let Some(root) = (0..nn)
            .filter(|&n| !visited[n] && !at_node[n].is_empty())
            .min_by(|&x, &y| {
                node_pos(x)
                    .dist(here)
                    .total_cmp(&node_pos(y).dist(here))
                    .then(x.cmp(&y))
            })
        else {
            break;
        };
        // The depth-first tree from the root: each node's tree edges to its children; the other
        // edges (a loop round an island) are swept from the node where they are first met.
        visited[root] = true;
        let mut order = vec![root];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); nn];
        let mut loops: Vec<Vec<usize>> = vec![Vec::new(); nn];
        let mut used = vec![false; graph.edges.len()];
        let mut stack = vec![(root, 0usize)];
        while let Some(top) = stack.last_mut() {
            let n = top.0;
            let Some(&k) = at_node[n].get(top.1) else {
                stack.pop();
                continue;
            };
            top.1 += 1;
            if std::mem::replace(&mut used[k], true) {
                continue;
            }
            let c = other(k, n);
            if visited[c] {
                loops[n].push(k);
            } else {
                visited[c] = true;
                children[n].push(k);
                order.push(c);
                stack.push((c, 0));
            }
        }
        // Subtree weights (edge lengths), children before parents.
        let mut sub = vec![0.0; nn];
        for &n in order.iter().rev() {
            sub[n] += loops[n].iter().map(|&k| weight[k]).sum::<f64>();
            for &k in &children[n] {
                let c = other(k, n);
                sub[n] += weight[k] + sub[c];
            }
        }
        let away = |k: usize, n: usize| -> Vec<(Vec<Point>, Mode)> {
            // Lane i runs A to B when i is even (the step-overs `across` expects); from the b
            // end the same lanes run backwards, which keeps every step-over where it was.
            let mut ls: Vec<(Vec<Point>, Mode)> = lanes[k]
                .iter()
                .enumerate()
                .map(|(i, &(a, b))| {
                    let v = if i % 2 == 0 { vec![a, b] } else { vec![b, a] };
                    (v, Mode::Cover)
                })
                .collect();
            if graph.edges[k].a != n {
                ls.reverse();
                for l in &mut ls {
                    l.0.reverse();
                }
            }
            ls
        };
        // Back along edge `k`'s centre line to node `n`.
        let back = |k: usize, n: usize| -> (Vec<Point>, Mode) {
            let mut v = axes[k].as_ref().map_or_else(Vec::new, |a| a.points.clone());
            if graph.edges[k].a == n {
                v.reverse();
            }
            (v, Mode::Drive)
        };
        // Emit: at a node, loops first, then the children, lightest first; back along each.
        let first_piece = pieces.len();
        let mut frames: Vec<(usize, Vec<usize>, Option<usize>)> = Vec::new();
        let sorted = |n: usize| {
            let mut ks = children[n].clone();
            ks.sort_by(|&x, &y| {
                (weight[x] + sub[other(x, n)])
                    .total_cmp(&(weight[y] + sub[other(y, n)]))
                    .then(x.cmp(&y))
            });
            ks.reverse();
            ks
        };
        for &k in &loops[root] {
            pieces.extend(away(k, root));
            pieces.push(back(k, root));
        }
        frames.push((root, sorted(root), None));
        while let Some(top) = frames.last_mut() {
            let n = top.0;
            match top.1.pop() {
                Some(k) => {
                    let c = other(k, n);
                    pieces.extend(away(k, n));
                    for &l in &loops[c] {
                        pieces.extend(away(l, c));
                        pieces.push(back(l, c));
                    }
                    frames.push((c, sorted(c), Some(k)));
                }
                None => {
                    let (n, _, via) = frames.pop().expect("a frame");
                    if let Some(k) = via {
                        pieces.push(back(k, other(k, n)));
                    }
                }
            }
        }
        while pieces.len() > first_piece && pieces.last().is_some_and(|p| p.1 == Mode::Drive) {
            pieces.pop();
        }
        here = pieces
            .last()
            .and_then(|p| p.0.last().copied())
            .unwrap_or(here);
    }
    assemble(region, footprint, &Coverer::Uav, pieces)
}
