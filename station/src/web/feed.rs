//! What the web view shows, kept apart from the service: the missions (fixed at start) and a
//! view of each vehicle (its last state with what the page derives from it), updated by the
//! service through two calls that never wait on a reader (a short lock and a broadcast send:
//! a slow browser loses events and is told to reload, it never slows a rendezvous).

use crate::service::Mission;
use agcvg_shared::{
    Commanded, Georef, Phase, Point, Rendezvous, Takeover, VehicleKind, VehicleState,
};
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::{Arc, RwLock};
use tokio::sync::broadcast;

/// Points of a vehicle's trail kept for the page.
const TRAIL: usize = 400;
/// A vehicle this many seconds behind its plan is "late".
pub const LATE_S: f64 = 10.0;
/// Events a browser may fall behind by before it is told to resynchronise.
const BACKLOG: usize = 256;

/// One mission as the page draws it.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct MissionView {
    /// Mission id (the team in `sim`).
    pub id: String,
    /// The scenario's name.
    pub scenario: String,
    /// Vehicle ids and kinds.
    pub vehicles: Vec<(String, VehicleKind)>,
    /// Planned makespan, s.
    pub planned_makespan: f64,
    /// The planned rendezvous.
    pub rendezvous: Vec<Rendezvous>,
    /// Width and height of the map, metres (the map picture's frame: 1000 SVG units across,
    /// a 70-unit header, y up).
    pub extent: (f64, f64),
    /// The UAV's full battery, s.
    pub battery: f64,
    /// The planned reserve, s.
    pub reserve: f64,
    /// Landing time, s.
    pub landing: f64,
    /// UAV speed, m/s.
    pub uav_speed: f64,
    /// Where the map picture is.
    pub map: String,
    /// How the mission ended, once it has (the service validated its execution); `null` while
    /// it runs.
    pub end: Option<MissionEnd>,
    /// Map frame to latitude/longitude, as in the plan file, on a georeferenced mission.
    pub georef: Option<Georef>,
}

/// A mission's end as the service judged it.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct MissionEnd {
    /// Whether the execution validates against the scenario.
    pub valid: bool,
    /// How many violations the validator found (0 when valid).
    pub violations: usize,
    /// The first few of them.
    pub first: Vec<String>,
    /// Executed makespan, s.
    pub makespan: f64,
    /// The operator ended the mission: the record is of what ran (validated but for coverage).
    pub ended: bool,
}

/// The next rendezvous of a mission, with both vehicles' expected arrivals.
#[derive(Clone, Debug, PartialEq, Serialize, schemars::JsonSchema)]
pub struct NextRendezvous {
    /// Its index.
    pub index: usize,
    /// Where.
    pub x: f64,
    /// Where.
    pub y: f64,
    /// Planned UAV arrival plus the UAV's current delay, mission time.
    pub uav_eta: f64,
    /// Planned UGV arrival plus the UGV's current delay, mission time.
    pub ugv_eta: f64,
    /// Seconds from the UAV's mission time (its last state's) to `uav_eta`: negative when the
    /// ETA has passed (overdue); none before the UAV's first state.
    pub uav_in: Option<f64>,
    /// The same for the UGV.
    pub ugv_in: Option<f64>,
    /// Where, as latitude and longitude (degrees), on a georeferenced mission.
    pub lat_lon: Option<(f64, f64)>,
}

/// A vehicle as the page shows it.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct VehicleView {
    /// Vehicle id.
    pub id: String,
    /// Its mission.
    pub mission: String,
    /// UAV or UGV.
    pub kind: VehicleKind,
    /// Whether its agent is up (its liveliness token is there).
    pub up: bool,
    /// Its last state, as the service stored it (schema `docs/schemas/state.v8.json`).
    pub state: Option<VehicleState>,
    /// Its recent positions, map frame.
    pub trail: Vec<(f64, f64)>,
    /// Where it is (its last position), as latitude and longitude (degrees), on a
    /// georeferenced mission.
    pub lat_lon: Option<(f64, f64)>,
    /// The UAV's full battery, s.
    pub full_battery: f64,
    /// The planned reserve, s.
    pub reserve: f64,
    /// UAV: battery needed to fly to the UGV's last known position and land, s.
    pub failsafe_margin: Option<f64>,
    /// The mission's next rendezvous.
    pub next_rendezvous: Option<NextRendezvous>,
    /// The mission's rendezvous completed so far (as either vehicle reported them): index and
    /// landing time.
    pub rendezvous_done: Vec<(usize, f64)>,
    /// What needs the operator's eye: `agent down`, `holding`, `diverted`, `late`, `battery
    /// low`, `held by the operator`, `ended by the operator`.
    pub alerts: Vec<String>,
    /// The operator's commands this vehicle accepted (the newest [`COMMANDS`]), in order.
    pub commands: Vec<Commanded>,
    /// Its speed over ground between its last two states that differ in time, m/s (none
    /// before two states).
    pub speed: Option<f64>,
    /// Its course over ground between those states, degrees clockwise from the map's +y (north
    /// on a map not turned against north); none while it stands.
    pub course: Option<f64>,
}

/// Accepted commands a vehicle's view keeps.
pub const COMMANDS: usize = 20;

/// An event of the stream (`/api/events`): its SSE event name is its `type`.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ApiEvent {
    /// Every vehicle: the stream's first event, and again for a client that fell behind.
    Vehicles {
        /// Each vehicle's view, its whole trail.
        vehicles: Vec<VehicleView>,
    },
    /// One vehicle changed (a state taken in, its agent up or down).
    Vehicle {
        /// Its view; the trail holds only the newest point.
        vehicle: VehicleView,
    },
    /// A mission ended: its view with `end` set.
    Mission {
        /// The mission's view.
        mission: MissionView,
    },
    /// The page sent a command, and these are the vehicles' answers.
    Command {
        /// What was sent and what each vehicle answered.
        command: CommandSent,
    },
}

/// A command sent from the page (`POST /api/missions/{id}/command`) with the vehicles'
/// answers: the POST's answer, and a `command` event to every page.
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct CommandSent {
    /// The mission.
    pub mission: String,
    /// The order.
    pub order: agcvg_shared::Order,
    /// The command's id.
    pub id: u64,
    /// Each vehicle's answer.
    pub acks: Vec<crate::command::Ack>,
}

impl ApiEvent {
    /// The event's data, JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("views serialise")
    }
}

/// What the API answers for an unknown id or page (`404`).
#[derive(Clone, Debug, Serialize, schemars::JsonSchema)]
pub struct ApiError {
    /// What was not found.
    pub error: String,
}

struct Inner {
    missions: Vec<MissionView>,
    vehicles: BTreeMap<String, VehicleView>,
}

/// The web view's data, shared by the service (writer) and the HTTP server (readers).
pub struct Feed {
    inner: RwLock<Inner>,
    /// Each event's name (`vehicle`, `mission`) and its JSON.
    events: broadcast::Sender<(&'static str, Arc<str>)>,
    maps: BTreeMap<String, Arc<str>>,
}

impl std::fmt::Debug for Feed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Feed")
            .field("missions", &self.maps.len())
            .field("watchers", &self.events.receiver_count())
            .finish()
    }
}

impl Feed {
    /// The feed of `missions`: their views and map pictures (drawn once, here).
    pub fn new(missions: &[Mission]) -> Arc<Feed> {
        let mut views = Vec::new();
        let mut vehicles = BTreeMap::new();
        let mut maps = BTreeMap::new();
        for m in missions {
            let uav = &m.plan.params.uav;
            let view = MissionView {
                id: m.id.clone(),
                scenario: m.plan.scenario.clone(),
                vehicles: m
                    .plan
                    .vehicles
                    .iter()
                    .map(|v| (v.id.clone(), v.kind))
                    .collect(),
                planned_makespan: m.plan.metrics.makespan,
                rendezvous: m.plan.rendezvous.clone(),
                extent: m.world.grid.extent(),
                battery: uav.battery,
                reserve: uav.reserve.unwrap_or(0.0),
                landing: uav.landing,
                uav_speed: uav.speed,
                map: format!("/api/missions/{}/map.svg", m.id),
                end: None,
                georef: m.plan.georef.clone(),
            };
            for v in &m.plan.vehicles {
                vehicles.insert(
                    v.id.clone(),
                    VehicleView {
                        id: v.id.clone(),
                        mission: m.id.clone(),
                        kind: v.kind,
                        up: false,
                        state: None,
                        trail: v.track.first().map(|p| (p.x, p.y)).into_iter().collect(),
                        lat_lon: None,
                        full_battery: uav.battery,
                        reserve: view.reserve,
                        failsafe_margin: None,
                        next_rendezvous: None,
                        rendezvous_done: Vec::new(),
                        commands: Vec::new(),
                        speed: None,
                        course: None,
                        alerts: Vec::new(),
                    },
                );
            }
            let title = format!("{} ({})", m.id, m.plan.method);
            maps.insert(
                m.id.clone(),
                Arc::from(agcvg_planner::render_svg(&m.world, &m.plan, &title)),
            );
            views.push(view);
        }
        let (events, _) = broadcast::channel(BACKLOG);
        Arc::new(Feed {
            inner: RwLock::new(Inner {
                missions: views,
                vehicles,
            }),
            events,
            maps,
        })
    }

    /// A state the service took in.
    pub fn state(&self, st: &VehicleState) {
        let changed = {
            let mut inner = self.inner.write().expect("feed lock");
            let Some(v) = inner.vehicles.get_mut(&st.vehicle) else {
                return;
            };
            v.up = true;
            if v.trail
                .last()
                .is_none_or(|p| (p.0 - st.x).hypot(p.1 - st.y) > 1e-3)
            {
                v.trail.push((st.x, st.y));
                if v.trail.len() > TRAIL {
                    v.trail.remove(0);
                }
            }
            for r in &st.rendezvous {
                if !v.rendezvous_done.iter().any(|d| d.0 == r.index) {
                    v.rendezvous_done.push((r.index, r.landed));
                }
            }
            if matches!(
                st.mode,
                agcvg_shared::Mode::Wait | agcvg_shared::Mode::Hover
            ) {
                // Standing from this state on (the mode is what it does from here).
                (v.speed, v.course) = (Some(0.0), None);
            } else if let Some(prev) = v.state.as_ref().filter(|p| st.t > p.t + 1e-6) {
                let (dx, dy) = (st.x - prev.x, st.y - prev.y);
                let dt = st.t - prev.t;
                v.speed = Some(dx.hypot(dy) / dt);
                v.course =
                    (dx.hypot(dy) > 1e-3).then(|| dx.atan2(dy).to_degrees().rem_euclid(360.0));
            }
            v.commands.extend(st.commands.iter().copied());
            let n = v.commands.len();
            v.commands.drain(..n.saturating_sub(COMMANDS));
            v.state = Some(st.clone());
            let mission = v.mission.clone();
            inner.derive(&mission)
        };
        self.send(changed);
    }

    /// Mission `id` ended and its execution was judged: kept for `/api/missions` and sent as a
    /// `mission` event, so the page shows the verdict (before, it showed two agents down).
    pub fn ended(&self, id: &str, end: MissionEnd) {
        let view = {
            let mut inner = self.inner.write().expect("feed lock");
            let Some(m) = inner.missions.iter_mut().find(|m| m.id == id) else {
                return;
            };
            m.end = Some(end);
            m.clone()
        };
        let event = ApiEvent::Mission { mission: view }.to_json();
        let _ = self.events.send(("mission", Arc::from(event)));
    }

    /// A command the page sent, answered: a `command` event.
    pub fn commanded(&self, sent: CommandSent) {
        let event = ApiEvent::Command { command: sent }.to_json();
        let _ = self.events.send(("command", Arc::from(event)));
    }

    /// A vehicle's agent came up or went down.
    pub fn alive(&self, vehicle: &str, up: bool) {
        let changed = {
            let mut inner = self.inner.write().expect("feed lock");
            let Some(v) = inner.vehicles.get_mut(vehicle) else {
                return;
            };
            if v.up == up {
                return;
            }
            v.up = up;
            let mission = v.mission.clone();
            inner.derive(&mission)
        };
        self.send(changed);
    }

    /// One event per changed vehicle. Its trail holds only the newest point (the page appends
    /// it to the trail it has): a stream event stays small however long the trail.
    fn send(&self, changed: Vec<VehicleView>) {
        for mut v in changed {
            let n = v.trail.len();
            v.trail.drain(..n.saturating_sub(1));
            let event = ApiEvent::Vehicle { vehicle: v }.to_json();
            // No receiver is not an error: nobody is watching.
            let _ = self.events.send(("vehicle", Arc::from(event)));
        }
    }

    /// The missions.
    pub fn missions(&self) -> Vec<MissionView> {
        self.inner.read().expect("feed lock").missions.clone()
    }

    /// Every vehicle.
    pub fn vehicles(&self) -> Vec<VehicleView> {
        self.inner
            .read()
            .expect("feed lock")
            .vehicles
            .values()
            .cloned()
            .collect()
    }

    /// One vehicle.
    pub fn vehicle(&self, id: &str) -> Option<VehicleView> {
        self.inner
            .read()
            .expect("feed lock")
            .vehicles
            .get(id)
            .cloned()
    }

    /// A mission's map picture.
    pub fn map(&self, mission: &str) -> Option<Arc<str>> {
        self.maps.get(mission).cloned()
    }

    /// The live events (JSON text), from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<(&'static str, Arc<str>)> {
        self.events.subscribe()
    }
}

impl Inner {
    /// Recomputes what is derived for the vehicles of `mission` (margin, next rendezvous,
    /// alerts); returns their views.
    fn derive(&mut self, mission: &str) -> Vec<VehicleView> {
        let Some(m) = self.missions.iter().find(|m| m.id == mission) else {
            return Vec::new();
        };
        let of = |kind: VehicleKind| {
            self.vehicles
                .values()
                .find(|v| v.mission == mission && v.kind == kind)
        };
        let uav = of(VehicleKind::Uav).and_then(|v| v.state.clone());
        let ugv_view = of(VehicleKind::Ugv);
        let ugv = ugv_view.and_then(|v| v.state.clone());
        let ugv_pos = ugv
            .as_ref()
            .map(|s| (s.x, s.y))
            .or_else(|| ugv_view.and_then(|v| v.trail.first().copied()));
        let completed = uav
            .as_ref()
            .map(|s| s.completed)
            .unwrap_or(0)
            .min(ugv.as_ref().map(|s| s.completed).unwrap_or(0)) as usize;
        let lat_lon = |x: f64, y: f64| m.georef.as_ref().map(|g| g.to_latlon(Point::new(x, y)));
        let next = m.rendezvous.get(completed).map(|r| {
            let uav_eta = r.uav_arrival + uav.as_ref().map_or(0.0, |s| s.delay);
            let ugv_eta = r.ugv_arrival + ugv.as_ref().map_or(0.0, |s| s.delay);
            NextRendezvous {
                index: r.index,
                x: r.x,
                y: r.y,
                uav_eta,
                ugv_eta,
                uav_in: uav.as_ref().map(|s| uav_eta - s.t),
                ugv_in: ugv.as_ref().map(|s| ugv_eta - s.t),
                lat_lon: lat_lon(r.x, r.y),
            }
        });
        let margin = match (&uav, ugv_pos) {
            (Some(u), Some((x, y))) => Some((u.x - x).hypot(u.y - y) / m.uav_speed + m.landing),
            _ => None,
        };
        let ids: Vec<String> = self
            .vehicles
            .values()
            .filter(|v| v.mission == mission)
            .map(|v| v.id.clone())
            .collect();
        let mut done: Vec<(usize, f64)> = Vec::new();
        for id in &ids {
            for d in &self.vehicles[id].rendezvous_done {
                if !done.iter().any(|x| x.0 == d.0) {
                    done.push(*d);
                }
            }
        }
        done.sort_by_key(|d| d.0);
        let mut out = Vec::new();
        for id in ids {
            let v = self.vehicles.get_mut(&id).expect("listed");
            v.rendezvous_done = done.clone();
            v.next_rendezvous = next.clone();
            v.lat_lon = v.trail.last().and_then(|&(x, y)| lat_lon(x, y));
            v.failsafe_margin = if v.kind == VehicleKind::Uav {
                margin
            } else {
                None
            };
            v.alerts = alerts(v);
            out.push(v.clone());
        }
        out
    }
}

/// What a vehicle's view calls for.
fn alerts(v: &VehicleView) -> Vec<String> {
    let mut out = Vec::new();
    let Some(st) = &v.state else {
        if !v.up {
            out.push("agent not started".into());
        }
        return out;
    };
    let done = matches!(st.phase, Phase::Done | Phase::Ended { .. });
    if !v.up && !done {
        out.push("agent down".into());
    }
    match st.phase {
        Phase::Holding { .. } => out.push("holding".into()),
        Phase::Diverted { .. } => out.push("diverted".into()),
        Phase::Held { .. } => out.push("held by the operator".into()),
        Phase::Ended { .. } => out.push("ended by the operator".into()),
        Phase::TakenOver {
            by: Takeover::Silent,
            ..
        } => out.push("its autopilot's link is silent".into()),
        Phase::TakenOver { by, .. } => {
            out.push(format!("taken over by its autopilot ({})", by.name()))
        }
        _ => {}
    }
    if st.delay > LATE_S && !done {
        out.push(format!("late {:.0} s", st.delay));
    }
    if v.kind == VehicleKind::Uav && st.mode.airborne() {
        let need = v.failsafe_margin.unwrap_or(0.0) + 0.1 * v.full_battery;
        if st.battery < need {
            out.push("battery low".into());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use agcvg_shared::Mode;

    /// On a georeferenced mission (satellite's world file) a vehicle's view and its next
    /// rendezvous carry latitude and longitude (the georeference's, at the positions the views
    /// give in metres), and the next rendezvous counts down from each vehicle's own mission
    /// time: a UGV 20 s behind its plan at the point before its first rendezvous is as far from
    /// its ETA there as planned; held there 5 s past that ETA, it is overdue by 5 s.
    #[test]
    fn a_georeferenced_view_has_latitude_longitude_and_countdowns() {
        let sc = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/satellite/scenario.toml");
        let (world, plan) = crate::plan_mission(
            &sc,
            None,
            agcvg_planner::Method::Agcvg,
            &agcvg_planner::PlanOptions::default(),
        )
        .unwrap();
        let g = plan.georef.clone().expect("satellite is georeferenced");
        let ugv = plan
            .vehicles
            .iter()
            .find(|v| v.kind == VehicleKind::Ugv)
            .unwrap()
            .clone();
        let r = plan.rendezvous[0];
        let mission = Mission {
            id: "m".into(),
            world,
            plan: plan.clone(),
            record: None,
            epoch: 0,
            tolerance: None,
        };
        let feed = Feed::new(&[mission]);
        assert!(feed.missions()[0].georef.is_some());
        // At the UGV's last point before rendezvous 0, 20 s late (its ETA there planned).
        let k = ugv.track.partition_point(|p| p.t < r.ugv_arrival) - 1;
        let p = ugv.track[k];
        let delay = 20.0;
        feed.state(&VehicleState {
            mission: "m".into(),
            vehicle: ugv.id.clone(),
            completed: 0,
            point: Some(k as u32),
            t: p.t + delay,
            x: p.x,
            y: p.y,
            mode: Mode::Drive,
            battery: 0.0,
            margin: None,
            phase: Phase::Executing,
            delay,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        });
        let v = feed.vehicle(&ugv.id).unwrap();
        let (lat, lon) = g.to_latlon(Point::new(p.x, p.y));
        assert_eq!(v.lat_lon, Some((lat, lon)));
        let n = v.next_rendezvous.unwrap();
        assert_eq!(n.index, 0);
        assert_eq!(n.lat_lon, Some(g.to_latlon(Point::new(r.x, r.y))));
        assert_eq!(n.ugv_eta, r.ugv_arrival + delay);
        assert_eq!(n.ugv_in, Some(r.ugv_arrival - p.t));
        assert!(n.ugv_in.unwrap() >= 0.0);
        // No state of the UAV yet: its ETA, no countdown.
        assert_eq!(n.uav_in, None);
        let st = feed.vehicle(&ugv.id).unwrap().state.unwrap();
        feed.state(&VehicleState {
            t: n.ugv_eta + 5.0,
            phase: Phase::Holding {
                index: 0,
                hold: agcvg_shared::Hold {
                    x: p.x,
                    y: p.y,
                    point: k as u32,
                    planned: p.t,
                    since: p.t + delay,
                    leave: p.t + delay,
                    ready: None,
                },
            },
            ..st
        });
        let held = feed.vehicle(&ugv.id).unwrap();
        let n = held.next_rendezvous.unwrap();
        assert!((n.ugv_in.unwrap() + 5.0).abs() < 1e-9, "{n:?}");
        // It stood still those 5 s: speed 0, no course; then 3 m east and 4 m north in 10 s.
        assert_eq!((held.speed, held.course), (Some(0.0), None));
        let st = held.state.unwrap();
        feed.state(&VehicleState {
            t: st.t + 10.0,
            x: st.x + 3.0,
            y: st.y + 4.0,
            phase: Phase::Executing,
            ..st
        });
        let moved = feed.vehicle(&ugv.id).unwrap();
        assert!(
            (moved.speed.unwrap() - 0.5).abs() < 1e-9,
            "{:?}",
            moved.speed
        );
        let course = 3.0f64.atan2(4.0).to_degrees();
        assert!(
            (moved.course.unwrap() - course).abs() < 1e-9,
            "{:?}",
            moved.course
        );
    }
}
