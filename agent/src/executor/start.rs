//! Starting and resuming: the link opened, the mission learnt from the first segment, stored
//! progress read back (and, after downtime on a wall clock, its length counted from the
//! journal's wall clock and the peer's mission time), and each
//! segment taken up where the vehicle stands in it.

use super::body::{Body, Meter};
use super::book::Book;
use super::link::further_than;
use super::link::Link;
use super::{decide, AgentConfig, AgentError, Executor, Leg, Progress, Step};
use crate::clock::{Clock, ClockSpec};
use crate::vehicle::VehicleBackend;
use agcvg_shared::keys::check_id;
use agcvg_shared::{Mode, Phase, Point, TrackPoint, VehicleState};
use std::sync::{Arc, Mutex};

impl<'s> Executor<'s> {
    /// Opens the link, learns the mission from the first segment, resumes from stored progress
    /// if the mission was under way, and joins the mission (answering the peer). Returns the
    /// executor and whether it resumed.
    pub(super) async fn start(
        session: &'s zenoh::Session,
        cfg: &AgentConfig,
        clock: ClockSpec,
        mut backend: Box<dyn VehicleBackend>,
    ) -> Result<(Executor<'s>, bool), AgentError> {
        check_id(&cfg.fleet)?;
        check_id(&cfg.vehicle)?;
        let mut link = Link::open(
            session,
            &cfg.fleet,
            &cfg.vehicle,
            cfg.takeover,
            cfg.mission_key.clone(),
            cfg.lease,
        )
        .await?;
        let first = link.first_segment(cfg.patience).await?;
        let mission = first.mission.clone();
        let mut journal = match &cfg.journal {
            Some(path) => Some(crate::journal::Journal::open(path).map_err(AgentError::Protocol)?),
            None => None,
        };
        // The store holds the last state the service heard; the journal may hold later ones
        // (sent as the agent died, never heard): the vehicle stands where the journal says.
        let journaled = journal.as_ref().and_then(|j| j.last(&mission));
        let journaled = journaled.map(|(s, _)| s);
        // Both stored states before the clock runs: on a fast clock a query that waits for its
        // timeout (a ground station frozen, a query zenoh dropped) is minutes of mission time.
        // The peer's is for a wall clock only (its start, its phase at a resume): in virtual
        // time nothing reads it, and it is not asked (a simulation of 500 teams starts 1000
        // agents at once against one router).
        let peer_state = async {
            match clock {
                ClockSpec::Virtual => Ok(None),
                _ => link.stored_state(&first.peer, &mission).await,
            }
        };
        let (own, peer) = tokio::join!(link.stored_state(&cfg.vehicle, &mission), peer_state);
        let peer_stored = peer.ok().flatten();
        let stored = own?
            .map(|s| further_on(s, journaled))
            .filter(|s| s.phase != Phase::Done)
            .filter(|s| match super::sanity::stored_state(s, &first) {
                Ok(()) => true,
                Err(why) => {
                    tracing::warn!(vehicle = %cfg.vehicle, why, "stored progress refused: starting the mission from its beginning");
                    false
                }
            });
        if let (Some(j), None) = (journal.as_mut(), &stored) {
            // A mission from its beginning: a journal of its own.
            j.start_fresh().map_err(AgentError::Protocol)?;
        }
        let journal = journal.map(|j| Arc::new(Mutex::new(j)));
        let t0 = stored.as_ref().map(|s| s.t).unwrap_or(0.0);
        // Resuming on a wall clock: mission time counts from the start the state carries.
        let start_ms = stored
            .as_ref()
            .and_then(|s| s.start_ms)
            .and_then(|s| plausible_start(&cfg.vehicle, "the resumed state's", s, first.epoch));
        let clock: Arc<dyn Clock> = Arc::from(clock.build(t0, start_ms));
        if let Some(launch) = first.track.first() {
            backend.begin(launch.pos(), clock.clone());
        }
        let book = Arc::new(Mutex::new(Book {
            mission: mission.clone(),
            pos: backend.position(),
            ..Book::default()
        }));
        let orders = Arc::new(Mutex::new(super::orders::Orders::new(
            &mission,
            first.kind,
            clock.is_virtual(),
        )));
        if let Some(Phase::Held { .. }) = stored.as_ref().map(|s| s.phase) {
            // Held when it stopped: it stays held until the operator's resume.
            orders.lock().expect("orders").held = Some(0);
        }
        link.join(
            &mission,
            &first.peer,
            book.clone(),
            orders.clone(),
            clock.clone(),
            journal.clone(),
        )
        .await?;
        let meter = Meter {
            battery: stored.as_ref().map(|s| s.battery).unwrap_or(first.battery),
            mode: stored.as_ref().map(|s| s.mode).unwrap_or(Mode::Wait),
            last_t: t0,
        };
        let progress = Progress {
            kind: first.kind,
            total: first.total,
            seq: stored.as_ref().map(|s| s.completed).unwrap_or(0),
            point: stored.as_ref().and_then(|s| s.point),
            delay: stored.as_ref().map(|s| s.delay).unwrap_or(0.0),
            waiting_at: match stored.as_ref().map(|s| s.phase) {
                Some(Phase::AtRendezvous { index, arrival }) => Some((index, arrival)),
                _ => None,
            },
            downtime: None,
            done: 0,
            margin: None,
            failsafe: None,
            failsafe_point: 0,
            failsafe_pack: None,
            leave_sortie: false,
            revision: 0,
            team_start: stored.is_none() && !clock.is_virtual(),
            stated: stored.as_ref().map_or(f64::NEG_INFINITY, |s| s.t),
            ended: false,
        };
        let mut ex = Executor {
            link,
            clock,
            body: Body::new(backend, meter),
            book,
            orders,
            progress,
            patience: cfg.patience,
            failsafe_reserve: cfg.failsafe_reserve,
            link_loss_timeout: cfg.link_loss_timeout,
            link_loss_said: None,
            journal,
            epoch: first.epoch,
        };
        let resumed = stored.is_some();
        if let Some(st) = stored {
            ex.after_restart(st, peer_stored.map(|p| p.phase));
        } else if !ex.clock.is_virtual() {
            // A mission from its beginning: the peer may have started it already.
            if let Some(peer) = peer_stored {
                ex.adopt_peer_start(&peer);
            }
        }
        Ok((ex, resumed))
    }

    /// A restart: on a wall clock, mission time went on while this agent was down, and the
    /// vehicle stood (or hovered) where it was all that time. How long needs nobody to answer:
    /// the clock counts from the mission's start, which the state resumed from carries.
    /// `peer_phase` is the peer's phase as the store had it (asked before the clock ran).
    pub(super) fn after_restart(&mut self, st: VehicleState, peer_phase: Option<Phase>) {
        let me = self.link.me();
        let (seq, point) = (self.progress.seq, self.progress.point);
        tracing::info!(vehicle = me, mission = %self.link.mission(), seq, ?point, "resuming from stored progress");
        if self.clock.is_virtual() || self.progress.waiting_at.is_some() {
            return;
        }
        if st.start_ms.is_none() || st.start_ms != self.clock.start_ms() {
            tracing::warn!(vehicle = me, down_from = st.t, "was down for an unknown time: the state resumed from carries no mission start to count from; the downtime is not counted");
            return;
        }
        let now = self.clock.now();
        // The peer's phase is for where this vehicle stood (a UAV on board moved with its UGV).
        if now > st.t {
            tracing::warn!(
                vehicle = me,
                down_from = st.t,
                now,
                down_s = now - st.t,
                start_ms = ?st.start_ms,
                "was down: the vehicle went on to the point it was sent to, if any, and stood there meanwhile"
            );
            self.progress.downtime = Some((now, peer_phase, st));
        }
    }

    /// Before the mission's first point (wall clock, a mission begun from its start): the team
    /// starts together. The vehicle says it stands at its start and stands there until its
    /// peer's agent has been heard from in this mission (at most the patience, 60 s without
    /// one), and is late from there on by however long the mission's clock ran meanwhile: the
    /// record has it standing at its first point from the mission's start (docked, for a UAV
    /// whose first point is its take-off), then the first point again, late. An agent that
    /// starts late (its first query of the store dropped, its process slow to come up) finds
    /// its peer still at the start, not gone on without it: a UGV that drove away under a UAV
    /// whose agent was not up yet left it behind, and that UAV's clock, taking the UGV's
    /// earlier start, played through its ride and sortie at once and hovered the difference at
    /// the rendezvous (chaos seed 424242 run 15: 5 s of wall time at `scaled:45`, the battery
    /// 95 s below empty).
    pub(super) async fn start_together(&mut self, leg: &Leg) -> Result<(), AgentError> {
        let Some(&p0) = leg.seg.track.first() else {
            return Ok(());
        };
        self.say_standing(p0.pos()).await?;
        let w = super::PeerWait {
            waiting: "at the mission's start: waiting for the peer's agent to be heard from",
            late: "",
            gave_up: "no news of the peer at the mission's start: going on without it",
            again: Some(p0.pos()),
        };
        self.await_peer(w, 0, p0.t, |_| Some(None)).await;
        if let Some((peer, _)) = self.link.peer_news() {
            self.adopt_peer_start(&peer);
        }
        let late = self.clock.now() - (p0.t + self.progress.delay);
        if late <= agcvg_shared::TIME_EPS {
            return Ok(());
        }
        if late > crate::clock::lag(self.clock.as_ref()) {
            tracing::info!(
                vehicle = self.link.me(),
                late_s = late,
                "the team started together: late from the mission's start by as much"
            );
        }
        let mode = match self.progress.kind {
            agcvg_shared::VehicleKind::Uav => Mode::Docked,
            agcvg_shared::VehicleKind::Ugv => Mode::Wait,
        };
        let stood = TrackPoint {
            t: p0.t + self.progress.delay,
            mode,
            ..p0
        };
        self.body.go_to(&leg.seg, stood).await?;
        self.progress.delay += late;
        Ok(())
    }

    /// Says this vehicle stands at `pos` before the mission's first point (no point yet), at
    /// the clock's now, never before its zero (a clock that adopted a start a few ms ahead
    /// said t = -0.021 s, and the ground station dropped the state as outside its mission).
    pub(super) async fn say_standing(&mut self, pos: Point) -> Result<(), AgentError> {
        let t = self.clock.now().max(0.0);
        self.publish(t, pos, Phase::Executing, vec![]).await
    }

    /// Takes the peer's mission start when it is earlier than this clock's (both agents
    /// started the mission, each on its own clock, the peer first): this clock moves on.
    pub(super) fn adopt_peer_start(&mut self, peer: &VehicleState) {
        let Some(start) = peer.start_ms else {
            return;
        };
        if peer.mission != self.link.mission() || Some(start) >= self.clock.start_ms() {
            return;
        }
        let me = self.link.me();
        let Some(start) = plausible_start(me, "the peer's", start, self.epoch) else {
            return;
        };
        let moved = self.clock.adopt_start(start);
        if moved > 0.0 {
            tracing::info!(
                vehicle = me,
                peer = %peer.vehicle,
                start_ms = start,
                moved_s = moved,
                now = self.clock.now(),
                "the peer started the mission earlier: this clock counts from its start"
            );
        }
    }

    /// Takes segment `seq` and decides where to start in it.
    pub(super) async fn await_segment(&mut self) -> Result<(Leg, Step), AgentError> {
        let p = &mut self.progress;
        let seg = self.link.next_segment(p.seq, self.patience).await?;
        if !self.clock.is_virtual() {
            self.link.prefetch_peer_segment(&seg);
        }
        p.total = seg.total;
        p.revision = p.revision.max(seg.revision);
        let rv = seg
            .rendezvous
            .map(|r| (decide::arrival_index(&seg, &r, p.kind), r));
        let last_play = rv.map_or(seg.track.len().saturating_sub(1), |(i, _)| i);
        if let Some((_, r)) = rv {
            let eta = seg.track[last_play].t + p.delay;
            self.book
                .lock()
                .expect("book")
                .etas
                .insert(r.index as u32, eta);
        }
        let mut leg = Leg {
            rv,
            last_play,
            d0: p.delay,
            held: None,
            forced: None,
            met: Vec::new(),
            seg,
        };
        let mut from = p.point.map(|p| p as usize + 1).unwrap_or(0);
        if let Some((now, peer_phase, st)) = p.downtime.take() {
            let r = decide::resume_after_downtime(&st, now, peer_phase, &leg.seg);
            if st.point.is_some_and(|k| r.start > k as usize) {
                tracing::info!(
                    vehicle = self.link.me(),
                    point = r.start,
                    reached = ?r.stood.map(|p| p.t),
                    "it was on its way to the next point when its agent died: went on there"
                );
            }
            if let Some(stood) = r.stood {
                self.body.go_to(&leg.seg, stood).await?;
                // It stood (or hovered) there the rest of the downtime: the battery counts it.
                if now > stood.t {
                    self.body
                        .go_to(&leg.seg, TrackPoint { t: now, ..stood })
                        .await?;
                }
            }
            self.progress.delay = r.delay;
            from = r.start;
            leg.forced = r.forced;
        }
        let next = match (self.progress.waiting_at, rv) {
            (Some((_, arrival)), Some(_)) => Step::Meet { arrival },
            (Some(_), None) => Step::EndSegment { landed: None },
            (None, _) => Step::Drive { from },
        };
        Ok((leg, next))
    }
}

/// The store's last state of this vehicle, or the journal's last one of the same mission when
/// it is further on. Only a mission the store knows to be under way is resumed: a journal
/// alone may be of an earlier run of a mission of the same name.
fn further_on(store: VehicleState, journal: Option<VehicleState>) -> VehicleState {
    match journal {
        Some(j) if further_than(&j, &store) => {
            tracing::info!(
                vehicle = %j.vehicle,
                journal_t = j.t,
                store_t = store.t,
                "the journal is further on than the store: resuming from the journal"
            );
            j
        }
        _ => store,
    }
}

/// `start` (ms since the Unix epoch) as this mission's start, or `None` with a warning: a start
/// before the mission instance was planned (`seg.epoch`) is of another run, one more than a
/// minute ahead of this machine's clock or a horizon behind it is not this mission's either.
fn plausible_start(vehicle: &str, whose: &str, start: u64, epoch: u64) -> Option<u64> {
    let wall = agcvg_shared::wall_ms();
    let why = if start < epoch {
        Some("before the mission was planned")
    } else if start > wall + 60_000 {
        Some("more than a minute ahead of this machine's clock")
    } else if (wall.saturating_sub(start) as f64) / 1000.0 > super::sanity::HORIZON {
        Some("more than a day ago")
    } else {
        None
    };
    match why {
        None => Some(start.min(wall)),
        Some(why) => {
            tracing::warn!(
                vehicle,
                start_ms = start,
                epoch,
                "{whose} mission start is refused: {why}"
            );
            None
        }
    }
}
