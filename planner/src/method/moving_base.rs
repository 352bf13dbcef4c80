//! The UGV as a moving base: once its coverage path is done, the UGV drives on to where the UAV's
//! remaining work is instead of parking at its path's end.
//!
//! The extension follows `pi_a'` from the point where the UGV would park: every half battery of
//! flight along `pi_a'` the ground nearest that point (reachable from the launch point) becomes a
//! stop, stops closer than two UGV footprints to the last one are skipped, and consecutive stops
//! are joined by shortest drives on traversable ground (the same router as the UGV's transits).
//! The sortie program then runs over `pi_g` followed by this drive, so it chooses for itself how
//! far along the drive the UGV goes, where it holds for several sorties, and where it waits.

use crate::coverage::grid_path::Router;
use crate::coverage::path::{ArcPath, Path};
use crate::prepare::Prepared;
use agcvg_shared::Mode;

/// The drive from `from` that follows `pi_a'` from distance `a0` to `a1`: for each window of
/// two batteries of flight along `pi_a'`, a stop at the ground nearest one of the window's points,
/// the one that is near the window's work and near where the UGV stands (so it moves with the
/// work instead of zig-zagging between the two ends of long lanes). Returns the drive and its
/// stops.
fn follow(
    prep: &Prepared,
    router: &mut Router,
    ground: &crate::map::grid::Mask,
    from: agcvg_shared::Point,
    a0: f64,
    a1: f64,
) -> Option<(Path, usize)> {
    let a = &prep.uav_path;
    let m = prep.model;
    let f = &prep.world.file;
    let sortie = (m.flight_budget().ok()? * m.uav_speed).max(f.uav.footprint);
    let (window, step) = (2.0 * sortie, 0.5 * sortie);
    let mut path = Path::start(from);
    let mut here = from;
    let mut s = a0;
    let mut stops = 0;
    while s < a1 {
        let e = (s + window).min(a1);
        let n = ((e - s) / step).ceil().max(1.0) as usize;
        let samples: Vec<agcvg_shared::Point> = (0..=n)
            .map(|k| a.point_at(s + (e - s) * k as f64 / n as f64))
            .collect();
        let best = samples
            .iter()
            .filter_map(|&p| ground.nearest_set(p))
            .map(|c| {
                let work = samples.iter().map(|q| q.dist(c)).sum::<f64>() / samples.len() as f64;
                (c, here.dist(c) + 2.0 * work)
            })
            .min_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((stop, _)) = best {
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
        s = e;
    }
    Some((path, stops))
}

fn ground_and_router<'w>(prep: &Prepared<'w>) -> Option<(crate::map::grid::Mask, Router<'w>)> {
    let world = prep.world;
    let (i, j) = world.grid.pixel_of(world.launch)?;
    Some((
        world.traversable.component_of(i, j),
        Router::new(&world.traversable),
    ))
}

/// `pi_g` followed by a drive that follows `pi_a'` from distance `from` to its end; `None` when
/// there is nothing to follow or no stop can be reached.
pub fn extended_base(prep: &Prepared, from: f64) -> Option<ArcPath> {
    let a = &prep.uav_path;
    if from >= a.length() - 1e-9 {
        return None;
    }
    let (ground, mut router) = ground_and_router(prep)?;
    let mut path: Path = prep.ugv_path.path.clone();
    let (tail, stops) = follow(prep, &mut router, &ground, path.end()?, from, a.length())?;
    path.extend(&tail, Mode::Drive);
    tracing::debug!(from, stops, "moving base extended");
    (stops > 0).then(|| ArcPath::new(path.densified(prep.world.file.ugv.footprint)))
}

/// `pi_g` with a detour where the UGV would hold at distance `hold` for the sorties that cover
/// `pi_a'` from `a0` to `a1`: it follows that work instead and comes back to `hold` to go on.
/// The whole base is then the UGV's to drive.
pub fn detour_base(prep: &Prepared, hold: f64, a0: f64, a1: f64) -> Option<ArcPath> {
    let (ground, mut router) = ground_and_router(prep)?;
    let g = &prep.ugv_path;
    let at = g.point_at(hold);
    let (mut out, stops) = follow(prep, &mut router, &ground, at, a0, a1)?;
    if stops == 0 {
        return None;
    }
    let back = router.route(out.end()?, at)?;
    for q in back.into_iter().skip(1) {
        out.line_to(q, Mode::Drive);
    }
    let mut path = g.slice(0.0, hold);
    path.extend(&out, Mode::Drive);
    path.extend(&g.slice(hold, g.length()), Mode::Drive);
    tracing::debug!(hold, a0, a1, stops, "moving base detour");
    Some(ArcPath::new(path.densified(prep.world.file.ugv.footprint)))
}
