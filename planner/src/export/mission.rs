//! The flight mission of a UAV track as MAVLink mission items (shared by WPL and `.plan`):
//! home, then per sortie a take-off, the waypoints of its flight (straight runs merged), and at
//! its rendezvous a land, or, with `rendezvous = "hover"`, a descent over the UGV and a timed hold.

use agcvg_shared::{Georef, Mode, Plan, Point, RendezvousStyle, TrackPoint, Vehicle};

/// MAV_CMD_NAV_WAYPOINT.
pub const WAYPOINT: u16 = 16;
/// MAV_CMD_NAV_LOITER_TIME.
pub const LOITER_TIME: u16 = 19;
/// MAV_CMD_NAV_LAND.
pub const LAND: u16 = 21;
/// MAV_CMD_NAV_TAKEOFF.
pub const TAKEOFF: u16 = 22;
/// MAV_FRAME_GLOBAL.
pub const FRAME_GLOBAL: u8 = 0;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT.
pub const FRAME_RELATIVE: u8 = 3;

/// Default cruise altitude (the paper's field trials), metres.
pub const DEFAULT_ALTITUDE: f64 = 3.0;
/// Default hover height at a rendezvous, metres.
pub const DEFAULT_RENDEZVOUS_ALTITUDE: f64 = 1.0;

/// One mission item.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// MAV_CMD.
    pub command: u16,
    /// MAV_FRAME.
    pub frame: u8,
    /// param1 to param4.
    pub params: [f64; 4],
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
    /// Altitude, metres (relative to home except for home itself).
    pub alt: f64,
}

/// Home (item 0) then the mission of `uav`.
pub fn items(plan: &Plan, uav: &Vehicle, g: &Georef) -> Vec<Item> {
    let p = &plan.params.uav;
    let cruise = p.altitude.unwrap_or(DEFAULT_ALTITUDE);
    let hover = p.rendezvous == Some(RendezvousStyle::Hover);
    let rv_alt = p.rendezvous_altitude.unwrap_or(DEFAULT_RENDEZVOUS_ALTITUDE);
    let item = |command: u16, params: [f64; 4], at: Point, alt: f64| {
        let (lat, lon) = g.to_latlon(at);
        Item {
            command,
            frame: FRAME_RELATIVE,
            params,
            lat,
            lon,
            alt,
        }
    };
    let launch = Point::new(plan.params.launch.x, plan.params.launch.y);
    let mut out = vec![Item {
        frame: FRAME_GLOBAL,
        ..item(WAYPOINT, [0.0; 4], launch, 0.0)
    }];
    let track = &uav.track;
    let mut flown_once = false;
    let mut k = 0;
    while k + 1 < track.len() {
        let (a, b) = (&track[k], &track[k + 1]);
        match a.mode {
            Mode::Takeoff if !(hover && flown_once) => {
                out.push(item(TAKEOFF, [0.0; 4], a.pos(), cruise));
            }
            Mode::Fly | Mode::Cover if a.pos().dist(b.pos()) > 1e-6 => {
                push_waypoint(&mut out, item(WAYPOINT, [0.0; 4], b.pos(), cruise));
            }
            Mode::Landing => {
                if hover {
                    let hold = hold_time(track, k);
                    out.push(item(WAYPOINT, [0.0; 4], a.pos(), rv_alt));
                    out.push(item(LOITER_TIME, [hold, 0.0, 0.0, 0.0], a.pos(), rv_alt));
                } else {
                    out.push(item(LAND, [0.0; 4], a.pos(), 0.0));
                }
                flown_once = true;
            }
            // Riding the UGV: hovering above it when the UAV does not land.
            Mode::Docked if hover && flown_once && a.pos().dist(b.pos()) > 1e-6 => {
                push_waypoint(&mut out, item(WAYPOINT, [0.0; 4], b.pos(), rv_alt));
            }
            _ => {}
        }
        k += 1;
    }
    out
}

/// Seconds from the start of the landing at `k` to the next take-off's end (or the track's end).
fn hold_time(track: &[TrackPoint], k: usize) -> f64 {
    let start = track[k].t;
    let next = track[k + 1..]
        .iter()
        .position(|p| p.mode == Mode::Takeoff)
        .map(|i| k + 1 + i);
    let end = match next {
        Some(i) if i + 1 < track.len() => track[i + 1].t,
        _ => track[track.len() - 1].t,
    };
    (end - start).max(0.0)
}

/// Appends a waypoint, dropping the previous one when it sits on a straight run of waypoints.
fn push_waypoint(out: &mut Vec<Item>, it: Item) {
    let n = out.len();
    if n >= 2 {
        let (a, b) = (&out[n - 2], &out[n - 1]);
        let plain = |x: &Item| x.command == WAYPOINT && x.frame == FRAME_RELATIVE;
        if plain(a) && plain(b) && a.alt == it.alt && b.alt == it.alt {
            // Collinearity in degrees is enough to spot straight runs of a lawnmower.
            let (ax, ay) = (b.lon - a.lon, b.lat - a.lat);
            let (bx, by) = (it.lon - b.lon, it.lat - b.lat);
            let cross = ax * by - ay * bx;
            let scale = (ax.hypot(ay)) * (bx.hypot(by));
            if cross.abs() <= 1e-9 * scale.max(1e-30) && ax * bx + ay * by > 0.0 {
                out[n - 1] = it;
                return;
            }
        }
    }
    if out.last().is_some_and(|l| {
        l.lat == it.lat && l.lon == it.lon && l.alt == it.alt && l.command == it.command
    }) {
        return;
    }
    out.push(it);
}
