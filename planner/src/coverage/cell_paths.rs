//! Directions per cell (as ETH's polygon_coverage_planning chooses them): a composite coverage
//! path whose cells are each swept at their own angle.
//!
//! The region is decomposed at an axis-aligned angle (0 or 90 degrees, where the decomposition's
//! cells are exactly the region's pixels). Each cell, in Chinese Postman order, is swept alone at
//! the best of the candidate angles and of the angles its shape suggests (`hull`: least width,
//! longest edges, in 1-degree steps). A cell much longer than it is wide (a winding river, a long
//! road) is cut into pieces about four widths long, each with its own angle, when that is
//! shorter. Which end each piece starts from is chosen by a dynamic program over the order (two
//! ends per piece, a restricted generalised TSP), and the pieces are joined by straight transits
//! (UAV) or shortest drives on traversable ground (UGV). The caller keeps this path only when it
//! is shorter than the best single-angle one and covers as much.

use crate::coverage::coverage_path::{
    best_coverage_path, better, finished, on_ground, transit, CoveragePath, Coverer,
    COVERAGE_TARGET,
};
use crate::coverage::decomposition::{decompose, Cell, Frame};
use crate::coverage::hull::suggested_angles;
use crate::coverage::path::Path;
use crate::coverage::postman::cell_order;
use crate::map::grid::{Grid, Mask};
use agcvg_shared::Point;

/// Angles every piece of a per-cell sweep tries, besides those its shape suggests.
const PIECE_ANGLES: [f64; 4] = [0.0, 45.0, 90.0, 135.0];

/// The coverage path of `region`: the shortest of the single-angle sweeps (the candidate angles
/// and those the region's shape suggests) and the per-cell composites, among those that reach the
/// coverage target. `None` when the region vanishes at every angle.
pub fn coverage_path(
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    start: Point,
    angles: &[f64],
) -> Option<CoveragePath> {
    let g = region.grid;
    // The hull of a raster is the hull of each row's first and last set pixels.
    let mut extremes: Vec<Point> = Vec::new();
    for j in 0..g.height {
        let row = (0..g.width).filter(|&i| region.get(i, j));
        let (mut first, mut last) = (None, None);
        for i in row {
            first.get_or_insert(i);
            last = Some(i);
        }
        if let (Some(a), Some(b)) = (first, last) {
            extremes.push(g.center(a, j));
            extremes.push(g.center(b, j));
        }
    }
    let mut all: Vec<f64> = angles.to_vec();
    for a in suggested_angles(&extremes) {
        if !all.iter().any(|b| (a - b).abs() < 0.5) {
            all.push(a);
        }
    }
    // Every candidate gets its touch-up, the whole-region sweep too (it once went without, and
    // a random map kept 2% of its UGV region uncovered: two corner pixels its path drove over).
    let mut best = best_coverage_path(region, footprint, coverer, start, &all)
        .map(|c| touched(c, region, footprint, coverer))
        .filter(|c| on_ground(&c.path, coverer));
    let others = [
        // Each cell tries the angles its own shape suggests and the four principal ones.
        per_cell_path(region, footprint, coverer, start, &PIECE_ANGLES),
        crate::coverage::ribbon::ribbon_path(region, footprint, coverer, start),
        match coverer {
            Coverer::Uav => crate::coverage::ribbon::cross_ribbon_path(region, footprint, start),
            Coverer::Ugv { .. } => None,
        },
    ];
    for (name, c) in ["per-cell", "ribbon", "cross-ribbon"]
        .into_iter()
        .zip(others)
    {
        let c = c.map(|c| touched(c, region, footprint, coverer));
        if let Some(c) = c.filter(|c| {
            let ok = on_ground(&c.path, coverer);
            if !ok {
                tracing::debug!(
                    kind = name,
                    "coverage path rejected: it leaves traversable ground"
                );
            }
            ok
        }) {
            tracing::debug!(
                kind = name,
                length = c.path.length(),
                covered = c.coverage,
                "coverage path tried"
            );
            if best.as_ref().is_none_or(|b| better(&c, b)) {
                best = Some(c);
            }
        }
    }
    best
}

/// A path just short of the coverage target, with excursions to what it misses (`touch_up`)
/// when they bring it to the target.
fn touched(c: CoveragePath, region: &Mask, footprint: f64, coverer: &Coverer) -> CoveragePath {
    if c.coverage >= COVERAGE_TARGET || c.coverage < 0.95 {
        return c;
    }
    match crate::coverage::touch_up::to_target(&c.path, c.coverage, region, footprint, coverer) {
        Some((path, coverage)) => CoveragePath {
            path,
            coverage,
            ..c
        },
        None => c,
    }
}

/// The best composite path over the two axis-aligned base decompositions, if any.
pub fn per_cell_path(
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    start: Point,
    angles: &[f64],
) -> Option<CoveragePath> {
    let mut best: Option<CoveragePath> = None;
    for base in [0.0, 90.0] {
        if let Some(c) = composite(region, footprint, coverer, start, base, angles) {
            tracing::debug!(
                base,
                length = c.path.length(),
                covered = c.coverage,
                cells = c.cells,
                "per-cell sweep tried"
            );
            if best.as_ref().is_none_or(|b| better(&c, b)) {
                best = Some(c);
            }
        }
    }
    best
}

/// The pixels of columns `c0..=c1` of `cell` (an axis-aligned frame), as a mask cropped to their
/// bounding box, and the map offset of that box's corner.
fn crop(
    grid: Grid,
    f: &Frame,
    cell: &Cell,
    c0: usize,
    c1: usize,
) -> Option<(Mask, (usize, usize))> {
    let mut pix: Vec<(usize, usize)> = Vec::new();
    for a in c0..=c1 {
        let (lo, hi) = cell.at(a);
        for b in lo..=hi {
            if let Some(ij) = grid.pixel_of(f.to_map(f.u_of(a), f.v_of(b as usize))) {
                pix.push(ij);
            }
        }
    }
    let i0 = pix.iter().map(|p| p.0).min()?;
    let j0 = pix.iter().map(|p| p.1).min()?;
    let i1 = pix.iter().map(|p| p.0).max()?;
    let j1 = pix.iter().map(|p| p.1).max()?;
    let g = Grid {
        width: i1 - i0 + 1,
        height: j1 - j0 + 1,
        resolution: grid.resolution,
    };
    let mut m = Mask::empty(g);
    for (i, j) in pix {
        m.set(i - i0, j - j0, true);
    }
    Some((m, (i0, j0)))
}

/// `mask`'s window of `w` x `h` pixels from `(i0, j0)`.
fn window(mask: &Mask, i0: usize, j0: usize, w: usize, h: usize) -> Mask {
    let g = Grid {
        width: w,
        height: h,
        resolution: mask.grid.resolution,
    };
    let mut m = Mask::empty(g);
    for j in 0..h {
        for i in 0..w {
            m.set(i, j, mask.get_signed((i0 + i) as i64, (j0 + j) as i64));
        }
    }
    m
}

/// Column ranges cutting `cell` into pieces about four widths long (one piece when it is not
/// long).
fn pieces_of(cell: &Cell, q: f64, footprint: f64) -> Vec<(usize, usize)> {
    let w = cell.intervals.len();
    let mut heights: Vec<u32> = cell.intervals.iter().map(|iv| iv.1 - iv.0 + 1).collect();
    heights.sort_unstable();
    let h = heights[heights.len() / 2] as f64 * q;
    let piece = 4.0 * h.max(2.0 * footprint);
    let n = ((w as f64 * q / piece).ceil() as usize).clamp(1, w);
    (0..n)
        .map(|k| {
            (
                cell.first_col + k * w / n,
                cell.first_col + (k + 1) * w / n - 1,
            )
        })
        .collect()
}

/// The best single-region sweep of one piece, in map coordinates.
fn sweep_piece(
    region: &Mask,
    f: &Frame,
    cell: &Cell,
    cols: (usize, usize),
    footprint: f64,
    coverer: &Coverer,
    angles: &[f64],
) -> Option<Path> {
    let (mask, (i0, j0)) = crop(region.grid, f, cell, cols.0, cols.1)?;
    let r = region.grid.resolution;
    let centres: Vec<Point> = (0..mask.grid.height)
        .flat_map(|j| (0..mask.grid.width).map(move |i| (i, j)))
        .filter(|&(i, j)| mask.get(i, j))
        .map(|(i, j)| mask.grid.center(i, j))
        .collect();
    let mut local: Vec<f64> = angles.to_vec();
    for a in suggested_angles(&centres) {
        if !local.iter().any(|b| (a - b).abs() < 0.5) {
            local.push(a);
        }
    }
    let trav;
    let local_coverer = match coverer {
        Coverer::Uav => Coverer::Uav,
        Coverer::Ugv { traversable, .. } => {
            trav = window(traversable, i0, j0, mask.grid.width, mask.grid.height);
            Coverer::Ugv {
                traversable: &trav,
                launch: None,
            }
        }
    };
    let best = best_coverage_path(
        &mask,
        footprint,
        &local_coverer,
        Point::new(0.0, 0.0),
        &local,
    )?;
    let off = Point::new(i0 as f64 * r, j0 as f64 * r);
    Some(Path {
        points: best.path.points.iter().map(|&p| p + off).collect(),
        modes: best.path.modes,
    })
}

/// The composite path over the decomposition at `base` degrees.
fn composite(
    region: &Mask,
    footprint: f64,
    coverer: &Coverer,
    start: Point,
    base: f64,
    angles: &[f64],
) -> Option<CoveragePath> {
    let sampling = coverer.sampling();
    // The UGV's ground is often ragged (a scan's noise): its specks and one-pixel spurs would
    // each make cells of their own, so the cells come from the ground opened by a quarter
    // footprint (lanes then stay inside the ground; coverage is still measured on all of it).
    let smooth;
    let cells_of = match coverer {
        Coverer::Ugv { .. } => {
            smooth = crate::map::morphology::open(region, footprint / 4.0);
            &smooth
        }
        Coverer::Uav => region,
    };
    let d = decompose(cells_of, base.to_radians(), sampling);
    let f = &d.frame;
    let mut seen = vec![false; d.cells.len()];
    let mut pieces: Vec<Path> = Vec::new();
    for t in cell_order(&d, start) {
        if std::mem::replace(&mut seen[t.cell], true) {
            continue;
        }
        let cell = &d.cells[t.cell];
        let whole = sweep_piece(
            region,
            f,
            cell,
            (cell.first_col, cell.last_col()),
            footprint,
            coverer,
            angles,
        )?;
        let mut cut = pieces_of(cell, f.q, footprint);
        let mut chosen = vec![whole];
        if cut.len() > 1 {
            if !t.forward {
                cut.reverse();
            }
            let parts: Option<Vec<Path>> = cut
                .iter()
                .map(|&c| sweep_piece(cells_of, f, cell, c, footprint, coverer, angles))
                .collect();
            if let Some(parts) = parts {
                let joints: f64 = parts
                    .windows(2)
                    .map(|w| {
                        let (a, b) = (&w[0], &w[1]);
                        let ends = [a.points[0], *a.points.last().expect("a piece has points")];
                        let starts = [b.points[0], *b.points.last().expect("a piece has points")];
                        ends.iter()
                            .flat_map(|e| starts.iter().map(move |s| e.dist(*s)))
                            .fold(f64::INFINITY, f64::min)
                    })
                    .sum();
                let total: f64 = parts.iter().map(Path::length).sum::<f64>() + joints;
                tracing::trace!(
                    cell = t.cell,
                    whole = chosen[0].length(),
                    pieces = parts.len(),
                    total,
                    "cell cut in pieces?"
                );
                if total < chosen[0].length() {
                    chosen = parts;
                }
            }
        }
        pieces.extend(chosen);
    }
    if pieces.is_empty() {
        return None;
    }
    // Which end each piece starts from: least total transit, by dynamic programming.
    let ends = |p: &Path, rev: bool| {
        let (a, b) = (p.points[0], *p.points.last().expect("a piece has points"));
        if rev {
            (b, a)
        } else {
            (a, b)
        }
    };
    let n = pieces.len();
    let mut cost = vec![[f64::INFINITY; 2]; n];
    let mut from = vec![[0usize; 2]; n];
    for v in 0..2 {
        cost[0][v] = start.dist(ends(&pieces[0], v == 1).0);
    }
    for k in 1..n {
        for v in 0..2 {
            let s = ends(&pieces[k], v == 1).0;
            for u in 0..2 {
                let c = cost[k - 1][u] + ends(&pieces[k - 1], u == 1).1.dist(s);
                if c < cost[k][v] {
                    cost[k][v] = c;
                    from[k][v] = u;
                }
            }
        }
    }
    let mut v = if cost[n - 1][0] <= cost[n - 1][1] {
        0
    } else {
        1
    };
    let mut rev = vec![false; n];
    for k in (0..n).rev() {
        rev[k] = v == 1;
        v = from[k][v];
    }
    let mut router = coverer.router();
    let mut path = coverer.start_path();
    for (p, &r) in pieces.iter().zip(&rev) {
        let p = if r { p.reversed() } else { p.clone() };
        transit(&mut path, p.points[0], coverer, router.as_mut())?;
        for (k, &m) in p.modes.iter().enumerate() {
            path.line_to(p.points[k + 1], m);
        }
    }
    finished(path, region, footprint, coverer, base, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(w: usize, h: usize, f: impl Fn(usize, usize) -> bool) -> Mask {
        let g = Grid {
            width: w,
            height: h,
            resolution: 1.0,
        };
        let mut m = Mask::empty(g);
        for j in 0..h {
            for i in 0..w {
                m.set(i, j, f(i, j));
            }
        }
        m
    }

    #[test]
    fn an_l_shaped_road_is_driven_along_both_arms() {
        // A 4 m wide road going east 80 m, then north 80 m: per cell, each arm is swept by
        // lanes along it.
        let road = mask(84, 84, |i, j| j < 4 || i >= 80);
        let cov = Coverer::Ugv {
            traversable: &road,
            launch: Some(Point::new(0.5, 0.5)),
        };
        let composite =
            per_cell_path(&road, 3.0, &cov, Point::new(0.5, 0.5), &crate::SWEEP_ANGLES).unwrap();
        assert!(composite.coverage >= 0.995, "{}", composite.coverage);
        // Two lanes along each 80 m arm and a few metres of stepovers: a square wave in either
        // arm would add over 30 m.
        assert!(
            composite.path.length() < 1.1 * 320.0,
            "{}",
            composite.path.length()
        );
        for w in composite.path.points.windows(2) {
            assert!(road.segment_inside(w[0], w[1]));
        }
    }
}
