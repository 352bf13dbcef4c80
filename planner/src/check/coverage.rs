//! Swept-disc coverage: which pixels of a mask a footprint of radius `s/2` sweeps along a track.
//! A pixel counts as covered when its centre lies within the radius of a segment (a capsule).

use crate::map::grid::{Grid, Mask};
use agcvg_shared::Point;

/// Pixels swept so far.
pub struct Sweep {
    grid: Grid,
    seen: Vec<bool>,
}

impl Sweep {
    /// Nothing swept yet.
    pub fn new(grid: Grid) -> Self {
        Sweep {
            grid,
            seen: vec![false; grid.width * grid.height],
        }
    }

    /// Marks every pixel centre within `radius` of the segment `a`-`b`.
    pub fn segment(&mut self, a: Point, b: Point, radius: f64) {
        let g = self.grid;
        let r = g.resolution;
        let y_lo = a.y.min(b.y) - radius;
        let y_hi = a.y.max(b.y) + radius;
        let j0 = ((y_lo / r - 0.5).ceil().max(0.0)) as usize;
        let j1 = (y_hi / r - 0.5).floor();
        if j1 < 0.0 {
            return;
        }
        let j1 = (j1 as usize).min(g.height.saturating_sub(1));
        let d = b - a;
        let len = d.norm();
        let n = if len > 0.0 {
            Point::new(-d.y / len, d.x / len) * radius
        } else {
            Point::new(0.0, 0.0)
        };
        let band = [a + n, b + n, b - n, a - n];
        for j in j0..=j1 {
            let y = (j as f64 + 0.5) * r;
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for c in [a, b] {
                let dy = y - c.y;
                if dy.abs() <= radius {
                    let dx = (radius * radius - dy * dy).sqrt();
                    lo = lo.min(c.x - dx);
                    hi = hi.max(c.x + dx);
                }
            }
            if len > 0.0 {
                for k in 0..4 {
                    let (p, q) = (band[k], band[(k + 1) % 4]);
                    if (p.y - y) * (q.y - y) <= 0.0 {
                        if (q.y - p.y).abs() < 1e-12 {
                            lo = lo.min(p.x.min(q.x));
                            hi = hi.max(p.x.max(q.x));
                        } else {
                            let x = p.x + (y - p.y) / (q.y - p.y) * (q.x - p.x);
                            lo = lo.min(x);
                            hi = hi.max(x);
                        }
                    }
                }
            }
            if lo > hi {
                continue;
            }
            // Tolerance of a micrometre so a centre exactly on the boundary counts.
            let i0 = ((lo - 1e-6) / r - 0.5).ceil().max(0.0) as usize;
            let i1 = ((hi + 1e-6) / r - 0.5).floor();
            if i1 < 0.0 {
                continue;
            }
            let i1 = (i1 as usize).min(g.width.saturating_sub(1));
            let row = j * g.width;
            for i in i0..=i1 {
                self.seen[row + i] = true;
            }
        }
    }

    /// Fraction of `mask`'s set pixels swept (1 for an empty mask).
    pub fn ratio(&self, mask: &Mask) -> f64 {
        let total = mask.count();
        if total == 0 {
            return 1.0;
        }
        let hit = mask
            .bits()
            .iter()
            .zip(&self.seen)
            .filter(|(m, s)| **m && **s)
            .count();
        hit as f64 / total as f64
    }

    /// The swept pixels as a mask.
    pub fn mask(&self) -> Mask {
        Mask::from_bits(self.grid, self.seen.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizontal_segment_sweeps_a_band_with_round_ends() {
        let g = Grid {
            width: 20,
            height: 9,
            resolution: 1.0,
        };
        let mut s = Sweep::new(g);
        s.segment(Point::new(5.5, 4.5), Point::new(14.5, 4.5), 2.0);
        let m = s.mask();
        assert!(m.get(10, 2) && m.get(10, 6) && !m.get(10, 7));
        assert!(m.get(3, 4) && !m.get(2, 4));
        // The corner (3.5, 2.5) is sqrt(8) > 2 from the end point.
        assert!(!m.get(3, 2));
    }

    #[test]
    fn diagonal_segment_is_symmetric() {
        let g = Grid {
            width: 10,
            height: 10,
            resolution: 1.0,
        };
        let mut s = Sweep::new(g);
        s.segment(Point::new(0.5, 0.5), Point::new(9.5, 9.5), 1.0);
        let m = s.mask();
        for i in 0..10 {
            for j in 0..10 {
                assert_eq!(m.get(i, j), m.get(j, i));
            }
        }
        assert!(m.get(5, 4) && !m.get(6, 4));
    }
}
