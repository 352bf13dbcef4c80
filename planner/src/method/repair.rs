//! Local repair of a sortie that would break the battery: flying a piece of `pi_a'` from where
//! the UGV stands, using every rendezvous the model allows, without re-solving anything else.
//!
//! Steps, each tried only when the one before fails (each counts as one repair):
//! 1. the planned sortie as it is (not a repair);
//! 2. the whole piece, landing at the best point of the UGV's path it can reach in time (any
//!    waypoint inside a leg, not only leg ends);
//! 3. the longest prefix of the piece that some such point can close; the rest is flown next
//!    from where that sortie landed;
//! 4. riding docked further along the UGV's path to the first point from which a sortie can
//!    reach the piece;
//! 5. the UGV leaving its path: it drives (routed on traversable ground) to the ground nearest the
//!    piece and the UAV flies out and back from there; after its coverage is done this is how
//!    the UGV follows the remaining UAV work instead of parking at its path's end.
//!
//! Only when no ground the UGV can reach lies within a sortie's round trip of the piece is the
//! piece infeasible, and the error says how far it is.

use crate::coverage::grid_path::Router;
use crate::coverage::path::Path;
use crate::error::PlanError;
use crate::map::grid::Mask;
use crate::prepare::Prepared;
use crate::rendezvous::schedule::{Simulator, Sortie, SortieTiming};
use agcvg_shared::{Mode, Point, TIME_EPS};

/// Repairs sorties over one prepared scenario; holds the routing state for step 5.
pub struct Repairer<'p> {
    prep: &'p Prepared<'p>,
    method: &'static str,
    /// Ground the UGV can reach from the launch point (built on first use of step 5).
    ground: Option<(Mask, Router<'p>)>,
    /// Repairs made so far.
    pub repairs: usize,
}

impl<'p> Repairer<'p> {
    /// A repairer for `method` (named in errors).
    pub fn new(prep: &'p Prepared<'p>, method: &'static str) -> Self {
        Repairer {
            prep,
            method,
            ground: None,
            repairs: 0,
        }
    }

    fn limit(&self) -> f64 {
        self.prep.model.battery + TIME_EPS
    }

    /// Flies the piece `a0..a1` of `pi_a'`, starting with `planned` when given.
    pub fn fly_piece(
        &mut self,
        sim: &mut Simulator,
        mut a0: f64,
        a1: f64,
        planned: Option<&Sortie>,
    ) -> Result<(), PlanError> {
        if let Some(so) = planned {
            // A repair before may have left the UGV past the planned take-off: start from there.
            let here = sim.position_s();
            let moved;
            let so = if so.takeoff_s < here - 1e-9 {
                let mut route = so.route.clone();
                let at = sim.base().point_at(here);
                route.points[0] = at;
                if so.rendezvous_s < here {
                    *route.points.last_mut().expect("a route has points") = at;
                }
                moved = Sortie {
                    takeoff_s: here,
                    route,
                    rendezvous_s: so.rendezvous_s.max(here),
                };
                &moved
            } else {
                so
            };
            if sim.preview(so).airborne() <= self.limit() {
                sim.fly(so);
                return Ok(());
            }
        }
        let step = self.prep.min_cluster();
        let mut takeoff = planned.map_or(sim.position_s(), |so| so.takeoff_s.max(sim.position_s()));
        while a1 - a0 > 1e-9 {
            self.repairs += 1;
            // Steps 2 and 3: the longest prefix some point of the path can close.
            if let Some((a, so)) = self.longest_prefix(sim, takeoff, a0, a1, step) {
                sim.fly(&so);
                a0 = a;
                takeoff = sim.position_s();
                continue;
            }
            // Step 4: further along the path.
            if let Some(s) = self.ahead(sim, a0, step) {
                takeoff = s;
                continue;
            }
            // Step 5: off the path.
            a0 = self.fly_off_path(sim, a0, a1, step)?;
            takeoff = sim.position_s();
        }
        Ok(())
    }

    /// The sortie taking off at `takeoff` that covers `a0..a` and lands at the best point of the
    /// UGV's path it can reach in time, if any lands within the battery.
    fn best_landing(&self, sim: &Simulator, takeoff: f64, a0: f64, a: f64) -> Option<Sortie> {
        let prep = self.prep;
        let g = sim.base();
        let m = prep.model;
        let from = g.point_at(takeoff);
        let (p0, p1) = (prep.uav_path.point_at(a0), prep.uav_path.point_at(a));
        let fixed = from.dist(p0) + (a - a0);
        let reach = m.flight_budget().unwrap_or(0.0) * m.ugv_speed;
        let lo = g.cum.partition_point(|&c| c < takeoff);
        let hi = g.cum.partition_point(|&c| c <= takeoff + reach);
        let mut best: Option<(SortieTiming, f64)> = None;
        let mut consider = |s: f64| {
            let t = sim.preview_parts(takeoff, fixed + p1.dist(g.point_at(s)), s);
            if t.airborne() > self.limit() {
                return;
            }
            let better = best.is_none_or(|(b, bs)| {
                t.landed < b.landed - 1e-9 || (t.landed <= b.landed + 1e-9 && s < bs)
            });
            if better {
                best = Some((t, s));
            }
        };
        consider(takeoff);
        for k in lo..hi {
            consider(g.cum[k]);
        }
        let (_, s) = best?;
        let mut route = Path::start(from);
        route.extend(&prep.uav_path.slice(a0, a), Mode::Fly);
        route.line_to(g.point_at(s), Mode::Fly);
        Some(Sortie {
            takeoff_s: takeoff,
            route,
            rendezvous_s: s,
        })
    }

    /// The longest prefix `a0..a` (at least `step` long, or all of the piece) that a sortie from
    /// `takeoff` can fly, found by bisection on `a`.
    fn longest_prefix(
        &self,
        sim: &Simulator,
        takeoff: f64,
        a0: f64,
        a1: f64,
        step: f64,
    ) -> Option<(f64, Sortie)> {
        if let Some(so) = self.best_landing(sim, takeoff, a0, a1) {
            return Some((a1, so));
        }
        let first = (a0 + step).min(a1);
        let mut found = (first, self.best_landing(sim, takeoff, a0, first)?);
        let (mut lo, mut hi) = (first, a1);
        while hi - lo > step {
            let mid = 0.5 * (lo + hi);
            match self.best_landing(sim, takeoff, a0, mid) {
                Some(so) => {
                    found = (mid, so);
                    lo = mid;
                }
                None => hi = mid,
            }
        }
        Some(found)
    }

    /// The first point further along the UGV's path from which a sortie can fly at least `step`
    /// of the piece starting at `a0`.
    fn ahead(&self, sim: &Simulator, a0: f64, step: f64) -> Option<f64> {
        let g = sim.base();
        let from = g.cum.partition_point(|&c| c <= sim.position_s());
        let p = self.prep.uav_path.point_at(a0);
        let m = self.prep.model;
        let radius = 0.5 * m.flight_budget().ok()? * m.uav_speed;
        (from..g.cum.len())
            .filter(|&k| g.path.points[k].dist(p) < radius)
            .map(|k| g.cum[k])
            .find(|&s| self.longest_prefix(sim, s, a0, a0 + step, step).is_some())
    }

    /// Step 5: the UGV drives to the reachable ground nearest the piece's start and the UAV flies
    /// out and back from there, as much of the piece as one battery allows. Returns where the
    /// next piece starts.
    fn fly_off_path(
        &mut self,
        sim: &mut Simulator,
        a0: f64,
        a1: f64,
        step: f64,
    ) -> Result<f64, PlanError> {
        let prep = self.prep;
        let p = prep.uav_path.point_at(a0);
        let limit = self.limit();
        let star = |sim: &Simulator, a: f64| -> Option<Path> {
            let here = sim.position();
            let mut route = Path::start(here);
            route.extend(&prep.uav_path.slice(a0, a), Mode::Fly);
            route.line_to(here, Mode::Fly);
            (sim.preview_here(&route).airborne() <= limit).then_some(route)
        };
        if sim.is_off_base() || sim.coverage_done() || star(sim, (a0 + step).min(a1)).is_none() {
            let (ground, router) = self.ground.get_or_insert_with(|| {
                let t = &prep.world.traversable;
                let (i, j) = t
                    .grid
                    .pixel_of(prep.world.launch)
                    .expect("launch is on the raster");
                (t.component_of(i, j), Router::new(t))
            });
            let here = sim.position();
            let route = ground
                .nearest_set(p)
                .and_then(|target| router.route(here, target));
            match route {
                Some(route) => sim.drive_off(&route[1..]),
                None => return Err(self.infeasible(p, f64::INFINITY)),
            }
        }
        // The longest prefix flown out and back.
        let first = (a0 + step).min(a1);
        let Some(mut route) = star(sim, first) else {
            return Err(self.infeasible(p, sim.position().dist(p)));
        };
        let mut a = first;
        if let Some(r) = star(sim, a1) {
            route = r;
            a = a1;
        } else {
            let (mut lo, mut hi) = (first, a1);
            while hi - lo > step {
                let mid = 0.5 * (lo + hi);
                match star(sim, mid) {
                    Some(r) => {
                        route = r;
                        a = mid;
                        lo = mid;
                    }
                    None => hi = mid,
                }
            }
        }
        sim.fly_here(&route);
        Ok(a)
    }

    fn infeasible(&self, p: Point, distance: f64) -> PlanError {
        let m = self.prep.model;
        let out = 0.5 * m.flight_budget().unwrap_or(0.0) * m.uav_speed;
        PlanError::Infeasible {
            method: self.method.into(),
            reason: if distance.is_finite() {
                format!(
                    "the UAV path near ({:.1}, {:.1}) is {distance:.1} m from the nearest ground the UGV can reach, but one battery ({} s less take-off and landing, at {} m/s) flies at most {out:.1} m out and back",
                    p.x, p.y, m.battery, m.uav_speed
                )
            } else {
                format!(
                    "no ground the UGV can reach is near the UAV path at ({:.1}, {:.1})",
                    p.x, p.y
                )
            },
        }
    }
}
