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

mod cross;
mod lanes;
mod skeleton;

pub use cross::cross_ribbon_path;
use lanes::{beyond_end, lanes, reach_along};
use skeleton::skeleton;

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

pub(super) fn assemble(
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
mod tests;
