//! The strip's skeleton: Zhang-Suen thinning, the graph of its junctions, ends and the pixel
//! chains between them, spurs pruned, chains smoothed.

use super::*;

/// The 8 neighbours clockwise from north (Zhang and Suen's P2..P9).
pub(super) const RING: [(i64, i64); 8] = [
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
pub(super) fn thin(mask: &Mask) -> Vec<bool> {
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
pub(super) struct Edge {
    pub(super) a: usize,
    pub(super) b: usize,
    pub(super) points: Vec<Point>,
    /// Half-width of the strip at each point, metres.
    pub(super) half: Vec<f64>,
}

/// The skeleton graph: nodes (pixel indices) and edges.
pub(super) struct Graph {
    pub(super) nodes: Vec<usize>,
    pub(super) edges: Vec<Edge>,
}

impl Graph {
    /// The edges at each node.
    pub(super) fn incident(&self) -> Vec<Vec<usize>> {
        let mut at_node = vec![Vec::new(); self.nodes.len()];
        for (k, e) in self.edges.iter().enumerate() {
            at_node[e.a].push(k);
            at_node[e.b].push(k);
        }
        at_node
    }

    /// Each node's number of edges (1 at a free end).
    pub(super) fn degrees(&self) -> Vec<usize> {
        self.incident().iter().map(Vec::len).collect()
    }

    /// Where node `n` is, on `grid`.
    pub(super) fn node_pos(&self, grid: crate::map::grid::Grid, n: usize) -> Point {
        grid.center(self.nodes[n] % grid.width, self.nodes[n] / grid.width)
    }
}

pub(super) fn neighbours(k: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (i, j) = ((k % w) as i64, (k / w) as i64);
    (-1..=1i64)
        .flat_map(move |dj| (-1..=1i64).map(move |di| (i + di, j + dj)))
        .filter(move |&(x, y)| (x, y) != (i, j) && x >= 0 && y >= 0 && x < w as i64 && y < h as i64)
        .map(move |(x, y)| (y as usize) * w + x as usize)
}

/// Crossing number of pixel `k`: 0-to-1 transitions around its 8 neighbours (1 at an end, 2
/// inside a chain, 3 or more at a junction), staircase corners counted once.
pub(super) fn crossings(skel: &[bool], k: usize, w: usize, h: usize) -> usize {
    let (i, j) = ((k % w) as i64, (k / w) as i64);
    let on = |(di, dj): (i64, i64)| {
        let (x, y) = (i + di, j + dj);
        x >= 0 && y >= 0 && x < w as i64 && y < h as i64 && skel[(y as usize) * w + x as usize]
    };
    let n: [bool; 8] = RING.map(on);
    (0..8).filter(|&t| !n[t] && n[(t + 1) % 8]).count()
}

pub(super) fn graph_of(skel: &[bool], mask: &Mask, half: &[f64]) -> Graph {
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
pub(super) fn prune(g: &mut Graph) {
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
pub(super) fn smooth(p: &[Point], r: usize) -> Vec<Point> {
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

/// The pruned skeleton graph of `region`, or `None` when the region is wider than
/// [`MAX_LANES`] footprints somewhere (not a ribbon) or thins to nothing.
pub(super) fn skeleton(region: &Mask, footprint: f64) -> Option<Graph> {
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
