//! The schedule (AG-Cvg step 6): timestamps per the model of docs/model.md, produced by
//! playing sorties against the UGV's path.
//!
//! The UGV follows `pi_g` at constant speed. Before a sortie it holds at the take-off point until
//! the UAV is full, then while the UAV takes off; it drives to the rendezvous point; whoever
//! arrives first waits (the UAV hovers, the UGV waits); the UAV lands; then both go on. Over legs
//! without a sortie the UAV rides docked, charging.

use crate::coverage::path::{ArcPath, Path};
use agcvg_shared::{EnergyModel, Mode, Point, Rendezvous, TrackPoint};

/// One sortie to play: take off where the UGV is at distance `takeoff_s` along its path, fly
/// `route` (from that point to the rendezvous point), land where the UGV is at `rendezvous_s`.
#[derive(Clone, Debug)]
pub struct Sortie {
    /// Distance along `pi_g` of the take-off point.
    pub takeoff_s: f64,
    /// The UAV's route, `fly` and `cover` segments.
    pub route: Path,
    /// Distance along `pi_g` of the rendezvous point (`>= takeoff_s`).
    pub rendezvous_s: f64,
}

/// Times of a sortie played from the current state, without playing it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SortieTiming {
    /// Start of take-off.
    pub takeoff: f64,
    /// UAV reaches the rendezvous point.
    pub uav_arrival: f64,
    /// UGV reaches it.
    pub ugv_arrival: f64,
    /// Landing complete.
    pub landed: f64,
}

impl SortieTiming {
    /// From the start of take-off to the end of landing.
    pub fn airborne(&self) -> f64 {
        self.landed - self.takeoff
    }
}

/// Tracks, rendezvous and per-sortie times of a played schedule.
#[derive(Clone, Debug, Default)]
pub struct Timeline {
    /// UAV track.
    pub uav: Vec<TrackPoint>,
    /// UGV track.
    pub ugv: Vec<TrackPoint>,
    /// Rendezvous in order.
    pub rendezvous: Vec<Rendezvous>,
    /// Each sortie's times, in order.
    pub sorties: Vec<SortieTiming>,
}

/// Plays sorties one after another.
///
/// The UGV follows its base path (`pi_g`, possibly extended beyond its coverage part) forward; it
/// may also leave the base ([`Simulator::drive_off`]) to stand where remaining UAV work is, fly
/// sorties from there ([`Simulator::fly_here`]) and come back to where it left the base before
/// going on along it.
pub struct Simulator<'a> {
    model: EnergyModel,
    ugv_path: &'a ArcPath,
    /// The UGV's coverage is done once it reaches this distance along the base.
    coverage_end: f64,
    t: f64,
    s: f64,
    /// Off the base: the route driven from the base point at `s` to where the UGV stands.
    off: Option<Vec<Point>>,
    battery: f64,
    out: Timeline,
    /// Rendezvous whose departure is not known yet.
    pending: Option<usize>,
}

fn push(track: &mut Vec<TrackPoint>, t: f64, p: Point, mode: Mode) {
    if let Some(last) = track.last_mut() {
        if (last.t - t).abs() <= 1e-12 && last.pos().dist(p) <= 1e-9 {
            last.mode = mode;
            return;
        }
    }
    track.push(TrackPoint {
        t,
        x: p.x,
        y: p.y,
        mode,
    });
}

impl<'a> Simulator<'a> {
    /// Both vehicles at the start of `ugv_path`, the UAV docked and full, at time 0.
    pub fn new(model: EnergyModel, ugv_path: &'a ArcPath) -> Self {
        let mut sim = Simulator {
            model,
            ugv_path,
            coverage_end: ugv_path.length(),
            t: 0.0,
            s: 0.0,
            off: None,
            battery: model.battery,
            out: Timeline::default(),
            pending: None,
        };
        let p = ugv_path.point_at(0.0);
        push(&mut sim.out.ugv, 0.0, p, Mode::Wait);
        push(&mut sim.out.uav, 0.0, p, Mode::Docked);
        sim
    }

    /// The UGV's coverage ends at distance `end` along the base (the rest of the base is an
    /// extension it drives only as far as sorties need).
    pub fn with_coverage_end(mut self, end: f64) -> Self {
        self.coverage_end = end.min(self.ugv_path.length());
        self
    }

    /// The base path the UGV follows.
    pub fn base(&self) -> &'a ArcPath {
        self.ugv_path
    }

    /// Current mission time.
    pub fn now(&self) -> f64 {
        self.t
    }

    /// Where the UGV stands.
    pub fn position(&self) -> Point {
        match &self.off {
            Some(route) => *route.last().expect("an off-base route has points"),
            None => self.ugv_path.point_at(self.s),
        }
    }

    /// Whether the UGV has left its base.
    pub fn is_off_base(&self) -> bool {
        self.off.is_some()
    }

    /// Whether the UGV's coverage part is done.
    pub fn coverage_done(&self) -> bool {
        self.s >= self.coverage_end - 1e-9
    }

    /// The UAV's battery now, seconds.
    pub fn battery(&self) -> f64 {
        self.battery
    }

    /// Length of the drive back to the base, metres (0 on the base).
    fn off_length(&self) -> f64 {
        self.off
            .as_ref()
            .map_or(0.0, |r| r.windows(2).map(|w| w[0].dist(w[1])).sum())
    }

    /// Drives the UGV through `points` (from where it stands), the UAV docked when `docked`.
    fn drive_points(&mut self, points: &[Point], docked: bool) {
        if let Some(k) = self.pending.take() {
            self.out.rendezvous[k].departure = self.t;
        }
        let mut here = self.position_now();
        let mut dt_all = 0.0;
        for &p in points {
            let dt = self.model.ugv_time(here.dist(p));
            if dt <= 0.0 {
                continue;
            }
            if let Some(last) = self.out.ugv.last_mut() {
                last.mode = Mode::Drive;
            }
            self.t += dt;
            dt_all += dt;
            push(&mut self.out.ugv, self.t, p, Mode::Wait);
            if docked {
                push(&mut self.out.uav, self.t, p, Mode::Docked);
            }
            here = p;
        }
        if docked {
            self.battery = self.model.charged(self.battery, dt_all);
        }
    }

    /// Where the UGV's track ends now.
    fn position_now(&self) -> Point {
        self.out.ugv.last().map_or(self.position(), |p| p.pos())
    }

    /// Drives the UGV off its base along `route` (from where it stands; the first point may
    /// repeat it), the UAV docked and charging.
    pub fn drive_off(&mut self, route: &[Point]) {
        self.drive_points(route, true);
        let mut trail = self
            .off
            .take()
            .unwrap_or_else(|| vec![self.ugv_path.point_at(self.s)]);
        trail.extend_from_slice(route);
        self.off = Some(trail);
    }

    /// Back on the base, where the UGV left it (the UAV docked).
    fn return_to_base(&mut self) {
        if let Some(mut trail) = self.off.take() {
            trail.reverse();
            self.drive_points(&trail, true);
        }
    }

    /// Distance of the UGV along its path.
    pub fn position_s(&self) -> f64 {
        self.s
    }

    /// Drives the UGV to distance `s_to`, the UAV docked (and charging) when `docked`.
    fn drive_to(&mut self, s_to: f64, docked: bool) {
        if s_to <= self.s + 1e-12 {
            return;
        }
        self.return_to_base();
        if let Some(k) = self.pending.take() {
            self.out.rendezvous[k].departure = self.t;
        }
        let t0 = self.t;
        let s0 = self.s;
        for (p, mode, s_here) in self.ugv_path.walk(s0, s_to) {
            // Mark the segment that leads to p with its mode: the previous point carries it.
            if let Some(last) = self.out.ugv.last_mut() {
                last.mode = mode;
            }
            let t = t0 + self.model.ugv_time(s_here - s0);
            push(&mut self.out.ugv, t, p, Mode::Wait);
            if docked {
                push(&mut self.out.uav, t, p, Mode::Docked);
            }
        }
        let dt = self.model.ugv_time(s_to - s0);
        if docked {
            self.battery = self.model.charged(self.battery, dt);
        }
        self.t = t0 + dt;
        self.s = s_to;
    }

    /// Both stand still for `dt` (UAV docked, charging).
    fn hold(&mut self, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        self.t += dt;
        self.battery = self.model.charged(self.battery, dt);
        let p = self.position();
        push(&mut self.out.ugv, self.t, p, Mode::Wait);
        push(&mut self.out.uav, self.t, p, Mode::Docked);
    }

    /// The times `sortie` would have if played now.
    pub fn preview(&self, sortie: &Sortie) -> SortieTiming {
        self.preview_parts(sortie.takeoff_s, sortie.route.length(), sortie.rendezvous_s)
    }

    /// [`Simulator::preview`] of a sortie given by its take-off and rendezvous distances along
    /// the base and the length of its route.
    pub fn preview_parts(
        &self,
        takeoff_s: f64,
        route_length: f64,
        rendezvous_s: f64,
    ) -> SortieTiming {
        let m = &self.model;
        let drive = m.ugv_time((takeoff_s - self.s).max(0.0) + self.off_length());
        let level = m.charged(self.battery, drive);
        let takeoff = self.t + drive + m.time_to_full(level);
        let airborne_from = takeoff + m.takeoff;
        let uav_arrival = airborne_from + m.uav_time(route_length);
        let ugv_arrival = airborne_from + m.ugv_time((rendezvous_s - takeoff_s).max(0.0));
        SortieTiming {
            takeoff,
            uav_arrival,
            ugv_arrival,
            landed: uav_arrival.max(ugv_arrival) + m.landing,
        }
    }

    /// Plays `sortie` and returns its times.
    pub fn fly(&mut self, sortie: &Sortie) -> SortieTiming {
        let m = self.model;
        self.return_to_base();
        self.drive_to(sortie.takeoff_s, true);
        self.hold(m.time_to_full(self.battery));
        let timing = self.preview(sortie);
        let start = self.ugv_path.point_at(self.s);
        debug_assert!(
            sortie
                .route
                .points
                .first()
                .is_some_and(|p| p.dist(start) < 1e-6),
            "a sortie takes off where the UGV stands"
        );
        // Take-off: the UGV waits under the UAV.
        self.begin_takeoff();
        self.hold_ugv_only(m.takeoff, start);
        push(&mut self.out.uav, self.t, start, Mode::Fly);
        // The UAV's route.
        let mut t = self.t;
        for (k, w) in sortie.route.points.windows(2).enumerate() {
            if let Some(last) = self.out.uav.last_mut() {
                last.mode = sortie.route.modes[k];
            }
            t += m.uav_time(w[0].dist(w[1]));
            push(&mut self.out.uav, t, w[1], Mode::Hover);
        }
        // The UGV's leg.
        self.drive_to(sortie.rendezvous_s, false);
        // The route's accumulated time may differ from the preview by rounding: never go back.
        let meet = timing.uav_arrival.max(timing.ugv_arrival).max(t);
        // Whoever is first waits.
        let rv = self.ugv_path.point_at(self.s);
        debug_assert!(
            sortie.route.end().is_some_and(|p| p.dist(rv) < 1e-6),
            "a sortie lands where the UGV stands: route ends at {:?}, UGV at {rv:?} (s = {}, rendezvous_s = {})",
            sortie.route.end(),
            self.s,
            sortie.rendezvous_s
        );
        if let Some(last) = self.out.uav.last_mut() {
            last.mode = Mode::Hover;
        }
        push(&mut self.out.uav, meet, rv, Mode::Landing);
        if let Some(last) = self.out.ugv.last_mut() {
            last.mode = Mode::Wait;
        }
        self.t = meet;
        push(&mut self.out.ugv, meet, rv, Mode::Wait);
        self.t = meet + m.landing;
        self.landed(timing, rv)
    }

    /// Books the end of a landing at `at` (now): both tracks, the battery, the rendezvous.
    fn landed(&mut self, timing: SortieTiming, at: Point) -> SortieTiming {
        let timing = SortieTiming {
            landed: self.t,
            ..timing
        };
        push(&mut self.out.ugv, self.t, at, Mode::Wait);
        push(&mut self.out.uav, self.t, at, Mode::Docked);
        self.battery = self.model.battery - timing.airborne();
        self.out.rendezvous.push(Rendezvous {
            index: self.out.rendezvous.len(),
            x: at.x,
            y: at.y,
            uav_arrival: timing.uav_arrival,
            ugv_arrival: timing.ugv_arrival,
            landed: timing.landed,
            departure: timing.landed,
        });
        self.pending = Some(self.out.rendezvous.len() - 1);
        self.out.sorties.push(timing);
        timing
    }

    /// Marks the UAV's last point as the start of a take-off; right after a landing (a battery
    /// swap) a docked point is kept first, so every landing and take-off are told apart.
    fn begin_takeoff(&mut self) {
        let n = self.out.uav.len();
        if n >= 2 && self.out.uav[n - 2].mode == Mode::Landing {
            let last = self.out.uav[n - 1];
            self.out.uav.push(TrackPoint {
                mode: Mode::Takeoff,
                ..last
            });
        } else if let Some(last) = self.out.uav.last_mut() {
            last.mode = Mode::Takeoff;
        }
    }

    /// The times of a sortie that takes off where the UGV stands and lands there again, the UGV
    /// holding meanwhile; `route` starts and ends at the UGV's position.
    pub fn preview_here(&self, route: &Path) -> SortieTiming {
        let m = &self.model;
        let takeoff = self.t + m.time_to_full(self.battery);
        let uav_arrival = takeoff + m.takeoff + m.uav_time(route.length());
        SortieTiming {
            takeoff,
            uav_arrival,
            ugv_arrival: takeoff + m.takeoff,
            landed: uav_arrival + m.landing,
        }
    }

    /// Plays a sortie from where the UGV stands back to it (see [`Simulator::preview_here`]).
    pub fn fly_here(&mut self, route: &Path) -> SortieTiming {
        let m = self.model;
        self.hold(m.time_to_full(self.battery));
        let timing = self.preview_here(route);
        let p = self.position();
        self.begin_takeoff();
        self.hold_ugv_only(m.takeoff, p);
        push(&mut self.out.uav, self.t, p, Mode::Fly);
        let mut t = self.t;
        for (k, w) in route.points.windows(2).enumerate() {
            if let Some(last) = self.out.uav.last_mut() {
                last.mode = route.modes[k];
            }
            t += m.uav_time(w[0].dist(w[1]));
            push(&mut self.out.uav, t, w[1], Mode::Hover);
        }
        debug_assert!(
            route.end().is_some_and(|e| e.dist(p) < 1e-6),
            "a sortie from here ends here"
        );
        let meet = t.max(timing.uav_arrival);
        if let Some(last) = self.out.uav.last_mut() {
            last.mode = Mode::Hover;
        }
        push(&mut self.out.uav, meet, p, Mode::Landing);
        self.t = meet;
        push(&mut self.out.ugv, meet, p, Mode::Wait);
        self.t = meet + m.landing;
        self.landed(timing, p)
    }

    /// The UGV stands still at `p` for `dt` while the UAV does something else.
    fn hold_ugv_only(&mut self, dt: f64, p: Point) {
        if let Some(k) = self.pending {
            // Taking off again from the rendezvous: the UGV leaves after the take-off.
            self.out.rendezvous[k].departure = self.t + dt;
        }
        self.t += dt;
        push(&mut self.out.ugv, self.t, p, Mode::Wait);
    }

    /// Drives the rest of the path and returns the timeline; the mission ends there.
    pub fn finish(mut self) -> Timeline {
        if !(self.off.is_some() && self.coverage_done()) {
            let end = self.coverage_end.max(self.s);
            self.return_to_base();
            self.drive_to(end, true);
        }
        if let Some(k) = self.pending.take() {
            self.out.rendezvous[k].departure = self.out.rendezvous[k].departure.max(self.t);
        }
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> EnergyModel {
        EnergyModel {
            battery: 100.0,
            takeoff: 5.0,
            landing: 5.0,
            recharge: 50.0,
            uav_speed: 2.0,
            ugv_speed: 1.0,
        }
    }

    fn straight(len: f64) -> ArcPath {
        let mut p = Path::start(Point::new(0.0, 0.0));
        p.line_to(Point::new(len, 0.0), Mode::Cover);
        ArcPath::new(p)
    }

    #[test]
    fn uav_early_hovers_until_the_ugv_arrives() {
        let g = straight(200.0);
        let mut sim = Simulator::new(model(), &g);
        let mut route = Path::start(Point::new(0.0, 0.0));
        route.line_to(Point::new(40.0, 0.0), Mode::Cover);
        let t = sim.fly(&Sortie {
            takeoff_s: 0.0,
            route,
            rendezvous_s: 40.0,
        });
        assert_eq!(t.takeoff, 0.0);
        assert_eq!(t.uav_arrival, 25.0);
        assert_eq!(t.ugv_arrival, 45.0);
        assert_eq!(t.landed, 50.0);
        let tl = sim.finish();
        let hover: f64 = tl
            .uav
            .windows(2)
            .filter(|w| w[0].mode == Mode::Hover)
            .map(|w| w[1].t - w[0].t)
            .sum();
        assert_eq!(hover, 20.0);
        assert_eq!(tl.ugv.last().unwrap().t, 50.0 + 160.0);
    }

    #[test]
    fn second_sortie_waits_for_a_full_battery() {
        let g = straight(200.0);
        let mut sim = Simulator::new(model(), &g);
        let mut route = Path::start(Point::new(0.0, 0.0));
        route.line_to(Point::new(10.0, 0.0), Mode::Fly);
        sim.fly(&Sortie {
            takeoff_s: 0.0,
            route: route.clone(),
            rendezvous_s: 10.0,
        });
        // 20 s airborne: 80 left, 10 s to full.
        let mut back = Path::start(Point::new(10.0, 0.0));
        back.line_to(Point::new(20.0, 0.0), Mode::Fly);
        let t = sim.fly(&Sortie {
            takeoff_s: 10.0,
            route: back,
            rendezvous_s: 20.0,
        });
        assert!((t.takeoff - (20.0 + 10.0)).abs() < 1e-9, "{t:?}");
    }
}
