//! Shortest UGV transits on traversable ground: A* over 8-connected pixels (a diagonal step only
//! where both orthogonal neighbours are free, so no corner is cut), then string pulling with
//! pixel-exact line-of-sight checks. The result never touches a non-traversable pixel.

use crate::map::grid::Mask;
use agcvg_shared::Point;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Reusable A* state for one mask (the buffers are as large as the raster).
pub struct Router<'m> {
    mask: &'m Mask,
    g: Vec<f64>,
    from: Vec<u32>,
    stamp: Vec<u32>,
    round: u32,
}

#[derive(PartialEq)]
struct Open(f64, u32);
impl Eq for Open {}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

impl<'m> Router<'m> {
    /// A router over the set pixels of `mask`.
    pub fn new(mask: &'m Mask) -> Self {
        let n = mask.grid.width * mask.grid.height;
        Router {
            mask,
            g: vec![0.0; n],
            from: vec![0; n],
            stamp: vec![0; n],
            round: 0,
        }
    }

    /// A shortest path from `a` to `b` (both on set pixels), as map points from `a` to `b`;
    /// `None` when `b` cannot be reached.
    pub fn route(&mut self, a: Point, b: Point) -> Option<Vec<Point>> {
        if self.mask.segment_inside(a, b) {
            return Some(vec![a, b]);
        }
        let grid = self.mask.grid;
        let (ai, aj) = grid.pixel_of(a)?;
        let (bi, bj) = grid.pixel_of(b)?;
        if !self.mask.get(ai, aj) || !self.mask.get(bi, bj) {
            return None;
        }
        let w = grid.width;
        let start = (aj * w + ai) as u32;
        let goal = (bj * w + bi) as u32;
        self.round = self.round.wrapping_add(1);
        if self.round == 0 {
            self.stamp.fill(0);
            self.round = 1;
        }
        let h = |idx: u32| -> f64 {
            let (i, j) = ((idx as usize % w) as f64, (idx as usize / w) as f64);
            let dx = (i - bi as f64).abs();
            let dy = (j - bj as f64).abs();
            dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)
        };
        let mut heap = BinaryHeap::new();
        self.g[start as usize] = 0.0;
        self.from[start as usize] = start;
        self.stamp[start as usize] = self.round;
        heap.push(Open(h(start), start));
        let mut found = false;
        while let Some(Open(f, u)) = heap.pop() {
            let gu = self.g[u as usize];
            if f > gu + h(u) + 1e-9 {
                continue;
            }
            if u == goal {
                found = true;
                break;
            }
            let (ui, uj) = ((u as usize % w) as i64, (u as usize / w) as i64);
            for (di, dj) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (ni, nj) = (ui + di, uj + dj);
                if !self.mask.get_signed(ni, nj) {
                    continue;
                }
                let diagonal = di != 0 && dj != 0;
                if diagonal
                    && !(self.mask.get_signed(ui + di, uj) && self.mask.get_signed(ui, uj + dj))
                {
                    continue;
                }
                let v = (nj as usize * w + ni as usize) as u32;
                let ng = gu
                    + if diagonal {
                        std::f64::consts::SQRT_2
                    } else {
                        1.0
                    };
                if self.stamp[v as usize] != self.round || ng < self.g[v as usize] - 1e-12 {
                    self.stamp[v as usize] = self.round;
                    self.g[v as usize] = ng;
                    self.from[v as usize] = u;
                    heap.push(Open(ng + h(v), v));
                }
            }
        }
        if !found {
            return None;
        }
        let mut cells = vec![goal];
        let mut v = goal;
        while v != start {
            v = self.from[v as usize];
            cells.push(v);
        }
        cells.reverse();
        let mut pts: Vec<Point> = Vec::with_capacity(cells.len() + 2);
        pts.push(a);
        pts.extend(
            cells
                .iter()
                .map(|&c| grid.center(c as usize % w, c as usize / w)),
        );
        pts.push(b);
        Some(self.pull(&pts))
    }

    /// Shortcuts a pixel path wherever the straight line stays on set pixels.
    fn pull(&self, pts: &[Point]) -> Vec<Point> {
        let mut out = vec![pts[0]];
        let mut anchor = 0;
        let mut k = 1;
        while k < pts.len() {
            // Extend as far as the line of sight holds (checked against the next point).
            let mut last_ok = k;
            let mut probe = k + 1;
            while probe < pts.len() && self.mask.segment_inside(pts[anchor], pts[probe]) {
                last_ok = probe;
                probe += 1;
            }
            out.push(pts[last_ok]);
            anchor = last_ok;
            k = last_ok + 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::Grid;

    #[test]
    fn route_goes_around_a_wall_without_touching_it() {
        let g = Grid {
            width: 7,
            height: 7,
            resolution: 1.0,
        };
        let mut m = Mask::from_bits(g, vec![true; 49]);
        for j in 0..6 {
            m.set(3, j, false);
        }
        let mut r = Router::new(&m);
        let path = r.route(g.center(0, 0), g.center(6, 0)).unwrap();
        for w in path.windows(2) {
            assert!(m.segment_inside(w[0], w[1]), "{w:?}");
        }
        assert!(path.iter().any(|p| p.y > 6.0), "goes over the wall top");
    }

    #[test]
    fn unreachable_goal_is_none() {
        let g = Grid {
            width: 3,
            height: 1,
            resolution: 1.0,
        };
        let m = Mask::from_bits(g, vec![true, false, true]);
        assert!(Router::new(&m)
            .route(g.center(0, 0), g.center(2, 0))
            .is_none());
    }
}
