//! The execution record: what the vehicles report (their executed track points and the
//! rendezvous as they occurred) assembled per mission, and written as a plan file (DESIGN.md
//! section 7: the same validator checks an execution and a plan).

use agcvg_planner::{compute_metrics, World};
use agcvg_shared::{Phase, Plan, Rendezvous, TrackPoint, Vehicle, VehicleKind, VehicleState};
use std::collections::BTreeMap;
use std::path::Path;

/// One mission's execution as the vehicles report it.
pub struct Recorder {
    ids: Vec<(String, VehicleKind)>,
    tracks: BTreeMap<String, Vec<TrackPoint>>,
    rendezvous: BTreeMap<usize, Rendezvous>,
    done: BTreeMap<String, bool>,
}

impl Recorder {
    /// An empty record for the vehicles of `plan`.
    pub fn new(plan: &Plan) -> Self {
        Recorder {
            ids: plan
                .vehicles
                .iter()
                .map(|v| (v.id.clone(), v.kind))
                .collect(),
            tracks: BTreeMap::new(),
            rendezvous: BTreeMap::new(),
            done: BTreeMap::new(),
        }
    }

    /// Takes in one state: its executed points (a point repeating the last one replaces it),
    /// its rendezvous, and whether the vehicle is done.
    pub fn absorb(&mut self, st: &VehicleState) {
        let track = self.tracks.entry(st.vehicle.clone()).or_default();
        for p in &st.executed {
            match track.last_mut() {
                Some(l) if (l.t - p.t).abs() <= 1e-9 && l.pos().dist(p.pos()) <= 1e-9 => *l = *p,
                _ => track.push(*p),
            }
        }
        for r in &st.rendezvous {
            self.rendezvous.insert(r.index, *r);
        }
        if st.phase == Phase::Done {
            self.done.insert(st.vehicle.clone(), true);
        }
    }

    /// Whether every vehicle of the mission said it is done.
    pub fn complete(&self) -> bool {
        self.ids
            .iter()
            .all(|(id, _)| self.done.get(id).copied().unwrap_or(false))
    }

    /// The execution so far, as a plan file.
    pub fn execution(&self, world: &World, planned: &Plan) -> Plan {
        let tracks = self
            .ids
            .iter()
            .map(|(id, kind)| {
                (
                    id.clone(),
                    *kind,
                    self.tracks.get(id).cloned().unwrap_or_default(),
                )
            })
            .collect();
        execution_plan(
            world,
            planned,
            tracks,
            self.rendezvous.values().copied().collect(),
        )
    }
}

/// Writes an execution (pretty JSON, the plan file format).
pub fn write_record(path: &Path, exec: &Plan) -> std::io::Result<()> {
    let text = serde_json::to_string_pretty(exec).expect("plans serialise");
    std::fs::write(path, text)
}

/// An execution as a plan file: the tracks as flown, the rendezvous as they occurred, metrics
/// recomputed from the tracks; `method` is `executed`.
pub fn execution_plan(
    world: &World,
    planned: &Plan,
    tracks: Vec<(String, VehicleKind, Vec<TrackPoint>)>,
    rendezvous: Vec<Rendezvous>,
) -> Plan {
    let vehicles: Vec<Vehicle> = tracks
        .into_iter()
        .map(|(id, kind, track)| Vehicle { id, kind, track })
        .collect();
    let find = |k: VehicleKind| {
        vehicles
            .iter()
            .find(|v| v.kind == k)
            .map(|v| v.track.clone())
            .unwrap_or_default()
    };
    let (uav, ugv) = (find(VehicleKind::Uav), find(VehicleKind::Ugv));
    let metrics = compute_metrics(world, &uav, &ugv, rendezvous.len());
    Plan {
        format: planned.format.clone(),
        version: planned.version,
        scenario: planned.scenario.clone(),
        method: "executed".into(),
        params: planned.params.clone(),
        vehicles,
        rendezvous,
        metrics,
        georef: planned.georef.clone(),
    }
}
