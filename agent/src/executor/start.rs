//! Starting and resuming: the link opened, the mission learnt from the first segment, stored
//! progress read back (and, after downtime on a wall clock, its length counted from the
//! journal's wall clock and the peer's mission time), and each
//! segment taken up where the vehicle stands in it.

use super::body::{Body, Meter};
use super::book::Book;
use super::link::progress_key;
use super::link::Link;
use super::{decide, AgentConfig, AgentError, Executor, Leg, Progress, Step};
use crate::clock::{Clock, ClockSpec};
use crate::vehicle::VehicleBackend;
use agcvg_shared::keys::check_id;
use agcvg_shared::{Mode, Phase, TrackPoint, VehicleState};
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
        let stored = link
            .stored_state(&cfg.vehicle, &mission)
            .await?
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
        link.join(
            &mission,
            &first.peer,
            book.clone(),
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
            revision: 0,
        };
        let mut ex = Executor {
            link,
            clock,
            body: Body::new(backend, meter),
            book,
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
            ex.after_restart(st).await;
        } else if !ex.clock.is_virtual() {
            // A mission from its beginning: the peer may have started it already.
            if let Ok(Some(peer)) = ex.link.peer_state().await {
                ex.adopt_peer_start(&peer);
            }
        }
        Ok((ex, resumed))
    }

    /// A restart: on a wall clock, mission time went on while this agent was down, and the
    /// vehicle stood (or hovered) where it was all that time. How long needs nobody to answer:
    /// the clock counts from the mission's start, which the state resumed from carries.
    pub(super) async fn after_restart(&mut self, st: VehicleState) {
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
        // The peer's phase, for where this vehicle stood (a UAV on board moved with its UGV).
        let peer_phase = match self.link.peer_state().await {
            Ok(Some(p)) => Some(p.phase),
            _ => None,
        };
        if now > st.t {
            tracing::warn!(
                vehicle = me,
                down_from = st.t,
                now,
                down_s = now - st.t,
                start_ms = ?st.start_ms,
                "was down: the vehicle stood still meanwhile"
            );
            self.progress.downtime = Some((now, peer_phase, st));
        }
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
            self.body.go_to(&leg.seg, r.stood).await?;
            // It stood (or hovered) there all the downtime: the battery counts it.
            if now > r.stood.t {
                self.body
                    .go_to(&leg.seg, TrackPoint { t: now, ..r.stood })
                    .await?;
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
        Some(j) if progress_key(&j) > progress_key(&store) => {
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
