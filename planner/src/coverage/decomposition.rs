//! Boustrophedon Cell Decomposition (Choset and Pignon 1997) of a mask, on a raster swept at an
//! angle, together with its Reeb graph (Xu, Viriyasuthee and Rekleitis 2014): cells are the
//! graph's edges, the critical events where the sweep line's free intervals split, merge, appear
//! or vanish are its nodes.
//!
//! The mask is resampled onto a grid rotated by the sweep angle (`u` across lanes, `v` along
//! them). At angles that are multiples of 90 degrees the rotated grid coincides with the pixel
//! grid, so nothing is resampled.

use crate::map::grid::Mask;
use agcvg_shared::Point;

/// How a rotated grid cell is decided from the pixels under it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// Set when any of five sample points (centre and near-corners) is set: nothing of the
    /// region is lost (the UAV's region).
    Dilate,
    /// Set when all five are set: lanes stay on the region (the UGV's ground).
    Erode,
}

/// A grid rotated by `angle`: map point `p` has frame coordinates `p.rotated(-angle)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Sweep angle, radians: lanes run along `v`, which is the map's `y` turned by `angle`.
    pub angle: f64,
    /// `u` of the left edge of column 0.
    pub u0: f64,
    /// `v` of the bottom edge of row 0.
    pub v0: f64,
    /// Cell size, metres.
    pub q: f64,
    /// Columns (along `u`).
    pub cols: usize,
    /// Rows (along `v`).
    pub rows: usize,
}

impl Frame {
    /// The frame at `angle` covering the whole raster of `mask`, cells the size of its pixels.
    pub fn covering(mask: &Mask, angle: f64) -> Frame {
        Frame::covering_with(mask, angle, mask.grid.resolution)
    }

    /// The frame at `angle` covering the whole raster of `mask`, cells of `q` metres.
    pub fn covering_with(mask: &Mask, angle: f64, q: f64) -> Frame {
        let (w, h) = mask.grid.extent();
        let corners = [
            Point::new(0.0, 0.0),
            Point::new(w, 0.0),
            Point::new(0.0, h),
            Point::new(w, h),
        ]
        .map(|c| c.rotated(-angle));
        let min_u = corners.iter().map(|c| c.x).fold(f64::MAX, f64::min);
        let max_u = corners.iter().map(|c| c.x).fold(f64::MIN, f64::max);
        let min_v = corners.iter().map(|c| c.y).fold(f64::MAX, f64::min);
        let max_v = corners.iter().map(|c| c.y).fold(f64::MIN, f64::max);
        // Snap to whole cells so that axis-aligned frames coincide with the pixel grid.
        let u0 = (min_u / q + 1e-7).floor() * q;
        let v0 = (min_v / q + 1e-7).floor() * q;
        Frame {
            angle,
            u0,
            v0,
            q,
            cols: ((max_u - u0) / q - 1e-7).ceil().max(1.0) as usize,
            rows: ((max_v - v0) / q - 1e-7).ceil().max(1.0) as usize,
        }
    }

    /// Map point of frame coordinates `(u, v)`.
    pub fn to_map(&self, u: f64, v: f64) -> Point {
        Point::new(u, v).rotated(self.angle)
    }

    /// `u` of the centre of column `a`.
    pub fn u_of(&self, a: usize) -> f64 {
        self.u0 + (a as f64 + 0.5) * self.q
    }

    /// `v` of the centre of row `b`.
    pub fn v_of(&self, b: usize) -> f64 {
        self.v0 + (b as f64 + 0.5) * self.q
    }

    /// Whether this frame's cells coincide with the pixel grid.
    pub fn axis_aligned(&self) -> bool {
        let quarter = self.angle / std::f64::consts::FRAC_PI_2;
        (quarter - quarter.round()).abs() < 1e-9
    }
}

/// A free interval of one column: rows `lo..=hi`.
pub type Interval = (u32, u32);

/// A cell: a run of columns whose free intervals continue one another.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// First column.
    pub first_col: usize,
    /// One interval per column, from `first_col` on.
    pub intervals: Vec<Interval>,
    /// Reeb node on the cell's low-`u` side.
    pub left: usize,
    /// Reeb node on the cell's high-`u` side.
    pub right: usize,
}

impl Cell {
    /// Last column.
    pub fn last_col(&self) -> usize {
        self.first_col + self.intervals.len() - 1
    }

    /// Interval of column `a` (which must be in the cell).
    pub fn at(&self, a: usize) -> Interval {
        self.intervals[a - self.first_col]
    }
}

/// A critical event of the sweep: where the node sits in the map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    /// Map-frame position.
    pub pos: Point,
}

/// The decomposition of one mask at one angle.
#[derive(Clone, Debug)]
pub struct Decomposition {
    /// The rotated grid.
    pub frame: Frame,
    /// Cells (Reeb graph edges).
    pub cells: Vec<Cell>,
    /// Critical events (Reeb graph nodes).
    pub nodes: Vec<Node>,
}

/// `v.floor()` as an integer without a call into libm (the baseline x86-64 target has no
/// rounding instruction, and this runs for every sample of every decomposition).
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t - i64::from((t as f64) > v)
}

/// Free intervals of every column of the rotated grid.
pub fn sample_columns(mask: &Mask, frame: &Frame, sampling: Sampling) -> Vec<Vec<Interval>> {
    let h = 0.49 * frame.q;
    let offsets: &[(f64, f64)] = if frame.axis_aligned() {
        &[(0.0, 0.0)]
    } else {
        &[(0.0, 0.0), (-h, -h), (h, -h), (-h, h), (h, h)]
    };
    let (s, c) = frame.angle.sin_cos();
    let g = mask.grid;
    let inv = 1.0 / g.resolution;
    let lookup = |u: f64, v: f64| -> bool {
        let x = c * u - s * v;
        let y = s * u + c * v;
        mask.get_signed(floor_i64(x * inv), floor_i64(y * inv))
    };
    let mut columns = Vec::with_capacity(frame.cols);
    for a in 0..frame.cols {
        let u = frame.u_of(a);
        let mut intervals = Vec::new();
        let mut open: Option<u32> = None;
        for b in 0..frame.rows {
            let v = frame.v_of(b);
            let free = match sampling {
                Sampling::Dilate => offsets.iter().any(|(du, dv)| lookup(u + du, v + dv)),
                Sampling::Erode => offsets.iter().all(|(du, dv)| lookup(u + du, v + dv)),
            };
            match (free, open) {
                (true, None) => open = Some(b as u32),
                (false, Some(lo)) => {
                    intervals.push((lo, b as u32 - 1));
                    open = None;
                }
                _ => {}
            }
        }
        if let Some(lo) = open {
            intervals.push((lo, frame.rows as u32 - 1));
        }
        columns.push(intervals);
    }
    columns
}

/// Decomposes `mask` swept at `angle` into boustrophedon cells and their Reeb graph.
pub fn decompose(mask: &Mask, angle: f64, sampling: Sampling) -> Decomposition {
    decompose_at(mask, angle, sampling, mask.grid.resolution)
}

/// [`decompose`] on a rotated grid of `q`-metre cells (coarser than the pixels for estimates).
pub fn decompose_at(mask: &Mask, angle: f64, sampling: Sampling, q: f64) -> Decomposition {
    let frame = Frame::covering_with(mask, angle, q);
    let columns = sample_columns(mask, &frame, sampling);
    decompose_columns(frame, &columns)
}

/// The sweep over already sampled columns.
pub fn decompose_columns(frame: Frame, columns: &[Vec<Interval>]) -> Decomposition {
    let mut cells: Vec<Cell> = Vec::new();
    let mut nodes: Vec<Node> = Vec::new();
    // Open cells of the previous column, in interval order.
    let mut open: Vec<(usize, Interval)> = Vec::new();
    let node_at = |nodes: &mut Vec<Node>, a: usize, ivs: &[Interval]| -> usize {
        let u = frame.u0 + a as f64 * frame.q;
        let (lo, hi) = ivs
            .iter()
            .fold((u32::MAX, 0), |(lo, hi), iv| (lo.min(iv.0), hi.max(iv.1)));
        let v = frame.v0 + (lo as f64 + hi as f64 + 1.0) * 0.5 * frame.q;
        nodes.push(Node {
            pos: frame.to_map(u, v),
        });
        nodes.len() - 1
    };
    for (a, cur) in columns
        .iter()
        .chain(std::iter::once(&Vec::new()))
        .enumerate()
    {
        // Components of the overlap graph between previous and current intervals are runs
        // in sweep order, since both lists are sorted and disjoint.
        let mut next_open = Vec::with_capacity(cur.len());
        let (mut p, mut c) = (0usize, 0usize);
        while p < open.len() || c < cur.len() {
            let (p0, c0) = (p, c);
            // Start a component from whichever interval comes first.
            let start_with_prev = c >= cur.len() || (p < open.len() && open[p].1 .0 <= cur[c].0);
            if start_with_prev {
                p += 1;
            } else {
                c += 1;
            }
            // Grow it while the next interval of either list overlaps the component.
            loop {
                let reach_p = open[p0..p].iter().map(|o| o.1 .1).max();
                let reach_c = cur[c0..c].iter().map(|iv| iv.1).max();
                if c < cur.len() && reach_p.is_some_and(|hi| cur[c].0 <= hi) {
                    c += 1;
                } else if p < open.len() && reach_c.is_some_and(|hi| open[p].1 .0 <= hi) {
                    p += 1;
                } else {
                    break;
                }
            }
            let prev = &open[p0..p];
            let now = &cur[c0..c];
            if prev.len() == 1 && now.len() == 1 {
                let id = prev[0].0;
                cells[id].intervals.push(now[0]);
                next_open.push((id, now[0]));
                continue;
            }
            let all: Vec<Interval> = prev
                .iter()
                .map(|o| o.1)
                .chain(now.iter().copied())
                .collect();
            let node = node_at(&mut nodes, a, &all);
            for &(id, _) in prev {
                cells[id].right = node;
            }
            for &iv in now {
                cells.push(Cell {
                    first_col: a,
                    intervals: vec![iv],
                    left: node,
                    right: usize::MAX,
                });
                next_open.push((cells.len() - 1, iv));
            }
        }
        open = next_open;
    }
    Decomposition {
        frame,
        cells,
        nodes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::mask_from_rows;

    fn mask(rows: &[&str]) -> Mask {
        mask_from_rows(rows)
    }

    #[test]
    fn rectangle_is_one_cell_between_two_nodes() {
        let d = decompose(&mask(&["####", "####"]), 0.0, Sampling::Erode);
        assert_eq!(d.cells.len(), 1);
        assert_eq!(d.nodes.len(), 2);
        assert_eq!(d.cells[0].intervals, vec![(0, 1); 4]);
    }

    #[test]
    fn obstacle_in_the_middle_gives_four_cells() {
        let d = decompose(&mask(&["#####", "##.##", "#####"]), 0.0, Sampling::Erode);
        // Left, below, above, right of the obstacle.
        assert_eq!(d.cells.len(), 4);
        let split = d.cells[0].right;
        assert_eq!(d.cells[1].left, split);
        assert_eq!(d.cells[2].left, split);
        assert_eq!(d.cells[1].right, d.cells[3].left);
    }

    #[test]
    fn quarter_turn_frame_coincides_with_pixels() {
        let m = mask(&["##", "##", "##"]);
        let f = Frame::covering(&m, std::f64::consts::FRAC_PI_2);
        assert!(f.axis_aligned());
        assert_eq!((f.cols, f.rows), (3, 2));
        let p = f.to_map(f.u_of(0), f.v_of(0));
        assert!(
            (p.x - 1.5).abs() < 1e-9 && (p.y - 0.5).abs() < 1e-9,
            "{p:?}"
        );
    }

    #[test]
    fn floor_without_libm_matches_floor() {
        for v in [-2.5, -2.0, -0.3, 0.0, 0.3, 1.0, 1.7, 1e9 + 0.5, -1e9 - 0.5] {
            assert_eq!(floor_i64(v), v.floor() as i64, "{v}");
        }
    }

    #[test]
    fn separate_blobs_are_separate_cells() {
        let d = decompose(&mask(&["#.#", "#.#"]), 0.0, Sampling::Dilate);
        assert_eq!(d.cells.len(), 2);
        assert_ne!(d.cells[0].right, d.cells[1].left);
    }
}
