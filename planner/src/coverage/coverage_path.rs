//! Coverage paths without energy constraints (AG-Cvg step 1): lawnmower lanes inside each
//! boustrophedon cell, cells in Chinese Postman order, and the sweep direction that gives the
//! shortest path.
//!
//! Lanes run along the frame's `v` axis at column centres, spaced so that every column lies within
//! half a footprint of a lane. UAV lanes reach over the whole strip they cover and step over in
//! straight lines; UGV lanes stay inside their column, step over along the cell boundary, and
//! transit between cells on shortest paths over traversable ground. A UGV path that would touch a
//! non-traversable pixel (possible only at resampled angles) rejects its angle. Among the angles,
//! the shortest path that sweeps at least [`COVERAGE_TARGET`] of the region wins.

use crate::check::coverage::Sweep;
use crate::coverage::decomposition::{
    decompose, decompose_at, Cell, Decomposition, Frame, Sampling,
};
use crate::coverage::grid_path::Router;
use crate::coverage::path::Path;
use crate::coverage::postman::cell_order;
use crate::map::grid::Mask;
use agcvg_shared::{Mode, Point};

/// Sweep angles tried, degrees (lanes along map `y` turned by the angle).
pub const SWEEP_ANGLES: [f64; 12] = [
    0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0, 135.0, 150.0, 165.0,
];

/// Which vehicle a coverage path is for.
pub enum Coverer<'a> {
    /// The UAV: flies over everything, straight transits, all of the path is `cover`.
    Uav,
    /// The UGV: stays on `traversable`, routed transits in `drive` mode, starting at `launch`
    /// (or at its first lane without one).
    Ugv {
        /// Where the UGV may drive.
        traversable: &'a Mask,
        /// Where the path starts.
        launch: Option<Point>,
    },
}

impl<'a> Coverer<'a> {
    /// How a rotated grid reads this vehicle's region: nothing lost for the UAV, only ground
    /// it may drive on for the UGV.
    pub(crate) fn sampling(&self) -> Sampling {
        match self {
            Coverer::Uav => Sampling::Dilate,
            Coverer::Ugv { .. } => Sampling::Erode,
        }
    }

    /// A router for the UGV's transits (none for the UAV, which flies straight).
    pub(crate) fn router(&self) -> Option<Router<'a>> {
        match self {
            Coverer::Ugv { traversable, .. } => Some(Router::new(traversable)),
            Coverer::Uav => None,
        }
    }

    /// An empty path, or one starting at the UGV's launch point.
    pub(crate) fn start_path(&self) -> Path {
        match self {
            Coverer::Ugv {
                launch: Some(l), ..
            } => Path::start(*l),
            _ => Path::default(),
        }
    }
}

/// `path` simplified and measured as a coverage path of `region`; `None` for a UGV path that
/// would touch a pixel it may not drive on.
pub(crate) fn finished(
    path: Path,
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    angle_deg: f64,
    cells: usize,
) -> Option<CoveragePath> {
    let path = path.simplified();
    if let Coverer::Ugv { traversable, .. } = coverer {
        if !path
            .points
            .windows(2)
            .all(|w| traversable.segment_inside(w[0], w[1]))
        {
            return None;
        }
    }
    let coverage = swept_ratio(region, &path, footprint);
    Some(CoveragePath {
        path,
        angle_deg,
        cells,
        coverage,
    })
}

/// A coverage path and the sweep angle that produced it.
#[derive(Clone, Debug)]
pub struct CoveragePath {
    /// The path (not densified).
    pub path: Path,
    /// Sweep angle, degrees.
    pub angle_deg: f64,
    /// Boustrophedon cells of the chosen decomposition.
    pub cells: usize,
    /// Fraction of the region its `cover` segments sweep.
    pub coverage: f64,
}

/// The shortest coverage path of `region` over the candidate angles, starting near `start`.
/// `None` when no angle gives a path (the region vanishes at every angle).
pub fn best_coverage_path(
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    start: Point,
    angles: &[f64],
) -> Option<CoveragePath> {
    let mut best: Option<CoveragePath> = None;
    let mut router = coverer.router();
    let sampling = coverer.sampling();
    for deg in shortlist(region, footprint, sampling, start, angles) {
        let d = decompose(region, deg.to_radians(), sampling);
        if d.cells.is_empty() {
            continue;
        }
        let Some(path) = lay_lanes(&d, footprint, coverer, start, router.as_mut()) else {
            tracing::debug!(
                angle = deg,
                "sweep angle rejected: path leaves traversable ground"
            );
            continue;
        };
        let len = path.length();
        let covered = swept_ratio(region, &path, footprint);
        tracing::debug!(
            angle = deg,
            cells = d.cells.len(),
            length = len,
            covered,
            "sweep angle tried"
        );
        let cand = CoveragePath {
            path,
            angle_deg: deg,
            cells: d.cells.len(),
            coverage: covered,
        };
        if best.as_ref().is_none_or(|b| better(&cand, b)) {
            best = Some(cand);
        }
    }
    best
}

/// Rasters above this many pixels rank the angles on a coarse grid first.
const COARSE_ABOVE: usize = 50_000;
/// Angles kept from the coarse ranking for the full evaluation.
const SHORTLIST: usize = 3;

/// The angles worth a full evaluation: all of them on small rasters; on large ones the few whose
/// path, laid on a grid of quarter-footprint cells with straight transits, is shortest.
fn shortlist(
    region: &Mask,
    footprint: f64,
    sampling: Sampling,
    start: Point,
    angles: &[f64],
) -> Vec<f64> {
    let g = region.grid;
    let q = footprint / 4.0;
    if g.width * g.height <= COARSE_ABOVE || q < 2.0 * g.resolution {
        return angles.to_vec();
    }
    let mut ranked: Vec<(f64, usize, f64)> = angles
        .iter()
        .enumerate()
        .filter_map(|(k, &deg)| {
            let d = decompose_at(region, deg.to_radians(), sampling, q);
            let p = lay_lanes(&d, footprint, &Coverer::Uav, start, None)?;
            Some((p.length(), k, deg))
        })
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    tracing::debug!(?ranked, "coarse ranking of sweep angles");
    ranked.into_iter().take(SHORTLIST).map(|r| r.2).collect()
}

/// Coverage a path must reach before its length decides.
pub const COVERAGE_TARGET: f64 = 0.995;

/// Shorter wins among paths that reach the coverage target; otherwise more coverage wins.
pub(crate) fn better(a: &CoveragePath, b: &CoveragePath) -> bool {
    let (ta, tb) = (a.coverage >= COVERAGE_TARGET, b.coverage >= COVERAGE_TARGET);
    match (ta, tb) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a.path.length() < b.path.length() - 1e-9,
        (false, false) => a.coverage > b.coverage + 1e-12,
    }
}

/// `path` with its `cover` stretches that sweep nothing of `region` turned into `fly`: where a
/// lane crosses a gap the UAV flies over (a closed hole, a road between fields) for at least
/// `min_len` metres, and the disc of radius `footprint / 2` around it touches no pixel of
/// `region` (so coverage is unchanged), the crossing is transit, not coverage.
pub fn fly_over_gaps(path: &Path, region: &Mask, footprint: f64, min_len: f64) -> Path {
    let g = region.grid;
    let d2 = crate::map::morphology::squared_distance(region.bits(), g.width, g.height);
    let r = g.resolution;
    // Clear of the region: every pixel centre of the region is farther than the disc's radius
    // plus a pixel's half-diagonal.
    let clear = (footprint / 2.0 / r + 0.75).powi(2);
    let far = |p: Point| match g.pixel_of(p) {
        Some((i, j)) => d2[j * g.width + i] > clear,
        None => true,
    };
    let step = 0.5 * r;
    let mut out = Path::default();
    for (w, &m) in path.points.windows(2).zip(&path.modes) {
        if out.points.is_empty() {
            out.points.push(w[0]);
        }
        let len = w[0].dist(w[1]);
        if m != Mode::Cover || len < min_len {
            out.line_to(w[1], m);
            continue;
        }
        let n = (len / step).ceil() as usize;
        let at = |k: usize| w[0].lerp(w[1], k as f64 / n as f64);
        // Runs of samples clear of the region, as (first, last) sample indices.
        let mut runs: Vec<(usize, usize)> = Vec::new();
        let mut open: Option<usize> = None;
        for k in 0..=n {
            match (far(at(k)), open) {
                (true, None) => open = Some(k),
                (false, Some(a)) => {
                    runs.push((a, k - 1));
                    open = None;
                }
                _ => {}
            }
        }
        if let Some(a) = open {
            runs.push((a, n));
        }
        for (a, b) in runs {
            if (b - a) as f64 * step >= min_len {
                out.line_to(at(a), Mode::Cover);
                out.line_to(at(b), Mode::Fly);
            }
        }
        out.line_to(w[1], Mode::Cover);
    }
    out
}

/// Whether a UGV's `path` stays on its traversable ground, every segment of it (pixel-exact, as
/// the validator checks); a UAV's always does. Every coverage candidate passes this gate,
/// whichever way it was laid (a ribbon's lane once ended 5 mm into a pixel the UGV may not drive
/// on).
pub(crate) fn on_ground(path: &Path, coverer: &Coverer) -> bool {
    match coverer {
        Coverer::Uav => true,
        Coverer::Ugv { traversable, .. } => path
            .points
            .windows(2)
            .all(|w| traversable.segment_inside(w[0], w[1])),
    }
}

/// Fraction of `region` swept by the `cover` segments of `path`.
pub(crate) fn swept_ratio(region: &Mask, path: &Path, footprint: f64) -> f64 {
    let mut sweep = Sweep::new(region.grid);
    for (w, m) in path.points.windows(2).zip(&path.modes) {
        if *m == Mode::Cover {
            sweep.segment(w[0], w[1], footprint / 2.0);
        }
    }
    sweep.ratio(region)
}

/// Columns of `cell` at which lanes run, so that every column is within `reach` columns of one.
fn lane_columns(cell: &Cell, reach: usize) -> Vec<usize> {
    let w = cell.intervals.len();
    let span = 2 * reach + 1;
    let mut n = w.div_ceil(span).max(1);
    loop {
        let cols: Vec<usize> = (0..n)
            .map(|i| {
                let x = ((i as f64 + 0.5) * w as f64 / n as f64 - 0.5).round();
                cell.first_col + (x.max(0.0) as usize).min(w - 1)
            })
            .collect();
        let ok = cols[0] - cell.first_col <= reach
            && cell.last_col() - cols[n - 1] <= reach
            && cols.windows(2).all(|p| p[1] - p[0] <= span);
        if ok || n >= w {
            let mut cols = cols;
            cols.dedup();
            return cols;
        }
        n += 1;
    }
}

/// Column groups of a UAV cell, each swept by one lane along its middle: as few as can be, of
/// near-equal size, each spanning at most `footprint - 2 slack` between its outer column centres
/// (so every pixel centre of the group is within half a footprint of the lane).
fn uav_lane_groups(cell: &Cell, q: f64, footprint: f64, slack: f64) -> Vec<(usize, usize)> {
    let w = cell.intervals.len();
    let per = (((footprint - 2.0 * slack).max(0.0) / q + 1e-9).floor() as usize + 1).max(1);
    let n = w.div_ceil(per);
    (0..n)
        .map(|k| {
            let (a, b) = (k * w / n, (k + 1) * w / n - 1);
            (cell.first_col + a, cell.first_col + b)
        })
        .collect()
}

/// Lays lanes over the cells of `d` in postman order. `None` for a UGV path that would leave
/// traversable ground.
pub(crate) fn lay_lanes(
    d: &Decomposition,
    footprint: f64,
    coverer: &Coverer,
    start: Point,
    mut router: Option<&mut Router>,
) -> Option<Path> {
    let f = &d.frame;
    let aligned = f.axis_aligned();
    // Slack for resampling: at other angles a pixel centre can sit up to ~0.7 cells off.
    let slack = if aligned { 1e-9 } else { 0.75 * f.q };
    let reach_m = (footprint / 2.0 - slack).max(0.0);
    let reach = (reach_m / f.q).floor() as usize;
    let is_uav = matches!(coverer, Coverer::Uav);
    let ext = if aligned || !is_uav { 0.0 } else { slack };

    let order = cell_order(d, start);
    let mut path = coverer.start_path();
    for t in &order {
        let cell = &d.cells[t.cell];
        // Columns each lane sweeps; the UGV's lanes run along one column, the UAV's reach over
        // a group of them.
        let groups: Vec<(usize, usize)> = if is_uav {
            uav_lane_groups(cell, f.q, footprint, slack)
        } else {
            lane_columns(cell, reach)
                .into_iter()
                .map(|a| (a, a))
                .collect()
        };
        let all: Vec<usize> = groups.iter().map(|g| g.0).collect();
        // Indices into `all` of this pass's lanes, in walking order.
        let mut mine: Vec<usize> = (0..all.len()).filter(|k| k % t.passes == t.pass).collect();
        if !t.forward {
            mine.reverse();
        }
        // Side of the cell where the previous lane ended: true = high v.
        let mut at_top = false;
        for (li, &k) in mine.iter().enumerate() {
            let a = all[k];
            let (c0, c1) = groups[k];
            let (lo, hi) = (c0..=c1).fold((u32::MAX, 0), |(lo, hi), c| {
                let iv = cell.at(c);
                (lo.min(iv.0), hi.max(iv.1))
            });
            let u = 0.5 * (f.u_of(c0) + f.u_of(c1));
            let bottom = f.to_map(u, f.v_of(lo as usize) - ext);
            let top = f.to_map(u, f.v_of(hi as usize) + ext);
            if li == 0 {
                let here = path.end().unwrap_or(start);
                at_top = here.dist(top) < here.dist(bottom);
                let first = if at_top { top } else { bottom };
                transit(&mut path, first, coverer, router.as_deref_mut())?;
            } else if is_uav {
                path.line_to(if at_top { top } else { bottom }, Mode::Cover);
            } else {
                boundary_step(&mut path, f, cell, all[mine[li - 1]], a, at_top);
            }
            // Which side (false = lower columns) the stepovers before and after this lane walk.
            let came_from = (li > 0).then(|| mine[li - 1] > k);
            let goes_to = (li + 1 < mine.len()).then(|| mine[li + 1] > k);
            let spurs = (!is_uav).then_some(Spurs {
                f,
                cell,
                all: &all,
                k,
                reach_m,
            });
            if let Some(sp) = &spurs {
                sp.walk_except(&mut path, came_from, at_top);
            }
            let other = if at_top { bottom } else { top };
            path.line_to(other, Mode::Cover);
            at_top = !at_top;
            if let Some(sp) = &spurs {
                sp.walk_except(&mut path, goes_to, at_top);
            }
        }
    }
    let path = path.simplified();
    if !on_ground(&path, coverer) {
        return None;
    }
    Some(path)
}

/// Moves to `to`: straight for the UAV (part of its coverage path), routed for the UGV.
pub(crate) fn transit(
    path: &mut Path,
    to: Point,
    coverer: &Coverer,
    router: Option<&mut Router>,
) -> Option<()> {
    let Some(from) = path.end() else {
        path.line_to(to, Mode::Cover);
        return Some(());
    };
    match (coverer, router) {
        (Coverer::Ugv { .. }, Some(router)) => {
            let route = router.route(from, to)?;
            for p in route.into_iter().skip(1) {
                path.line_to(p, Mode::Drive);
            }
        }
        _ => path.line_to(to, Mode::Cover),
    }
    Some(())
}

/// Short there-and-back walks along the cell boundary from a UGV lane's end, into the half-gap
/// towards a neighbouring lane that no stepover walks on this side. Without them a slanted
/// boundary leaves corners between lanes unswept (the lanes of the UGV must stay inside its ground,
/// so they cannot reach over the strip as the UAV's do). A spur is walked only as far as a boundary
/// pixel lies beyond the footprint's reach from the lane.
struct Spurs<'a> {
    f: &'a Frame,
    cell: &'a Cell,
    all: &'a [usize],
    k: usize,
    reach_m: f64,
}

impl Spurs<'_> {
    /// Walks the spurs on both sides of the lane but `skip`, the side a stepover walks.
    fn walk_except(&self, path: &mut Path, skip: Option<bool>, top: bool) {
        for upper in [false, true] {
            if skip != Some(upper) {
                self.walk(path, upper, top);
            }
        }
    }

    fn walk(&self, path: &mut Path, upper: bool, top: bool) {
        let (cell, all, k) = (self.cell, self.all, self.k);
        let a = all[k];
        let (lo, hi) = cell.at(a);
        let range: Vec<usize> = if upper {
            let end = if k + 1 < all.len() {
                (a + all[k + 1]) / 2
            } else {
                cell.last_col()
            };
            (a + 1..=end).collect()
        } else {
            let end = if k > 0 {
                (all[k - 1] + a) / 2 + 1
            } else {
                cell.first_col
            };
            (end..a).rev().collect()
        };
        let q = self.f.q;
        let mut farthest = None;
        for &c in &range {
            let (clo, chi) = cell.at(c);
            let beyond = if top {
                chi as f64 - hi as f64
            } else {
                lo as f64 - clo as f64
            };
            if beyond > 0.0 {
                let lateral = c.abs_diff(a) as f64 * q;
                if (lateral * lateral + (beyond * q).powi(2)).sqrt() > self.reach_m {
                    farthest = Some(c);
                }
            }
        }
        if let Some(c) = farthest {
            boundary_step(path, self.f, cell, a, c, top);
            boundary_step(path, self.f, cell, c, a, top);
        }
    }
}

/// Steps from the end of the lane at column `a1` to the start of the lane at `a2` along the
/// cell's boundary on the `top` (or bottom) side, column by column, never leaving the cell.
fn boundary_step(path: &mut Path, f: &Frame, cell: &Cell, a1: usize, a2: usize, top: bool) {
    let edge = |iv: (u32, u32)| if top { iv.1 } else { iv.0 };
    let mut b = edge(cell.at(a1));
    let mut a = a1;
    let step: i64 = if a2 > a1 { 1 } else { -1 };
    while a != a2 {
        let na = (a as i64 + step) as usize;
        let (lo, hi) = cell.at(na);
        if b < lo || b > hi {
            // Slide along this column into the overlap with the next one.
            b = b.clamp(lo, hi);
            path.line_to(f.to_map(f.u_of(a), f.v_of(b as usize)), Mode::Cover);
        }
        path.line_to(f.to_map(f.u_of(na), f.v_of(b as usize)), Mode::Cover);
        let nb = edge((lo, hi));
        if nb != b {
            b = nb;
            path.line_to(f.to_map(f.u_of(na), f.v_of(b as usize)), Mode::Cover);
        }
        a = na;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::Grid;

    fn field(w: usize, h: usize, hole: Option<(usize, usize, usize, usize)>) -> Mask {
        let g = Grid {
            width: w,
            height: h,
            resolution: 1.0,
        };
        let mut m = Mask::from_bits(g, vec![true; w * h]);
        if let Some((i0, j0, i1, j1)) = hole {
            for j in j0..j1 {
                for i in i0..i1 {
                    m.set(i, j, false);
                }
            }
        }
        m
    }

    #[test]
    fn ugv_path_on_a_field_with_a_pond_never_enters_it() {
        let m = field(40, 30, Some((15, 10, 25, 20)));
        let cov = Coverer::Ugv {
            traversable: &m,
            launch: Some(Point::new(0.5, 0.5)),
        };
        let p = best_coverage_path(&m, 3.0, &cov, Point::new(0.5, 0.5), &SWEEP_ANGLES).unwrap();
        for w in p.path.points.windows(2) {
            assert!(m.segment_inside(w[0], w[1]));
        }
    }

    #[test]
    fn long_thin_field_is_swept_along_its_length() {
        // 60 m east-west by 8 m: lanes east-west (90 degrees) beat north-south ones.
        let m = field(60, 8, None);
        let p = best_coverage_path(&m, 4.0, &Coverer::Uav, Point::new(0.0, 0.0), &SWEEP_ANGLES)
            .unwrap();
        assert_eq!(p.angle_deg, 90.0);
    }

    #[test]
    fn lane_columns_leave_no_column_out_of_reach() {
        let cell = Cell {
            first_col: 3,
            intervals: vec![(0, 5); 17],
            left: 0,
            right: 1,
        };
        for reach in 0..5 {
            let cols = lane_columns(&cell, reach);
            for a in 3..20usize {
                assert!(
                    cols.iter().any(|&c| c.abs_diff(a) <= reach),
                    "reach {reach} col {a}"
                );
            }
        }
    }
}
