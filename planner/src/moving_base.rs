//! The UGV as a moving base: once its coverage path is done, the UGV drives on to where the UAV's
//! remaining work is instead of parking at its path's end.
//!
//! The extension follows `pi_a'` from the point where the UGV would park: every half battery of
//! flight along `pi_a'` the ground nearest that point (reachable from the launch point) becomes a
//! stop, stops closer than two UGV footprints to the last one are skipped, and consecutive stops
//! are joined by shortest drives on traversable ground (the same router as the UGV's transits).
//! The sortie program then runs over `pi_g` followed by this drive, so it chooses for itself how
//! far along the drive the UGV goes, where it holds for several sorties, and where it waits.

use crate::grid_path::Router;
use crate::path::{ArcPath, Path};
use crate::planner::Prepared;
use agcvg_shared::Mode;

/// `pi_g` followed by a drive that follows `pi_a'` from distance `from` to its end; `None` when
/// there is nothing to follow or no stop can be reached.
pub fn extended_base(prep: &Prepared, from: f64) -> Option<ArcPath> {
    let a = &prep.uav_path;
    let m = prep.model;
    let f = &prep.world.file;
    if from >= a.length() - 1e-9 {
        return None;
    }
    let world = prep.world;
    let (i, j) = world.grid.pixel_of(world.launch)?;
    let ground = world.traversable.component_of(i, j);
    let mut router = Router::new(&world.traversable);
    let step = (0.5 * m.flight_budget().ok()? * m.uav_speed).max(f.uav.footprint);
    let mut path: Path = prep.ugv_path.path.clone();
    let mut here = path.end()?;
    let mut s = from;
    let mut stops = 0;
    loop {
        let p = a.point_at(s);
        if let Some(stop) = ground.nearest_set(p) {
            if stop.dist(here) > 2.0 * f.ugv.footprint {
                if let Some(route) = router.route(here, stop) {
                    for q in route.into_iter().skip(1) {
                        path.line_to(q, Mode::Drive);
                    }
                    here = stop;
                    stops += 1;
                }
            }
        }
        if s >= a.length() {
            break;
        }
        s = (s + step).min(a.length());
    }
    tracing::debug!(from, stops, "moving base extended");
    (stops > 0).then(|| ArcPath::new(path.densified(f.ugv.footprint)))
}
