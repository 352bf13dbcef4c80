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
    decode, encode, Message, Mode, Phase, Point, Rendezvous, RendezvousQuery, RendezvousReply,
    Segment, TrackPoint, VehicleKind, VehicleState,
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
    let stored = fetch(session, &keys::state(fleet, me))
        .await?
        .into_iter()
        .filter_map(|(enc, b)| decode::<VehicleState>(&enc, &b).ok())
        .find(|s| s.mission == mission && s.phase != Phase::Done);
    let t0 = stored.as_ref().map(|s| s.t).unwrap_or(0.0);
    let clock = clock.build(t0);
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
        if waiting_at.is_none() {
            let start = point.map(|p| p as usize + 1).unwrap_or(0);
            for (i, p) in seg.track.iter().enumerate().take(last_play + 1).skip(start) {
                let tp = TrackPoint {
                    t: p.t + delay,
                    ..*p
                };
                clock.sleep_until(tp.t).await;
                meter.reach(&mut *backend, &seg, tp);
                point = Some(i as u32);
                shared.lock().expect("shared").pos = tp.pos();
                if !clock.is_virtual() {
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
            let (b, waited) = peer_arrival(
                session,
                &peer_sub,
                fleet,
                &mission,
                me,
                &peer,
                r.index as u32,
                cfg.patience,
            )
            .await?;
            if waited {
                // The peer arrived after this agent asked: its clock reads `b` now.
                clock.sync(b);
            }
            let meet = a.max(b);
            let landed = meet + seg.landing;
            let at = |t: f64, mode: Mode| TrackPoint {
                t,
                x: here.x,
                y: here.y,
                mode,
            };
            match kind {
                VehicleKind::Uav => {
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
                }
                VehicleKind::Ugv => {
                    meter.reach(&mut *backend, &seg, at(a, Mode::Wait));
                    clock.sleep_until(landed).await;
                    meter.reach(&mut *backend, &seg, at(landed, Mode::Wait));
                }
            }
            delay = landed - r.landed;
            tracing::debug!(
                vehicle = me,
                index = r.index,
                a,
                b,
                landed,
                "rendezvous done"
            );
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
    fn reach(&mut self, backend: &mut dyn VehicleBackend, seg: &Segment, p: TrackPoint) {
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
        self.last_t = self.last_t.max(p.t);
        self.mode = p.mode;
        backend.reach(p);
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

/// The peer's arrival (mission time) at rendezvous `index`: asked by query, then learnt from
/// its state stream, asking again whenever it reports.
#[allow(clippy::too_many_arguments)]
async fn peer_arrival(
    session: &Session,
    peer_sub: &PeerStates,
    fleet: &str,
    mission: &str,
    me: &str,
    peer: &str,
    index: u32,
    patience: Option<Duration>,
) -> Result<(f64, bool), AgentError> {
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
                    if let Some(b) = r.arrived {
                        return Ok((b, waited));
                    }
                }
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "malformed rendezvous reply dropped"),
            }
        }
        // Not there yet: read what the peer reports (for up to half a second), then ask again.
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
                Ok(st) => {
                    if let Phase::AtRendezvous { index: i, arrival } = st.phase {
                        if i == index && st.mission == mission {
                            return Ok((arrival, true));
                        }
                    }
                }
                Err(e) => tracing::warn!(error = %e, "malformed peer state dropped"),
            }
        }
    }
}
