//! The flight mission of a UAV track as MAVLink mission items (shared by WPL and `.plan`), with
//! the plan's timing kept:
//! - a speed command (`DO_CHANGE_SPEED`, ground speed) after each take-off, so the autopilot flies
//!   at the planned speed, not its default;
//! - every planned wait: where the UAV hovers for the UGV, a `NAV_LOITER_TIME` for the planned
//!   time at cruise altitude, before the landing (or the descent);
//! - land style (`rendezvous = "land"`): one mission per sortie (home at the take-off point,
//!   take-off, speed, waypoints, wait, land), since autopilots accept a take-off only as the first
//!   item and disarm after a landing;
//! - hover style: one mission; at each rendezvous a descent to the rendezvous height over the UGV,
//!   a timed hold while it stands, waypoints at the UGV's speed while it carries the UAV on, and a
//!   climb back to cruise altitude where the next sortie starts.
//!
//! Straight runs of waypoints are merged.

use agcvg_shared::{Georef, Mode, Plan, Point, TrackPoint, Vehicle};

/// MAV_CMD_NAV_WAYPOINT.
pub const WAYPOINT: u16 = 16;
/// MAV_CMD_NAV_LOITER_TIME.
pub const LOITER_TIME: u16 = 19;
/// MAV_CMD_NAV_LAND.
pub const LAND: u16 = 21;
/// MAV_CMD_NAV_TAKEOFF.
pub const TAKEOFF: u16 = 22;
/// MAV_CMD_DO_CHANGE_SPEED.
pub const CHANGE_SPEED: u16 = 178;
/// MAV_FRAME_GLOBAL.
pub const FRAME_GLOBAL: u8 = 0;
/// MAV_FRAME_MISSION (commands without a position).
pub const FRAME_MISSION: u8 = 2;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT.
pub const FRAME_RELATIVE: u8 = 3;
/// `DO_CHANGE_SPEED` speed type: ground speed.
const GROUND_SPEED: f64 = 1.0;

/// Default cruise altitude (the paper's field trials), metres.
pub const DEFAULT_ALTITUDE: f64 = 3.0;
/// Default hover height at a rendezvous, metres.
pub const DEFAULT_RENDEZVOUS_ALTITUDE: f64 = 1.0;

/// Times below this (seconds) and moves below this (metres) are not exported.
const EPS: f64 = 1e-6;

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

impl Item {
    /// Whether param4 is a yaw angle (navigation commands), which ground stations write as
    /// "keep heading" when it is 0.
    pub fn has_yaw(&self) -> bool {
        matches!(self.command, WAYPOINT | LOITER_TIME | LAND | TAKEOFF)
    }
}

/// A mission: item 0 is home.
pub type Mission = Vec<Item>;

/// The mission's altitudes above mean sea level, home at `home_amsl` metres: every item in
/// the relative frame goes to the global frame, its altitude raised by `home_amsl`; home's own
/// altitude is `home_amsl`.
pub fn to_amsl(m: &mut Mission, home_amsl: f64) {
    for (k, it) in m.iter_mut().enumerate() {
        if k == 0 {
            it.alt = home_amsl;
        } else if it.frame == FRAME_RELATIVE {
            it.frame = FRAME_GLOBAL;
            it.alt += home_amsl;
        }
    }
}

/// The missions of `uav`: one per sortie in land style, one in all in hover style.
pub fn missions(plan: &Plan, uav: &Vehicle, g: &Georef) -> Vec<Mission> {
    let p = &plan.params.uav;
    let mut b = Builder {
        g,
        cruise: p.altitude.unwrap_or(DEFAULT_ALTITUDE),
        rv_alt: p.rendezvous_altitude.unwrap_or(DEFAULT_RENDEZVOUS_ALTITUDE),
        uav_speed: p.speed,
        ugv_speed: plan.params.ugv.speed,
        out: Vec::new(),
        speed: None,
    };
    let track = &uav.track;
    let sorties = sorties(track);
    if !super::land_style(plan) {
        let Some(first) = sorties.first() else {
            return Vec::new();
        };
        b.home(track[first.start].pos());
        for (n, s) in sorties.iter().enumerate() {
            if n == 0 {
                b.takeoff(track[s.start].pos());
            } else {
                b.climb(track[s.start].pos());
            }
            b.flight(&track[s.start..=s.landing]);
            b.descend(track[s.landing].pos());
            let end = sorties.get(n + 1).map_or(track.len() - 1, |x| x.start);
            if s.landing < end {
                b.aboard(&track[s.landing + 1..=end]);
            }
        }
        return vec![b.out];
    }
    sorties
        .iter()
        .map(|s| {
            b.out.clear();
            b.speed = None;
            let at = track[s.start].pos();
            b.home(at);
            b.takeoff(at);
            b.flight(&track[s.start..=s.landing]);
            b.land(track[s.landing].pos());
            b.out.clone()
        })
        .collect()
}

/// Where a sortie lies in a track: its take-off point and its landing point.
#[derive(Clone, Copy, Debug)]
pub struct SortieSpan {
    /// Index of the take-off point.
    pub start: usize,
    /// Index of the landing point (the landing interval starts there).
    pub landing: usize,
}

/// The sorties of a UAV track, in order: each take-off with the landing that ends it.
pub fn sorties(track: &[TrackPoint]) -> Vec<SortieSpan> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, p) in track.iter().enumerate() {
        match p.mode {
            Mode::Takeoff if start.is_none() => start = Some(k),
            Mode::Landing => {
                if let Some(s) = start.take() {
                    out.push(SortieSpan {
                        start: s,
                        landing: k,
                    });
                }
            }
            _ => {}
        }
    }
    out
}

struct Builder<'g> {
    g: &'g Georef,
    cruise: f64,
    rv_alt: f64,
    uav_speed: f64,
    ugv_speed: f64,
    out: Mission,
    /// The speed last commanded in this mission.
    speed: Option<f64>,
}

impl Builder<'_> {
    fn item(&self, command: u16, params: [f64; 4], at: Point, alt: f64) -> Item {
        let (lat, lon) = self.g.to_latlon(at);
        Item {
            command,
            frame: FRAME_RELATIVE,
            params,
            lat,
            lon,
            alt,
        }
    }

    fn home(&mut self, at: Point) {
        let it = Item {
            frame: FRAME_GLOBAL,
            ..self.item(WAYPOINT, [0.0; 4], at, 0.0)
        };
        self.out.push(it);
    }

    fn set_speed(&mut self, speed: f64) {
        if self.speed == Some(speed) {
            return;
        }
        self.speed = Some(speed);
        self.out.push(Item {
            command: CHANGE_SPEED,
            frame: FRAME_MISSION,
            params: [GROUND_SPEED, speed, -1.0, 0.0],
            lat: 0.0,
            lon: 0.0,
            alt: 0.0,
        });
    }

    fn takeoff(&mut self, at: Point) {
        let it = self.item(TAKEOFF, [0.0; 4], at, self.cruise);
        self.out.push(it);
        self.set_speed(self.uav_speed);
    }

    /// Hover style: back up to cruise altitude over the UGV.
    fn climb(&mut self, at: Point) {
        self.set_speed(self.uav_speed);
        let it = self.item(WAYPOINT, [0.0; 4], at, self.cruise);
        self.push_waypoint(it);
    }

    /// The airborne part of a sortie, from its take-off point to its landing point.
    fn flight(&mut self, span: &[TrackPoint]) {
        for w in span.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            match a.mode {
                Mode::Fly | Mode::Cover if a.pos().dist(b.pos()) > EPS => {
                    let it = self.item(WAYPOINT, [0.0; 4], b.pos(), self.cruise);
                    self.push_waypoint(it);
                }
                Mode::Hover if b.t - a.t > EPS => self.wait(a.pos(), b.t - a.t, self.cruise),
                _ => {}
            }
        }
    }

    /// A timed hold at `at`, merged with a hold just before it at the same place.
    fn wait(&mut self, at: Point, seconds: f64, alt: f64) {
        let it = self.item(LOITER_TIME, [seconds, 0.0, 0.0, 0.0], at, alt);
        if let Some(last) = self.out.last_mut() {
            if last.command == LOITER_TIME
                && (last.lat, last.lon, last.alt) == (it.lat, it.lon, it.alt)
            {
                last.params[0] += seconds;
                return;
            }
        }
        self.out.push(it);
    }

    fn land(&mut self, at: Point) {
        let it = self.item(LAND, [0.0; 4], at, 0.0);
        self.out.push(it);
    }

    /// Hover style: down to the rendezvous height over the UGV.
    fn descend(&mut self, at: Point) {
        let it = self.item(WAYPOINT, [0.0; 4], at, self.rv_alt);
        self.push_waypoint(it);
    }

    /// Hover style: over the UGV from the end of a landing to the next take-off: a hold while it
    /// stands, waypoints at its speed while it drives.
    fn aboard(&mut self, span: &[TrackPoint]) {
        for w in span.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if a.mode != Mode::Docked {
                continue;
            }
            if a.pos().dist(b.pos()) > EPS {
                self.set_speed(self.ugv_speed);
                let it = self.item(WAYPOINT, [0.0; 4], b.pos(), self.rv_alt);
                self.push_waypoint(it);
            } else if b.t - a.t > EPS {
                self.wait(a.pos(), b.t - a.t, self.rv_alt);
            }
        }
    }

    /// Appends a waypoint, dropping the previous one when it sits on a straight run of
    /// waypoints at the same altitude and speed.
    fn push_waypoint(&mut self, it: Item) {
        let out = &mut self.out;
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
}
