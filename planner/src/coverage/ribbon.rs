//! Coverage of ribbon-like regions (rivers, roads, corridors) by lanes that follow their medial
//! axis, instead of straight lanes that turn every few metres across a winding or branching strip.
//!
//! The region is thinned to its skeleton (Zhang and Suen 1984); the skeleton becomes a graph
//! (junctions and ends are nodes, pixel chains between them are edges); spurs shorter than the
//! local width (boundary noise) are pruned. Each edge, smoothed, carries `n` lanes: offsets of its
//! polyline across the strip, spread over its local width (measured along the normals on each
//! side, since the skeleton need not sit in the middle of the pixels) so that consecutive lanes
//! are at most a footprint apart and the outer ones within half a footprint of the strip's edge;
//! `n` is set by the width 95% of the edge has (a junction widens a few points).
//! Lanes at an end of the strip are extended by the local half-width towards the end. A depth-
//! first walk over the graph sweeps each edge's lanes back and forth, entering every edge from the
//! node where it is first met and coming back to it (with one extra pass along the centre line
//! when `n` is odd), so the walk needs no graph to be a tree. For the UAV, `cross_ribbon_path`
//! sweeps the same skeleton across instead (lanes along its normals). Strips wider than
//! [`MAX_LANES`] footprints are not ribbons; the caller compares the result with the other
//! sweeps and keeps the shortest that covers the region.

use crate::coverage::coverage_path::{finished, transit, CoveragePath, Coverer};
use crate::map::grid::Mask;
use crate::map::morphology::squared_distance;
use agcvg_shared::{Mode, Point};

/// Widest strip, in footprints, swept as a ribbon.
pub const MAX_LANES: f64 = 8.0;

/// The 8 neighbours clockwise from north (Zhang and Suen's P2..P9).
const RING: [(i64, i64); 8] = [
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
];

/// Zhang-Suen thinning: the one-pixel-wide, 8-connected skeleton of `mask`.
fn thin(mask: &Mask) -> Vec<bool> {
    let g = mask.grid;
    let (w, h) = (g.width as i64, g.height as i64);
    let mut on: Vec<bool> = mask.bits().to_vec();
    let at = |on: &[bool], i: i64, j: i64| {
        i >= 0 && j >= 0 && i < w && j < h && on[(j * w + i) as usize]
    };
    let mut candidates: Vec<usize> = (0..on.len()).filter(|&k| on[k]).collect();
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut drop = Vec::new();
            for &k in &candidates {
                if !on[k] {
                    continue;
                }
                let (i, j) = ((k as i64) % w, (k as i64) / w);
                let n: [bool; 8] = RING.map(|(di, dj)| at(&on, i + di, j + dj));
                let b = n.iter().filter(|x| **x).count();
                if !(2..=6).contains(&b) {
                    continue;
                }
                let a = (0..8).filter(|&t| !n[t] && n[(t + 1) % 8]).count();
                if a != 1 {
                    continue;
                }
                let (p2, p4, p6, p8) = (n[0], n[2], n[4], n[6]);
                let ok = if pass == 0 {
                    !(p2 && p4 && p6) && !(p4 && p6 && p8)
                } else {
                    !(p2 && p4 && p8) && !(p2 && p6 && p8)
                };
                if ok {
                    drop.push(k);
                }
            }
            for &k in &drop {
                on[k] = false;
            }
            changed |= !drop.is_empty();
        }
        if !changed {
            break;
        }
        candidates.retain(|&k| on[k]);
    }
    on
}

/// A skeleton edge: the pixel centres of its chain, from one node to another.
struct Edge {
    a: usize,
    b: usize,
    points: Vec<Point>,
    /// Half-width of the strip at each point, metres.
    half: Vec<f64>,
}

/// The skeleton graph: nodes (pixel indices) and edges.
struct Graph {
    nodes: Vec<usize>,
    edges: Vec<Edge>,
}

impl Graph {
    /// The edges at each node.
    fn incident(&self) -> Vec<Vec<usize>> {
        let mut at_node = vec![Vec::new(); self.nodes.len()];
        for (k, e) in self.edges.iter().enumerate() {
            at_node[e.a].push(k);
            at_node[e.b].push(k);
        }
        at_node
    }

    /// Each node's number of edges (1 at a free end).
    fn degrees(&self) -> Vec<usize> {
        self.incident().iter().map(Vec::len).collect()
    }

    /// Where node `n` is, on `grid`.
    fn node_pos(&self, grid: crate::map::grid::Grid, n: usize) -> Point {
        grid.center(self.nodes[n] % grid.width, self.nodes[n] / grid.width)
    }
}

fn neighbours(k: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (i, j) = ((k % w) as i64, (k / w) as i64);
    (-1..=1i64)
        .flat_map(move |dj| (-1..=1i64).map(move |di| (i + di, j + dj)))
        .filter(move |&(x, y)| (x, y) != (i, j) && x >= 0 && y >= 0 && x < w as i64 && y < h as i64)
        .map(move |(x, y)| (y as usize) * w + x as usize)
}

/// Crossing number of pixel `k`: 0-to-1 transitions around its 8 neighbours (1 at an end, 2
/// inside a chain, 3 or more at a junction), staircase corners counted once.
fn crossings(skel: &[bool], k: usize, w: usize, h: usize) -> usize {
    let (i, j) = ((k % w) as i64, (k / w) as i64);
    let on = |(di, dj): (i64, i64)| {
        let (x, y) = (i + di, j + dj);
        x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && skel[(y as usize) * w + x as usize]
    };
    let n: [bool; 8] = RING.map(on);
    (0..8).filter(|&t| !n[t] && n[(t + 1) % 8]).count()
}

fn graph_of(skel: &[bool], mask: &Mask, half: &[f64]) -> Graph {
    let g = mask.grid;
    let (w, h) = (g.width, g.height);
    // Node pixels: ends and junctions; adjacent junction pixels are one node.
    let mut node_of = vec![usize::MAX; skel.len()];
    let mut nodes = Vec::new();
    for k in 0..skel.len() {
        if !skel[k] || node_of[k] != usize::MAX {
            continue;
        }
        let c = crossings(skel, k, w, h);
        if c == 2 {
            continue;
        }
        let id = nodes.len();
        nodes.push(k);
        node_of[k] = id;
        if c >= 3 {
            let mut stack = vec![k];
            while let Some(q) = stack.pop() {
                for m in neighbours(q, w, h) {
                    if skel[m] && node_of[m] == usize::MAX && crossings(skel, m, w, h) >= 3 {
                        node_of[m] = id;
                        stack.push(m);
                    }
                }
            }
        }
    }
    let centre = |k: usize| g.center(k % w, k / w);
    let mut used = vec![false; skel.len()];
    let mut edges = Vec::new();
    let trace = |start: usize,
                 first: usize,
                 nodes: &mut Vec<usize>,
                 node_of: &mut Vec<usize>,
                 used: &mut Vec<bool>|
     -> Edge {
        let a = node_of[start];
        let mut chain = vec![start, first];
        let mut cur = first;
        let mut prev = start;
        loop {
            if node_of[cur] != usize::MAX {
                break;
            }
            used[cur] = true;
            let cand: Vec<usize> = neighbours(cur, w, h)
                .filter(|&m| {
                    skel[m]
                        && m != prev
                        && (node_of[m] != usize::MAX && node_of[m] != a
                            || node_of[m] == a && chain.len() > 3
                            || node_of[m] == usize::MAX && !used[m])
                })
                .collect();
            // A node next to us ends the edge; otherwise go on, diagonally past a staircase.
            let next = cand
                .iter()
                .copied()
                .find(|&m| node_of[m] != usize::MAX)
                .or_else(|| {
                    cand.iter().copied().max_by(|&x, &y| {
                        let (px, py) = (centre(prev), centre(cur));
                        let _ = py;
                        centre(x)
                            .dist(px)
                            .total_cmp(&centre(y).dist(px))
                            .then(y.cmp(&x))
                    })
                });
            match next {
                Some(m) => {
                    for &o in &cand {
                        if o != m && node_of[o] == usize::MAX {
                            used[o] = true;
                        }
                    }
                    prev = cur;
                    cur = m;
                    chain.push(m);
                }
                None => {
                    // A chain whose last pixels another chain's staircase took stops a pixel
                    // or two short of its junction: it ends there, not at a new free end.
                    let (ci, cj) = ((cur % w) as i64, (cur / w) as i64);
                    let near = (-2..=2i64)
                        .flat_map(|dj| (-2..=2i64).map(move |di| (ci + di, cj + dj)))
                        .filter(|&(x, y)| x >= 0 && y >= 0 && x < w as i64 && y < h as i64)
                        .map(|(x, y)| y as usize * w + x as usize)
                        .find(|&m| {
                            m != cur
                                && node_of[m] != usize::MAX
                                && (node_of[m] != a || chain.len() > 3)
                        });
                    match near {
                        Some(m) => {
                            chain.push(m);
                            cur = m;
                        }
                        None => {
                            node_of[cur] = nodes.len();
                            nodes.push(cur);
                        }
                    }
                }
            }
        }
        Edge {
            a,
            b: node_of[cur],
            points: chain.iter().map(|&k| centre(k)).collect(),
            half: chain.iter().map(|&k| half[k]).collect(),
        }
    };
    for k in 0..skel.len() {
        if node_of[k] == usize::MAX {
            continue;
        }
        let firsts: Vec<usize> = neighbours(k, w, h)
            .filter(|&m| skel[m] && node_of[m] == usize::MAX && !used[m])
            .collect();
        for f in firsts {
            if !used[f] {
                edges.push(trace(k, f, &mut nodes, &mut node_of, &mut used));
            }
        }
    }
    // Loops without any node (a ring-shaped region): cut at their first pixel.
    for k in 0..skel.len() {
        if skel[k] && !used[k] && node_of[k] == usize::MAX {
            node_of[k] = nodes.len();
            nodes.push(k);
            if let Some(f) =
                neighbours(k, w, h).find(|&m| skel[m] && !used[m] && node_of[m] == usize::MAX)
            {
                edges.push(trace(k, f, &mut nodes, &mut node_of, &mut used));
            }
        }
    }
    Graph { nodes, edges }
}

/// Drops spurs: edges with a free end shorter than the strip is wide there.
fn prune(g: &mut Graph) {
    for _ in 0..3 {
        let deg = g.degrees();
        let before = g.edges.len();
        let keep: Vec<bool> = g
            .edges
            .iter()
            .map(|e| {
                let free = deg[e.a] == 1 || deg[e.b] == 1;
                let both_free = deg[e.a] == 1 && deg[e.b] == 1;
                let len: f64 = e.points.windows(2).map(|p| p[0].dist(p[1])).sum();
                let wide = 2.0 * e.half.iter().copied().fold(0.0, f64::max);
                both_free || !free || len >= wide
            })
            .collect();
        let mut k = 0;
        g.edges.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        if g.edges.len() == before {
            break;
        }
    }
}

/// Moving average over `r` points each side, the ends kept.
fn smooth(p: &[Point], r: usize) -> Vec<Point> {
    let n = p.len();
    (0..n)
        .map(|i| {
            if i == 0 || i == n - 1 {
                return p[i];
            }
            let k = r.min(i).min(n - 1 - i);
            let s = p[i - k..=i + k]
                .iter()
                .fold(Point::new(0.0, 0.0), |a, &b| a + b);
            s * (1.0 / (2 * k + 1) as f64)
        })
        .collect()
}

/// The lanes of one edge, each from its `a` end to its `b` end.
fn lanes(e: &Edge, footprint: f64, ends: (bool, bool), region: &Mask) -> Vec<Vec<Point>> {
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

/// The pruned skeleton graph of `region`, or `None` when the region is wider than
/// [`MAX_LANES`] footprints somewhere (not a ribbon) or thins to nothing.
fn skeleton(region: &Mask, footprint: f64) -> Option<Graph> {
    let g = region.grid;
    let r = g.resolution;
    let outside: Vec<bool> = region.bits().iter().map(|b| !b).collect();
    let half: Vec<f64> = squared_distance(&outside, g.width, g.height)
        .iter()
        .map(|d| ((d.sqrt() - 1.0) * r).max(0.0))
        .collect();
    let widest = region
        .bits()
        .iter()
        .zip(&half)
        .filter(|(b, _)| **b)
        .map(|(_, h)| *h)
        .fold(0.0, f64::max);
    if 2.0 * widest > MAX_LANES * footprint {
        return None;
    }
    let skel = thin(region);
    let mut graph = graph_of(&skel, region, &half);
    prune(&mut graph);
    if graph.edges.is_empty() {
        return None;
    }
    tracing::debug!(
        nodes = graph.nodes.len(),
        edges = graph.edges.len(),
        lengths = ?graph.edges.iter().map(|e| e.points.len()).collect::<Vec<_>>(),
        "ribbon skeleton"
    );
    Some(graph)
}

/// The ribbon coverage path of `region`, if it is a ribbon (no wider than [`MAX_LANES`]
/// footprints anywhere) and every lane stays where the vehicle may go.
pub fn ribbon_path(
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    start: Point,
) -> Option<CoveragePath> {
    // The ground's specks and spurs would each grow a skeleton branch: work on it opened by a
    // quarter footprint (lanes stay inside; coverage is measured on all of it).
    let whole = region;
    let smooth;
    let region = match coverer {
        Coverer::Ugv { .. } => {
            smooth = crate::map::morphology::open(region, footprint / 4.0);
            &smooth
        }
        Coverer::Uav => region,
    };
    let graph = skeleton(region, footprint)?;
    let g = region.grid;
    let deg = graph.degrees();
    let all_lanes: Vec<Vec<Vec<Point>>> = graph
        .edges
        .iter()
        .map(|e| lanes(e, footprint, (deg[e.a] == 1, deg[e.b] == 1), region))
        .collect();
    // Depth-first walk over the edges from the node nearest the start; other components after.
    let at_node = graph.incident();
    let node_pos = |n: usize| graph.node_pos(g, n);
    let mut done = vec![false; graph.edges.len()];
    let mut visited = vec![false; graph.nodes.len()];
    let mut pieces: Vec<(Vec<Point>, Mode)> = Vec::new();
    let mut here = start;
    loop {
        let next = (0..graph.nodes.len())
            .filter(|&n| !visited[n] && at_node[n].iter().any(|&e| !done[e]))
            .min_by(|&x, &y| {
                node_pos(x)
                    .dist(here)
                    .total_cmp(&node_pos(y).dist(here))
                    .then(x.cmp(&y))
            });
        let Some(root) = next else { break };
        visited[root] = true;
        let first_piece = pieces.len();
        // Frames: (node, next of its edges to try, what to fly when going back to the parent).
        let mut stack: Vec<(usize, usize, Vec<(Vec<Point>, Mode)>)> = vec![(root, 0, Vec::new())];
        while let Some(top) = stack.last_mut() {
            let n = top.0;
            if top.1 >= at_node[n].len() {
                let (_, _, back) = stack.pop().expect("a frame");
                pieces.extend(back);
                continue;
            }
            let ek = at_node[n][top.1];
            top.1 += 1;
            if std::mem::replace(&mut done[ek], true) {
                continue;
            }
            let e = &graph.edges[ek];
            let forward = e.a == n;
            let other = if forward { e.b } else { e.a };
            let lanes = &all_lanes[ek];
            let nl = lanes.len();
            // Lane k runs away from `n` when k is even.
            let pass = |k: usize, away: bool| {
                let mut v = lanes[k].clone();
                if away != forward {
                    v.reverse();
                }
                v
            };
            let centre = nl / 2;
            if visited[other] {
                for k in 0..nl {
                    pieces.push((pass(k, k % 2 == 0), Mode::Cover));
                }
                if nl % 2 == 1 {
                    pieces.push((pass(centre, false), Mode::Drive));
                }
                continue;
            }
            // Out with an odd number of passes, the subtree at `other`, then back.
            let out = if nl % 2 == 1 { nl } else { nl - 1 };
            for k in 0..out {
                pieces.push((pass(k, k % 2 == 0), Mode::Cover));
            }
            let back = if nl % 2 == 1 {
                vec![(pass(centre, false), Mode::Drive)]
            } else {
                vec![(pass(nl - 1, false), Mode::Cover)]
            };
            visited[other] = true;
            stack.push((other, 0, back));
        }
        // The walk ends where its last lane ends: the passes back along centre lines after it
        // lead nowhere.
        while pieces.len() > first_piece && pieces.last().is_some_and(|p| p.1 == Mode::Drive) {
            pieces.pop();
        }
        here = pieces
            .last()
            .and_then(|p| p.0.last().copied())
            .unwrap_or(here);
    }
    assemble(whole, footprint, coverer, pieces)
}

/// How far the part of the map where `inside` holds reaches from `p` along the unit vector `n`,
/// in steps of `q`, at most `cap`.
fn reach_along(inside: &dyn Fn(Point) -> bool, q: f64, p: Point, n: Point, cap: f64) -> f64 {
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
fn beyond_end(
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

/// Each pixel of `region` given to the skeleton edge nearest it over the region (a breadth-first
/// geodesic partition from the edges' chains); `u32::MAX` where no edge reaches.
fn territories(region: &Mask, graph: &Graph) -> Vec<u32> {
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
struct Axis {
    points: Vec<Point>,
    normals: Vec<Point>,
    half: Vec<f64>,
    arc: Vec<f64>,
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
const GAP: f64 = 0.98;

/// Which gaps beside a lane's end its neighbours' step-overs leave open: `(forward, backward)`
/// along the edge. Lane `i` runs from its `A` end to its `B` end when `i` is even, so the
/// step-over after it is at `B` for even `i` and at `A` for odd `i`; the first and the last lane
/// have open strip ends behind and before them.
fn open_gaps(i: usize, side_a: bool, first: bool, last: bool) -> (bool, bool) {
    let forward = side_a != (i % 2 == 1);
    (forward || last, !forward || first)
}

/// The lane across the strip at arc length `t` (lane number `i`): its two ends, `A` on the
/// right of the edge's direction and `B` on its left. At a step-over an end may stop half a
/// footprint short of the deepest pixel centre of the territory there (the step-over sweeps the
/// rest); where the gap beside it is open the disc round the end must reach each pixel centre
/// of that gap itself, up to the middle between the lanes.
fn across(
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
struct Land<'a> {
    region: &'a Mask,
    owner: &'a [u32],
    edge: u32,
}

impl Land<'_> {
    fn inside(&self, p: Point) -> bool {
        let g = self.region.grid;
        g.pixel_of(p)
            .is_some_and(|(i, j)| self.owner[j * g.width + i] == self.edge)
    }
}

/// Distance of `q` from the line through `a` and `b` (from `a` when they coincide).
fn off_line(q: Point, a: Point, b: Point) -> f64 {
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
fn cross_lanes(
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

fn assemble(
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    pieces: Vec<(Vec<Point>, Mode)>,
) -> Option<CoveragePath> {
    let mut router = coverer.router();
    let mut path = coverer.start_path();
    for (pts, mode) in pieces {
        let Some(&first) = pts.first() else { continue };
        if transit(&mut path, first, coverer, router.as_mut()).is_none() {
            tracing::debug!(from = ?path.end(), to = ?first, "ribbon: no drive between lanes");
            return None;
        }
        let mode = match coverer {
            Coverer::Uav => Mode::Cover,
            Coverer::Ugv { .. } => mode,
        };
        for p in &pts[1..] {
            let from = path.end().expect("the path has begun");
            match coverer {
                // Where a lane would cut a corner of the ground, drive round it.
                Coverer::Ugv { traversable, .. } if !traversable.segment_inside(from, *p) => {
                    let route = router.as_mut().and_then(|r| r.route(from, *p))?;
                    for q in route.into_iter().skip(1) {
                        path.line_to(q, mode);
                    }
                }
                _ => path.line_to(*p, mode),
            }
        }
    }
    finished(path, region, footprint, coverer, f64::NAN, 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::Grid;

    fn strip(w: usize, h: usize, width: f64) -> Mask {
        let g = Grid {
            width: w,
            height: h,
            resolution: 1.0,
        };
        let mut m = Mask::empty(g);
        for j in 0..h {
            for i in 0..w {
                let c = g.center(i, j);
                let yc = h as f64 / 2.0 + 25.0 * (c.x / 40.0).sin();
                m.set(
                    i,
                    j,
                    (c.y - yc).abs() < width / 2.0 && c.x > 3.0 && c.x < w as f64 - 3.0,
                );
            }
        }
        m
    }

    #[test]
    fn a_winding_strip_is_swept_along_its_axis() {
        let m = strip(300, 90, 20.0);
        let skel = thin(&m);
        let outside: Vec<bool> = m.bits().iter().map(|b| !b).collect();
        let half: Vec<f64> = squared_distance(&outside, 300, 90)
            .iter()
            .map(|d| d.sqrt() - 1.0)
            .collect();
        let mut g = graph_of(&skel, &m, &half);
        prune(&mut g);
        assert!(g.edges.len() <= 3, "{} edges", g.edges.len());
        let p = ribbon_path(&m, 5.0, &Coverer::Uav, Point::new(0.0, 45.0)).unwrap();
        let ideal = m.count() as f64 / 5.0;
        assert!(p.coverage >= 0.995, "coverage {}", p.coverage);
        assert!(
            p.path.length() < 1.25 * ideal,
            "length {} ideal {ideal}",
            p.path.length()
        );
    }

    /// A river 24 m wide from west to east with a tributary 14 m wide joining it from the
    /// north-east, on a 1 m grid.
    fn river_with_tributary() -> Mask {
        let g = Grid {
            width: 400,
            height: 200,
            resolution: 1.0,
        };
        let mut m = Mask::empty(g);
        for j in 0..g.height {
            for i in 0..g.width {
                let c = g.center(i, j);
                let yc = 60.0 + 20.0 * (c.x / 70.0).sin();
                let main = c.x > 5.0 && c.x < 395.0 && (c.y - yc).abs() < 12.0;
                let yt = 60.0 + 20.0 * (200.0f64 / 70.0).sin() + (c.x - 200.0) * 0.9;
                let trib = c.x > 200.0 && c.y < 190.0 && (c.y - yt).abs() < 7.0;
                m.set(i, j, main || trib);
            }
        }
        m
    }

    #[test]
    fn a_tributary_stays_joined_to_its_river_in_the_skeleton() {
        let m = river_with_tributary();
        let g = skeleton(&m, 4.0).expect("a ribbon");
        let deg = g.degrees();
        assert!(deg.contains(&3), "no junction: degrees {deg:?}");
        assert_eq!(
            deg.iter().filter(|&&d| d == 1).count(),
            3,
            "free ends: degrees {deg:?}"
        );
        // One component: the edges join every node.
        let mut seen = vec![false; g.nodes.len()];
        let mut stack = vec![g.edges[0].a];
        while let Some(n) = stack.pop() {
            if std::mem::replace(&mut seen[n], true) {
                continue;
            }
            for e in &g.edges {
                if e.a == n {
                    stack.push(e.b);
                }
                if e.b == n {
                    stack.push(e.a);
                }
            }
        }
        assert!(seen.iter().all(|s| *s), "more than one component");
    }

    #[test]
    fn lanes_across_a_winding_river_cost_little_more_than_its_area() {
        for (m, fp) in [(strip(300, 90, 20.0), 5.0), (river_with_tributary(), 4.0)] {
            let p = cross_ribbon_path(&m, fp, Point::new(0.0, 45.0)).expect("a path");
            let ideal = m.count() as f64 * m.grid.resolution.powi(2) / fp;
            assert!(p.coverage >= 0.99, "coverage {}", p.coverage);
            assert!(
                p.path.length() < 1.2 * ideal,
                "length {} ideal {ideal}",
                p.path.length()
            );
        }
    }
}
