//! The mission executor: fetches the vehicle's segments (those published before it started
//! too), plays them on the backend under the injected clock, publishes its state, holds a
//! liveliness token, answers the peer's rendezvous queries, and at each rendezvous learns the
//! peer's arrival by querying it (and listening to its state), so both apply the model: whoever
//! is first waits, the UAV lands at `max(a_k, g_k)`, both go on after the landing. A restarted
//! agent reads its last stored progress from the planner service and resumes there.

use crate::clock::ClockSpec;
use crate::vehicle::VehicleBackend;
use agcvg_shared::keys::{self, check_id, BadId};
use agcvg_shared::{
    decode, encode, Hold, Message, Mode, Phase, Point, Rendezvous, RendezvousQuery,
    RendezvousReply, Segment, TrackPoint, VehicleKind, VehicleState, TIME_EPS,
};
use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::qos::CongestionControl;
use zenoh::Session;

/// Who the agent is and how long it waits for others.
#[derive(Clone, Debug)]
pub struct AgentConfig {
    /// Fleet id (one key chunk).
    pub fleet: String,
    /// Vehicle id (one key chunk).
    pub vehicle: String,
    /// How long to wait (wall clock) for a segment or the peer before giving up; `None` waits
    /// for ever, as a vehicle in the field does.
    pub patience: Option<Duration>,
}

/// What an agent did.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentReport {
    /// Mission id.
    pub mission: String,
    /// Segments this run executed.
    pub segments: u32,
    /// Segment it resumed in (0 for a fresh start).
    pub resumed_at: u32,
    /// Whether it resumed from stored progress.
    pub resumed: bool,
    /// Mission time at the end.
    pub t_end: f64,
}

/// Why an agent stopped before its mission ended.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// An id is not a key chunk.
    #[error(transparent)]
    BadId(#[from] BadId),
    /// zenoh refused an operation.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// Nothing came within the patience.
    #[error("gave up waiting for {0}")]
    Timeout(String),
    /// The peer or the planner service said something this agent cannot act on.
    #[error("protocol: {0}")]
    Protocol(String),
}

/// How a rendezvous turns out, as learnt from the peer.
#[derive(Clone, Copy, Debug, PartialEq)]
enum PeerAt {
    /// The peer reached the point at this mission time.
    Arrived(f64),
    /// The UGV holds at a new meeting point.
    Hold(Hold),
    /// The UAV landed on board at the new meeting point (the UGV's own record).
    Aboard(f64),
}

/// What the peer said: a reply to a query, or a state it published.
enum PeerView<'a> {
    Reply(&'a RendezvousReply),
    State(&'a Phase),
}

fn z<E: std::fmt::Display>(e: E) -> AgentError {
    AgentError::Zenoh(e.to_string())
}

/// What the queryable answers from.
#[derive(Default)]
struct Shared {
    mission: String,
    /// Own arrival (mission time) at each rendezvous reached.
    arrivals: HashMap<u32, f64>,
    /// Own expected arrival at each rendezvous.
    etas: HashMap<u32, f64>,
    /// A UGV's new meeting point per rendezvous.
    holds: HashMap<u32, Hold>,
    /// A UAV's landing at a new meeting point per rendezvous.
    landed: HashMap<u32, f64>,
    /// When a UGV went on from a new meeting point, per rendezvous.
    resumed: HashMap<u32, f64>,
    pos: Point,
}

fn sample_bytes(s: &zenoh::sample::Sample) -> (String, Vec<u8>) {
    (
        s.encoding().to_string(),
        s.payload().to_bytes().into_owned(),
    )
}

/// Runs the vehicle's mission to its end.
pub async fn run_agent(
    session: &Session,
    cfg: AgentConfig,
    clock: ClockSpec,
    mut backend: Box<dyn VehicleBackend>,
) -> Result<AgentReport, AgentError> {
    check_id(&cfg.fleet)?;
    check_id(&cfg.vehicle)?;
    let (fleet, me) = (cfg.fleet.as_str(), cfg.vehicle.as_str());
    let _token = session
        .liveliness()
        .declare_token(keys::alive(fleet, me))
        .await
        .map_err(z)?;
    let seg_sub = session
        .declare_subscriber(keys::segments_of(fleet, me))
        .await
        .map_err(z)?;
    let mut segments: BTreeMap<u32, Segment> = BTreeMap::new();
    for (enc, bytes) in fetch(session, &keys::segments_of(fleet, me)).await? {
        take_segment(&mut segments, &enc, &bytes);
    }
    // Wait for the first segment to learn the mission.
    let first = next_segment(&mut segments, &seg_sub, 0, cfg.patience).await?;
    let mission = first.mission.clone();
    let peer = first.peer.clone();
    let kind = first.kind;
    // Stored progress from the planner service, if this mission was under way.
    let stored = stored_state(session, fleet, me, &mission)
        .await?
        .filter(|s| s.phase != Phase::Done);
    let t0 = stored.as_ref().map(|s| s.t).unwrap_or(0.0);
    let clock: Arc<dyn crate::clock::Clock> = Arc::from(clock.build(t0));
    let shared = Arc::new(Mutex::new(Shared {
        mission: mission.clone(),
        pos: backend.position(),
        ..Shared::default()
    }));
    // The rendezvous queryable answers the peer from `shared`.
    let queryable = session
        .declare_queryable(keys::rendezvous(fleet, me))
        .await
        .map_err(z)?;
    let answer = {
        let shared = shared.clone();
        let clock = clock.clone();
        let me = me.to_string();
        tokio::spawn(async move {
            while let Ok(q) = queryable.recv_async().await {
                let Some(payload) = q.payload() else {
                    tracing::warn!(vehicle = %me, "rendezvous query without payload dropped");
                    continue;
                };
                let enc = q.encoding().map(|e| e.to_string()).unwrap_or_default();
                let ask = match decode::<RendezvousQuery>(&enc, &payload.to_bytes()) {
                    Ok(a) => a,
                    Err(e) => {
                        tracing::warn!(vehicle = %me, error = %e, "malformed rendezvous query dropped");
                        continue;
                    }
                };
                let reply = {
                    let s = shared.lock().expect("shared");
                    RendezvousReply {
                        vehicle: me.clone(),
                        index: ask.index,
                        arrived: (s.mission == ask.mission)
                            .then(|| s.arrivals.get(&ask.index).copied())
                            .flatten(),
                        eta: s.etas.get(&ask.index).copied().unwrap_or(f64::NAN),
                        x: s.pos.x,
                        y: s.pos.y,
                        hold: (s.mission == ask.mission)
                            .then(|| s.holds.get(&ask.index).copied())
                            .flatten(),
                        landed: (s.mission == ask.mission)
                            .then(|| s.landed.get(&ask.index).copied())
                            .flatten(),
                        resumed: (s.mission == ask.mission)
                            .then(|| s.resumed.get(&ask.index).copied())
                            .flatten(),
                        now: clock.now(),
                    }
                };
                let key = q.key_expr().clone();
                if let Err(e) = q
                    .reply(key, encode(&reply))
                    .encoding(RendezvousReply::encoding())
                    .await
                {
                    tracing::warn!(vehicle = %me, error = %e, "rendezvous reply failed");
                }
            }
        })
    };
    // Only the peer's latest states matter, and they are read only at rendezvous: a ring keeps
    // the newest few and drops the rest, so a peer reporting every track point never fills a
    // queue that would stall this session's input (and with it the rendezvous queries).
    let peer_sub = session
        .declare_subscriber(keys::state(fleet, &peer))
        .with(zenoh::handlers::RingChannel::new(PEER_STATES))
        .await
        .map_err(z)?;

    let mut seq = stored.as_ref().map(|s| s.completed).unwrap_or(0);
    let mut point = stored.as_ref().and_then(|s| s.point);
    let mut delay = stored.as_ref().map(|s| s.delay).unwrap_or(0.0);
    let mut waiting_at = match stored.as_ref().map(|s| s.phase) {
        Some(Phase::AtRendezvous { index, arrival }) => Some((index, arrival)),
        _ => None,
    };
    let resumed_at = seq;
    if stored.is_some() {
        tracing::info!(vehicle = me, mission = %mission, seq, ?point, "resuming from stored progress");
    }
    // On a wall clock, mission time went on while this agent was down: the peer tells what
    // time it is, and the vehicle stood (or hovered) where it was all that time.
    let mut downtime: Option<(f64, Option<Phase>)> = None;
    if let (Some(st), false) = (&stored, clock.is_virtual()) {
        if waiting_at.is_none() {
            if let Some((now, peer_phase)) = peer_now(session, (fleet, &mission, me, &peer)).await {
                if now > st.t {
                    clock.sync(now);
                    tracing::warn!(
                        vehicle = me,
                        down_from = st.t,
                        now,
                        "was down: the vehicle stood still meanwhile"
                    );
                    downtime = Some((now, peer_phase));
                }
            }
        }
    }
    let total = first.total;
    let mut meter = Meter {
        battery: stored.as_ref().map(|s| s.battery).unwrap_or(first.battery),
        mode: stored.as_ref().map(|s| s.mode).unwrap_or(Mode::Wait),
        last_t: t0,
    };
    let mut done_segments = 0;
    let publish = |completed: u32,
                   point: Option<u32>,
                   t: f64,
                   pos: Point,
                   mode: Mode,
                   battery: f64,
                   phase: Phase,
                   delay: f64,
                   executed: Vec<TrackPoint>,
                   rendezvous: Vec<Rendezvous>| {
        let st = VehicleState {
            mission: mission.clone(),
            vehicle: me.to_string(),
            completed,
            point,
            t,
            x: pos.x,
            y: pos.y,
            mode,
            battery,
            phase,
            delay,
            executed,
            rendezvous,
        };
        async move {
            session
                .put(keys::state(fleet, me), encode(&st))
                .encoding(VehicleState::encoding())
                .congestion_control(CongestionControl::Block)
                .await
                .map_err(z)
        }
    };
    while seq < total {
        let seg = next_segment(&mut segments, &seg_sub, seq, cfg.patience).await?;
        let rv = seg.rendezvous;
        let arrive_idx = rv.map(|r| arrival_index(&seg, &r, kind));
        let last_play = arrive_idx.unwrap_or(seg.track.len().saturating_sub(1));
        if let Some(r) = rv {
            shared
                .lock()
                .expect("shared")
                .etas
                .insert(r.index as u32, seg.track[last_play].t + delay);
        }
        // The delay both vehicles carry from the previous rendezvous (the UAV's sortie keeps it).
        let d0 = delay;
        // A new meeting point this UGV held at for this segment's rendezvous: (hold, landing end).
        let mut held: Option<(Hold, f64)> = None;
        // A restart after downtime: stand at the last point reached until now, then go on from
        // there; a UGV whose UAV meanwhile came to it (or is coming) holds there for it.
        let mut forced: Option<Hold> = None;
        let mut start = point.map(|p| p as usize + 1).unwrap_or(0);
        if let (Some((now, peer_phase)), Some(st)) = (downtime.take(), &stored) {
            let i = point
                .map(|p| p as usize)
                .unwrap_or(0)
                .min(seg.track.len() - 1);
            let mode = match (kind, st.mode.airborne()) {
                (VehicleKind::Uav, true) => Mode::Hover,
                (VehicleKind::Uav, false) => Mode::Docked,
                (VehicleKind::Ugv, _) => Mode::Wait,
            };
            meter.reach(
                &mut *backend,
                &seg,
                TrackPoint {
                    t: st.t,
                    x: st.x,
                    y: st.y,
                    mode,
                },
            );
            delay = now - seg.track[i].t;
            start = i;
            if let (VehicleKind::Ugv, Some(r)) = (kind, rv) {
                let index = r.index as u32;
                let coming = matches!(peer_phase,
                    Some(Phase::Holding { index: k, .. }) | Some(Phase::Diverted { index: k, .. }) if k == index);
                if coming {
                    forced = Some(Hold {
                        x: st.x,
                        y: st.y,
                        point: i as u32,
                        planned: seg.track[i].t,
                        since: st.t,
                        leave: now,
                        ready: now,
                    });
                }
            }
        }
        if waiting_at.is_none() {
            for (i, p) in seg.track.iter().enumerate().take(last_play + 1).skip(start) {
                let tp = TrackPoint {
                    t: p.t + delay,
                    ..*p
                };
                tracing::trace!(vehicle = me, i, t = tp.t, now = clock.now(), "to point");
                clock.sleep_until(tp.t).await;
                let ready = meter.reach(&mut *backend, &seg, tp);
                if ready > tp.t + TIME_EPS {
                    tracing::warn!(
                        vehicle = me,
                        t = tp.t,
                        held_up = ready - tp.t,
                        "held up: late from here on"
                    );
                    delay += ready - tp.t;
                }
                point = Some(i as u32);
                shared.lock().expect("shared").pos = tp.pos();
                let hold = match (kind, rv, held, forced.take()) {
                    (VehicleKind::Ugv, Some(_), None, Some(h)) => Some(h),
                    (VehicleKind::Ugv, Some(r), None, None) if i < last_play => {
                        new_meeting_point(&seg, &r, i, last_play, tp.t, ready, delay, d0)
                    }
                    _ => None,
                };
                if !clock.is_virtual() || hold.is_some() {
                    let ex = backend.take_executed();
                    publish(
                        seq,
                        point,
                        tp.t,
                        tp.pos(),
                        meter.mode,
                        meter.battery,
                        Phase::Executing,
                        delay,
                        ex,
                        vec![],
                    )
                    .await?;
                }
                let (Some(h), Some(r)) = (hold, rv) else {
                    continue;
                };
                // Too late for the UAV's battery: stand here and let the UAV come.
                let index = r.index as u32;
                tracing::warn!(
                    vehicle = me,
                    index,
                    x = h.x,
                    y = h.y,
                    since = h.since,
                    "late for the rendezvous: holding at a new meeting point"
                );
                shared.lock().expect("shared").holds.insert(index, h);
                meter.reach(
                    &mut *backend,
                    &seg,
                    TrackPoint {
                        mode: Mode::Wait,
                        t: ready,
                        ..tp
                    },
                );
                let ex = backend.take_executed();
                publish(
                    seq,
                    point,
                    ready,
                    tp.pos(),
                    Mode::Wait,
                    meter.battery,
                    Phase::Holding { index, hold: h },
                    delay,
                    ex,
                    vec![],
                )
                .await?;
                let landed = match peer_event(
                    session,
                    &peer_sub,
                    (fleet, &mission, me, &peer),
                    index,
                    cfg.patience,
                    |ev| match ev {
                        PeerView::Reply(r) => r.landed,
                        PeerView::State(Phase::Diverted { index: i, landed }) if *i == index => {
                            Some(*landed)
                        }
                        PeerView::State(_) => None,
                    },
                )
                .await?
                {
                    (l, true) => {
                        clock.sync(l);
                        l
                    }
                    (l, false) => l,
                };
                // The UAV is on board: go on from here (once free to), late by what the hold
                // took.
                let go = landed.max(ready).max(if clock.is_virtual() {
                    f64::NEG_INFINITY
                } else {
                    clock.now()
                });
                clock.sleep_until(go).await;
                meter.reach(&mut *backend, &seg, TrackPoint { t: go, ..tp });
                delay = go - p.t;
                held = Some((h, landed));
                shared.lock().expect("shared").resumed.insert(index, go);
                let ex = backend.take_executed();
                publish(
                    seq,
                    point,
                    go,
                    tp.pos(),
                    meter.mode,
                    meter.battery,
                    Phase::Resumed { index, at: go },
                    delay,
                    ex,
                    vec![],
                )
                .await?;
                tracing::info!(
                    vehicle = me,
                    index,
                    landed,
                    "UAV landed at the new meeting point; going on"
                );
            }
        }
        let mut met = Vec::new();
        if let Some(r) = rv {
            let arrival_idx = arrive_idx.expect("a rendezvous has an arrival point");
            let a = match waiting_at {
                Some((_, arrival)) => arrival,
                None => seg.track[arrival_idx].t + delay,
            };
            let here = Point::new(r.x, r.y);
            shared
                .lock()
                .expect("shared")
                .arrivals
                .insert(r.index as u32, a);
            let ex = backend.take_executed();
            let phase = Phase::AtRendezvous {
                index: r.index as u32,
                arrival: a,
            };
            publish(
                seq,
                Some(arrival_idx as u32),
                a,
                here,
                meter.mode,
                meter.battery,
                phase,
                delay,
                ex,
                vec![],
            )
            .await?;
            let index = r.index as u32;
            let at = |t: f64, mode: Mode| TrackPoint {
                t,
                x: here.x,
                y: here.y,
                mode,
            };
            let event = match held {
                // The UAV already landed on board at the new meeting point.
                Some((_, landed)) => PeerAt::Aboard(landed),
                None => {
                    let want_hold = kind == VehicleKind::Uav;
                    let asked = peer_event(
                        session,
                        &peer_sub,
                        (fleet, &mission, me, &peer),
                        index,
                        cfg.patience,
                        |ev| match ev {
                            PeerView::Reply(r) => match (r.arrived, r.hold) {
                                (Some(b), _) => Some(PeerAt::Arrived(b)),
                                (None, Some(h)) if want_hold => Some(PeerAt::Hold(h)),
                                _ => None,
                            },
                            PeerView::State(Phase::AtRendezvous { index: i, arrival })
                                if *i == index =>
                            {
                                Some(PeerAt::Arrived(*arrival))
                            }
                            PeerView::State(Phase::Holding { index: i, hold })
                                if *i == index && want_hold =>
                            {
                                Some(PeerAt::Hold(*hold))
                            }
                            PeerView::State(_) => None,
                        },
                    );
                    tokio::pin!(asked);
                    // On a wall clock a UAV cannot wait for ever: if its UGV's agent is down
                    // (the vehicle stands where it was last seen) and the battery is down to
                    // what it takes to fly there and land, it goes there.
                    let watch = kind == VehicleKind::Uav && !clock.is_virtual();
                    let mut last_check = clock.now();
                    let (ev, waited) = loop {
                        tokio::select! {
                            r = &mut asked => break r?,
                            _ = tokio::time::sleep(Duration::from_millis(20)), if watch => {
                                let now = clock.now();
                                // Mission time between checks: the decision must come before it
                                // is too late by up to two of them.
                                let step = now - last_check;
                                last_check = now;
                                let left = meter.battery - (now - a) - 2.0 * step;
                                if let Some(h) = stranded(session, (fleet, &mission, &peer), seq, here, left, &seg, now).await {
                                    tracing::warn!(vehicle = me, index, x = h.x, y = h.y, battery = left, "the UGV's agent is down: flying to where the UGV stands");
                                    shared.lock().expect("shared").holds.insert(index, h);
                                    break (PeerAt::Hold(h), true);
                                }
                            }
                        }
                    };
                    if let (PeerAt::Arrived(b), true) = (&ev, waited) {
                        // The peer arrived after this agent asked: its clock reads `b` now.
                        clock.sync(*b);
                    }
                    ev
                }
            };
            let landed = match (kind, event) {
                (VehicleKind::Uav, PeerAt::Arrived(b)) => {
                    let meet = a.max(b);
                    let landed = meet + seg.landing;
                    meter.reach(
                        &mut *backend,
                        &seg,
                        at(a, if meet > a { Mode::Hover } else { Mode::Landing }),
                    );
                    if meet > a {
                        clock.sleep_until(meet).await;
                        meter.reach(&mut *backend, &seg, at(meet, Mode::Landing));
                    }
                    clock.sleep_until(landed).await;
                    meter.reach(&mut *backend, &seg, at(landed, Mode::Docked));
                    met.push(Rendezvous {
                        index: r.index,
                        x: r.x,
                        y: r.y,
                        uav_arrival: a,
                        ugv_arrival: b,
                        landed,
                        departure: r.departure + (landed - r.landed),
                    });
                    landed
                }
                (VehicleKind::Uav, PeerAt::Hold(h)) => {
                    // The UGV cannot make it in time: fly to where it holds, land there, ride
                    // on board to the planned point.
                    let q = Point::new(h.x, h.y);
                    // Say where the UAV is going (a restarting UGV must not drive off).
                    let ex = backend.take_executed();
                    publish(
                        seq,
                        Some(arrival_idx as u32),
                        a,
                        here,
                        meter.mode,
                        meter.battery,
                        Phase::Holding { index, hold: h },
                        delay,
                        ex,
                        vec![],
                    )
                    .await?;
                    let mut leave = a.max(h.leave);
                    if !clock.is_virtual() {
                        leave = leave.max(clock.now());
                    }
                    tracing::warn!(
                        vehicle = me,
                        index,
                        x = h.x,
                        y = h.y,
                        leave,
                        "the UGV is late: flying to its new meeting point"
                    );
                    meter.reach(
                        &mut *backend,
                        &seg,
                        at(a, if leave > a { Mode::Hover } else { Mode::Fly }),
                    );
                    if leave > a {
                        clock.sleep_until(leave).await;
                        meter.reach(&mut *backend, &seg, at(leave, Mode::Fly));
                    }
                    let arrive = leave + here.dist(q) / seg.uav_speed;
                    let land_from = arrive.max(h.since);
                    clock.sleep_until(arrive).await;
                    let pt = |t: f64, mode: Mode| TrackPoint {
                        t,
                        x: q.x,
                        y: q.y,
                        mode,
                    };
                    meter.reach(
                        &mut *backend,
                        &seg,
                        pt(
                            arrive,
                            if land_from > arrive {
                                Mode::Hover
                            } else {
                                Mode::Landing
                            },
                        ),
                    );
                    if land_from > arrive {
                        clock.sleep_until(land_from).await;
                        meter.reach(&mut *backend, &seg, pt(land_from, Mode::Landing));
                    }
                    let down = land_from + seg.landing;
                    clock.sleep_until(down).await;
                    meter.reach(&mut *backend, &seg, pt(down, Mode::Docked));
                    if meter.battery < -TIME_EPS {
                        tracing::error!(
                            vehicle = me,
                            index,
                            battery = meter.battery,
                            "battery ran out reaching the new meeting point"
                        );
                    }
                    shared.lock().expect("shared").landed.insert(index, down);
                    let ex = backend.take_executed();
                    publish(
                        seq,
                        Some(arrival_idx as u32),
                        down,
                        q,
                        Mode::Docked,
                        meter.battery,
                        Phase::Diverted {
                            index,
                            landed: down,
                        },
                        delay,
                        ex,
                        vec![],
                    )
                    .await?;
                    // On board, the UAV goes where the UGV goes: the UGV's planned track from
                    // the hold to the rendezvous point, late by what the hold took.
                    let ugv_seg = fetch_segment(session, fleet, &mission, &peer, seq).await?;
                    let ugv_arrival = arrival_index(&ugv_seg, &r, VehicleKind::Ugv);
                    let (go, _) = peer_event(
                        session,
                        &peer_sub,
                        (fleet, &mission, me, &peer),
                        index,
                        cfg.patience,
                        |ev| match ev {
                            PeerView::Reply(r) => r.resumed,
                            PeerView::State(Phase::Resumed { index: i, at }) if *i == index => {
                                Some(*at)
                            }
                            PeerView::State(_) => None,
                        },
                    )
                    .await?;
                    let late = go - h.planned;
                    if go > down {
                        clock.sleep_until(go).await;
                        meter.reach(&mut *backend, &seg, pt(go, Mode::Docked));
                    }
                    for p in ugv_seg
                        .track
                        .iter()
                        .take(ugv_arrival + 1)
                        .skip(h.point as usize + 1)
                    {
                        let t = p.t + late;
                        clock.sleep_until(t).await;
                        meter.reach(
                            &mut *backend,
                            &seg,
                            TrackPoint {
                                t,
                                mode: Mode::Docked,
                                ..*p
                            },
                        );
                    }
                    let b = ugv_seg.track[ugv_arrival].t + late;
                    let landed = b.max(down);
                    met.push(Rendezvous {
                        index: r.index,
                        x: q.x,
                        y: q.y,
                        uav_arrival: arrive,
                        ugv_arrival: h.since,
                        landed: down,
                        departure: r.departure + (landed - r.landed),
                    });
                    landed
                }
                (VehicleKind::Ugv, PeerAt::Aboard(down)) => {
                    meter.reach(&mut *backend, &seg, at(a, Mode::Wait));
                    a.max(down)
                }
                (VehicleKind::Ugv, PeerAt::Arrived(b)) => {
                    let landed = a.max(b) + seg.landing;
                    meter.reach(&mut *backend, &seg, at(a, Mode::Wait));
                    clock.sleep_until(landed).await;
                    meter.reach(&mut *backend, &seg, at(landed, Mode::Wait));
                    landed
                }
                (_, ev) => {
                    tracing::error!(vehicle = me, index, ?ev, "unexpected rendezvous outcome");
                    return Err(AgentError::Protocol(format!(
                        "rendezvous {index}: unexpected outcome {ev:?}"
                    )));
                }
            };
            delay = landed - r.landed;
            tracing::debug!(vehicle = me, index = r.index, a, landed, "rendezvous done");
        }
        seq += 1;
        point = None;
        waiting_at = None;
        done_segments += 1;
        let ex = backend.take_executed();
        let phase = if seq == total {
            Phase::Done
        } else {
            Phase::Executing
        };
        publish(
            seq,
            None,
            clock.now(),
            backend.position(),
            meter.mode,
            meter.battery,
            phase,
            delay,
            ex,
            met,
        )
        .await?;
    }
    answer.abort();
    tracing::info!(vehicle = me, mission = %mission, t = clock.now(), "mission complete");
    Ok(AgentReport {
        mission,
        segments: done_segments,
        resumed_at,
        resumed: stored.is_some(),
        t_end: clock.now(),
    })
}

/// Peer states kept between rendezvous (the newest).
const PEER_STATES: usize = 16;

type PeerStates =
    zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>;

/// The UAV's battery, counted along the points reached (the UGV's is not tracked).
struct Meter {
    battery: f64,
    mode: Mode,
    last_t: f64,
}

impl Meter {
    /// Reaches `p` on the backend, draining or charging for the time since the last point.
    fn reach(&mut self, backend: &mut dyn VehicleBackend, seg: &Segment, p: TrackPoint) -> f64 {
        let dt = p.t - self.last_t;
        if seg.kind == VehicleKind::Uav && dt > 0.0 {
            self.battery = if self.mode.airborne() {
                self.battery - dt
            } else if seg.recharge <= 0.0 {
                seg.battery
            } else {
                (self.battery + dt * seg.battery / seg.recharge).min(seg.battery)
            };
        }
        if seg.kind == VehicleKind::Uav && self.mode == Mode::Landing && seg.recharge <= 0.0 {
            self.battery = seg.battery;
        }
        self.mode = p.mode;
        let ready = backend.reach(p);
        self.last_t = self.last_t.max(ready);
        ready
    }
}

/// Index of the point where this vehicle reaches the rendezvous point at its planned arrival.
fn arrival_index(seg: &Segment, r: &Rendezvous, kind: VehicleKind) -> usize {
    let own = match kind {
        VehicleKind::Uav => r.uav_arrival,
        VehicleKind::Ugv => r.ugv_arrival,
    };
    let at = Point::new(r.x, r.y);
    seg.track
        .iter()
        .position(|p| p.pos().dist(at) <= 1e-6 && p.t >= own - 1e-6)
        .unwrap_or(seg.track.len().saturating_sub(1))
}

/// The last state of `vehicle` in `mission` that the planner service stored, if any.
async fn stored_state(
    session: &Session,
    fleet: &str,
    vehicle: &str,
    mission: &str,
) -> Result<Option<VehicleState>, AgentError> {
    Ok(fetch(session, &keys::state(fleet, vehicle))
        .await?
        .into_iter()
        .filter_map(|(enc, b)| decode::<VehicleState>(&enc, &b).ok())
        .find(|s| s.mission == mission))
}

/// Every stored sample answering `key`.
async fn fetch(session: &Session, key: &str) -> Result<Vec<(String, Vec<u8>)>, AgentError> {
    let replies = session
        .get(key)
        .timeout(Duration::from_secs(5))
        .await
        .map_err(z)?;
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(s) = reply.result() {
            out.push(sample_bytes(s));
        }
    }
    Ok(out)
}

fn take_segment(segments: &mut BTreeMap<u32, Segment>, enc: &str, bytes: &[u8]) {
    match decode::<Segment>(enc, bytes) {
        Ok(s) => {
            segments.insert(s.seq, s);
        }
        Err(e) => tracing::warn!(error = %e, "malformed segment dropped"),
    }
}

async fn next_segment(
    segments: &mut BTreeMap<u32, Segment>,
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    seq: u32,
    patience: Option<Duration>,
) -> Result<Segment, AgentError> {
    loop {
        if let Some(s) = segments.get(&seq) {
            return Ok(s.clone());
        }
        let got = match patience {
            Some(p) => tokio::time::timeout(p, sub.recv_async())
                .await
                .map_err(|_| AgentError::Timeout(format!("segment {seq}")))?,
            None => sub.recv_async().await,
        };
        let s = got.map_err(z)?;
        let (enc, bytes) = sample_bytes(&s);
        take_segment(segments, &enc, &bytes);
    }
}

/// Waits for the peer to say what `want` looks for about rendezvous `index`: asked by query,
/// then learnt from its state stream, asking again every half second. Returns the answer and
/// whether this agent had to wait for it (the peer's clock then reads about the same).
async fn peer_event<T>(
    session: &Session,
    peer_sub: &PeerStates,
    (fleet, mission, me, peer): (&str, &str, &str, &str),
    index: u32,
    patience: Option<Duration>,
    want: impl Fn(PeerView<'_>) -> Option<T>,
) -> Result<(T, bool), AgentError> {
    let deadline = patience.map(|p| tokio::time::Instant::now() + p);
    let mut waited = false;
    loop {
        let ask = RendezvousQuery {
            mission: mission.into(),
            from: me.into(),
            index,
        };
        let replies = session
            .get(keys::rendezvous(fleet, peer))
            .payload(encode(&ask))
            .encoding(RendezvousQuery::encoding())
            .timeout(Duration::from_secs(2))
            .await
            .map_err(z)?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(s) = reply.result() else { continue };
            let (enc, bytes) = sample_bytes(s);
            match decode::<RendezvousReply>(&enc, &bytes) {
                Ok(r) if r.index == index => {
                    if let Some(v) = want(PeerView::Reply(&r)) {
                        return Ok((v, waited));
                    }
                }
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "malformed rendezvous reply dropped"),
            }
        }
        // Not yet: read what the peer reports (for up to half a second), then ask again.
        let round = tokio::time::Instant::now() + Duration::from_millis(500);
        let round = match deadline {
            Some(d) => {
                if tokio::time::Instant::now() >= d {
                    return Err(AgentError::Timeout(format!("{peer} at rendezvous {index}")));
                }
                round.min(d)
            }
            None => round,
        };
        waited = true;
        while let Ok(Ok(s)) = tokio::time::timeout_at(round, peer_sub.recv_async()).await {
            let (enc, bytes) = sample_bytes(&s);
            match decode::<VehicleState>(&enc, &bytes) {
                Ok(st) if st.mission == mission => {
                    if let Some(v) = want(PeerView::State(&st.phase)) {
                        return Ok((v, true));
                    }
                }
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "malformed peer state dropped"),
            }
        }
    }
}

/// A new meeting point the UAV chooses itself, or `None` while it can still wait: when the
/// UGV's agent is down (no liveliness token) its vehicle stands where it last reported, and
/// once `battery` is down to the flight there plus the landing (plus a margin), the UAV goes.
async fn stranded(
    session: &Session,
    (fleet, mission, peer): (&str, &str, &str),
    seq: u32,
    here: Point,
    battery: f64,
    seg: &Segment,
    now: f64,
) -> Option<Hold> {
    let alive = session
        .liveliness()
        .get(keys::alive(fleet, peer))
        .timeout(Duration::from_millis(500))
        .await
        .ok()?;
    if alive.recv_async().await.is_ok() {
        return None;
    }
    let st = stored_state(session, fleet, peer, mission).await.ok()??;
    if st.completed != seq {
        return None;
    }
    let q = Point::new(st.x, st.y);
    let margin = (0.01 * seg.battery).max(0.5);
    let need = here.dist(q) / seg.uav_speed.max(1e-9) + seg.landing + margin;
    if battery > need {
        return None;
    }
    let ugv = fetch_segment(session, fleet, mission, peer, seq)
        .await
        .ok()?;
    let point = st.point.unwrap_or(0) as usize;
    Some(Hold {
        x: q.x,
        y: q.y,
        point: point as u32,
        planned: ugv.track.get(point)?.t,
        since: st.t,
        leave: now,
        ready: f64::INFINITY,
    })
}

/// The peer's mission time now (asked over its rendezvous queryable) and its last stored phase
/// (from the planner service); `None` when the peer does not answer.
async fn peer_now(
    session: &Session,
    (fleet, mission, me, peer): (&str, &str, &str, &str),
) -> Option<(f64, Option<Phase>)> {
    let ask = RendezvousQuery {
        mission: mission.into(),
        from: me.into(),
        index: u32::MAX,
    };
    let replies = session
        .get(keys::rendezvous(fleet, peer))
        .payload(encode(&ask))
        .encoding(RendezvousQuery::encoding())
        .timeout(Duration::from_secs(2))
        .await
        .ok()?;
    let mut now = None;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(s) = reply.result() {
            let (enc, bytes) = sample_bytes(s);
            if let Ok(r) = decode::<RendezvousReply>(&enc, &bytes) {
                now = Some(r.now);
            }
        }
    }
    let phase = stored_state(session, fleet, peer, mission)
        .await
        .ok()?
        .map(|s| s.phase);
    Some((now?, phase))
}

/// The peer's segment `seq`, from the planner service's store.
async fn fetch_segment(
    session: &Session,
    fleet: &str,
    mission: &str,
    vehicle: &str,
    seq: u32,
) -> Result<Segment, AgentError> {
    let key = keys::segment(fleet, mission, vehicle, seq);
    for (enc, bytes) in fetch(session, &key).await? {
        if let Ok(s) = decode::<Segment>(&enc, &bytes) {
            return Ok(s);
        }
    }
    Err(AgentError::Protocol(format!(
        "the planner service has no segment {seq} of {vehicle} ({key})"
    )))
}

/// Whether a UGV at track point `i` (reached at mission time `t_i`, late by `delay`) must hold
/// there as a new meeting point: it does when going on would leave the UAV no way to land in
/// time, neither at the planned rendezvous nor at the next point. The UAV's sortie started at
/// the planned take-off late by `d0` (the delay both carried from the previous rendezvous); it
/// waits at the planned point from its arrival and flies to the UGV from there.
#[allow(clippy::too_many_arguments)]
fn new_meeting_point(
    seg: &Segment,
    r: &Rendezvous,
    i: usize,
    arrival: usize,
    t_i: f64,
    ready: f64,
    delay: f64,
    d0: f64,
) -> Option<Hold> {
    let start = seg.sortie_start?;
    if seg.uav_speed <= 0.0 {
        return None;
    }
    let empty = start + d0 + seg.battery;
    let a = r.uav_arrival + d0;
    let planned_point = Point::new(r.x, r.y);
    let g = seg.track[arrival].t + delay;
    if a.max(g) + seg.landing <= empty + TIME_EPS {
        return None;
    }
    let lands_by = |q: Point, t_q: f64| {
        let leave = a.max(t_q);
        (leave + planned_point.dist(q) / seg.uav_speed).max(t_q) + seg.landing
    };
    let next = &seg.track[i + 1];
    if i + 1 < arrival && lands_by(next.pos(), next.t + delay) <= empty + TIME_EPS {
        return None;
    }
    let p = &seg.track[i];
    Some(Hold {
        x: p.x,
        y: p.y,
        point: i as u32,
        planned: p.t,
        since: t_i,
        leave: a.max(t_i),
        ready,
    })
}
