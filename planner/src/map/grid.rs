//! Raster masks in the map frame.
//!
//! Pixels are stored bottom row first: pixel `(i, j)` is column `i` from the left and row `j`
//! from the bottom, its centre at `((i + 0.5) r, (j + 0.5) r)`. That is the frame of docs/scenario.md
//! (image row `row` is `j = H - 1 - row`).

use agcvg_shared::Point;

/// Size and scale of the raster shared by every mask of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Metres per pixel.
    pub resolution: f64,
}

impl Grid {
    /// Centre of pixel `(i, j)`.
    pub fn center(&self, i: usize, j: usize) -> Point {
        Point::new(
            (i as f64 + 0.5) * self.resolution,
            (j as f64 + 0.5) * self.resolution,
        )
    }

    /// The pixel containing `p`, or `None` outside the raster.
    pub fn pixel_of(&self, p: Point) -> Option<(usize, usize)> {
        let fi = (p.x / self.resolution).floor();
        let fj = (p.y / self.resolution).floor();
        if fi < 0.0 || fj < 0.0 || fi >= self.width as f64 || fj >= self.height as f64 {
            return None;
        }
        Some((fi as usize, fj as usize))
    }

    /// Width and height of the raster, metres.
    pub fn extent(&self) -> (f64, f64) {
        (
            self.width as f64 * self.resolution,
            self.height as f64 * self.resolution,
        )
    }
}

/// A boolean raster over a [`Grid`].
#[derive(Clone, Debug, PartialEq)]
pub struct Mask {
    /// The raster this mask lives on.
    pub grid: Grid,
    bits: Vec<bool>,
}

impl Mask {
    /// An all-false mask.
    pub fn empty(grid: Grid) -> Self {
        Mask {
            grid,
            bits: vec![false; grid.width * grid.height],
        }
    }

    /// A mask from bottom-row-first bits.
    pub fn from_bits(grid: Grid, bits: Vec<bool>) -> Self {
        assert_eq!(bits.len(), grid.width * grid.height, "mask size");
        Mask { grid, bits }
    }

    /// Whether pixel `(i, j)` is set.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> bool {
        self.bits[j * self.grid.width + i]
    }

    /// Whether pixel `(i, j)` is inside the raster and set.
    #[inline]
    pub fn get_signed(&self, i: i64, j: i64) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.grid.width
            && (j as usize) < self.grid.height
            && self.get(i as usize, j as usize)
    }

    /// Sets pixel `(i, j)`.
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, v: bool) {
        let w = self.grid.width;
        self.bits[j * w + i] = v;
    }

    /// Whether the pixel containing `p` is set (false outside the raster).
    pub fn contains(&self, p: Point) -> bool {
        self.grid.pixel_of(p).is_some_and(|(i, j)| self.get(i, j))
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.bits.iter().filter(|b| **b).count()
    }

    /// Pixel-wise AND.
    pub fn and(&self, other: &Mask) -> Mask {
        let bits = self
            .bits
            .iter()
            .zip(&other.bits)
            .map(|(a, b)| *a && *b)
            .collect();
        Mask::from_bits(self.grid, bits)
    }

    /// The raw bits, bottom row first.
    pub fn bits(&self) -> &[bool] {
        &self.bits
    }

    /// Pixels 4-connected to `(i, j)` within this mask (empty if `(i, j)` is not set).
    pub fn component_of(&self, i: usize, j: usize) -> Mask {
        let g = self.grid;
        let mut seen = Mask::empty(g);
        if !self.get(i, j) {
            return seen;
        }
        let mut stack = vec![(i, j)];
        seen.set(i, j, true);
        while let Some((ci, cj)) = stack.pop() {
            let around = [
                (ci as i64 - 1, cj as i64),
                (ci as i64 + 1, cj as i64),
                (ci as i64, cj as i64 - 1),
                (ci as i64, cj as i64 + 1),
            ];
            for (ni, nj) in around {
                if self.get_signed(ni, nj) && !seen.get(ni as usize, nj as usize) {
                    seen.set(ni as usize, nj as usize, true);
                    stack.push((ni as usize, nj as usize));
                }
            }
        }
        seen
    }

    /// The centre of the set pixel nearest to `p`, by rings of growing radius (`None` when no
    /// pixel is set).
    pub fn nearest_set(&self, p: Point) -> Option<Point> {
        let g = self.grid;
        let r = g.resolution;
        let ci = (p.x / r).floor() as i64;
        let cj = (p.y / r).floor() as i64;
        let mut best: Option<(f64, Point)> = None;
        let max_ring = g.width.max(g.height) as i64 + ci.abs().max(cj.abs());
        for ring in 0..=max_ring {
            // Every pixel of this ring is at least (ring - 1) pixels from p.
            if let Some((d, _)) = best {
                if ((ring - 1).max(0) as f64) * r > d {
                    break;
                }
            }
            let mut visit = |i: i64, j: i64| {
                if self.get_signed(i, j) {
                    let c = g.center(i as usize, j as usize);
                    let d = c.dist(p);
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, c));
                    }
                }
            };
            if ring == 0 {
                visit(ci, cj);
                continue;
            }
            for k in -ring..=ring {
                visit(ci + k, cj - ring);
                visit(ci + k, cj + ring);
            }
            for k in -ring + 1..ring {
                visit(ci - ring, cj + k);
                visit(ci + ring, cj + k);
            }
        }
        best.map(|b| b.1)
    }

    /// Whether every pixel the segment `a`-`b` passes through is set (pixel-exact; a segment
    /// leaving the raster is not inside). Its ends count [`EDGE_EPS`] inside the segment: an end
    /// on a pixel's border, as a lane laid to the border ends, reads back from an interpolation
    /// a few 1e-16 m to either side, and the pixel it touches beyond is not one it goes into.
    pub fn segment_inside(&self, a: Point, b: Point) -> bool {
        let len = a.dist(b);
        let (a, b) = if len > 4.0 * EDGE_EPS {
            let u = (b - a) * (EDGE_EPS / len);
            (a + u, b - u)
        } else {
            (a, b)
        };
        let mut ok = true;
        visit_segment_pixels(self.grid, a, b, |i, j| {
            ok = ok && self.get_signed(i, j);
            ok
        });
        ok
    }
}

impl Mask {
    /// Whether every point of the segment `a`-`b` lies within `tol` metres of a set pixel:
    /// [`Mask::segment_inside`] for a segment between two positions a vehicle reported, each
    /// within `tol` of where it was sent. Checked every eighth of a pixel along it (a point
    /// between two checks is at most a sixteenth of a pixel further out).
    pub fn segment_within(&self, a: Point, b: Point, tol: f64) -> bool {
        if self.segment_inside(a, b) {
            return true;
        }
        if tol <= 0.0 {
            return false;
        }
        let r = self.grid.resolution;
        let steps = (a.dist(b) / (r / 8.0)).ceil().max(1.0) as usize;
        (0..=steps).all(|k| self.near(a + (b - a) * (k as f64 / steps as f64), tol))
    }

    /// Whether `p` is within `tol` metres of a set pixel (of its square, not its centre).
    fn near(&self, p: Point, tol: f64) -> bool {
        let r = self.grid.resolution;
        let (ci, cj) = ((p.x / r).floor() as i64, (p.y / r).floor() as i64);
        if self.get_signed(ci, cj) {
            return true;
        }
        let n = (tol / r).ceil() as i64;
        (-n..=n).any(|di| {
            (-n..=n).any(|dj| {
                let (i, j) = (ci + di, cj + dj);
                let dx = (i as f64 * r - p.x).max(p.x - (i + 1) as f64 * r).max(0.0);
                let dy = (j as f64 * r - p.y).max(p.y - (j + 1) as f64 * r).max(0.0);
                self.get_signed(i, j) && dx.hypot(dy) <= tol
            })
        })
    }
}

/// How far inside a segment its ends are taken when it is checked against a raster, metres
/// (far below any pixel, far above floating-point error at map scale).
pub const EDGE_EPS: f64 = 1e-9;

/// Calls `f(i, j)` for every pixel the segment `a`-`b` passes through, in order (a grid
/// traversal after Amanatides and Woo, 1987). Stops early when `f` returns false. Pixels may lie
/// outside the raster (negative or too large indices).
pub fn visit_segment_pixels(grid: Grid, a: Point, b: Point, mut f: impl FnMut(i64, i64) -> bool) {
    let r = grid.resolution;
    let (ax, ay) = (a.x / r, a.y / r);
    let (bx, by) = (b.x / r, b.y / r);
    let mut i = ax.floor() as i64;
    let mut j = ay.floor() as i64;
    let end_i = bx.floor() as i64;
    let end_j = by.floor() as i64;
    let dx = bx - ax;
    let dy = by - ay;
    let step_i: i64 = if dx > 0.0 { 1 } else { -1 };
    let step_j: i64 = if dy > 0.0 { 1 } else { -1 };
    let t_delta_x = if dx != 0.0 {
        (1.0 / dx).abs()
    } else {
        f64::INFINITY
    };
    let t_delta_y = if dy != 0.0 {
        (1.0 / dy).abs()
    } else {
        f64::INFINITY
    };
    let mut t_max_x = if dx > 0.0 {
        ((i + 1) as f64 - ax) / dx
    } else if dx < 0.0 {
        (i as f64 - ax) / dx
    } else {
        f64::INFINITY
    };
    let mut t_max_y = if dy > 0.0 {
        ((j + 1) as f64 - ay) / dy
    } else if dy < 0.0 {
        (j as f64 - ay) / dy
    } else {
        f64::INFINITY
    };
    if !f(i, j) {
        return;
    }
    // Bounded: a segment crosses at most |di| + |dj| pixel borders.
    let limit = (end_i - i).abs() + (end_j - j).abs() + 2;
    for _ in 0..limit {
        if i == end_i && j == end_j {
            return;
        }
        if (t_max_x - t_max_y).abs() <= 1e-9 {
            // Through a pixel corner exactly: the segment touches both side pixels too.
            if t_max_x > 1.0 {
                return;
            }
            if !f(i + step_i, j) || !f(i, j + step_j) {
                return;
            }
            i += step_i;
            j += step_j;
            t_max_x += t_delta_x;
            t_max_y += t_delta_y;
        } else if t_max_x < t_max_y {
            if t_max_x > 1.0 {
                return;
            }
            i += step_i;
            t_max_x += t_delta_x;
        } else {
            if t_max_y > 1.0 {
                return;
            }
            j += step_j;
            t_max_y += t_delta_y;
        }
        if !f(i, j) {
            return;
        }
    }
}

/// A mask drawn as text rows, top row first, `#` set (for tests), 1 m pixels.
#[cfg(test)]
mod nearest_tests {
    use super::*;

    #[test]
    fn nearest_set_pixel_by_rings() {
        let m = mask_from_rows(&["....#", ".....", "#...."]);
        assert_eq!(
            m.nearest_set(Point::new(0.2, 1.4)),
            Some(Point::new(0.5, 0.5))
        );
        assert_eq!(
            m.nearest_set(Point::new(4.9, 2.9)),
            Some(Point::new(4.5, 2.5))
        );
        assert_eq!(Mask::empty(m.grid).nearest_set(Point::new(1.0, 1.0)), None);
    }
}

#[cfg(test)]
pub fn mask_from_rows(rows: &[&str]) -> Mask {
    let h = rows.len();
    let g = Grid {
        width: rows[0].len(),
        height: h,
        resolution: 1.0,
    };
    let mut m = Mask::empty(g);
    for (r, line) in rows.iter().enumerate() {
        for (i, ch) in line.chars().enumerate() {
            m.set(i, h - 1 - r, ch == '#');
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_within_a_tolerance_of_the_set_pixels() {
        // A 10 x 10 grid of 0.5 m pixels, set on x < 2.5 m.
        let g = grid(10, 10);
        let bits = (0..100).map(|k| k % 10 < 5).collect();
        let m = Mask::from_bits(g, bits);
        let (a, b) = (Point::new(1.0, 0.5), Point::new(2.9, 4.5));
        assert!(!m.segment_inside(a, b));
        assert!(!m.segment_within(a, b, 0.0));
        assert!(!m.segment_within(a, b, 0.3), "0.4 m out");
        assert!(m.segment_within(a, b, 0.45));
        assert!(m.segment_within(a, Point::new(2.0, 4.0), 0.0));
    }

    fn grid(w: usize, h: usize) -> Grid {
        Grid {
            width: w,
            height: h,
            resolution: 0.5,
        }
    }

    #[test]
    fn pixel_centre_round_trips() {
        let g = grid(4, 3);
        assert_eq!(g.pixel_of(g.center(3, 2)), Some((3, 2)));
        assert_eq!(g.pixel_of(Point::new(-0.01, 0.2)), None);
        assert_eq!(g.pixel_of(Point::new(2.0, 0.2)), None);
    }

    #[test]
    fn diagonal_segment_visits_a_connected_pixel_chain() {
        let g = grid(10, 10);
        let mut seen = Vec::new();
        visit_segment_pixels(g, g.center(0, 0), g.center(3, 2), |i, j| {
            seen.push((i, j));
            true
        });
        assert_eq!(seen.first(), Some(&(0, 0)));
        assert_eq!(seen.last(), Some(&(3, 2)));
        for w in seen.windows(2) {
            assert!((w[0].0 - w[1].0).abs() <= 1 && (w[0].1 - w[1].1).abs() <= 1);
        }
    }

    #[test]
    fn segment_through_a_corner_touches_both_side_pixels() {
        let g = grid(4, 4);
        let mut m = Mask::from_bits(g, vec![true; 16]);
        // A 45 degree line through the corner shared by (0,0), (1,0), (0,1), (1,1).
        let (a, b) = (Point::new(0.25, 0.25), Point::new(0.75, 0.75));
        assert!(m.segment_inside(a, b));
        m.set(1, 0, false);
        assert!(!m.segment_inside(a, b));
    }

    #[test]
    fn segment_through_a_hole_is_not_inside() {
        let g = grid(5, 1);
        let mut m = Mask::from_bits(g, vec![true; 5]);
        assert!(m.segment_inside(g.center(0, 0), g.center(4, 0)));
        m.set(2, 0, false);
        assert!(!m.segment_inside(g.center(0, 0), g.center(4, 0)));
        assert!(m.segment_inside(g.center(0, 0), g.center(1, 0)));
    }

    #[test]
    fn component_follows_four_connectivity_only() {
        let g = grid(2, 2);
        let m = Mask::from_bits(g, vec![true, false, false, true]);
        assert_eq!(m.component_of(0, 0).count(), 1);
    }
}
