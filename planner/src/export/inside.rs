//! Lane ends kept inside the region (`export --inside SCENARIO`): a coverage path's lanes may
//! overhang the UAV region's edge (the footprint sweeps the edge from beyond it); a field that
//! must not be overflown gets every coverage point outside the region moved onto the nearest
//! pixel centre of the region.

use crate::map::grid::Mask;
use agcvg_shared::{Mode, Plan, Point, VehicleKind};

/// How far a point is looked for inside the region, metres: beyond it a point stays (it is no
/// lane end that overhangs, and the plan is left as it is there).
pub const INSIDE_SEARCH_M: f64 = 50.0;

/// What [`keep_inside`] moved.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moved {
    /// Coverage points moved.
    pub points: usize,
    /// The longest move, metres.
    pub farthest_m: f64,
    /// Coverage points outside the region with no region pixel within [`INSIDE_SEARCH_M`].
    pub left: usize,
}

/// `plan` with every UAV coverage point (mode `cover`) outside `region` moved onto the nearest
/// centre of a region pixel; every other point as it was. The times stay the plan's: a moved
/// leg is flown at the speed the autopilot is told, so its time changes by the distance moved
/// over that speed.
pub fn keep_inside(plan: &Plan, region: &Mask) -> (Plan, Moved) {
    let mut out = plan.clone();
    let mut moved = Moved::default();
    let reach = (INSIDE_SEARCH_M / region.grid.resolution).ceil() as i64;
    for v in out
        .vehicles
        .iter_mut()
        .filter(|v| v.kind == VehicleKind::Uav)
    {
        for p in v.track.iter_mut().filter(|p| p.mode == Mode::Cover) {
            let here = p.pos();
            if region.contains(here) {
                continue;
            }
            match nearest_inside(region, here, reach) {
                Some(q) => {
                    moved.points += 1;
                    moved.farthest_m = moved.farthest_m.max(here.dist(q));
                    (p.x, p.y) = (q.x, q.y);
                }
                None => moved.left += 1,
            }
        }
    }
    (out, moved)
}

/// The nearest centre of a set pixel of `region` to `p`, within `reach` pixels (rings of
/// growing radius; a ring's best is final once no farther ring can be nearer).
fn nearest_inside(region: &Mask, p: Point, reach: i64) -> Option<Point> {
    let r = region.grid.resolution;
    let (ci, cj) = ((p.x / r).floor() as i64, (p.y / r).floor() as i64);
    let mut best: Option<(f64, Point)> = None;
    for ring in 0..=reach {
        // Every pixel of this ring is at least (ring - 1) pixels from p.
        if best.is_some_and(|(d, _)| d < ((ring - 1).max(0) as f64) * r) {
            break;
        }
        for di in -ring..=ring {
            for dj in -ring..=ring {
                if di.abs() != ring && dj.abs() != ring {
                    continue;
                }
                let (i, j) = (ci + di, cj + dj);
                if !region.get_signed(i, j) {
                    continue;
                }
                let q = region.grid.center(i as usize, j as usize);
                let d = p.dist(q);
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, q));
                }
            }
        }
    }
    best.map(|(_, q)| q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::grid::Grid;

    #[test]
    fn a_point_beyond_the_edge_goes_to_the_nearest_pixel_centre() {
        let grid = Grid {
            width: 10,
            height: 10,
            resolution: 1.0,
        };
        let mut m = Mask::empty(grid);
        for i in 0..5 {
            for j in 0..10 {
                m.set(i, j, true);
            }
        }
        let q = nearest_inside(&m, Point::new(7.2, 3.4), 20).unwrap();
        assert_eq!(q, Point::new(4.5, 3.5));
        assert!(nearest_inside(&Mask::empty(grid), Point::new(1.0, 1.0), 20).is_none());
    }
}
