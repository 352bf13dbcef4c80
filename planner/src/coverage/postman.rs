//! Cell order by a Chinese Postman walk over the Reeb graph (Xu, Viriyasuthee and Rekleitis
//! 2014; Mannadiar and Rekleitis 2010).
//!
//! Cells are edges weighted by their width (the cost of crossing a cell once more). Odd-degree
//! nodes are paired by a minimum-weight perfect matching of their shortest-path distances (exact
//! by dynamic programming up to 16 odd nodes, greedy plus 2-opt beyond), the paths between pairs
//! are duplicated, and an Euler walk (Hierholzer) gives the order. The walk is open: two odd
//! nodes are left unpaired, one of them the start, so a simple field is swept once end to end.
//! A cell walked `m` times is covered in `m` interleaved passes, a share of its lanes each time.

use crate::coverage::decomposition::Decomposition;
use agcvg_shared::Point;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// One walk through a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Traversal {
    /// Cell index.
    pub cell: usize,
    /// From the cell's left node to its right node.
    pub forward: bool,
    /// Which of the cell's passes this is (`0..passes`).
    pub pass: usize,
    /// How many times the walk goes through this cell.
    pub passes: usize,
}

/// Exact matching up to this many odd nodes.
const EXACT_LIMIT: usize = 16;

/// Orders the cells of every connected part of the Reeb graph, starting near `start` and going
/// on to the part nearest where the previous one ended.
pub fn cell_order(d: &Decomposition, start: Point) -> Vec<Traversal> {
    let n = d.nodes.len();
    let weight: Vec<f64> = d
        .cells
        .iter()
        .map(|c| c.intervals.len() as f64 * d.frame.q)
        .collect();
    let mut adj: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
    for (k, c) in d.cells.iter().enumerate() {
        adj[c.left].push((c.right, k));
        adj[c.right].push((c.left, k));
    }
    // Connected parts.
    let mut part = vec![usize::MAX; n];
    let mut parts: Vec<Vec<usize>> = Vec::new();
    for s in 0..n {
        if part[s] != usize::MAX || adj[s].is_empty() {
            continue;
        }
        let id = parts.len();
        let mut members = vec![s];
        part[s] = id;
        let mut k = 0;
        while k < members.len() {
            let u = members[k];
            k += 1;
            for &(v, _) in &adj[u] {
                if part[v] == usize::MAX {
                    part[v] = id;
                    members.push(v);
                }
            }
        }
        members.sort_unstable();
        parts.push(members);
    }
    let mut done = vec![false; parts.len()];
    let mut here = start;
    let mut order = Vec::new();
    for _ in 0..parts.len() {
        // The next part: the one with a node nearest to where we are.
        let (pi, _) = parts
            .iter()
            .enumerate()
            .filter(|(i, _)| !done[*i])
            .map(|(i, m)| {
                let dmin = m
                    .iter()
                    .map(|&u| d.nodes[u].pos.dist(here))
                    .fold(f64::MAX, f64::min);
                (i, dmin)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .expect("a part is left");
        done[pi] = true;
        let walk = part_walk(d, &adj, &weight, &parts[pi], here);
        if let Some(last) = walk.last() {
            let c = &d.cells[last.0];
            here = d.nodes[if last.1 { c.right } else { c.left }].pos;
        }
        let mut times = vec![0usize; d.cells.len()];
        for &(c, _) in &walk {
            times[c] += 1;
        }
        let mut seen = vec![0usize; d.cells.len()];
        for (c, forward) in walk {
            order.push(Traversal {
                cell: c,
                forward,
                pass: seen[c],
                passes: times[c],
            });
            seen[c] += 1;
        }
    }
    order
}

/// The Euler walk of one connected part: (cell, forward) in order.
fn part_walk(
    d: &Decomposition,
    adj: &[Vec<(usize, usize)>],
    weight: &[f64],
    members: &[usize],
    here: Point,
) -> Vec<(usize, bool)> {
    let nearest = |cands: &[usize]| -> usize {
        *cands
            .iter()
            .min_by(|&&a, &&b| {
                d.nodes[a]
                    .pos
                    .dist(here)
                    .total_cmp(&d.nodes[b].pos.dist(here))
                    .then(a.cmp(&b))
            })
            .expect("non-empty")
    };
    let odd: Vec<usize> = members
        .iter()
        .copied()
        .filter(|&u| adj[u].len() % 2 == 1)
        .collect();
    // Multiplicity of each cell in the walk.
    let mut mult = vec![0usize; d.cells.len()];
    for &u in members {
        for &(_, k) in &adj[u] {
            mult[k] = 1;
        }
    }
    let start = if odd.is_empty() {
        nearest(members)
    } else {
        let s = nearest(&odd);
        let trees: Vec<(Vec<f64>, Vec<usize>)> =
            odd.iter().map(|&o| dijkstra(d, adj, weight, o)).collect();
        let idx_s = odd.iter().position(|&o| o == s).expect("s is odd");
        // Leave s and one end e unpaired; try the ends that look most promising.
        let mut ends: Vec<usize> = (0..odd.len()).filter(|&i| i != idx_s).collect();
        ends.sort_by(|&a, &b| {
            trees[idx_s].0[odd[b]]
                .total_cmp(&trees[idx_s].0[odd[a]])
                .then(a.cmp(&b))
        });
        let tries = if odd.len() <= 12 { ends.len() } else { 6 };
        let mut best: Option<(f64, Vec<(usize, usize)>)> = None;
        for &e in ends.iter().take(tries) {
            let rest: Vec<usize> = (0..odd.len()).filter(|&i| i != idx_s && i != e).collect();
            let dist = |a: usize, b: usize| trees[a].0[odd[b]];
            let (cost, pairs) = min_matching(&rest, &dist);
            if best.as_ref().is_none_or(|b| cost < b.0 - 1e-9) {
                best = Some((cost, pairs));
            }
        }
        for (a, b) in best.map(|b| b.1).unwrap_or_default() {
            // Duplicate the cells on the shortest path from odd[a] to odd[b].
            let pred = &trees[a].1;
            let mut v = odd[b];
            while v != odd[a] {
                let k = pred[v];
                mult[k] += 1;
                let c = &d.cells[k];
                v = if c.left == v { c.right } else { c.left };
            }
        }
        s
    };
    euler_walk(d, adj, &mut mult, start)
}

#[derive(PartialEq)]
struct Entry(f64, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Distances from `s` and, per node, the cell by which it was reached.
fn dijkstra(
    d: &Decomposition,
    adj: &[Vec<(usize, usize)>],
    weight: &[f64],
    s: usize,
) -> (Vec<f64>, Vec<usize>) {
    let n = d.nodes.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut pred = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    dist[s] = 0.0;
    heap.push(Entry(0.0, s));
    while let Some(Entry(du, u)) = heap.pop() {
        if du > dist[u] {
            continue;
        }
        for &(v, k) in &adj[u] {
            let nd = du + weight[k];
            if nd < dist[v] {
                dist[v] = nd;
                pred[v] = k;
                heap.push(Entry(nd, v));
            }
        }
    }
    (dist, pred)
}

/// Minimum-weight perfect matching of `items` (even count) under `dist`.
pub fn min_matching(
    items: &[usize],
    dist: &dyn Fn(usize, usize) -> f64,
) -> (f64, Vec<(usize, usize)>) {
    let n = items.len();
    if n == 0 {
        return (0.0, Vec::new());
    }
    if n <= EXACT_LIMIT {
        // dp[mask] = best cost pairing the items in mask; the lowest unpaired item is paired first.
        let full = (1usize << n) - 1;
        let mut dp = vec![f64::INFINITY; 1 << n];
        let mut choice = vec![(0u8, 0u8); 1 << n];
        dp[0] = 0.0;
        for mask in 0..=full {
            if dp[mask].is_infinite() || mask == full {
                continue;
            }
            let i = (!mask).trailing_zeros() as usize;
            for j in i + 1..n {
                if mask & (1 << j) != 0 {
                    continue;
                }
                let m2 = mask | (1 << i) | (1 << j);
                let c = dp[mask] + dist(items[i], items[j]);
                if c < dp[m2] {
                    dp[m2] = c;
                    choice[m2] = (i as u8, j as u8);
                }
            }
        }
        let mut pairs = Vec::new();
        let mut mask = full;
        while mask != 0 {
            let (i, j) = choice[mask];
            pairs.push((items[i as usize], items[j as usize]));
            mask &= !((1 << i) | (1 << j));
        }
        pairs.reverse();
        return (dp[full], pairs);
    }
    // Greedy on sorted pair costs, then 2-opt exchanges until none improves.
    let mut cand: Vec<(f64, usize, usize)> = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            cand.push((dist(items[a], items[b]), a, b));
        }
    }
    cand.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    let mut used = vec![false; n];
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    for (_, a, b) in cand {
        if !used[a] && !used[b] {
            used[a] = true;
            used[b] = true;
            pairs.push((a, b));
        }
    }
    let cost = |a: usize, b: usize| dist(items[a], items[b]);
    for _round in 0..50 {
        let mut improved = false;
        for x in 0..pairs.len() {
            for y in x + 1..pairs.len() {
                let (a, b) = pairs[x];
                let (c, e) = pairs[y];
                let now = cost(a, b) + cost(c, e);
                let alt1 = cost(a, c) + cost(b, e);
                let alt2 = cost(a, e) + cost(b, c);
                if alt1 < now - 1e-9 && alt1 <= alt2 {
                    pairs[x] = (a, c);
                    pairs[y] = (b, e);
                    improved = true;
                } else if alt2 < now - 1e-9 {
                    pairs[x] = (a, e);
                    pairs[y] = (b, c);
                    improved = true;
                }
            }
        }
        if !improved {
            break;
        }
    }
    let total = pairs.iter().map(|&(a, b)| cost(a, b)).sum();
    (
        total,
        pairs
            .into_iter()
            .map(|(a, b)| (items[a], items[b]))
            .collect(),
    )
}

/// Hierholzer's walk using every cell `mult[cell]` times, from `start`.
fn euler_walk(
    d: &Decomposition,
    adj: &[Vec<(usize, usize)>],
    mult: &mut [usize],
    start: usize,
) -> Vec<(usize, bool)> {
    let mut next = vec![0usize; d.nodes.len()];
    // Stack of (node, cell used to get here, forward).
    let mut stack: Vec<(usize, usize, bool)> = vec![(start, usize::MAX, true)];
    let mut walk = Vec::new();
    while let Some(&(u, _, _)) = stack.last() {
        let mut moved = false;
        while next[u] < adj[u].len() {
            let (v, k) = adj[u][next[u]];
            if mult[k] > 0 {
                mult[k] -= 1;
                let forward = d.cells[k].left == u && d.cells[k].right == v;
                stack.push((v, k, forward));
                moved = true;
                break;
            }
            next[u] += 1;
        }
        if !moved {
            let (_, k, f) = stack.pop().expect("non-empty");
            if k != usize::MAX {
                walk.push((k, f));
            }
        }
    }
    walk.reverse();
    walk
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coverage::decomposition::{decompose, Sampling};
    use crate::map::grid::{mask_from_rows, Mask};

    fn mask(rows: &[&str]) -> Mask {
        mask_from_rows(rows)
    }

    #[test]
    fn simple_field_is_walked_once() {
        let d = decompose(&mask(&["######", "######"]), 0.0, Sampling::Erode);
        let order = cell_order(&d, Point::new(0.0, 0.0));
        assert_eq!(order.len(), 1);
        assert!(order[0].forward);
        assert_eq!(order[0].passes, 1);
    }

    #[test]
    fn every_cell_is_walked_and_walk_is_connected() {
        let d = decompose(
            &mask(&[
                "#########",
                "##.###.##",
                "#########",
                "##.###.##",
                "#########",
            ]),
            0.0,
            Sampling::Erode,
        );
        let order = cell_order(&d, Point::new(0.0, 0.0));
        let mut seen = vec![false; d.cells.len()];
        for t in &order {
            seen[t.cell] = true;
        }
        assert!(seen.iter().all(|s| *s));
        for w in order.windows(2) {
            let a = &d.cells[w[0].cell];
            let b = &d.cells[w[1].cell];
            let end = if w[0].forward { a.right } else { a.left };
            let start = if w[1].forward { b.left } else { b.right };
            assert_eq!(end, start, "walk jumps between nodes");
        }
    }

    #[test]
    fn exact_matching_beats_greedy_trap() {
        // Points on a line at 0, 1, 2, 3.1: greedy pairs (1,2) first, optimum is (0,1),(2,3).
        let xs: [f64; 4] = [0.0, 1.0, 2.0, 3.1];
        let (cost, pairs) = min_matching(&[0, 1, 2, 3], &|a, b| (xs[a] - xs[b]).abs());
        assert!((cost - 2.1).abs() < 1e-9, "{cost} {pairs:?}");
    }
}
