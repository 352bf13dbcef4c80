//! The ground-station planner service: routing only. It stores each mission's segments and plan
//! under their key expressions, publishes them, answers queries from its store (an embedded
//! storage: a late or restarted agent fetches its mission and its last progress), keeps the last
//! state of every vehicle, logs liveliness changes, and hands every state of a served mission to
//! its [`Recorder`], which assembles the execution (written in the plan file format when asked).

use crate::record::{write_record, Recorder, PARTIAL};
use agcvg_planner::{split, validate, ValidateOptions, World};
use agcvg_shared::keys::{self, check_id, BadId};
use agcvg_shared::{decode, encode, Message, Phase, Plan, Segment, VehicleState};
use std::collections::BTreeMap;
use std::path::PathBuf;
use zenoh::key_expr::KeyExpr;
use zenoh::Session;

/// Warnings about states dropped: at most one a second (the rest counted).
static DROPPED: agcvg_agent::Throttle = agcvg_agent::Throttle::new();

/// One mission the service serves.
#[derive(Clone, Debug)]
pub struct Mission {
    /// Mission id (one key chunk; the scenario's name by default).
    pub id: String,
    /// The world it was planned in (for the recorded execution's metrics).
    pub world: World,
    /// The plan served.
    pub plan: Plan,
    /// Write the execution here (plan file format) when the mission completes.
    pub record: Option<PathBuf>,
    /// The mission instance ([`agcvg_shared::Segment::epoch`]): when it was first planned,
    /// milliseconds since the Unix epoch ([`new_epoch`]).
    pub epoch: u64,
}

/// A new mission instance: the wall clock in milliseconds since the Unix epoch, which a later
/// planning of the same mission on this ground station exceeds.
pub fn new_epoch() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// How the service serves.
#[derive(Clone, Debug, Default)]
pub struct ServeConfig {
    /// Fleet id.
    pub fleet: String,
    /// Return once every mission is complete.
    pub exit_when_done: bool,
    /// Every decoded vehicle state of a served mission is also sent here (live progress).
    pub progress: Option<tokio::sync::mpsc::UnboundedSender<VehicleState>>,
    /// The web view's feed: every state and liveliness change is written to it (never waiting
    /// on a browser).
    pub feed: Option<std::sync::Arc<crate::web::Feed>>,
    /// The fleet's mission key: every segment served is signed with it (the signature is the
    /// sample's attachment; agents given the public key refuse anything else).
    pub signer: Option<std::sync::Arc<agcvg_agent::security::Signer>>,
    /// The durable store (`serve --state`): every state taken in is logged there, and a
    /// restarted service replays the log before it serves.
    pub durable: Option<std::sync::Arc<crate::durable::Durable>>,
}

/// Why the service stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// An id is not a key chunk.
    #[error(transparent)]
    BadId(#[from] BadId),
    /// Two missions of the fleet name the same vehicle, or the same mission twice.
    #[error("{0}")]
    Duplicate(String),
    /// zenoh refused an operation.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The durable store failed.
    #[error(transparent)]
    Durable(#[from] crate::durable::DurableError),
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

/// The executions as the service saw them.
#[derive(Clone, Debug, Default)]
pub struct ServeOutcome {
    /// Each completed mission's execution in the plan file format, by mission id.
    pub executions: BTreeMap<String, Plan>,
    /// What the validator found in each completed execution that fails it, by mission id.
    pub invalid: BTreeMap<String, Vec<String>>,
    /// The executions so far of the missions that had not completed when the service stopped
    /// (their `method` is [`PARTIAL`]), by mission id.
    pub partial: BTreeMap<String, Plan>,
}

impl ServeOutcome {
    /// The execution of the only (or first) mission, if it completed.
    pub fn execution(&self) -> Option<&Plan> {
        self.executions.values().next()
    }
}

/// A stored sample: payload and encoding.
type Stored = (Vec<u8>, String);

/// The service's state: what it serves and what it has heard.
struct Store<'m> {
    fleet: String,
    missions: &'m [Mission],
    /// Which mission each vehicle belongs to.
    owner: BTreeMap<String, usize>,
    /// Each vehicle's number of segments.
    totals: BTreeMap<String, u32>,
    /// Missions whose vehicles are all done, with the vehicles whose journals are still to be
    /// read before the mission is closed.
    closing: BTreeMap<usize, Vec<String>>,
    /// Replaying the durable store's log (nothing is logged again).
    replaying: bool,
    /// When the durable store was last synced to disk.
    synced: Option<std::time::Instant>,
    /// The durable store, if any.
    durable: Option<std::sync::Arc<crate::durable::Durable>>,
    /// The next log sequence number of each mission (durable store).
    logged: BTreeMap<usize, u64>,
    /// Segments and plans, by key.
    served: BTreeMap<String, Stored>,
    /// The signature of each served segment, by key (with a mission key).
    signatures: BTreeMap<String, Vec<u8>>,
    /// Each vehicle's last state, by key.
    states: BTreeMap<String, Stored>,
    /// The same as JSON, by its JSON key.
    json_states: BTreeMap<String, Stored>,
    recorders: Vec<Recorder>,
    outcome: ServeOutcome,
    /// Each mission's plan as served now (its last revision).
    current: Vec<Plan>,
    /// Each mission's revision (0 as first planned).
    revisions: Vec<u32>,
    /// Sorties the UAV's failsafe left, by mission and rendezvous, once asked to be planned.
    replanned: std::collections::BTreeSet<(usize, u32)>,
    /// Replans asked for by the states taken in, not yet started.
    pending_replans: Vec<Replan>,
    /// Missions whose record changed since the last checkpoint.
    dirty: std::collections::BTreeSet<usize>,
    /// What each vehicle may still send (`intake`: repeats free, a budget per mission).
    intake: crate::intake::Intake,
}

/// The rest of mission `m` to plan again: the UAV's failsafe left the sortie of rendezvous
/// `abandoned.index`.
#[derive(Clone, Debug)]
pub struct Replan {
    /// Mission index.
    pub m: usize,
    /// The revision it was left in.
    pub revision: u32,
    /// Where.
    pub abandoned: agcvg_planner::Abandoned,
}

impl<'m> Store<'m> {
    /// Checks the ids (unique vehicles across missions, unique missions) and stores every
    /// mission's segments and plan.
    fn new(
        fleet: &str,
        missions: &'m [Mission],
        signer: Option<&agcvg_agent::security::Signer>,
    ) -> Result<Self, ServeError> {
        let fleet = check_id(fleet)?.to_string();
        let mut owner: BTreeMap<String, usize> = BTreeMap::new();
        let mut served = BTreeMap::new();
        let mut signatures = BTreeMap::new();
        let mut totals = BTreeMap::new();
        let mut recorders = Vec::new();
        let mut intake = crate::intake::Intake::default();
        for (m, mission) in missions.iter().enumerate() {
            check_id(&mission.id)?;
            if missions[..m].iter().any(|o| o.id == mission.id) {
                return Err(ServeError::Duplicate(format!(
                    "mission `{}` is served twice",
                    mission.id
                )));
            }
            for v in &mission.plan.vehicles {
                check_id(&v.id)?;
                if let Some(o) = owner.insert(v.id.clone(), m) {
                    return Err(ServeError::Duplicate(format!(
                        "vehicle `{}` is in missions `{}` and `{}`: vehicle ids must be unique in a fleet",
                        v.id, missions[o].id, mission.id
                    )));
                }
            }
            let segments: Vec<Segment> = split(&mission.plan, &mission.id, mission.epoch);
            for s in &segments {
                *totals.entry(s.vehicle.clone()).or_insert(0) += 1;
                let key = keys::segment(&fleet, &mission.id, &s.vehicle, s.seq);
                let bytes = encode(s);
                if let Some(signer) = signer {
                    signatures.insert(key.clone(), signer.sign(&key, &bytes));
                }
                served.insert(key, (bytes, Segment::encoding()));
            }
            let plan_json = serde_json::to_vec(&mission.plan).expect("plans serialise");
            served.insert(
                keys::plan(&fleet, &mission.id),
                (plan_json, "application/json".into()),
            );
            let roster: Vec<&str> = mission
                .plan
                .vehicles
                .iter()
                .map(|v| v.id.as_str())
                .collect();
            served.insert(
                keys::roster(&fleet, &mission.id),
                (roster.join(",").into_bytes(), "text/plain".into()),
            );
            recorders.push(Recorder::new(&mission.plan));
            for v in &mission.plan.vehicles {
                intake.open(&v.id, v.track.len());
            }
            tracing::info!(fleet = %fleet, mission = %mission.id, segments = segments.len(), "mission stored");
        }
        Ok(Store {
            fleet,
            missions,
            owner,
            totals,
            closing: BTreeMap::new(),
            dirty: Default::default(),
            logged: BTreeMap::new(),
            replaying: false,
            synced: None,
            durable: None,
            served,
            signatures,
            states: BTreeMap::new(),
            json_states: BTreeMap::new(),
            recorders,
            outcome: ServeOutcome::default(),
            current: missions.iter().map(|m| m.plan.clone()).collect(),
            revisions: vec![0; missions.len()],
            replanned: std::collections::BTreeSet::new(),
            pending_replans: Vec::new(),
            intake,
        })
    }

    /// Takes in one state sample: stored as the vehicle's last state (and as JSON, returned
    /// with its key for republishing), recorded, sent to the progress channel. Returns the
    /// mission whose vehicles are now all done (to be closed once their journals are read).
    fn on_state(
        &mut self,
        key: &str,
        enc: &str,
        bytes: Vec<u8>,
        cfg: &ServeConfig,
    ) -> Result<(Option<usize>, Option<(String, Vec<u8>)>), ServeError> {
        let st = match decode::<VehicleState>(enc, &bytes) {
            Ok(st) => st,
            Err(e) => {
                if let Some(held) = DROPPED.allow() {
                    tracing::warn!(key, error = %e, held_back = held, "malformed state dropped");
                }
                return Ok((None, None));
            }
        };
        let Some(m) = self.missions.iter().position(|m| m.id == st.mission) else {
            tracing::debug!(mission = %st.mission, "state of another mission ignored");
            return Ok((None, None));
        };
        if self.owner.get(&st.vehicle) != Some(&m) {
            if let Some(held) = DROPPED.allow() {
                tracing::warn!(vehicle = %st.vehicle, mission = %st.mission, held_back = held, "state of a vehicle not in its mission dropped");
            }
            return Ok((None, None));
        }
        // Stored once per vehicle, under its own key: states on made-up keys (a flood of them)
        // neither grow the store nor speak for a vehicle.
        if keys::vehicle_of(key) != Some(st.vehicle.as_str()) {
            if let Some(held) = DROPPED.allow() {
                tracing::warn!(key, vehicle = %st.vehicle, held_back = held, "state on another vehicle's key dropped");
            }
            return Ok((None, None));
        }
        let total = self.totals.get(&st.vehicle).copied().unwrap_or(0);
        if let Err(why) = within_mission(&st, &self.missions[m], total) {
            if let Some(held) = DROPPED.allow() {
                tracing::warn!(key, vehicle = %st.vehicle, why, held_back = held, "state outside its mission dropped");
            }
            return Ok((None, None));
        }
        // Bounded: a repeat of the last state is dropped, and so is everything past the
        // vehicle's budget (a flood grows neither the store nor the record).
        if self.intake.offer(&st.vehicle, &bytes) != crate::intake::Verdict::Take {
            return Ok((None, None));
        }
        tracing::debug!(vehicle = %st.vehicle, completed = st.completed, phase = ?st.phase, t = st.t, "progress");
        if let Some(d) = cfg.durable.as_ref().filter(|_| !self.replaying) {
            // On disk at every rendezvous and at least once a second (a crash loses at most
            // the last second, which the agents' journals hold).
            let sync = st.phase != Phase::Executing
                || self
                    .synced
                    .is_none_or(|t| t.elapsed() >= std::time::Duration::from_secs(1));
            if sync {
                self.synced = Some(std::time::Instant::now());
            }
            let seq = self.logged.entry(m).or_insert(0);
            d.log(&self.missions[m].id, *seq, &bytes, sync)
                .map_err(ServeError::Durable)?;
            *seq += 1;
        }
        self.recorders[m].absorb(&st);
        self.dirty.insert(m);
        if let Phase::Failsafe { index, point } = st.phase {
            self.ask_replan(m, &st, index, point);
        }
        let json = self.keep_last(&st, bytes, enc.to_string());
        if let Some(feed) = &cfg.feed {
            feed.state(&st);
        }
        if let Some(tx) = &cfg.progress {
            let _ = tx.send(st);
        }
        Ok((self.begin_close(m), Some(json)))
    }

    /// The UAV of mission `m` says its failsafe left the sortie of rendezvous `index` at point
    /// `point` of its segment: the rest is to be planned again (once per sortie; not while
    /// replaying the durable store, whose missions' vehicles have gone on since).
    fn ask_replan(&mut self, m: usize, st: &VehicleState, index: u32, point: u32) {
        if self.replaying || !self.replanned.insert((m, index)) {
            return;
        }
        let segments = split(
            &self.current[m],
            &self.missions[m].id,
            self.missions[m].epoch,
        );
        let Some(seg) = segments
            .iter()
            .find(|s| s.vehicle == st.vehicle && s.seq == index)
        else {
            tracing::warn!(mission = %self.missions[m].id, index, "failsafe at a rendezvous the plan has not: nothing to replan");
            return;
        };
        let Some(p) = seg.track.get(point as usize) else {
            return;
        };
        tracing::warn!(mission = %self.missions[m].id, vehicle = %st.vehicle, index, point, battery = st.battery, "the UAV's failsafe left its sortie: planning the rest of the mission again");
        self.pending_replans.push(Replan {
            m,
            revision: self.revisions[m],
            abandoned: agcvg_planner::Abandoned {
                index: index as usize,
                left_at: p.t,
            },
        });
    }

    /// The rest of mission `r.m` planned again (`plan`): served as the next revision, unless
    /// the mission moved on meanwhile (another revision, or a vehicle already under way after
    /// the rendezvous: then the old plan goes on). Returns the keys to publish.
    fn revise(
        &mut self,
        r: &Replan,
        plan: Result<Plan, String>,
        signer: Option<&agcvg_agent::security::Signer>,
    ) -> Vec<String> {
        let id = self.missions[r.m].id.clone();
        let plan = match plan {
            Ok(p) => p,
            Err(e) => {
                tracing::error!(mission = %id, error = %e, "the rest of the mission could not be planned: the vehicles go on with the old plan");
                return Vec::new();
            }
        };
        let next = r.abandoned.index as u32 + 1;
        let moved_on = self.missions[r.m].plan.vehicles.iter().any(|v| {
            self.states
                .get(&keys::state(&self.fleet, &v.id))
                .and_then(|(b, e)| decode::<VehicleState>(e, b).ok())
                .is_some_and(|st| {
                    st.completed > next || (st.completed == next && st.point.is_some())
                })
        });
        if self.revisions[r.m] != r.revision || moved_on {
            tracing::warn!(mission = %id, "the rest was planned too late (the vehicles went on with the old plan): not served");
            return Vec::new();
        }
        let revision = r.revision + 1;
        if let Some(d) = &self.durable {
            // On disk before anyone is told: a restarted service serves this revision too.
            if let Err(e) = d.put_revision(&id, revision, next - 1, &plan) {
                tracing::error!(mission = %id, revision, error = %e, "the revision is served but not stored: a restarted service would not know it");
            }
        }
        tracing::info!(mission = %id, revision, rendezvous = plan.rendezvous.len(), makespan = plan.metrics.makespan, "the rest of the mission planned again and served");
        self.apply_revision(r.m, plan, revision, next, signer)
    }

    /// Serves `plan` as revision `revision` of mission `m`, planned again after rendezvous
    /// `next - 1`: its segments replace the old ones (those before `next` keep their old
    /// revision: they are the same as before). Returns the keys that changed (to publish).
    fn apply_revision(
        &mut self,
        m: usize,
        plan: Plan,
        revision: u32,
        next: u32,
        signer: Option<&agcvg_agent::security::Signer>,
    ) -> Vec<String> {
        let id = self.missions[m].id.clone();
        let mut kept = BTreeMap::new();
        for v in &plan.vehicles {
            let old = self.totals.insert(v.id.clone(), 0).unwrap_or(0);
            for seq in 0..old {
                let key = keys::segment(&self.fleet, &id, &v.id, seq);
                if let Some((b, e)) = self.served.remove(&key) {
                    if let Ok(s) = decode::<Segment>(&e, &b) {
                        kept.insert(key.clone(), s.revision);
                    }
                }
                self.signatures.remove(&key);
            }
        }
        let mut keys_out = Vec::new();
        for mut s in split(&plan, &id, self.missions[m].epoch) {
            let key = keys::segment(&self.fleet, &id, &s.vehicle, s.seq);
            s.revision = match kept.get(&key) {
                Some(&old) if s.seq < next => old,
                _ => revision,
            };
            *self.totals.entry(s.vehicle.clone()).or_insert(0) += 1;
            let bytes = encode(&s);
            if let Some(signer) = signer {
                self.signatures
                    .insert(key.clone(), signer.sign(&key, &bytes));
            }
            self.served
                .insert(key.clone(), (bytes, Segment::encoding()));
            if s.seq >= next {
                keys_out.push(key);
            }
        }
        let plan_key = keys::plan(&self.fleet, &id);
        let plan_json = serde_json::to_vec(&plan).expect("plans serialise");
        self.served
            .insert(plan_key.clone(), (plan_json, "application/json".into()));
        keys_out.push(plan_key);
        self.current[m] = plan;
        self.revisions[m] = revision;
        self.replanned.insert((m, next - 1));
        keys_out
    }

    /// A restarted service: every mission's revisions stored in the durable store served
    /// again, in order, as they were (before the log is replayed: a revision changes how many
    /// segments a vehicle has).
    fn restore_revisions(
        &mut self,
        signer: Option<&agcvg_agent::security::Signer>,
    ) -> Result<(), ServeError> {
        let Some(d) = self.durable.clone() else {
            return Ok(());
        };
        for m in 0..self.missions.len() {
            for (revision, index, plan) in d
                .revisions(&self.missions[m].id)
                .map_err(ServeError::Durable)?
            {
                tracing::info!(mission = %self.missions[m].id, revision, rendezvous = index, "revision restored from the durable store");
                self.apply_revision(m, plan, revision, index + 1, signer);
            }
        }
        Ok(())
    }

    /// Keeps `st` (its wire `bytes` in encoding `enc`) as its vehicle's last state, and the
    /// same as JSON; returns the JSON key and bytes (for republishing).
    fn keep_last(&mut self, st: &VehicleState, bytes: Vec<u8>, enc: String) -> (String, Vec<u8>) {
        self.states
            .insert(keys::state(&self.fleet, &st.vehicle), (bytes, enc));
        let json_key = keys::json_state(&self.fleet, &st.vehicle);
        let json = serde_json::to_vec(st).expect("states serialise");
        self.json_states
            .insert(json_key.clone(), (json.clone(), "application/json".into()));
        (json_key, json)
    }

    /// Mission `m`, when its vehicles are all done and it is neither closed nor closing yet:
    /// marked closing (its vehicles' journals to be read before it is closed) and returned.
    fn begin_close(&mut self, m: usize) -> Option<usize> {
        let ready = self.recorders[m].complete()
            && !self.outcome.executions.contains_key(&self.missions[m].id)
            && !self.closing.contains_key(&m);
        if ready {
            let vehicles = self.missions[m]
                .plan
                .vehicles
                .iter()
                .map(|v| v.id.clone())
                .collect();
            self.closing.insert(m, vehicles);
        }
        ready.then_some(m)
    }

    /// A vehicle's journal, read: its record is rebuilt from it (what the service missed on
    /// the link or while it was down is filled in; what came in live since the read began
    /// stays after it). With `last`, the read the mission's
    /// close waits for. Returns whether every mission is now complete, and the mission whose
    /// vehicles are now all done, to close (as [`Store::on_state`]).
    fn journal_in(&mut self, read: JournalRead) -> Result<(bool, Option<usize>), ServeError> {
        let Some(&m) = self.owner.get(&read.vehicle) else {
            return Ok((false, None));
        };
        let mission = &self.missions[m];
        let mut ready = None;
        if !self.outcome.executions.contains_key(&mission.id) {
            let total = self.totals.get(&read.vehicle).copied().unwrap_or(0);
            let states: Vec<VehicleState> = read
                .states
                .into_iter()
                .filter(|st| {
                    st.mission == mission.id
                        && st.vehicle == read.vehicle
                        && within_mission(st, mission, total).is_ok()
                })
                .collect();
            let journal_end = states
                .iter()
                .flat_map(|s| s.executed.iter().map(|p| p.t))
                .fold(f64::NEG_INFINITY, f64::max);
            let recorded_end = self.recorders[m].last_t(&read.vehicle);
            let contradicts = self.recorders[m].contradiction(&read.vehicle, &states);
            if let Some(p) = contradicts {
                // Damaged (cut short, junk in it) or not the vehicle's: what came in live
                // stands, and the journal is not merged over it.
                tracing::warn!(vehicle = %read.vehicle, t = p.t, x = p.x, y = p.y, states = states.len(), "the journal lacks a point the vehicle reported live: not merged (a damaged journal, or not this vehicle's)");
            } else if !states.is_empty() {
                tracing::info!(vehicle = %read.vehicle, states = states.len(), "record rebuilt from the vehicle's journal");
                self.recorders[m].rebuild(&read.vehicle, &states);
                self.dirty.insert(m);
                // The journal's last state is the vehicle's newest unless live states came in
                // since the read began: a restarted agent (or its peer) asking the service
                // gets the newest, not an older one from before a gap.
                if recorded_end.is_none_or(|t| journal_end >= t - 1e-9) {
                    let newest = states.last().expect("not empty");
                    self.keep_last(newest, encode(newest), VehicleState::encoding());
                }
                ready = self.begin_close(m);
            }
        }
        if read.last {
            if let Some(pending) = self.closing.get_mut(&m) {
                pending.retain(|v| v != &read.vehicle);
                if pending.is_empty() {
                    self.closing.remove(&m);
                    self.close(m)?;
                }
            }
        }
        Ok((self.outcome.executions.len() == self.missions.len(), ready))
    }

    /// Replays the durable store's log of every mission (a restarted service): the record
    /// and each vehicle's last state as they were. Returns the missions whose vehicles were
    /// all done.
    fn replay(&mut self, cfg: &ServeConfig) -> Result<Vec<usize>, ServeError> {
        let Some(d) = cfg.durable.clone() else {
            return Ok(Vec::new());
        };
        let mut closing = Vec::new();
        self.replaying = true;
        for m in 0..self.missions.len() {
            let log = d
                .replay(&self.missions[m].id)
                .map_err(ServeError::Durable)?;
            let n = log.len() as u64;
            for bytes in log {
                let Ok(st) = decode::<VehicleState>(&VehicleState::encoding(), &bytes) else {
                    continue;
                };
                let key = keys::state(&self.fleet, &st.vehicle);
                if let (Some(c), _) = self.on_state(&key, &VehicleState::encoding(), bytes, cfg)? {
                    closing.push(c);
                }
            }
            self.logged.insert(m, n);
            if n > 0 {
                tracing::info!(mission = %self.missions[m].id, states = n, "record and last states restored from the durable store");
            }
        }
        self.replaying = false;
        Ok(closing)
    }

    /// Mission `m` is done: its execution validated, recorded and kept.
    fn close(&mut self, m: usize) -> Result<(), ServeError> {
        let mission = &self.missions[m];
        if self.outcome.executions.contains_key(&mission.id) {
            return Ok(());
        }
        let exec = self.recorders[m].execution(&mission.world, &mission.plan);
        let report = validate(&exec, &mission.world, ValidateOptions::default());
        if report.is_valid() {
            tracing::info!(mission = %mission.id, "mission complete; the execution validates");
        } else {
            tracing::error!(
                mission = %mission.id,
                violations = report.violations.len(),
                first = %report.violations.iter().take(3).cloned().collect::<Vec<_>>().join("; "),
                "mission ended, but its execution fails validation"
            );
            self.outcome
                .invalid
                .insert(mission.id.clone(), report.violations);
        }
        record(mission, &exec)?;
        if let Some(d) = &self.durable {
            // Done: a later `serve` of the same scenario is a new mission.
            d.forget(&mission.id).map_err(ServeError::Durable)?;
        }
        self.outcome.executions.insert(mission.id.clone(), exec);
        Ok(())
    }

    /// Stopped early: the missions not complete get their execution so far, marked partial
    /// (and recorded, where asked).
    /// Writes the record of every mission under way whose execution changed since the last
    /// checkpoint, marked partial (as a stopped service does): a service killed with SIGKILL,
    /// which cannot write anything, leaves the record as it stood at most
    /// [`CHECKPOINT`] before. The mission's end replaces it with the whole record.
    fn checkpoint(&mut self) {
        for m in std::mem::take(&mut self.dirty) {
            let mission = &self.missions[m];
            if mission.record.is_none() || self.outcome.executions.contains_key(&mission.id) {
                continue;
            }
            let mut exec = self.recorders[m].execution(&mission.world, &mission.plan);
            exec.method = PARTIAL.into();
            let path = mission.record.as_ref().expect("checked");
            match write_record(path, &exec) {
                Ok(()) => {
                    tracing::debug!(mission = %mission.id, path = %path.display(), "partial record checkpointed")
                }
                Err(e) => {
                    tracing::warn!(mission = %mission.id, path = %path.display(), error = %e, "partial record not checkpointed")
                }
            }
        }
    }

    fn stop(mut self) -> Result<ServeOutcome, ServeError> {
        for (m, mission) in self.missions.iter().enumerate() {
            if self.outcome.executions.contains_key(&mission.id) {
                continue;
            }
            let mut exec = self.recorders[m].execution(&mission.world, &mission.plan);
            exec.method = PARTIAL.into();
            tracing::warn!(mission = %mission.id, "stopped before the mission ended: recording what was executed so far, marked partial");
            record(mission, &exec)?;
            self.outcome.partial.insert(mission.id.clone(), exec);
        }
        Ok(self.outcome)
    }
}

/// How often a mission's partial record is written while it runs (when it changed).
const CHECKPOINT: std::time::Duration = std::time::Duration::from_secs(3);

/// A vehicle's journal as read from its agent.
struct JournalRead {
    vehicle: String,
    states: Vec<VehicleState>,
    /// The read a finished mission waits for.
    last: bool,
}

/// How long a journal read waits for the agent's answer: below the agent's linger (10 s), above
/// what a router with hundreds of clients on two cores takes to pass a query on.
const JOURNAL_READ: std::time::Duration = std::time::Duration::from_secs(8);

/// Every state a vehicle's journal queryable returns (none when no agent answers), at most
/// `limit` (the vehicle's state budget: a journal longer than what the vehicle may send is cut
/// there, said once).
async fn read_journal(session: &Session, key: &str, limit: usize) -> Vec<VehicleState> {
    let replies = match session
        .get(key)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(JOURNAL_READ)
        .await
    {
        Ok(r) => r,
        Err(e) => {
            tracing::warn!(key, error = %e, "journal not read");
            return Vec::new();
        }
    };
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        let Ok(s) = reply.result() else { continue };
        if out.len() >= limit {
            tracing::warn!(
                key,
                limit,
                "the journal is longer than the vehicle's state budget: the rest is not read"
            );
            break;
        }
        match decode::<VehicleState>(&s.encoding().to_string(), &s.payload().to_bytes()) {
            Ok(st) => out.push(st),
            Err(e) => {
                if let Some(held) = DROPPED.allow() {
                    tracing::warn!(key, error = %e, held_back = held, "malformed journal entry dropped");
                }
            }
        }
    }
    out
}

/// Mission time past the planned makespan that a state may still report: a day.
const HORIZON: f64 = 86_400.0;

/// Whether a state fits its mission: segments completed at most the vehicle's number, its
/// position and executed points within the map (with a margin of a tenth of its diagonal, at
/// least 100 m), its times not negative and within the planned makespan plus a day.
fn within_mission(st: &VehicleState, mission: &Mission, total: u32) -> Result<(), String> {
    let g = &mission.world.grid;
    let (w, h) = (
        g.width as f64 * g.resolution,
        g.height as f64 * g.resolution,
    );
    let margin = (0.1 * w.hypot(h)).max(100.0);
    let horizon = mission.plan.metrics.makespan + HORIZON;
    if st.completed > total {
        return Err(format!(
            "`completed` = {} of {total} segments",
            st.completed
        ));
    }
    let inside =
        |x: f64, y: f64| (-margin..=w + margin).contains(&x) && (-margin..=h + margin).contains(&y);
    let points =
        std::iter::once((st.t, st.x, st.y)).chain(st.executed.iter().map(|p| (p.t, p.x, p.y)));
    for (t, x, y) in points {
        if !inside(x, y) {
            return Err(format!(
                "({x:.1}, {y:.1}) is outside the map ({w:.0} x {h:.0} m, {margin:.0} m margin)"
            ));
        }
        if !(0.0..=horizon).contains(&t) {
            return Err(format!(
                "mission time {t:.3} is outside 0 to {horizon:.0} s (the planned makespan plus a day)"
            ));
        }
    }
    Ok(())
}

/// Writes `exec` as `mission`'s record, if it has one.
fn record(mission: &Mission, exec: &Plan) -> Result<(), ServeError> {
    if let Some(path) = &mission.record {
        write_record(path, exec).map_err(|source| ServeError::Record {
            path: path.clone(),
            source,
        })?;
        tracing::info!(path = %path.display(), method = %exec.method, makespan = exec.metrics.makespan, "execution recorded");
    }
    Ok(())
}

/// Serves `missions` to one fleet until every mission completes (with `exit_when_done`) or
/// `shutdown` fires. Vehicle ids must be unique across the missions: a vehicle's state key has
/// no mission in it.
pub async fn serve(
    session: &Session,
    missions: &[Mission],
    cfg: ServeConfig,
    mut shutdown: tokio::sync::watch::Receiver<bool>,
) -> Result<ServeOutcome, ServeError> {
    let mut store = Store::new(&cfg.fleet, missions, cfg.signer.as_deref())?;
    store.durable = cfg.durable.clone();
    store.restore_revisions(cfg.signer.as_deref())?;
    let replayed = store.replay(&cfg)?;
    let fleet = store.fleet.clone();
    let _token = session
        .liveliness()
        .declare_token(keys::alive(&fleet, "planner"))
        .await
        .map_err(z)?;
    let alive = session
        .liveliness()
        .declare_subscriber(keys::alive_all(&fleet))
        .history(true)
        .await
        .map_err(z)?;
    // The `seen/<vehicle>` tokens this service holds, one per vehicle whose agent it sees up.
    let mut seen: BTreeMap<String, zenoh::liveliness::LivelinessToken> = BTreeMap::new();
    let state_sub = session
        .declare_subscriber(keys::states(&fleet))
        .await
        .map_err(z)?;
    let mission_q = session
        .declare_queryable(keys::missions_all(&fleet))
        .await
        .map_err(z)?;
    let state_q = session
        .declare_queryable(keys::states(&fleet))
        .await
        .map_err(z)?;
    let json_q = session
        .declare_queryable(keys::json_all(&fleet))
        .await
        .map_err(z)?;
    for (k, (bytes, enc)) in &store.served {
        session
            .put(k, bytes.clone())
            .encoding(enc.as_str())
            .attachment(store.signatures.get(k).cloned())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .map_err(z)?;
    }
    tracing::info!(fleet = %fleet, missions = missions.len(), "missions served");
    let (journal_tx, mut journal_rx) = tokio::sync::mpsc::unbounded_channel::<JournalRead>();
    let (replan_tx, mut replan_rx) =
        tokio::sync::mpsc::unbounded_channel::<(Replan, Result<Plan, String>)>();
    // Plans the rest of a mission off the async runtime (planning is synchronous).
    let start_replans = |store: &mut Store| {
        for r in std::mem::take(&mut store.pending_replans) {
            let mission = &missions[r.m];
            let (world, plan, tx) = (
                mission.world.clone(),
                store.current[r.m].clone(),
                replan_tx.clone(),
            );
            tokio::task::spawn_blocking(move || {
                // The rest with agcvg+ whatever the mission was planned with: it tries AG-Cvg
                // and greedy among its constructions and is never worse than either. On a rest
                // whose UGV has little left to drive, AG-Cvg's one bottleneck t_max for every
                // sortie leaves each a fraction of a second (field-trial-small, failsafe at
                // rendezvous 12 of 18: AG-Cvg 126 to 176 more rendezvous and 3000 to 4000 s;
                // agcvg+ 19 to 20 and 650 to 670 s against the plan's 617 s).
                let method = agcvg_planner::Method::AgcvgPlus;
                let options = agcvg_planner::PlanOptions::default();
                let out = agcvg_planner::replan_rest(&world, &plan, method, r.abandoned, &options)
                    .map_err(|e| e.to_string());
                let _ = tx.send((r, out));
            });
        }
    };
    // A journal is read up to what its vehicle may send.
    let limits: BTreeMap<String, usize> = missions
        .iter()
        .flat_map(|m| m.plan.vehicles.iter())
        .map(|v| (v.id.clone(), store.intake.max_states(&v.id)))
        .collect();
    let read = |vehicle: &str, last: bool| {
        let (session, tx, vehicle) = (session.clone(), journal_tx.clone(), vehicle.to_string());
        let key = keys::journal(&fleet, &vehicle);
        let limit = limits.get(&vehicle).copied().unwrap_or(usize::MAX);
        tokio::spawn(async move {
            let states = read_journal(&session, &key, limit).await;
            let _ = tx.send(JournalRead {
                vehicle,
                states,
                last,
            });
        });
    };
    // A mission whose vehicles are all done is closed once their journals are read.
    let read_to_close = |m: usize| {
        for v in &missions[m].plan.vehicles {
            read(&v.id, true);
        }
    };
    for m in replayed {
        read_to_close(m);
    }
    if missions.is_empty() && cfg.exit_when_done {
        return Ok(store.outcome);
    }
    let mut checkpoints = tokio::time::interval(CHECKPOINT);
    checkpoints.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = shutdown.changed() => return store.stop(),
            _ = checkpoints.tick() => store.checkpoint(),
            s = state_sub.recv_async() => {
                let Ok(s) = s else { break };
                let bytes = s.payload().to_bytes().into_owned();
                let (closing, json) =
                    store.on_state(s.key_expr().as_str(), &s.encoding().to_string(), bytes, &cfg)?;
                start_replans(&mut store);
                if let Some((key, bytes)) = json {
                    if let Err(e) = session.put(&key, bytes).encoding("application/json").await {
                        tracing::warn!(key = %key, error = %e, "JSON state not republished");
                    }
                }
                if let Some(m) = closing {
                    read_to_close(m);
                }
            }
            r = replan_rx.recv() => {
                let Some((r, plan)) = r else { break };
                for k in store.revise(&r, plan, cfg.signer.as_deref()) {
                    let (bytes, enc) = store.served[&k].clone();
                    let put = session
                        .put(&k, bytes)
                        .encoding(enc.as_str())
                        .attachment(store.signatures.get(&k).cloned())
                        .congestion_control(zenoh::qos::CongestionControl::Block)
                        .await;
                    if let Err(e) = put {
                        tracing::warn!(key = %k, error = %e, "revised segment not published (agents fetch it from the store)");
                    }
                }
            }
            j = journal_rx.recv() => {
                let Some(j) = j else { break };
                let (all, closing) = store.journal_in(j)?;
                if let Some(m) = closing {
                    read_to_close(m);
                }
                if all && cfg.exit_when_done {
                    break;
                }
            }
            q = mission_q.recv_async() => {
                let Ok(q) = q else { break };
                answer(&q, &store.served, &store.signatures).await;
            }
            q = state_q.recv_async() => {
                let Ok(q) = q else { break };
                answer(&q, &store.states, &BTreeMap::new()).await;
            }
            q = json_q.recv_async() => {
                let Ok(q) = q else { break };
                answer(&q, &store.json_states, &BTreeMap::new()).await;
            }
            a = alive.recv_async() => {
                let Ok(a) = a else { break };
                tracing::info!(token = %a.key_expr(), kind = ?a.kind(), "liveliness");
                if let Some(id) = a.key_expr().as_str().rsplit('/').next() {
                    if store.owner.contains_key(id) {
                        let up = a.kind() == zenoh::sample::SampleKind::Put;
                        // Said on: an agent cut from its peer's direct link still learns here
                        // that the peer is up (the router does not pass one peer's token on
                        // to another it knows connected directly).
                        if up && !seen.contains_key(id) {
                            match session.liveliness().declare_token(keys::seen(&fleet, id)).await {
                                Ok(t) => {
                                    seen.insert(id.to_string(), t);
                                }
                                Err(e) => tracing::warn!(vehicle = id, error = %e, "cannot say the vehicle is seen"),
                            }
                        } else if !up {
                            seen.remove(id);
                        }
                        // An agent (re)appeared (or this service restarted): what it did while
                        // the service did not hear it is in its journal.
                        if up {
                            read(id, false);
                        }
                    }
                }
                if let (Some(feed), Some(id)) = (&cfg.feed, a.key_expr().as_str().rsplit('/').next()) {
                    feed.alive(id, a.kind() == zenoh::sample::SampleKind::Put);
                }
            }
        }
    }
    Ok(store.outcome)
}

/// Replies with every stored sample whose key the query's key expression intersects. A query
/// the store cannot answer gets an error reply that says why: one with a payload or selector
/// parameters (the store takes none), or one that matches nothing stored (yet).
async fn answer(
    q: &zenoh::query::Query,
    store: &BTreeMap<String, Stored>,
    signatures: &BTreeMap<String, Vec<u8>>,
) {
    let payload = q.payload().map(|p| p.to_bytes().into_owned());
    let answers = match answers(
        q.key_expr(),
        payload.as_deref(),
        q.parameters().as_str(),
        store,
    ) {
        Ok(a) => a,
        Err(why) => {
            if let Err(e) = q.reply_err(why).await {
                tracing::warn!(error = %e, "error reply failed");
            }
            return;
        }
    };
    for (key, (bytes, enc)) in answers {
        let signature = signatures.get(key.as_str()).cloned();
        if let Err(e) = q
            .reply(key, bytes.clone())
            .encoding(enc.as_str())
            .attachment(signature)
            .await
        {
            tracing::warn!(error = %e, "reply failed");
        }
    }
}

/// What the store answers to a query on `asked` with `payload` and selector `parameters`:
/// every stored sample whose key intersects it, or why it answers nothing (a payload or
/// parameters given, nothing stored there).
fn answers<'s>(
    asked: &KeyExpr<'_>,
    payload: Option<&[u8]>,
    parameters: &str,
    store: &'s BTreeMap<String, Stored>,
) -> Result<Vec<(KeyExpr<'static>, &'s Stored)>, String> {
    if payload.is_some_and(|p| !p.is_empty()) {
        return Err(format!(
            "`{asked}`: the planner service's store takes no payload (a plain get)"
        ));
    }
    if !parameters.is_empty() {
        return Err(format!(
            "`{asked}`: the planner service's store takes no selector parameters, got `{parameters}`"
        ));
    }
    let out: Vec<_> = store
        .iter()
        .filter_map(|(k, v)| {
            let key = KeyExpr::try_from(k.clone()).ok()?;
            asked.intersects(&key).then_some((key, v))
        })
        .collect();
    if out.is_empty() {
        return Err(format!("`{asked}`: nothing stored there (yet)"));
    }
    Ok(out)
}

#[cfg(test)]
mod fuzz {
    //! The service's state handler under at least 100,000 random and mutated state samples on
    //! random keys: no panic, never more than one stored state per vehicle of its missions,
    //! and a state is stored only under its own vehicle's key.

    use super::*;
    use agcvg_planner::{Method, PlanOptions};
    use agcvg_shared::{Mode, Phase, TrackPoint};
    use proptest::prelude::*;

    fn mission() -> Mission {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let (world, plan) =
            crate::plan_mission(&path, None, Method::Agcvg, &PlanOptions::default()).unwrap();
        Mission {
            id: "field-trial-small".into(),
            world,
            plan,
            record: None,
            epoch: 1,
        }
    }

    fn f() -> impl Strategy<Value = f64> {
        prop_oneof![
            0.0..400.0f64,
            Just(f64::NAN),
            Just(1e300),
            Just(-1.0),
            any::<f64>()
        ]
    }

    fn state() -> impl Strategy<Value = VehicleState> {
        (
            prop_oneof![Just("field-trial-small".to_string()), "[a-z]{0,4}"],
            prop_oneof![
                Just("uav1".to_string()),
                Just("ugv1".to_string()),
                "[a-z0-9]{0,5}"
            ],
            0u32..12,
            (f(), f(), f(), f()),
            prop_oneof![
                Just(Phase::Executing),
                Just(Phase::Done),
                (0u32..8, f()).prop_map(|(index, arrival)| Phase::AtRendezvous { index, arrival })
            ],
            prop::collection::vec((f(), f(), f()), 0..5),
        )
            .prop_map(
                |(mission, vehicle, completed, (t, x, y, battery), phase, pts)| VehicleState {
                    mission,
                    vehicle,
                    completed,
                    point: None,
                    t,
                    x,
                    y,
                    mode: Mode::Cover,
                    battery,
                    margin: None,
                    phase,
                    delay: 0.0,
                    executed: pts
                        .into_iter()
                        .map(|(t, x, y)| TrackPoint {
                            t,
                            x,
                            y,
                            mode: Mode::Cover,
                        })
                        .collect(),
                    rendezvous: vec![],
                },
            )
    }

    fn sample() -> impl Strategy<Value = (String, String, Vec<u8>)> {
        let key = prop_oneof![
            Just("agcvg/f/vehicle/uav1/state".to_string()),
            Just("agcvg/f/vehicle/ugv1/state".to_string()),
            "agcvg/f/vehicle/[a-z0-9]{1,8}/state",
        ];
        let bytes = prop_oneof![
            3 => (state(), prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..3)).prop_map(|(s, edits)| {
                let mut b = encode(&s);
                for (i, v) in edits {
                    let i = i.index(b.len());
                    b[i] = v;
                }
                b
            }),
            1 => prop::collection::vec(any::<u8>(), 0..200),
        ];
        let enc = prop_oneof![8 => Just(VehicleState::encoding()), 1 => "[a-z/;.0-9]{0,20}"];
        (key, enc, bytes)
    }

    /// A message of any type as a query's payload, mutated or random, on a random key
    /// expression with random parameters: the store refuses every query that carries one, and
    /// answers a plain one only with what it holds under a key the query matches.
    #[test]
    fn queries_never_panic_the_service() {
        use agcvg_shared::{Ask, RendezvousQuery, RendezvousReply};
        let missions = vec![mission()];
        let store = Store::new("f", &missions, None).unwrap();
        let chunk = prop_oneof![
            Just("agcvg".to_string()),
            Just("f".to_string()),
            Just("mission".to_string()),
            Just("segment".to_string()),
            Just("uav1".to_string()),
            Just("*".to_string()),
            Just("**".to_string()),
            Just("0".to_string()),
            "[a-z0-9$*]{1,4}",
        ];
        let key = prop::collection::vec(chunk, 1..7).prop_map(|c| c.join("/"));
        let query = RendezvousQuery {
            mission: "field-trial-small".into(),
            from: "uav1".into(),
            ask: Ask::Time,
        };
        let reply = RendezvousReply {
            vehicle: "ugv1".into(),
            ask: Ask::Rendezvous(0),
            arrived: Some(1.0),
            eta: None,
            x: 0.0,
            y: 0.0,
            hold: None,
            landed: None,
            resumed: None,
            now: 1.0,
        };
        let seed: Vec<Vec<u8>> = vec![
            store.served.values().next().unwrap().0.clone(),
            encode(&query),
            encode(&reply),
            Vec::new(),
        ];
        let payload = prop_oneof![
            Just(None),
            (
                0usize..4,
                prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..3)
            )
                .prop_map(move |(k, edits)| {
                    let mut b = seed[k].clone();
                    for (i, v) in edits {
                        if !b.is_empty() {
                            let i = i.index(b.len());
                            b[i] = v;
                        }
                    }
                    Some(b)
                }),
            prop::collection::vec(any::<u8>(), 0..100).prop_map(Some),
        ];
        let params = prop_oneof![4 => Just(String::new()), 1 => "[a-z=;]{1,8}"];
        let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
            cases: 100_000,
            failure_persistence: None,
            ..ProptestConfig::default()
        });
        runner
            .run(&(key, payload, params), |(key, payload, params)| {
                let Ok(asked) = KeyExpr::try_from(key) else {
                    return Ok(());
                };
                let r = answers(&asked, payload.as_deref(), &params, &store.served);
                let plain = payload.as_ref().is_none_or(|p| p.is_empty()) && params.is_empty();
                match r {
                    Ok(found) => {
                        prop_assert!(plain, "answered a query with a payload or parameters");
                        for (k, _) in found {
                            prop_assert!(asked.intersects(&k));
                        }
                    }
                    Err(_) => {}
                }
                Ok(())
            })
            .unwrap();
    }

    #[test]
    fn states_never_panic_the_service() {
        let missions = vec![mission()];
        let store = std::cell::RefCell::new(Store::new("f", &missions, None).unwrap());
        let cfg = ServeConfig::default();
        let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
            cases: 100_000,
            failure_persistence: None,
            ..ProptestConfig::default()
        });
        let taken = std::cell::Cell::new(0u32);
        runner
            .run(&sample(), |(key, enc, bytes)| {
                let mut store = store.borrow_mut();
                let before = store.states.len();
                let r = store.on_state(&key, &enc, bytes, &cfg);
                prop_assert!(r.is_ok());
                if store.states.len() > before {
                    taken.set(taken.get() + 1);
                }
                prop_assert!(
                    store.states.len() <= 2,
                    "{} states stored",
                    store.states.len()
                );
                for k in store.states.keys() {
                    prop_assert!(
                        k == "agcvg/f/vehicle/uav1/state" || k == "agcvg/f/vehicle/ugv1/state",
                        "stored under {k}"
                    );
                }
                Ok(())
            })
            .unwrap();
        // Some samples were valid states of the mission's vehicles: the handler was exercised.
        assert!(taken.get() >= 1 && !store.borrow().states.is_empty());
    }
}

#[cfg(test)]
mod revisions {
    //! A revision planned after an abandoned sortie is kept in the durable store: a service
    //! restarted on the same store serves exactly what the one before served.

    use super::*;
    use agcvg_planner::{Abandoned, Method, PlanOptions};
    use agcvg_shared::{Mode, VehicleKind};

    #[test]
    fn a_restarted_service_serves_the_last_revision_from_the_durable_store() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let (world, plan) =
            crate::plan_mission(&path, None, Method::AgcvgPlus, &PlanOptions::default()).unwrap();
        let k = plan.rendezvous.len() / 2;
        let start = plan.rendezvous[k - 1].departure;
        let left_at = plan
            .vehicle(VehicleKind::Uav)
            .unwrap()
            .track
            .iter()
            .find(|p| p.mode == Mode::Cover && p.t > start)
            .unwrap()
            .t;
        let abandoned = Abandoned { index: k, left_at };
        let revised = agcvg_planner::replan_rest(
            &world,
            &plan,
            Method::AgcvgPlus,
            abandoned,
            &PlanOptions::default(),
        )
        .unwrap();
        let missions = vec![Mission {
            id: "field-trial-small".into(),
            world,
            plan,
            record: None,
            epoch: 1,
        }];
        let dir = std::env::temp_dir().join(format!("agcvg-revisions-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let durable = std::sync::Arc::new(crate::durable::Durable::open(&dir).unwrap());
        let mut first = Store::new("f", &missions, None).unwrap();
        first.durable = Some(durable.clone());
        let before = first.served.clone();
        let r = Replan {
            m: 0,
            revision: 0,
            abandoned,
        };
        let changed = first.revise(&r, Ok(revised.clone()), None);
        assert!(!changed.is_empty());
        assert_ne!(first.served, before, "the revision changed what is served");
        drop(first);

        let mut again = Store::new("f", &missions, None).unwrap();
        again.durable = Some(durable.clone());
        assert_eq!(again.served, before, "before restoring: the first plan");
        again.restore_revisions(None).unwrap();
        let mut first = Store::new("f", &missions, None).unwrap();
        first.revise(&r, Ok(revised.clone()), None);
        assert_eq!(again.served, first.served);
        assert_eq!(again.totals, first.totals);
        assert_eq!(again.revisions, vec![1]);
        assert_eq!(again.current[0], revised);
        // The sortie is not planned again when the UAV's failsafe says so once more.
        assert!(again.replanned.contains(&(0, k as u32)));
        std::fs::remove_dir_all(&dir).ok();
    }
}
