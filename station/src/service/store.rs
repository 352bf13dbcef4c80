//! The service's state: what it serves (segments, plans, rosters, signatures) and what it has
//! heard (each vehicle's last state, the records, the durable log), and how each state, journal
//! and revision changes it. `serve` (in `mod.rs`) runs the loop around it.

use super::{Mission, ServeConfig, ServeError, ServeOutcome, DROPPED};
use crate::record::{write_record, Recorder, ENDED, PARTIAL};
use agcvg_planner::split;
use agcvg_shared::keys::{self, check_id};
use agcvg_shared::{decode, encode, Message, Phase, Plan, Segment, VehicleKind, VehicleState};
use std::collections::BTreeMap;

pub use super::replans::Replan;

/// A stored sample: payload and encoding.
pub(super) type Stored = (Vec<u8>, String);

/// The service's state: what it serves and what it has heard.
pub(super) struct Store<'m> {
    pub(super) fleet: String,
    pub(super) missions: &'m [Mission],
    /// Which mission each vehicle belongs to.
    pub(super) owner: BTreeMap<String, usize>,
    /// Each vehicle's number of segments.
    pub(super) totals: BTreeMap<String, u32>,
    /// Missions whose vehicles are all done, with the vehicles whose journals are still to be
    /// read before the mission is closed.
    pub(super) closing: BTreeMap<usize, Vec<String>>,
    /// Replaying the durable store's log (nothing is logged again).
    pub(super) replaying: bool,
    /// When the durable store was last synced to disk.
    pub(super) synced: Option<std::time::Instant>,
    /// The durable store, if any.
    pub(super) durable: Option<std::sync::Arc<crate::durable::Durable>>,
    /// The next log sequence number of each mission (durable store).
    pub(super) logged: BTreeMap<usize, u64>,
    /// States the durable store could not take yet (a full disk).
    pub(super) backlog: super::backlog::Backlog,
    /// Segments and plans, by key.
    pub(super) served: BTreeMap<String, Stored>,
    /// The signature of each served segment, by key (with a mission key).
    pub(super) signatures: BTreeMap<String, Vec<u8>>,
    /// Each vehicle's last state, by key.
    pub(super) states: BTreeMap<String, Stored>,
    /// The states and the segments served as JSON, by their JSON keys
    /// (`agcvg/<fleet>/json/...`, docs/runtime.md).
    pub(super) json: BTreeMap<String, Stored>,
    pub(super) recorders: Vec<Recorder>,
    pub(super) outcome: ServeOutcome,
    /// Each mission's plan as served now (its last revision).
    pub(super) current: Vec<Plan>,
    /// Each mission's revision (0 as first planned).
    pub(super) revisions: Vec<u32>,
    /// Sorties the UAV's failsafe left, by mission and rendezvous, once asked to be planned.
    pub(super) replanned: std::collections::BTreeSet<(usize, u32)>,
    /// Replans asked for by the states taken in, not yet started.
    pub(super) pending_replans: Vec<Replan>,
    /// Missions whose record changed since the last checkpoint.
    pub(super) dirty: std::collections::BTreeSet<usize>,
    /// What each vehicle may still send (`intake`: repeats free, a budget per mission).
    pub(super) intake: crate::intake::Intake,
    /// The web view's feed, told each mission's verdict as it closes.
    pub(super) feed: Option<std::sync::Arc<crate::web::Feed>>,
}

impl<'m> Store<'m> {
    /// Checks the ids (unique vehicles across missions, unique missions) and stores every
    /// mission's segments and plan.
    pub(super) fn new(
        fleet: &str,
        missions: &'m [Mission],
        signer: Option<&agcvg_agent::security::Signer>,
    ) -> Result<Self, ServeError> {
        let fleet = check_id(fleet)?.to_string();
        let mut owner: BTreeMap<String, usize> = BTreeMap::new();
        let mut served = BTreeMap::new();
        let mut signatures = BTreeMap::new();
        let mut json = BTreeMap::new();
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
                json.insert(
                    keys::json_segment(&fleet, &mission.id, &s.vehicle, s.seq),
                    json_of(s),
                );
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
            recorders.push(Recorder::new(&mission.plan).with_tolerance(mission.tolerance));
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
            backlog: Default::default(),
            replaying: false,
            synced: None,
            durable: None,
            served,
            signatures,
            states: BTreeMap::new(),
            json,
            recorders,
            outcome: ServeOutcome::default(),
            current: missions.iter().map(|m| m.plan.clone()).collect(),
            revisions: vec![0; missions.len()],
            replanned: std::collections::BTreeSet::new(),
            pending_replans: Vec::new(),
            intake,
            feed: None,
        })
    }

    /// Takes in one state sample: stored as the vehicle's last state (and as JSON, returned
    /// with its key for republishing), recorded, sent to the progress channel. Returns the
    /// mission whose vehicles are now all done (to be closed once their journals are read).
    pub(super) fn on_state(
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
            let missions = self.missions;
            self.backlog
                .log(d.as_ref(), |m| &missions[m].id, m, *seq, &bytes, sync);
            *seq += 1;
        }
        self.recorders[m].absorb(&st);
        self.dirty.insert(m);
        match st.phase {
            Phase::Failsafe { index, point, pack } => self.ask_replan(m, &st, index, point, pack),
            // The UAV's autopilot took over its sortie in the air: it leaves the sortie once
            // handed back, as a failsafe does, and the rest is planned now (a UAV taken over on
            // its UGV's pad, or a UGV, goes on late).
            Phase::TakenOver {
                index, point, pack, ..
            } if st.mode.airborne()
                && self.missions[m]
                    .plan
                    .vehicle(VehicleKind::Uav)
                    .is_some_and(|u| u.id == st.vehicle) =>
            {
                tracing::warn!(mission = %self.missions[m].id, vehicle = %st.vehicle, index, point, phase = %st.phase, "the UAV's autopilot took over its sortie");
                self.ask_replan(m, &st, index, point, pack);
            }
            _ => {}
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

    /// A restarted service: every mission's revisions stored in the durable store served
    /// again, in order, as they were (before the log is replayed: a revision changes how many
    /// segments a vehicle has).
    pub(super) fn restore_revisions(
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
    pub(super) fn keep_last(
        &mut self,
        st: &VehicleState,
        bytes: Vec<u8>,
        enc: String,
    ) -> (String, Vec<u8>) {
        self.states
            .insert(keys::state(&self.fleet, &st.vehicle), (bytes, enc));
        let json_key = keys::json_state(&self.fleet, &st.vehicle);
        let json = serde_json::to_vec(st).expect("states serialise");
        self.json
            .insert(json_key.clone(), (json.clone(), "application/json".into()));
        (json_key, json)
    }

    /// Mission `m`, when its vehicles are all done and it is neither closed nor closing yet:
    /// marked closing (its vehicles' journals to be read before it is closed) and returned.
    pub(super) fn begin_close(&mut self, m: usize) -> Option<usize> {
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
    pub(super) fn journal_in(
        &mut self,
        read: JournalRead,
    ) -> Result<(bool, Option<usize>), ServeError> {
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
                self.recorders[m].refuse_journal(
                    &read.vehicle,
                    format!(
                        "a read of {} states lacks the point at t = {:.3} s ({:.3}, {:.3}) that the vehicle reported live: a damaged journal, or not this vehicle's; what came in live stands",
                        states.len(),
                        p.t,
                        p.x,
                        p.y
                    ),
                );
                self.dirty.insert(m);
            } else if !states.is_empty() {
                self.recorders[m].rebuild(&read.vehicle, &states);
                let from = self.recorders[m]
                    .provenance()
                    .into_iter()
                    .find(|p| p.vehicle == read.vehicle)
                    .unwrap_or_default();
                tracing::info!(
                    vehicle = %read.vehicle,
                    states = states.len(),
                    live_points = from.live_points,
                    journal_points = from.journal_points,
                    "record rebuilt from the vehicle's journal: the points received live, and those only its journal held"
                );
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
    pub(super) fn replay(&mut self, cfg: &ServeConfig) -> Result<Vec<usize>, ServeError> {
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
            let mut unread = 0;
            for bytes in log {
                let Ok(st) = decode::<VehicleState>(&VehicleState::encoding(), &bytes) else {
                    unread += 1;
                    continue;
                };
                let key = keys::state(&self.fleet, &st.vehicle);
                if let (Some(c), _) = self.on_state(&key, &VehicleState::encoding(), bytes, cfg)? {
                    closing.push(c);
                }
            }
            self.logged.insert(m, n);
            if unread > 0 {
                tracing::warn!(mission = %self.missions[m].id, unread, "logged states that do not read as this version's states (an older agcvg's, or damaged) are not restored");
            }
            if n > 0 {
                tracing::info!(mission = %self.missions[m].id, states = n, "record and last states restored from the durable store");
            }
        }
        self.replaying = false;
        Ok(closing)
    }

    /// Mission `m` is done: its execution validated, recorded and kept.
    pub(super) fn close(&mut self, m: usize) -> Result<(), ServeError> {
        let mission = &self.missions[m];
        if self.outcome.executions.contains_key(&mission.id) {
            return Ok(());
        }
        let mut exec = self.recorders[m].execution(&mission.world, &mission.plan);
        let ended = self.recorders[m].ended();
        if ended {
            exec.method = ENDED.into();
        }
        let report = crate::record::judge(&exec, &mission.world);
        let end = crate::web::MissionEnd {
            valid: report.is_valid(),
            violations: report.violations.len(),
            first: report.violations.iter().take(3).cloned().collect(),
            makespan: exec.metrics.makespan,
            ended,
        };
        if report.is_valid() && ended {
            tracing::warn!(mission = %mission.id, commands = exec.commands.len(), "mission ended by the operator; what ran validates (coverage aside)");
        } else if report.is_valid() {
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
        if let Some(feed) = &self.feed {
            feed.ended(&mission.id, end);
        }
        if let Some(d) = &self.durable {
            // Done: a later `serve` of the same scenario is a new mission.
            match d.forget(&mission.id) {
                Ok(()) => self.backlog.forget(m),
                Err(e) => {
                    tracing::error!(mission = %mission.id, error = %e, "the completed mission could not be removed from the durable store: a later serve on this --state resumes it (give --new-mission to plan it anew)")
                }
            }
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
    pub(super) fn checkpoint(&mut self) {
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

    pub(super) fn stop(mut self) -> Result<ServeOutcome, ServeError> {
        for (m, mission) in self.missions.iter().enumerate() {
            if self.outcome.executions.contains_key(&mission.id) {
                continue;
            }
            let mut exec = self.recorders[m].execution(&mission.world, &mission.plan);
            exec.method = PARTIAL.into();
            tracing::warn!(mission = %mission.id, "stopped before the mission ended: recording what was executed so far, marked partial");
            let held = self.backlog.held(m);
            if held > 0 {
                tracing::error!(mission = %mission.id, states = held, "states the durable store never took (it could not be written): a restarted serve on this --state takes them from the agents' journals");
            }
            record(mission, &exec)?;
            self.outcome.partial.insert(mission.id.clone(), exec);
        }
        Ok(self.outcome)
    }
}

/// A vehicle's journal as read from its agent.
pub(super) struct JournalRead {
    pub(super) vehicle: String,
    pub(super) states: Vec<VehicleState>,
    /// The read a finished mission waits for.
    pub(super) last: bool,
}

/// Mission time past the planned makespan that a state may still report: a day.
pub(super) const HORIZON: f64 = 86_400.0;

/// Whether a state fits its mission: segments completed at most the vehicle's number, its
/// position and executed points within the map (with a margin of a tenth of its diagonal, at
/// least 100 m), its times not negative and within the planned makespan plus a day.
pub(super) fn within_mission(
    st: &VehicleState,
    mission: &Mission,
    total: u32,
) -> Result<(), String> {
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

/// A message's JSON copy, as stored for the JSON keys.
pub(super) fn json_of<T: serde::Serialize>(m: &T) -> Stored {
    (
        serde_json::to_vec(m).expect("messages serialise"),
        "application/json".into(),
    )
}

/// Writes `exec` as `mission`'s record, if it has one.
pub(super) fn record(mission: &Mission, exec: &Plan) -> Result<(), ServeError> {
    if let Some(path) = &mission.record {
        write_record(path, exec).map_err(|source| ServeError::Record {
            path: path.clone(),
            source,
        })?;
        tracing::info!(path = %path.display(), method = %exec.method, makespan = exec.metrics.makespan, "execution recorded");
    }
    Ok(())
}
