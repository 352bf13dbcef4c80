//! Goal files of the paper's field stack: CSV `id, x, y, type, uav_id`, one row per waypoint,
//! `type` `wp` or `rv` (a rendezvous), metres relative to the launch position in the vehicle's
//! frame (UGV: x left, y forward; UAV: x forward, y right, its origin 1 m ahead of the UGV's, by
//! default). `uav_id` names the UAV met at an `rv` row and is empty on `wp` rows.

use super::frames::Frame;
use super::ExportOptions;
use agcvg_shared::{Mode, Plan, Point, Vehicle, VehicleKind};
use std::fmt::Write;

/// The goal file of `v`.
pub fn write(plan: &Plan, v: &Vehicle, opts: &ExportOptions) -> String {
    let launch = Point::new(plan.params.launch.x, plan.params.launch.y);
    let ugv = Frame::new(launch, opts.ugv_axes, opts.heading_deg);
    let frame = match v.kind {
        VehicleKind::Ugv => ugv,
        VehicleKind::Uav => Frame::new(
            ugv.map(opts.uav_origin.0, opts.uav_origin.1),
            opts.uav_axes,
            opts.heading_deg,
        ),
    };
    let uav_id = plan
        .vehicles
        .iter()
        .find(|x| x.kind == VehicleKind::Uav)
        .map(|x| x.id.as_str())
        .unwrap_or("");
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
    let mut s = String::from("id, x, y, type, uav_id\n");
    for (id, (p, is_rv)) in rows.iter().enumerate() {
        let (x, y) = frame.local(*p);
        let _ = writeln!(
            s,
            "{id}, {x:.3}, {y:.3}, {}, {}",
            if *is_rv { "rv" } else { "wp" },
            if *is_rv { uav_id } else { "" }
        );
    }
    s
}
