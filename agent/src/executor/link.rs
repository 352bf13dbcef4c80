//! The link: every zenoh call the executor makes, typed. It holds the agent's liveliness token,
//! its segment inbox, the peer's state stream and the rendezvous queryable (a task tied to a
//! guard, so it ends with the link however the executor ends).

mod ask;
mod offset;
mod segments;
mod store;

pub use offset::Offset;

use super::answer::answer;
use super::book::Book;
use super::contact::Contact;
use super::inbox::Inbox;
use super::twin::Twin;
use super::AgentError;
use crate::clock::Clock;
use crate::security::Verifier;
use crate::session::TaskGuard;
use agcvg_shared::keys;
use agcvg_shared::{decode, encode, Message, Phase, RendezvousReply, Segment, VehicleState};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::Session;

/// Warnings about malformed samples: at most one a second (the rest counted).
static MALFORMED: crate::session::Throttle = crate::session::Throttle::new();

/// Peer states kept between rendezvous (the newest).
const PEER_STATES: usize = 16;

/// What the peer said: a reply to a query, or a state it published.
pub enum PeerView<'a> {
    /// A reply of its rendezvous queryable.
    Reply(&'a RendezvousReply),
    /// The phase of a state it published.
    State(&'a Phase),
    /// A state it published, offered after its phase, for the waits that can tell from where
    /// the peer is that what they wait for happened: the ground station keeps only the peer's
    /// newest state, so with the team link down the state that said it may be gone by the
    /// time it is asked for (a UAV that arrived, landed and is docked in its next segment).
    Progress(&'a VehicleState),
}

fn z<E: std::fmt::Display>(e: E) -> AgentError {
    AgentError::Zenoh(e.to_string())
}

fn sample_bytes(s: &Sample) -> (String, Vec<u8>) {
    (
        s.encoding().to_string(),
        s.payload().to_bytes().into_owned(),
    )
}

/// The agent's zenoh side.
pub struct Link<'s> {
    session: &'s Session,
    fleet: String,
    me: String,
    /// Set once the first segment names them.
    mission: String,
    peer: String,
    _token: LivelinessToken,
    /// The segment subscriber: its callback checks and keeps each sample in `inbox` as it
    /// arrives (nothing queues behind the executor).
    _segments_in: Subscriber<()>,
    /// This vehicle's segments received.
    inbox: Arc<Inbox>,
    peer_states: Option<Subscriber<RingChannelHandler<Sample>>>,
    /// The newest state of the peer in this mission read from its stream, and when (wall
    /// clock) it came: what the failsafes know of the peer without asking.
    last_peer: Mutex<Option<(VehicleState, tokio::time::Instant)>>,
    /// The peer's newest [`PEER_STATES`] states taken off the stream (by [`Link::peer_news`],
    /// from the store, or by an [`Link::ask_peer`] that was not looking for them), for the
    /// waits to come to read.
    backlog: Mutex<std::collections::VecDeque<VehicleState>>,
    /// The rendezvous the peer's failsafe flew to (a UAV left that sortie), as its states said.
    failsafes: Mutex<std::collections::BTreeSet<u32>>,
    /// The peer's segments as last fetched from the store (used while it is out of reach).
    peer_segments: Arc<Mutex<BTreeMap<u32, Segment>>>,
    /// The fetch of the peer's segment for the segment under way, in the background.
    prefetching: Mutex<Option<TaskGuard>>,
    answering: Option<TaskGuard>,
    /// The operator's command queryable's task.
    commanding: Option<TaskGuard>,
    /// Whom this agent can reach (the peer's and the planner service's liveliness tokens, and
    /// the service's `seen` token of the peer), kept by liveliness subscribers: the link-loss
    /// action's clock.
    contact: Arc<Mutex<Contact>>,
    _contacts: Vec<zenoh::pubsub::Subscriber<()>>,
    /// The journal queryable's task.
    journaling: Option<TaskGuard>,
    /// How many times the journal was read.
    journal_reads: Arc<std::sync::atomic::AtomicU64>,
    /// How many times it had been read when this agent last published a state (every state is
    /// in the journal before it is published).
    reads_at_publish: std::sync::atomic::AtomicU64,
    /// Another agent that runs this vehicle (this one's process stopped and ran again).
    twin: Arc<Twin>,
    _twin_watch: Option<TaskGuard>,
    /// The peer's mission clock against this one's, measured on every rendezvous query.
    offset: offset::OffsetMeter,
    /// How often a rendezvous wait asks again ([`Link::pace`]): set from the mission clock.
    pace: Duration,
    /// The query of the ground station's copy of the peer's state under way, and its answer.
    store_news: Arc<store::StoreNews>,
    /// Whether the mission runs on a wall clock: only there do waits hedge their queries, race
    /// the ground station's copy and read where the peer is (in virtual time the plan alone
    /// decides, and runs are deterministic).
    wall: bool,
}

impl<'s> Link<'s> {
    /// Says the agent is alive and takes in its segments (those published before it started
    /// too).
    /// Refuses to run a vehicle another agent runs: its token must be gone within `takeover`.
    /// `lease` is the session's (how long a stopped process keeps its token).
    pub async fn open(
        session: &'s Session,
        fleet: &str,
        me: &str,
        takeover: Duration,
        verifier: Option<Verifier>,
        lease: Duration,
    ) -> Result<Link<'s>, AgentError> {
        let deadline = tokio::time::Instant::now() + takeover;
        let mut said = false;
        while token_up(session, &keys::alive(fleet, me)).await? {
            if tokio::time::Instant::now() >= deadline {
                return Err(AgentError::Duplicate(me.into()));
            }
            if !std::mem::replace(&mut said, true) {
                tracing::warn!(vehicle = me, wait = ?takeover, "another agent's token for this vehicle is up: waiting for it to go");
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
        let token = session
            .liveliness()
            .declare_token(keys::alive(fleet, me))
            .await
            .map_err(z)?;
        // The fleet's mission key: segments must carry its signature. `None` takes unsigned
        // segments (plain loopback tests and simulations that give no key).
        let inbox = Arc::new(Inbox::new(me, verifier));
        let offered = inbox.clone();
        let segments_in = session
            .declare_subscriber(keys::segments_of(fleet, me))
            .callback(move |s| offered.offer(&s))
            .await
            .map_err(z)?;
        let mut link = Link {
            session,
            fleet: fleet.into(),
            me: me.into(),
            mission: String::new(),
            peer: String::new(),
            _token: token,
            _segments_in: segments_in,
            inbox,
            peer_states: None,
            last_peer: Mutex::new(None),
            backlog: Mutex::new(std::collections::VecDeque::new()),
            failsafes: Mutex::new(std::collections::BTreeSet::new()),
            peer_segments: Arc::new(Mutex::new(BTreeMap::new())),
            prefetching: Mutex::new(None),
            answering: None,
            commanding: None,
            contact: Arc::new(Mutex::new(Contact::default())),
            _contacts: Vec::new(),
            journaling: None,
            journal_reads: Arc::new(std::sync::atomic::AtomicU64::new(0)),
            reads_at_publish: std::sync::atomic::AtomicU64::new(0),
            twin: Twin::new(me, lease),
            _twin_watch: None,
            offset: offset::OffsetMeter::default(),
            pace: ask::ASK_TIMEOUT,
            store_news: Arc::default(),
            wall: false,
        };
        link.fetch_stored().await?;
        Ok(link)
    }

    /// How often a wait asks the peer again, and how long the peer may say nothing before a
    /// wait asks the ground station's copy of its state (or the UAV's failsafe asks whether
    /// the UGV's agent is down): a mission second, within 20 ms and 500 ms of wall time (a
    /// constant in wall time was 380 s of mission at `scaled:759`).
    pub fn pace(&self) -> Duration {
        self.pace
    }

    /// This agent's vehicle id.
    pub fn me(&self) -> &str {
        &self.me
    }

    /// The mission joined (empty before [`Link::join`]).
    pub fn mission(&self) -> &str {
        &self.mission
    }

    /// Joins `mission` with `peer`: answers the peer's rendezvous queries from `book` (on the
    /// clock `clock`), and keeps the peer's newest states. Only the peer's latest states matter,
    /// and they are read only at rendezvous: a ring keeps the newest few and drops the rest, so
    /// a peer reporting every track point never fills a queue that would stall this session's
    /// input (and with it the rendezvous queries).
    pub async fn join(
        &mut self,
        mission: &str,
        peer: &str,
        book: Arc<Mutex<Book>>,
        orders: Arc<Mutex<super::orders::Orders>>,
        clock: Arc<dyn Clock>,
        journal: Option<Arc<Mutex<crate::journal::Journal>>>,
    ) -> Result<(), AgentError> {
        self.mission = mission.into();
        self.pace = ask::pace(clock.rate());
        self.wall = !clock.is_virtual();
        self.offset.set_clock(clock.clone());
        if let Some(journal) = journal {
            let q = self
                .session
                .declare_queryable(keys::journal(&self.fleet, &self.me))
                .await
                .map_err(z)?;
            let (mission, reads) = (self.mission.clone(), self.journal_reads.clone());
            self.journaling = Some(TaskGuard(tokio::spawn(async move {
                while let Ok(q) = q.recv_async().await {
                    let states = journal
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .states(&mission);
                    for st in &states {
                        let r = q
                            .reply(q.key_expr().clone(), encode(st))
                            .encoding(VehicleState::encoding())
                            .await;
                        if r.is_err() {
                            break;
                        }
                    }
                    reads.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            })));
        }
        self.peer = peer.into();
        self._twin_watch = Some(super::twin::watch(
            self.session,
            &self.fleet,
            mission,
            self.twin.clone(),
        ));
        let queryable = self
            .session
            .declare_queryable(keys::rendezvous(&self.fleet, &self.me))
            .await
            .map_err(z)?;
        let commands = self
            .session
            .declare_queryable(keys::command(&self.fleet, &self.me))
            .await
            .map_err(z)?;
        self.commanding = Some(super::orders::serve(
            commands,
            orders,
            clock.clone(),
            self.me.clone(),
            self.twin.clone(),
        ));
        let (me, twin) = (self.me.clone(), self.twin.clone());
        self.answering = Some(TaskGuard(tokio::spawn(async move {
            while let Ok(q) = queryable.recv_async().await {
                // Nothing said while this agent may not be the one running its vehicle (the
                // asker asks again).
                if !twin.suspect() {
                    answer(&q, &book, clock.as_ref(), &me).await;
                }
            }
        })));
        self.peer_states = Some(
            self.session
                .declare_subscriber(keys::state(&self.fleet, peer))
                .with(RingChannel::new(PEER_STATES))
                .await
                .map_err(z)?,
        );
        let contact = self.contact.clone();
        let watched = [
            keys::alive(&self.fleet, peer),
            keys::alive(&self.fleet, "planner"),
            keys::seen(&self.fleet, peer),
        ];
        let watched_keys = watched.clone();
        self.contact.lock().expect("contact").lost_since = Some(tokio::time::Instant::now());
        let on_token = move |sample: Sample| {
            let key = sample.key_expr().as_str();
            let up = sample.kind() == zenoh::sample::SampleKind::Put;
            let mut c = contact.lock().unwrap_or_else(|e| e.into_inner());
            if c.heard(&watched, key, up) {
                tracing::debug!(token = key, kind = %sample.kind(), reach = c.up.len(), "contact");
            }
        };
        // One subscriber per token, on its exact key: the access control of a secure fleet
        // allows a vehicle these keys and no wildcard over them (a subscriber on `alive/*`
        // would hear nothing there, and every failsafe would take the peer for gone).
        let mut contacts = Vec::with_capacity(watched_keys.len());
        for key in watched_keys {
            contacts.push(
                self.session
                    .liveliness()
                    .declare_subscriber(key)
                    .history(true)
                    .callback(on_token.clone())
                    .await
                    .map_err(z)?,
            );
        }
        self._contacts = contacts;
        Ok(())
    }

    /// Whether this agent sees `who`'s liveliness token (its peer's or `planner`, the
    /// service's), as its liveliness subscriber last heard: no query, so no wait on a link
    /// that is down.
    pub fn reaches(&self, who: &str) -> bool {
        self.token_up(&keys::alive(&self.fleet, who))
    }

    /// Whether the liveliness subscribers last heard token `key` up.
    fn token_up(&self, key: &str) -> bool {
        self.contact
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .up
            .contains(key)
    }

    /// Whether the planner service says it sees the peer's agent up (its `seen` token of the
    /// peer): the peer is alive even when its own token does not come through (a cut team link).
    pub fn service_sees_peer(&self) -> bool {
        self.token_up(&keys::seen(&self.fleet, &self.peer))
    }

    /// Whether the peer's agent came back (its tokens up again after both had gone) and has
    /// said nothing since: an agent started again is up before it has resumed and decided
    /// anything, and its vehicle still stands where it stood.
    pub fn peer_back_but_silent(&self) -> bool {
        let back = self
            .contact
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .peer_back_at;
        let Some(back) = back else {
            return false;
        };
        let _ = self.peer_news();
        // A peer standing where it said it waits (at the point, at its new meeting point) says
        // nothing until something happens: not silent.
        self.last_peer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .as_ref()
            .is_none_or(|(st, heard)| *heard < back && !stands_waiting(st))
    }

    /// How long this agent has reached neither its peer nor the planner service (their
    /// liveliness tokens both gone: its own links are down); `None` while it reaches either.
    pub fn link_lost(&self) -> Option<Duration> {
        self.contact
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .lost_since
            .map(|t| t.elapsed())
    }

    /// Waits until the journal is read after the last state was published (the planner
    /// service reads it before it records a finished mission, maybe before this agent is done
    /// publishing), at most `limit`.
    pub async fn journal_read(&self, limit: Duration) {
        use std::sync::atomic::Ordering;
        let before = self.reads_at_publish.load(Ordering::SeqCst);
        let deadline = tokio::time::Instant::now() + limit;
        while self.journal_reads.load(Ordering::Relaxed) == before
            && tokio::time::Instant::now() < deadline
        {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Whether the peer's agent is down, as far as this agent can tell: its liveliness token is
    /// gone while the planner service's is up. With both gone this agent may be the one cut
    /// off (its link down), and the peer is not taken for down.
    ///
    /// A peer whose token this agent cannot see may still be alive behind a cut team link (the
    /// router does not broker between peers that were connected directly): while the planner
    /// service says it sees the peer (its `seen` token), or its store holds a state of the peer
    /// newer than any this agent heard (that state becomes this agent's news of it), the peer
    /// is alive.
    pub async fn peer_down(&self) -> bool {
        if self.reaches(&self.peer) || !self.reaches("planner") || self.service_sees_peer() {
            return false;
        }
        if self.news_from_store().await {
            return false;
        }
        // A UGV standing at the point it said it waits at is where the UAV goes anyway.
        let standing = self
            .last_peer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .as_ref()
            .is_some_and(|(st, _)| stands_waiting(st));
        !standing
    }

    /// What this agent knows of another agent running its vehicle.
    pub fn twin(&self) -> Arc<Twin> {
        self.twin.clone()
    }

    /// Publishes this vehicle's state, never waiting for a listener that does not read:
    /// under congestion the state is dropped on that route alone (zenoh's `Drop`, after a
    /// millisecond), not held. With `Block`, a ground station frozen or black-holed for a few
    /// seconds filled the buffers of its link, and every publication then waited for it (up to
    /// zenoh's 5 s before it closes the link): the vehicle's executor stood still, its state
    /// reached its peer over the healthy team link no more, and the UAV hovered 340 s at
    /// `scaled:167`. Nothing is lost for it: every state is in the journal before it is
    /// published (the ground station rebuilds its record from it), and a wait for the peer
    /// reads its rendezvous queryable, the ground station's copy and where the peer is
    /// (`PeerView::Progress`), not its stream alone.
    pub async fn publish(&self, st: &VehicleState) -> Result<(), AgentError> {
        use std::sync::atomic::Ordering;
        self.twin.published(st);
        self.reads_at_publish
            .store(self.journal_reads.load(Ordering::SeqCst), Ordering::SeqCst);
        self.session
            .put(keys::state(&self.fleet, &self.me), encode(st))
            .encoding(VehicleState::encoding())
            .congestion_control(CongestionControl::Drop)
            .await
            .map_err(z)
    }

    /// Whether the peer said its failsafe left the sortie of rendezvous `index`.
    pub fn peer_failsafe(&self, index: u32) -> bool {
        let _ = self.peer_news();
        self.failsafes
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .contains(&index)
    }

    /// Takes in a state of the peer read off the stream or from the store: queued for
    /// [`Link::ask_peer`] (the newest [`PEER_STATES`]) and remembered.
    fn take_in(&self, st: VehicleState) {
        let mut backlog = self.backlog.lock().unwrap_or_else(|e| e.into_inner());
        if backlog.len() == PEER_STATES {
            backlog.pop_front();
        }
        backlog.push_back(st.clone());
        drop(backlog);
        self.remember(st);
    }

    /// Keeps `st` as the newest state of the peer unless the one kept is further on.
    fn remember(&self, st: VehicleState) {
        if let Phase::Failsafe { index, .. } | Phase::TakenOver { index, .. } = st.phase {
            self.failsafes
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .insert(index);
        }
        let mut last = self.last_peer.lock().unwrap_or_else(|e| e.into_inner());
        if last.as_ref().is_none_or(|(l, _)| !further_than(l, &st)) {
            *last = Some((st, tokio::time::Instant::now()));
        }
    }

    /// The newest state the peer published in this mission, read from its stream without
    /// waiting (what came since the last call is taken in, and kept for [`Link::ask_peer`]),
    /// with how long ago (wall clock) it came; `None` before the first.
    pub fn peer_news(&self) -> Option<(VehicleState, Duration)> {
        if let Some(states) = self.peer_states.as_ref() {
            while let Ok(Some(s)) = states.try_recv() {
                let (enc, bytes) = sample_bytes(&s);
                if let Ok(st) = decode::<VehicleState>(&enc, &bytes) {
                    if st.mission == self.mission {
                        self.take_in(st);
                    }
                }
            }
        }
        let last = self.last_peer.lock().unwrap_or_else(|e| e.into_inner());
        last.as_ref().map(|(st, at)| (st.clone(), at.elapsed()))
    }
}

/// Whether a vehicle's state says it stands where it waits (at the rendezvous point, at its
/// new meeting point): it says nothing more until something happens.
fn stands_waiting(st: &VehicleState) -> bool {
    matches!(st.phase, Phase::AtRendezvous { .. } | Phase::Holding { .. })
}

/// How far a vehicle's state is in its mission: segments completed, then the point reached in
/// the current one (none: at its start), then mission time. States' times alone do not order
/// them: a state at a point carries the point's time (planned plus delay), one between points
/// the clock's, which on a fast clock runs ahead of the points by the processing lag.
pub(super) fn progress_key(st: &VehicleState) -> (u32, i64, f64) {
    (st.completed, st.point.map_or(-1, i64::from), st.t)
}

/// Whether state `st` of a vehicle is further on than `than`: a later [`progress_key`], or the
/// same one with news beyond the point's own state. At a point a vehicle first says it reached
/// it (`Executing`) and then, with the same point and time, what it does there (at the
/// rendezvous, holding, its failsafe): the ground station keeps only the newest, so an agent
/// that read the first from it and took the second for no news, as it did before, waited for
/// an arrival it had been told of (chaos seed 31415926 run 46: a UAV hovering 120 s at the
/// rendezvous point with its UGV there, the team link cut).
pub(super) fn further_than(st: &VehicleState, than: &VehicleState) -> bool {
    match progress_key(st).partial_cmp(&progress_key(than)) {
        Some(std::cmp::Ordering::Greater) => true,
        Some(std::cmp::Ordering::Equal) => {
            than.phase == Phase::Executing && st.phase != Phase::Executing
        }
        _ => false,
    }
}

/// Whether a liveliness token answers `key`.
async fn token_up(session: &Session, key: &str) -> Result<bool, AgentError> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(Duration::from_millis(500))
        .await
        .map_err(z)?;
    while let Ok(reply) = replies.recv_async().await {
        if reply.result().is_ok() {
            return Ok(true);
        }
    }
    Ok(false)
}
