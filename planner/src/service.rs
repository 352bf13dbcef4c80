//! The ground-station planner service (DESIGN.md section 7), behind the `service` feature: the
//! only part of this crate that knows zenoh. It stores the mission's segments and the plan under
//! their key expressions, publishes them, answers queries from its store (an embedded storage: a
//! late or restarted agent fetches its mission and its last progress), keeps the last state of
//! every vehicle, logs liveliness changes, and assembles the execution as it happened, written in
//! the plan file format when asked.

use crate::segments::{execution_plan, split};
use crate::world::World;
use agcvg_shared::keys::{self, check_id, BadId};
use agcvg_shared::{
    decode, encode, Message, Phase, Plan, Rendezvous, Segment, TrackPoint, VehicleKind,
    VehicleState,
};
use std::collections::BTreeMap;
use std::path::PathBuf;
use zenoh::key_expr::KeyExpr;
use zenoh::Session;

/// What the service serves.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// Fleet id.
    pub fleet: String,
    /// Mission id (the scenario's name by default).
    pub mission: String,
    /// Write the execution here (plan file format) when the mission completes.
    pub record: Option<PathBuf>,
    /// Return once the mission is complete.
    pub exit_when_done: bool,
}

/// Why the service stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// An id is not a key chunk.
    #[error(transparent)]
    BadId(#[from] BadId),
    /// zenoh refused an operation.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The record could not be written.
    #[error("{path}: cannot write the record: {source}")]
    Record {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

fn z<E: std::fmt::Display>(e: E) -> ServeError {
    ServeError::Zenoh(e.to_string())
}

/// The execution as the service saw it.
#[derive(Clone, Debug)]
pub struct ServeOutcome {
    /// The executed mission in the plan file format, once every vehicle reported done.
    pub execution: Option<Plan>,
}

/// A stored sample: payload and encoding.
type Stored = (Vec<u8>, String);

struct Recorder {
    ids: Vec<(String, VehicleKind)>,
    tracks: BTreeMap<String, Vec<TrackPoint>>,
    rendezvous: BTreeMap<usize, Rendezvous>,
    done: BTreeMap<String, bool>,
}

impl Recorder {
    fn absorb(&mut self, st: &VehicleState) {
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

    fn complete(&self) -> bool {
        self.ids
            .iter()
            .all(|(id, _)| self.done.get(id).copied().unwrap_or(false))
    }
}

/// Serves `plan` until the mission completes (with `exit_when_done`) or `shutdown` fires.
pub async fn serve(
    session: &Session,
    world: &World,
    plan: &Plan,
    cfg: ServeConfig,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<ServeOutcome, ServeError> {
    let fleet = check_id(&cfg.fleet)?.to_string();
    let mission = check_id(&cfg.mission)?.to_string();
    for v in &plan.vehicles {
        check_id(&v.id)?;
    }
    let mut store: BTreeMap<String, Stored> = BTreeMap::new();
    let segments: Vec<Segment> = split(plan, &mission);
    for s in &segments {
        store.insert(
            keys::segment(&fleet, &mission, &s.vehicle, s.seq),
            (encode(s), Segment::encoding()),
        );
    }
    let plan_json = serde_json::to_vec(plan).expect("plans serialise");
    store.insert(
        keys::plan(&fleet, &mission),
        (plan_json, "application/json".into()),
    );
    let mut states: BTreeMap<String, Stored> = BTreeMap::new();
    let mut rec = Recorder {
        ids: plan
            .vehicles
            .iter()
            .map(|v| (v.id.clone(), v.kind))
            .collect(),
        tracks: BTreeMap::new(),
        rendezvous: BTreeMap::new(),
        done: BTreeMap::new(),
    };

    let _token = session
        .liveliness()
        .declare_token(keys::alive(&fleet, "planner"))
        .await
        .map_err(z)?;
    let alive = session
        .liveliness()
        .declare_subscriber(keys::alive_all(&fleet))
        .await
        .map_err(z)?;
    let state_sub = session
        .declare_subscriber(keys::states(&fleet))
        .await
        .map_err(z)?;
    let mission_q = session
        .declare_queryable(keys::mission_all(&fleet, &mission))
        .await
        .map_err(z)?;
    let state_q = session
        .declare_queryable(keys::states(&fleet))
        .await
        .map_err(z)?;
    for (k, (bytes, enc)) in &store {
        session
            .put(k, bytes.clone())
            .encoding(enc.as_str())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .map_err(z)?;
    }
    tracing::info!(fleet = %fleet, mission = %mission, segments = segments.len(), "mission served");

    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            s = state_sub.recv_async() => {
                let Ok(s) = s else { break };
                let enc = s.encoding().to_string();
                let bytes = s.payload().to_bytes().into_owned();
                match decode::<VehicleState>(&enc, &bytes) {
                    Ok(st) if st.mission == mission => {
                        tracing::debug!(vehicle = %st.vehicle, completed = st.completed, phase = ?st.phase, t = st.t, "progress");
                        rec.absorb(&st);
                        states.insert(s.key_expr().to_string(), (bytes, enc));
                        if rec.complete() {
                            tracing::info!(mission = %mission, "mission complete");
                            let outcome = finish(world, plan, &rec, &cfg)?;
                            if cfg.exit_when_done {
                                return Ok(outcome);
                            }
                        }
                    }
                    Ok(st) => tracing::debug!(mission = %st.mission, "state of another mission ignored"),
                    Err(e) => tracing::warn!(key = %s.key_expr(), error = %e, "malformed state dropped"),
                }
            }
            q = mission_q.recv_async() => {
                let Ok(q) = q else { break };
                answer(&q, &store).await;
            }
            q = state_q.recv_async() => {
                let Ok(q) = q else { break };
                answer(&q, &states).await;
            }
            a = alive.recv_async() => {
                let Ok(a) = a else { break };
                tracing::info!(token = %a.key_expr(), kind = ?a.kind(), "liveliness");
            }
        }
    }
    Ok(ServeOutcome {
        execution: rec.complete().then(|| assemble(world, plan, &rec)),
    })
}

/// Replies with every stored sample whose key the query's key expression intersects.
async fn answer(q: &zenoh::query::Query, store: &BTreeMap<String, Stored>) {
    let asked = q.key_expr().clone();
    for (k, (bytes, enc)) in store {
        let Ok(key) = KeyExpr::try_from(k.as_str()) else {
            continue;
        };
        if asked.intersects(&key) {
            if let Err(e) = q.reply(key, bytes.clone()).encoding(enc.as_str()).await {
                tracing::warn!(error = %e, "reply failed");
            }
        }
    }
}

fn assemble(world: &World, plan: &Plan, rec: &Recorder) -> Plan {
    let tracks = rec
        .ids
        .iter()
        .map(|(id, kind)| {
            (
                id.clone(),
                *kind,
                rec.tracks.get(id).cloned().unwrap_or_default(),
            )
        })
        .collect();
    execution_plan(
        world,
        plan,
        tracks,
        rec.rendezvous.values().copied().collect(),
    )
}

fn finish(
    world: &World,
    plan: &Plan,
    rec: &Recorder,
    cfg: &ServeConfig,
) -> Result<ServeOutcome, ServeError> {
    let exec = assemble(world, plan, rec);
    if let Some(path) = &cfg.record {
        let text = serde_json::to_string_pretty(&exec).expect("plans serialise");
        std::fs::write(path, text).map_err(|source| ServeError::Record {
            path: path.clone(),
            source,
        })?;
        tracing::info!(path = %path.display(), makespan = exec.metrics.makespan, "execution recorded");
    }
    Ok(ServeOutcome {
        execution: Some(exec),
    })
}
