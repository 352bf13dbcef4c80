//! The simulated vehicle's body: where it is, how it moves toward a goal (a speed limit and an
//! acceleration limit, so that a multirotor slows down before a point it must stop at and
//! rounds a sharp corner slowly), seeded wind gusts that push it off its track, seeded GPS
//! noise on what it reports, and a battery that drains while flying and charges on the pad.

/// How the body moves and what its battery holds.
#[derive(Clone, Debug)]
pub struct Params {
    /// Top horizontal speed, m/s.
    pub max_speed: f64,
    /// Horizontal acceleration limit, m/s².
    pub accel: f64,
    /// Climb rate (take-off), m/s.
    pub climb_rate: f64,
    /// Descent rate (landing), m/s.
    pub land_rate: f64,
    /// Seconds of flight a full battery holds, at the planned speed in still air.
    pub battery_s: f64,
    /// Seconds the pad takes to charge an empty battery full (0: full at once on landing).
    pub recharge_s: f64,
    /// How many times faster than [`Params::battery_s`] says the battery drains (a rehearsal
    /// fault: an old battery, a cold day).
    pub drain: f64,
    /// Mean wind, m/s, and the direction it blows toward, degrees clockwise from north.
    pub wind: (f64, f64),
    /// Standard deviation of the gusts, m/s (an Ornstein-Uhlenbeck process with a 5 s time
    /// constant that the position controller corrects like any other error).
    pub gust: f64,
    /// Standard deviation of the GPS's horizontal error, m (correlated over 10 s).
    pub gps_noise: f64,
    /// The seed of the wind and the noise.
    pub seed: u64,
    /// A ground vehicle's waypoint radius, m (ArduPilot Rover's `WP_RADIUS`): it takes a
    /// target as reached this far from it and stops there, short of the target (0: it brakes
    /// to stop on the target itself).
    pub wp_radius: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            max_speed: 12.0,
            accel: 3.0,
            climb_rate: 2.5,
            land_rate: 1.0,
            battery_s: 1200.0,
            recharge_s: 0.0,
            drain: 1.0,
            wind: (0.0, 0.0),
            gust: 0.0,
            gps_noise: 0.0,
            seed: 1,
            wp_radius: 0.0,
        }
    }
}

/// Where the body should go.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// Stand or hover where it is.
    Stay,
    /// Go to (`x`, `y`) m east/north of home at height `z` m, at most `speed` m/s.
    To { x: f64, y: f64, z: f64, speed: f64 },
    /// Climb (or descend) in place to height `z`.
    Height(f64),
    /// Descend in place until on the ground.
    Down,
}

/// A small seeded generator (SplitMix64): the same seed, the same wind and noise.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// Seeded with `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1].
    fn unit(&mut self) -> f64 {
        ((self.next() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let (u, v) = (self.unit(), self.unit());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A first-order Gauss-Markov process in two axes: std `sigma`, time constant `tau` s.
#[derive(Clone, Debug, Default)]
struct Drift {
    v: (f64, f64),
}

impl Drift {
    fn step(&mut self, rng: &mut Rng, sigma: f64, tau: f64, dt: f64) -> (f64, f64) {
        if sigma <= 0.0 || dt <= 0.0 {
            self.v = (0.0, 0.0);
            return self.v;
        }
        let a = (-dt / tau).exp();
        let k = sigma * (1.0 - a * a).sqrt();
        self.v = (
            a * self.v.0 + k * rng.normal(),
            a * self.v.1 + k * rng.normal(),
        );
        self.v
    }
}

/// The vehicle's body.
#[derive(Clone, Debug)]
pub struct Body {
    /// Metres east of home.
    pub x: f64,
    /// Metres north of home.
    pub y: f64,
    /// Height above home, m.
    pub z: f64,
    /// Velocity east, north, up, m/s.
    pub v: (f64, f64, f64),
    /// Battery left, 0 to 1.
    pub battery: f64,
    /// On the ground.
    pub landed: bool,
    params: Params,
    rng: Rng,
    gusts: Drift,
    gps: Drift,
    /// A push of its own (a rehearsal's gust): (until, east m/s, north m/s).
    push: Option<(f64, f64, f64)>,
    /// What the position controller holds against the wind, east and north m/s: its estimate
    /// of the push, learnt at the acceleration limit, at most the top speed.
    held: (f64, f64),
}

impl Body {
    /// A body at home, on the ground, with a full battery.
    pub fn new(params: Params) -> Body {
        Body {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            v: (0.0, 0.0, 0.0),
            battery: 1.0,
            landed: true,
            rng: Rng::new(params.seed),
            params,
            gusts: Drift::default(),
            gps: Drift::default(),
            push: None,
            held: (0.0, 0.0),
        }
    }

    /// Its parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Makes the battery drain `factor` times faster from now on.
    pub fn set_drain(&mut self, factor: f64) {
        self.params.drain = factor.max(0.0);
    }

    /// A gust of `speed` m/s toward `toward` degrees for `seconds`, from `now`.
    pub fn gust(&mut self, now: f64, seconds: f64, speed: f64, toward: f64) {
        let a = toward.to_radians();
        self.push = Some((now + seconds, speed * a.sin(), speed * a.cos()));
    }

    /// Moves on by `dt` s toward `goal` (`aircraft`: it climbs, lands and is pushed by the
    /// wind; a ground vehicle is not; `charging`: a landed battery charges; `now` is the
    /// simulation's time). Returns whether it touched down in this step.
    pub fn step(&mut self, now: f64, dt: f64, goal: Goal, aircraft: bool, charging: bool) -> bool {
        if dt <= 0.0 {
            return false;
        }
        let p = self.params.clone();
        let airborne = aircraft && !self.landed;
        // Horizontal: toward the goal's point, braking to stop there.
        let (tx, ty, speed) = match goal {
            Goal::To { x, y, speed, .. } => (x, y, speed.min(p.max_speed).max(0.0)),
            _ => (self.x, self.y, 0.0),
        };
        let (ex, ey) = (tx - self.x, ty - self.y);
        let d = ex.hypot(ey);
        // A ground vehicle stops once within its waypoint radius: it brakes to stop there.
        let stop_at = if aircraft { 0.0 } else { p.wp_radius.max(0.0) };
        let brake = (2.0 * p.accel * (d - stop_at).max(0.0)).sqrt();
        // Never past the stop in one step: a long step (a loaded machine, a fast time scale)
        // would carry it over and back, rolling about the point instead of standing on it.
        let want = speed.min(brake).min((d - stop_at).max(0.0) / dt);
        let (wx, wy) = if d > 1e-6 {
            (want * ex / d, want * ey / d)
        } else {
            (0.0, 0.0)
        };
        let moving = airborne || !aircraft;
        let (wx, wy) = if moving { (wx, wy) } else { (0.0, 0.0) };
        let (dvx, dvy) = (wx - self.v.0, wy - self.v.1);
        let dv = dvx.hypot(dvy);
        let max_dv = p.accel * dt;
        let s = if dv > max_dv { max_dv / dv } else { 1.0 };
        self.v.0 += dvx * s;
        self.v.1 += dvy * s;
        // Wind pushes an airborne body; the controller above corrects what it sees.
        let (mut px, mut py) = (0.0, 0.0);
        if airborne {
            let g = self.gusts.step(&mut self.rng, p.gust, 5.0, dt);
            px += g.0;
            py += g.1;
            if let Some((until, gx, gy)) = self.push {
                if now < until {
                    px += gx;
                    py += gy;
                } else {
                    self.push = None;
                }
            }
        }
        // The controller leans into what pushes it, as a multirotor's does (its velocity loop
        // holds ground speed against a wind up to its top speed): the push goes on moving the
        // body only until the controller has learnt it, at the acceleration limit. Before, a
        // push was never held: a copter cruising at 0.5 m/s was blown off by any gust faster
        // than that, and a rehearsal's 4.6 m/s gust kept it from its point until the battery
        // ran out.
        if airborne {
            let (ex, ey) = (px - self.held.0, py - self.held.1);
            let e = ex.hypot(ey);
            let k = if e > max_dv { max_dv / e } else { 1.0 };
            self.held.0 += ex * k;
            self.held.1 += ey * k;
            let h = self.held.0.hypot(self.held.1);
            if h > p.max_speed {
                self.held.0 *= p.max_speed / h;
                self.held.1 *= p.max_speed / h;
            }
        } else {
            self.held = (0.0, 0.0);
        }
        self.x += (self.v.0 + px - self.held.0) * dt;
        self.y += (self.v.1 + py - self.held.1) * dt;
        // Vertical.
        let mut touched = false;
        if aircraft {
            let tz = match goal {
                Goal::To { z, .. } | Goal::Height(z) => Some(z),
                Goal::Down => Some(0.0),
                Goal::Stay => None,
            };
            if let Some(tz) = tz {
                let rate = if tz < self.z {
                    p.land_rate
                } else {
                    p.climb_rate
                };
                let dz = (tz - self.z).clamp(-rate * dt, rate * dt);
                self.v.2 = dz / dt;
                self.z += dz;
                if self.z > 0.05 {
                    self.landed = false;
                }
            } else {
                self.v.2 = 0.0;
            }
            if !self.landed && self.z <= 0.0 && tz.is_some() {
                self.z = 0.0;
                self.landed = true;
                self.v = (0.0, 0.0, 0.0);
                touched = true;
            }
        }
        // Battery: an airborne body drains, one on the pad charges.
        if aircraft && !self.landed {
            let (w, _) = p.wind;
            let load = 1.0 + 0.1 * (w / p.max_speed.max(1.0)).powi(2);
            self.battery -= dt / p.battery_s.max(1e-3) * p.drain * load;
        } else if charging {
            self.battery = if p.recharge_s <= 0.0 {
                1.0
            } else {
                (self.battery + dt / p.recharge_s).min(1.0)
            };
        }
        self.battery = self.battery.max(0.0);
        touched
    }

    /// Where the GPS says it is: metres east and north, with its noise.
    pub fn reported(&mut self, dt: f64) -> (f64, f64) {
        let sigma = self.params.gps_noise;
        let n = self.gps.step(&mut self.rng, sigma, 10.0, dt);
        (self.x + n.0, self.y + n.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(b: &mut Body, goal: Goal, seconds: f64) {
        let dt = 0.02;
        let mut t = 0.0;
        while t < seconds {
            b.step(t, dt, goal, true, false);
            t += dt;
        }
    }

    #[test]
    fn a_copter_climbs_flies_to_a_point_and_stops_there() {
        let mut b = Body::new(Params::default());
        fly(&mut b, Goal::Height(10.0), 5.0);
        assert!((b.z - 10.0).abs() < 1e-9 && !b.landed);
        let goal = Goal::To {
            x: 100.0,
            y: 0.0,
            z: 10.0,
            speed: 10.0,
        };
        fly(&mut b, goal, 9.0);
        // 100 m at 10 m/s with 3 m/s² of acceleration takes 10 + 10/3 s: not there yet.
        assert!(b.x < 100.0 - 1.0, "{}", b.x);
        fly(&mut b, goal, 10.0);
        assert!(
            (b.x - 100.0).abs() < 0.05 && b.v.0.abs() < 0.05,
            "{} {:?}",
            b.x,
            b.v
        );
        fly(&mut b, Goal::Down, 12.0);
        assert!(b.landed && b.z == 0.0);
        assert!(b.battery < 1.0 && b.battery > 0.9);
    }

    #[test]
    fn a_rover_stops_within_its_waypoint_radius_short_of_the_target() {
        let p = Params {
            wp_radius: 1.5,
            ..Params::default()
        };
        let mut b = Body::new(p);
        let goal = Goal::To {
            x: 40.0,
            y: 0.0,
            z: 0.0,
            speed: 4.0,
        };
        let dt = 0.02;
        for i in 0..1500 {
            b.step(i as f64 * dt, dt, goal, false, false);
        }
        assert!(b.v.0.abs() < 1e-6, "still moving: {:?}", b.v);
        assert!(b.x > 40.0 - 1.5 - 0.05 && b.x < 40.0 - 1.4, "{}", b.x);
        // Without one it stops on the target.
        let mut b = Body::new(Params::default());
        for i in 0..1500 {
            b.step(i as f64 * dt, dt, goal, false, false);
        }
        assert!((b.x - 40.0).abs() < 0.05, "{}", b.x);
    }

    /// Long steps (0.5 s) still bring it to a standstill on the point, not rolling about it.
    #[test]
    fn long_steps_stop_it_on_the_point() {
        let mut b = Body::new(Params::default());
        let goal = Goal::To {
            x: 3.0,
            y: 0.0,
            z: 0.0,
            speed: 0.25,
        };
        for i in 0..60 {
            b.step(i as f64 * 0.5, 0.5, goal, false, false);
        }
        assert!((b.x - 3.0).abs() < 1e-9, "{}", b.x);
        assert_eq!(b.v.0.hypot(b.v.1), 0.0, "{:?}", b.v);
    }

    #[test]
    fn gusts_push_it_off_and_the_same_seed_pushes_the_same_way() {
        let p = Params {
            gust: 2.0,
            gps_noise: 1.0,
            seed: 7,
            ..Params::default()
        };
        let run = || {
            let mut b = Body::new(p.clone());
            fly(&mut b, Goal::Height(10.0), 5.0);
            let goal = Goal::To {
                x: 0.0,
                y: 200.0,
                z: 10.0,
                speed: 8.0,
            };
            let mut worst: f64 = 0.0;
            for _ in 0..1500 {
                b.step(0.0, 0.02, goal, true, false);
                worst = worst.max(b.x.abs());
            }
            (worst, b.reported(0.1))
        };
        let (a, b) = (run(), run());
        assert_eq!(a, b);
        assert!(a.0 > 0.05, "no drift at all: {}", a.0);
    }

    /// A push the copter can fight (below its top speed) moves it only until its controller has
    /// learnt it: a 0.5 m/s cruise into a 4.6 m/s gust of 9 s still gets to its point.
    #[test]
    fn a_steady_gust_is_held_and_a_slow_copter_gets_to_its_point() {
        let mut b = Body::new(Params::default());
        fly(&mut b, Goal::Height(3.0), 3.0);
        let goal = Goal::To {
            x: 0.0,
            y: 10.0,
            z: 3.0,
            speed: 0.5,
        };
        b.gust(0.0, 9.0, 4.6, 180.0);
        let mut t = 0.0;
        let mut worst: f64 = 0.0;
        while t < 9.0 {
            b.step(t, 0.02, goal, true, false);
            worst = worst.max(-b.y);
            t += 0.02;
        }
        // Pushed back while the controller learns the gust (4.6 m/s at 3 m/s²: about 1.5 s,
        // about 3.5 m), then on its way against it.
        assert!(worst > 1.0 && worst < 5.0, "pushed {worst} m");
        assert!(b.y > -worst + 2.0, "going on against the gust: {}", b.y);
        // After the gust the controller lets go again, and it gets there.
        while t < 60.0 {
            b.step(t, 0.02, goal, true, false);
            t += 0.02;
        }
        assert!(
            (b.y - 10.0).abs() < 0.1 && b.x.abs() < 0.1,
            "({}, {})",
            b.x,
            b.y
        );
    }

    #[test]
    fn the_pad_charges_a_landed_battery() {
        let p = Params {
            recharge_s: 100.0,
            battery_s: 20.0,
            ..Params::default()
        };
        let mut b = Body::new(p);
        fly(&mut b, Goal::Height(5.0), 5.0);
        fly(&mut b, Goal::Down, 6.0);
        assert!(b.landed);
        // About 10 s airborne of 20.
        assert!(b.battery > 0.45 && b.battery < 0.55, "{}", b.battery);
        let low = b.battery;
        for _ in 0..500 {
            b.step(0.0, 0.02, Goal::Stay, true, true);
        }
        assert!((b.battery - (low + 0.1)).abs() < 1e-6, "{}", b.battery);
    }
}
