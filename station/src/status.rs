//! `agcvg-planner status`: an operator's view of a running fleet, read from zenoh alone. The
//! planner service answers the last state of every vehicle; liveliness tokens say which agents
//! are up; each vehicle's first segment gives the number of segments of its mission.

use agcvg_agent::get_all;
use agcvg_shared::keys::{self, check_id, BadId};
use agcvg_shared::{fixed, Segment, VehicleKind, VehicleState};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;
use zenoh::Session;

/// One vehicle of the fleet as last reported.
#[derive(Clone, Debug, Serialize)]
pub struct VehicleRow {
    /// Vehicle id.
    pub vehicle: String,
    /// Whether its agent's liveliness token is up.
    pub alive: bool,
    /// Its mission.
    pub mission: String,
    /// UAV or UGV, when its segments are known.
    pub kind: Option<VehicleKind>,
    /// Segments completed.
    pub completed: u32,
    /// Segments in its mission, when known.
    pub total: Option<u32>,
    /// Mode (docked, cover, hover, drive, ...).
    pub mode: String,
    /// What it is doing: executing, at rendezvous k, done.
    pub phase: String,
    /// UAV battery left, s (None for a UGV).
    pub battery: Option<f64>,
    /// Mission time of the report, s.
    pub t: f64,
    /// Position, map frame, m.
    pub x: f64,
    /// Position, map frame, m.
    pub y: f64,
    /// Delay against the plan, s.
    pub delay: f64,
}

/// The fleet as read from zenoh.
#[derive(Clone, Debug, Serialize)]
pub struct FleetStatus {
    /// Fleet id.
    pub fleet: String,
    /// Whether the planner service's token is up.
    pub planner_alive: bool,
    /// Every vehicle with a stored state or a liveliness token.
    pub vehicles: Vec<VehicleRow>,
    /// Samples that did not decode (dropped).
    pub malformed: usize,
}

/// Why the status could not be read.
#[derive(Debug, thiserror::Error)]
pub enum StatusError {
    /// The fleet id is not a key chunk.
    #[error(transparent)]
    BadId(#[from] BadId),
    /// zenoh refused a query.
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn z<E: std::fmt::Display>(e: E) -> StatusError {
    StatusError::Zenoh(e.to_string())
}

/// Reads the fleet's state once.
pub async fn fleet_status(
    session: &Session,
    fleet: &str,
    timeout: Duration,
) -> Result<FleetStatus, StatusError> {
    check_id(fleet)?;
    let mut alive = BTreeSet::new();
    let tokens = session
        .liveliness()
        .get(keys::alive_all(fleet))
        .timeout(timeout)
        .await
        .map_err(z)?;
    while let Ok(reply) = tokens.recv_async().await {
        if let Ok(s) = reply.result() {
            if let Some(id) = s.key_expr().as_str().rsplit('/').next() {
                alive.insert(id.to_string());
            }
        }
    }
    let got = get_all::<VehicleState>(session, &keys::states(fleet), None, timeout)
        .await
        .map_err(StatusError::Zenoh)?;
    for (key, e) in &got.malformed {
        tracing::warn!(key, error = %e, "malformed state dropped");
    }
    let malformed = got.malformed.len();
    let states: BTreeMap<String, VehicleState> = got
        .ok
        .into_iter()
        .map(|(_, st)| (st.vehicle.clone(), st))
        .collect();
    let mut rows = Vec::new();
    for (id, st) in &states {
        // The first segment carries the vehicle's kind and its number of segments.
        let key = keys::segment(fleet, &st.mission, id, 0);
        let seg: Option<Segment> = get_all::<Segment>(session, &key, None, timeout)
            .await
            .ok()
            .and_then(|r| r.ok.into_iter().last().map(|(_, s)| s));
        let kind = seg.as_ref().map(|s| s.kind);
        rows.push(VehicleRow {
            vehicle: id.clone(),
            alive: alive.contains(id),
            mission: st.mission.clone(),
            kind,
            completed: st.completed,
            total: seg.as_ref().map(|s| s.total),
            mode: st.mode.name().into(),
            phase: st.phase.to_string(),
            battery: (kind != Some(VehicleKind::Ugv)).then_some(st.battery),
            t: st.t,
            x: st.x,
            y: st.y,
            delay: st.delay,
        });
    }
    for id in &alive {
        if id != "planner" && !states.contains_key(id) {
            rows.push(VehicleRow {
                vehicle: id.clone(),
                alive: true,
                mission: String::new(),
                kind: None,
                completed: 0,
                total: None,
                mode: "-".into(),
                phase: "no state yet".into(),
                battery: None,
                t: 0.0,
                x: 0.0,
                y: 0.0,
                delay: 0.0,
            });
        }
    }
    Ok(FleetStatus {
        fleet: fleet.into(),
        planner_alive: alive.contains("planner"),
        vehicles: rows,
        malformed,
    })
}

/// The status as a table.
pub fn format_status(s: &FleetStatus) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "fleet {}: planner service {}, {} vehicles",
        s.fleet,
        if s.planner_alive { "up" } else { "NOT SEEN" },
        s.vehicles.len()
    );
    let _ = writeln!(
        out,
        "{:<28} {:<5} {:<20} {:<8} {:<18} {:>10} {:>9} {:>10} {:>9} {:>19}",
        "vehicle",
        "agent",
        "mission",
        "mode",
        "phase",
        "battery s",
        "segments",
        "t s",
        "delay s",
        "position m"
    );
    for v in &s.vehicles {
        let _ = writeln!(
            out,
            "{:<28} {:<5} {:<20} {:<8} {:<18} {:>10} {:>9} {:>10} {:>9} {:>19}",
            v.vehicle,
            if v.alive { "up" } else { "DOWN" },
            v.mission,
            v.mode,
            v.phase,
            v.battery.map_or("-".into(), |b| fixed(b, 1)),
            match v.total {
                Some(t) => format!("{}/{}", v.completed, t),
                None => v.completed.to_string(),
            },
            fixed(v.t, 1),
            fixed(v.delay, 1),
            format!("({}, {})", fixed(v.x, 1), fixed(v.y, 1))
        );
    }
    if s.malformed > 0 {
        let _ = writeln!(out, "{} malformed state samples dropped", s.malformed);
    }
    out
}
