//! The validator: checks any plan (or recorded execution) against its scenario and the model of
//! docs/model.md, from the plan file alone.
//!
//! Checks: format; tracks time-ordered, starting together at the launch point at t = 0 with the
//! UAV docked; modes that fit each vehicle; speeds; take-off and landing durations; every
//! airborne interval within the battery and the battery never below empty; the UAV docked only
//! where and when the UGV is, taking off and landing only on a still UGV; the mission ending with
//! the UAV docked; the UGV only on traversable pixels (pixel-exact); coverage of both regions;
//! rendezvous matching the landings; the metrics recomputed.

use crate::check::metrics::{airborne_intervals, compute};
use crate::map::world::World;
use agcvg_shared::{Metrics, Mode, Plan, Point, TrackPoint, VehicleKind, PLAN_FORMAT};

/// Validator settings.
#[derive(Clone, Copy, Debug)]
pub struct ValidateOptions {
    /// Smallest accepted coverage of each region (fraction of its pixels).
    pub min_coverage: f64,
    /// Compare the plan's metrics with recomputed ones.
    pub check_metrics: bool,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        ValidateOptions {
            min_coverage: 0.99,
            check_metrics: true,
        }
    }
}

/// What the validator found.
#[derive(Clone, Debug)]
pub struct Report {
    /// Every broken rule, one sentence each; empty for a valid plan.
    pub violations: Vec<String>,
    /// Metrics recomputed from the tracks.
    pub metrics: Metrics,
}

impl Report {
    /// Whether no rule is broken.
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }
}

const POS_EPS: f64 = 1e-6;
const T_EPS: f64 = 1e-6;

/// The slack of the checks: the model's own rounding, and a record's tolerance for what real
/// vehicles reported (`Plan::tolerance`).
#[derive(Clone, Copy, Debug)]
struct Eps {
    /// A reported position against the model's.
    pos: f64,
    /// Two reported positions against each other (each within `pos`).
    apart: f64,
    /// A reported time against the model's: the start, a take-off's or a landing's duration,
    /// a rendezvous' landing against the track's.
    t: f64,
}

impl Eps {
    fn of(plan: &Plan) -> Eps {
        let tol = plan.tolerance.unwrap_or_default();
        let p = tol.position_m.max(0.0);
        Eps {
            pos: POS_EPS + p,
            apart: POS_EPS + 2.0 * p,
            t: T_EPS + tol.time_s.max(0.0),
        }
    }
}

/// Position of a track at time `t` (linear between points; clamped at the ends).
pub fn position_at(track: &[TrackPoint], t: f64) -> Point {
    let k = track.partition_point(|p| p.t <= t);
    if k == 0 {
        return track[0].pos();
    }
    if k >= track.len() {
        return track[track.len() - 1].pos();
    }
    let (a, b) = (&track[k - 1], &track[k]);
    let dt = b.t - a.t;
    if dt <= 0.0 {
        return b.pos();
    }
    a.pos().lerp(b.pos(), (t - a.t) / dt)
}

/// The fields of the plan's `params` that differ from the scenario's `[uav]` and `[ugv]`
/// tables, each as `uav.speed: plan 5, scenario 6`. `[uav] reserve` is not among them: a plan
/// made with `--reserve` kept that much of the battery back, which changes the plan, not the
/// vehicle, and every check here holds it to the full battery.
fn params_differences(plan: &Plan, world: &World) -> Vec<String> {
    let mut uav = plan.params.uav.clone();
    uav.reserve = world.file.uav.reserve;
    let pairs = [
        (
            "uav",
            serde_json::to_value(&uav),
            serde_json::to_value(&world.file.uav),
        ),
        (
            "ugv",
            serde_json::to_value(&plan.params.ugv),
            serde_json::to_value(&world.file.ugv),
        ),
    ];
    let mut out = Vec::new();
    for (table, a, b) in pairs {
        let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (a, b) else {
            continue;
        };
        let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
        keys.sort();
        keys.dedup();
        for k in keys {
            let (x, y) = (a.get(k), b.get(k));
            if x != y {
                let show = |v: Option<&serde_json::Value>| {
                    v.map_or("unset".to_string(), |v| v.to_string())
                };
                out.push(format!(
                    "{table}.{k}: plan {}, scenario {}",
                    show(x),
                    show(y)
                ));
            }
        }
    }
    out
}

/// Checks `plan` against `world`.
pub fn validate(plan: &Plan, world: &World, opts: ValidateOptions) -> Report {
    let mut v: Vec<String> = Vec::new();
    if plan.format != PLAN_FORMAT {
        v.push(format!(
            "format is \"{}\", not \"{PLAN_FORMAT}\"",
            plan.format
        ));
    }
    if plan.version != 1 {
        v.push(format!("version {} is not supported (1 is)", plan.version));
    }
    let differ = params_differences(plan, world);
    if !differ.is_empty() {
        v.push(format!(
            "params differ from the scenario's [uav] / [ugv] tables: {}",
            differ.join(", ")
        ));
    }
    let (Some(uav), Some(ugv)) = (
        plan.vehicle(VehicleKind::Uav),
        plan.vehicle(VehicleKind::Ugv),
    ) else {
        v.push("the plan needs one uav and one ugv vehicle".into());
        return Report {
            violations: v,
            metrics: Metrics::default(),
        };
    };
    let (ua, ug) = (&uav.track, &ugv.track);
    if ua.is_empty() || ug.is_empty() {
        v.push("a track is empty".into());
        return Report {
            violations: v,
            metrics: Metrics::default(),
        };
    }
    let m = world.model();
    let eps = Eps::of(plan);
    let launch = Point::new(plan.params.launch.x, plan.params.launch.y);
    if launch.dist(world.launch) > POS_EPS {
        v.push(format!(
            "launch ({}, {}) is not the scenario's",
            launch.x, launch.y
        ));
    }
    for (name, tr) in [(&uav.id, ua), (&ugv.id, ug)] {
        if tr[0].t.abs() > eps.t || tr[0].pos().dist(launch) > eps.pos {
            v.push(format!(
                "{name} does not start at the launch point at t = 0"
            ));
        }
        for (k, w) in tr.windows(2).enumerate() {
            if !(w[1].t >= w[0].t)
                || !w[1].t.is_finite()
                || !w[1].x.is_finite()
                || !w[1].y.is_finite()
            {
                v.push(format!(
                    "{name} point {} is not finite and time-ordered",
                    k + 1
                ));
            }
        }
    }
    // The UAV starts docked; it may take off at once.
    if !matches!(ua[0].mode, Mode::Docked | Mode::Takeoff) {
        v.push(format!("{} does not start docked on the UGV", uav.id));
    }
    check_kinematics(&mut v, &uav.id, ua, m.uav_speed, true, eps);
    check_kinematics(&mut v, &ugv.id, ug, m.ugv_speed, false, eps);

    // Take-off and landing durations.
    for (mode, want) in [(Mode::Takeoff, m.takeoff), (Mode::Landing, m.landing)] {
        for (t0, t1) in runs(ua, mode) {
            if ((t1 - t0) - want).abs() > eps.t {
                v.push(format!(
                    "{} at t = {t0:.3} lasts {:.3} s, not {want} s",
                    mode.name(),
                    t1 - t0
                ));
            }
        }
    }
    // Airborne intervals and battery.
    let intervals = airborne_intervals(ua);
    for &(t0, t1) in &intervals {
        if t1 - t0 > m.battery + T_EPS {
            v.push(format!(
                "airborne from t = {t0:.3} to {t1:.3}: {:.3} s, over uav.battery = {} s",
                t1 - t0,
                m.battery
            ));
        }
    }
    let mut level = m.battery;
    for w in ua.windows(2) {
        let dt = w[1].t - w[0].t;
        if w[0].mode.airborne() {
            level -= dt;
            if level < -T_EPS {
                v.push(format!("battery empty at t = {:.3}", w[1].t));
                break;
            }
        } else {
            level = m.charged(level, dt);
        }
        if w[0].mode == Mode::Landing {
            // Landed: a battery swap (recharge = 0) refills at once.
            level = m.charged(level, 0.0);
        }
    }
    // Docked only where and when the UGV is; take-off and landing on a still UGV.
    for w in ua.windows(2) {
        let (t0, t1) = (w[0].t, w[1].t);
        let on_ugv = matches!(w[0].mode, Mode::Docked | Mode::Takeoff | Mode::Landing);
        if !on_ugv {
            continue;
        }
        let mut times = vec![t0, t1];
        let k0 = ug.partition_point(|p| p.t <= t0);
        times.extend(ug[k0..].iter().take_while(|p| p.t < t1).map(|p| p.t));
        for t in times {
            let pu = position_at(ua, t);
            let pg = position_at(ug, t);
            if pu.dist(pg) > POS_EPS * 10.0 + eps.apart - POS_EPS {
                v.push(format!(
                    "{} is {} at t = {t:.3} but the UGV is {:.3} m away",
                    uav.id,
                    w[0].mode.name(),
                    pu.dist(pg)
                ));
                break;
            }
        }
        if w[0].mode != Mode::Docked {
            let (a, b) = (position_at(ug, t0), position_at(ug, t1));
            let moved = ug[k0..]
                .iter()
                .take_while(|p| p.t <= t1)
                .any(|p| p.pos().dist(a) > eps.apart);
            if moved || a.dist(b) > eps.apart {
                v.push(format!(
                    "the UGV moves during the {} at t = {t0:.3}",
                    w[0].mode.name()
                ));
            }
        }
    }
    let (last_u, last_g) = (ua[ua.len() - 1], ug[ug.len() - 1]);
    let final_mode = ua[ua.len().saturating_sub(2)].mode;
    if ua.len() > 1 && final_mode.airborne() && final_mode != Mode::Landing {
        v.push(format!("{} ends the mission in the air", uav.id));
    }
    if last_u.pos().dist(last_g.pos()) > eps.apart {
        v.push("the UAV does not end on the UGV".into());
    }
    // UGV on traversable ground.
    for (k, w) in ug.windows(2).enumerate() {
        if w[0].pos().dist(w[1].pos()) > 0.0
            && !world
                .traversable
                .segment_within(w[0].pos(), w[1].pos(), eps.pos - POS_EPS)
        {
            v.push(format!(
                "{} segment {k} from ({:.2}, {:.2}) to ({:.2}, {:.2}) leaves traversable ground",
                ugv.id, w[0].x, w[0].y, w[1].x, w[1].y
            ));
            break;
        }
    }
    // Rendezvous are the landings.
    let landings = runs(ua, Mode::Landing);
    if landings.len() != plan.rendezvous.len() {
        v.push(format!(
            "{} rendezvous listed for {} landings",
            plan.rendezvous.len(),
            landings.len()
        ));
    } else {
        for (r, &(_, t1)) in plan.rendezvous.iter().zip(&landings) {
            let p = position_at(ua, t1);
            let off = p.dist(Point::new(r.x, r.y));
            if (r.landed - t1).abs() > eps.t || off > POS_EPS * 10.0 + eps.apart - POS_EPS {
                v.push(format!(
                    "rendezvous {} does not match landing at t = {t1:.3}",
                    r.index
                ));
            }
        }
    }
    let metrics = compute(world, ua, ug, plan.rendezvous.len());
    for (name, c) in [("uav", metrics.uav_coverage), ("ugv", metrics.ugv_coverage)] {
        if c < opts.min_coverage {
            v.push(format!(
                "{name} coverage {:.4} is below {:.4}",
                c, opts.min_coverage
            ));
        }
    }
    if opts.check_metrics {
        compare_metrics(&mut v, &plan.metrics, &metrics);
    }
    Report {
        violations: v,
        metrics,
    }
}

/// Time spans of maximal runs of segments in `mode`.
fn runs(track: &[TrackPoint], mode: Mode) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for w in track.windows(2) {
        match (w[0].mode == mode, start) {
            (true, None) => start = Some(w[0].t),
            (false, Some(s)) => {
                out.push((s, w[0].t));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, track[track.len() - 1].t));
    }
    out
}

fn check_kinematics(
    v: &mut Vec<String>,
    name: &str,
    tr: &[TrackPoint],
    speed: f64,
    uav: bool,
    eps: Eps,
) {
    for (k, w) in tr.windows(2).enumerate() {
        let mode = w[0].mode;
        let fits = if uav {
            !matches!(mode, Mode::Drive | Mode::Wait)
        } else {
            matches!(mode, Mode::Drive | Mode::Wait | Mode::Cover)
        };
        if !fits {
            v.push(format!(
                "{name} segment {k} has mode {} that a {} cannot have",
                mode.name(),
                if uav { "UAV" } else { "UGV" }
            ));
            return;
        }
        let d = w[0].pos().dist(w[1].pos());
        let dt = w[1].t - w[0].t;
        let still = matches!(
            mode,
            Mode::Takeoff | Mode::Landing | Mode::Hover | Mode::Wait
        );
        if still && d > eps.apart {
            v.push(format!(
                "{name} moves {d:.3} m during {} at t = {:.3}",
                mode.name(),
                w[0].t
            ));
            return;
        }
        // Docked, the UAV moves with the UGV; its speed is checked through the UGV's track.
        if !still && mode != Mode::Docked && d > speed * dt * (1.0 + 1e-9) + eps.apart {
            v.push(format!(
                "{name} segment {k} at t = {:.3} goes {:.4} m/s, faster than {speed} m/s",
                w[0].t,
                d / dt.max(1e-300)
            ));
            return;
        }
    }
}

fn compare_metrics(v: &mut Vec<String>, got: &Metrics, want: &Metrics) {
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * (1.0 + a.abs().max(b.abs()));
    let pairs = [
        (
            "uav_coverage_length",
            got.uav_coverage_length,
            want.uav_coverage_length,
        ),
        ("uav_length", got.uav_length, want.uav_length),
        ("overhead", got.overhead, want.overhead),
        ("makespan", got.makespan, want.makespan),
        ("uav_hover", got.uav_hover, want.uav_hover),
        ("ugv_wait", got.ugv_wait, want.ugv_wait),
        ("max_airborne", got.max_airborne, want.max_airborne),
        ("ugv_length", got.ugv_length, want.ugv_length),
        ("uav_coverage", got.uav_coverage, want.uav_coverage),
        ("ugv_coverage", got.ugv_coverage, want.ugv_coverage),
    ];
    for (name, a, b) in pairs {
        if !close(a, b) {
            v.push(format!("metric {name} is {a} but the tracks give {b}"));
        }
    }
    if got.sorties != want.sorties {
        v.push(format!(
            "metric sorties is {} but the tracks give {}",
            got.sorties, want.sorties
        ));
    }
}
