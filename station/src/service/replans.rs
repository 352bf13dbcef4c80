//! Planning the rest of a mission again: a UAV's failsafe (or its autopilot's take-over) left a
//! sortie, the rest is asked for once per sortie, and the plan that comes back is served as the
//! mission's next revision unless the vehicles went on meanwhile.

use super::store::Store;
use agcvg_planner::split;
use agcvg_shared::keys;
use agcvg_shared::{decode, encode, Message, Plan, Segment, VehicleState};
use std::collections::BTreeMap;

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

impl Store<'_> {
    /// The UAV of mission `m` says its failsafe left the sortie of rendezvous `index` at point
    /// `point` of its segment: the rest is to be planned again (once per sortie; not while
    /// replaying the durable store, whose missions' vehicles have gone on since).
    pub(super) fn ask_replan(
        &mut self,
        m: usize,
        st: &VehicleState,
        index: u32,
        point: u32,
        pack: Option<f64>,
    ) {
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
        tracing::warn!(mission = %self.missions[m].id, vehicle = %st.vehicle, index, point, battery = st.battery, pack_s = pack, "the UAV's failsafe left its sortie: planning the rest of the mission again");
        self.pending_replans.push(Replan {
            m,
            revision: self.revisions[m],
            abandoned: agcvg_planner::Abandoned {
                index: index as usize,
                left_at: p.t,
                pack,
            },
        });
    }

    /// The rest of mission `r.m` planned again (`plan`): served as the next revision, unless
    /// the mission moved on meanwhile (another revision, or a vehicle already under way after
    /// the rendezvous: then the old plan goes on). Returns the keys to publish.
    pub(super) fn revise(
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
    pub(super) fn apply_revision(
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
                self.json
                    .remove(&keys::json_segment(&self.fleet, &id, &v.id, seq));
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
            self.json.insert(
                keys::json_segment(&self.fleet, &id, &s.vehicle, s.seq),
                super::store::json_of(&s),
            );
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
}
