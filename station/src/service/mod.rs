//! The ground-station planner service: routing only. It stores each mission's segments and plan
//! under their key expressions, publishes them, answers queries from its store (an embedded
//! storage: a late or restarted agent fetches its mission and its last progress), keeps the last
//! state of every vehicle, logs liveliness changes, and hands every state of a served mission to
//! its [`Recorder`], which assembles the execution (written in the plan file format when asked).

use agcvg_planner::World;
use agcvg_shared::keys::{self, BadId};
use agcvg_shared::{Plan, VehicleState};
use std::collections::BTreeMap;
use std::path::PathBuf;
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
    /// The record's tolerance for what real vehicles report (`serve --tolerance`); none: the
    /// model exactly.
    pub tolerance: Option<agcvg_shared::Tolerance>,
}

/// A new mission instance: the wall clock in milliseconds since the Unix epoch, which a later
/// planning of the same mission on this ground station exceeds.
pub fn new_epoch() -> u64 {
    agcvg_shared::wall_ms()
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

mod backlog;
mod queries;
mod replans;
mod store;
use queries::*;
use store::*;

/// How often a mission's partial record is written while it runs (when it changed).
const CHECKPOINT: std::time::Duration = std::time::Duration::from_secs(3);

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
    store.feed = cfg.feed.clone();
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
                answer(&q, &store.json, &BTreeMap::new()).await;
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

#[cfg(test)]
mod fuzz {
    //! The service's state handler under at least 100,000 random and mutated state samples on
    //! random keys: no panic, never more than one stored state per vehicle of its missions,
    //! and a state is stored only under its own vehicle's key.

    use super::*;
    use agcvg_planner::{Method, PlanOptions};
    use agcvg_shared::{encode, Message, Mode, Phase, TrackPoint};
    use proptest::prelude::*;
    use zenoh::key_expr::KeyExpr;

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
            tolerance: None,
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
                    start_ms: None,
                    commands: Vec::new(),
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
        let abandoned = Abandoned {
            index: k,
            left_at,
            pack: None,
        };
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
            tolerance: None,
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
