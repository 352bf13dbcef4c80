//! The schedule (AG-Cvg step 6): timestamps per the model of DESIGN.md section 4, produced by
//! playing sorties against the UGV's path.
//!
//! The UGV follows `pi_g` at constant speed. Before a sortie it holds at the take-off point until
//! the UAV is full, then while the UAV takes off; it drives to the rendezvous point; whoever
//! arrives first waits (the UAV hovers, the UGV waits); the UAV lands; then both go on. Over legs
//! without a sortie the UAV rides docked, charging.

use crate::path::{ArcPath, Path};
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
pub struct Simulator<'a> {
    model: EnergyModel,
    ugv_path: &'a ArcPath,
    t: f64,
    s: f64,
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
            t: 0.0,
            s: 0.0,
            battery: model.battery,
            out: Timeline::default(),
            pending: None,
        };
        let p = ugv_path.point_at(0.0);
        push(&mut sim.out.ugv, 0.0, p, Mode::Wait);
        push(&mut sim.out.uav, 0.0, p, Mode::Docked);
        sim
    }

    /// Current mission time.
    pub fn now(&self) -> f64 {
        self.t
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
        let p = self.ugv_path.point_at(self.s);
        push(&mut self.out.ugv, self.t, p, Mode::Wait);
        push(&mut self.out.uav, self.t, p, Mode::Docked);
    }

    /// The times `sortie` would have if played now.
    pub fn preview(&self, sortie: &Sortie) -> SortieTiming {
        let m = &self.model;
        let drive = m.ugv_time((sortie.takeoff_s - self.s).max(0.0));
        let level = m.charged(self.battery, drive);
        let takeoff = self.t + drive + m.time_to_full(level);
        let airborne_from = takeoff + m.takeoff;
        let uav_arrival = airborne_from + m.uav_time(sortie.route.length());
        let ugv_arrival =
            airborne_from + m.ugv_time((sortie.rendezvous_s - sortie.takeoff_s).max(0.0));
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
        self.drive_to(sortie.takeoff_s, true);
        self.hold(m.time_to_full(self.battery));
        let timing = self.preview(sortie);
        let start = self.ugv_path.point_at(self.s);
        // Take-off: the UGV waits under the UAV.
        if let Some(last) = self.out.uav.last_mut() {
            last.mode = Mode::Takeoff;
        }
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
        let timing = SortieTiming {
            landed: self.t,
            ..timing
        };
        push(&mut self.out.ugv, self.t, rv, Mode::Wait);
        push(&mut self.out.uav, self.t, rv, Mode::Docked);
        self.battery = m.battery - timing.airborne();
        self.out.rendezvous.push(Rendezvous {
            index: self.out.rendezvous.len(),
            x: rv.x,
            y: rv.y,
            uav_arrival: timing.uav_arrival,
            ugv_arrival: timing.ugv_arrival,
            landed: timing.landed,
            departure: timing.landed,
        });
        self.pending = Some(self.out.rendezvous.len() - 1);
        self.out.sorties.push(timing);
        timing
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
        let end = self.ugv_path.length();
        self.drive_to(end, true);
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
