//! Goal files of the paper's field stack, as its parsers read them: a header line (skipped), then
//! one comma-separated row per goal, metres in the vehicle's frame:
//! - UGV: `id, x, y, wp` for a waypoint, `id, x, y, rv, N` at a rendezvous, `N` the UAV's number
//!   as an integer (the stack publishes `rendezvous_reached uav{N}` there and waits for the UAV);
//! - UAV: `id, x, y, wp` or `id, x, y, rv` (where it lands).
//!
//! No row has an empty field. The UGV's y is written less `ugv_y_bias`, for a stack that adds a
//! fixed offset to every y it reads.

use super::frames::{Frame, UavOrigin};
use super::{ExportError, ExportOptions};
use agcvg_shared::{fixed, Mode, Plan, Point, Vehicle, VehicleKind};
use std::fmt::Write;

/// The goal file of `v`.
pub fn write(plan: &Plan, v: &Vehicle, opts: &ExportOptions) -> Result<String, ExportError> {
    let start = |kind: VehicleKind| {
        plan.vehicles
            .iter()
            .find(|x| x.kind == kind)
            .and_then(|x| x.track.first())
            .map_or(
                Point::new(plan.params.launch.x, plan.params.launch.y),
                |p| p.pos(),
            )
    };
    let f = &opts.frames;
    let ugv = Frame::new(start(VehicleKind::Ugv), f.ugv_axes, opts.heading_deg);
    let uav_origin = match f.uav_origin {
        UavOrigin::Start => start(VehicleKind::Uav),
        UavOrigin::InUgvFrame(x, y) => ugv.map(x, y),
    };
    let (frame, y_bias) = match v.kind {
        VehicleKind::Ugv => (ugv, opts.ugv_y_bias),
        VehicleKind::Uav => (Frame::new(uav_origin, f.uav_axes, opts.heading_deg), 0.0),
    };
    let rows = rows(plan, v);
    let mut s = String::new();
    match v.kind {
        VehicleKind::Ugv => {
            let n = uav_number(plan, opts)?;
            s.push_str("id, x, y, type, uav\n");
            for (id, (p, is_rv)) in rows.iter().enumerate() {
                let (x, y) = frame.local(*p);
                // Never "-0.000" (a goal a hair west of the start).
                let (x, y) = (fixed(x, 3), fixed(y - y_bias, 3));
                if *is_rv {
                    let _ = writeln!(s, "{id}, {x}, {y}, rv, {n}");
                } else {
                    let _ = writeln!(s, "{id}, {x}, {y}, wp");
                }
            }
        }
        VehicleKind::Uav => {
            s.push_str("id, x, y, type\n");
            for (id, (p, is_rv)) in rows.iter().enumerate() {
                let (x, y) = frame.local(*p);
                let (x, y) = (fixed(x, 3), fixed(y, 3));
                let kind = if *is_rv { "rv" } else { "wp" };
                let _ = writeln!(s, "{id}, {x}, {y}, {kind}");
            }
        }
    }
    Ok(s)
}

/// The UAV's number on `rv` rows: `--uav-number`, else the trailing digits of the plan's UAV id.
pub fn uav_number(plan: &Plan, opts: &ExportOptions) -> Result<u32, ExportError> {
    if let Some(n) = opts.uav_number {
        return Ok(n);
    }
    let id = plan
        .vehicles
        .iter()
        .find(|x| x.kind == VehicleKind::Uav)
        .map_or("", |x| x.id.as_str());
    let digits = id.len() - id.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    id[id.len() - digits..]
        .parse()
        .map_err(|_| ExportError::NoUavNumber(id.into()))
}

/// The goals of `v` in map coordinates: each with whether it is a rendezvous.
fn rows(plan: &Plan, v: &Vehicle) -> Vec<(Point, bool)> {
    let mut rows: Vec<(Point, bool)> = Vec::new();
    let mut rv = plan.rendezvous.iter().peekable();
    for (k, p) in v.track.iter().enumerate() {
        let here = p.pos();
        // A rendezvous row where the UAV lands (UAV) or where the UGV meets it (UGV).
        let is_rv = match v.kind {
            VehicleKind::Uav => p.mode == Mode::Landing,
            VehicleKind::Ugv => rv.peek().is_some_and(|r| {
                Point::new(r.x, r.y).dist(here) < 1e-6 && p.t >= r.ugv_arrival - 1e-6
            }),
        };
        if is_rv {
            if v.kind == VehicleKind::Ugv {
                rv.next();
            }
            rows.push((here, true));
            continue;
        }
        let moved = k == 0 || rows.last().is_none_or(|(q, _)| q.dist(here) > 1e-6);
        let flying_or_driving = match v.kind {
            VehicleKind::Uav => p.mode.airborne() || k == 0,
            VehicleKind::Ugv => true,
        };
        if moved && flying_or_driving {
            rows.push((here, false));
        }
    }
    rows
}
