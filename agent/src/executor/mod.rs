//! The mission executor: fetches the vehicle's segments (those published before it started
//! too), plays them on the vehicle under the injected clock, publishes its state, holds a
//! liveliness token, answers the peer's rendezvous queries, and at each rendezvous learns the
//! peer's arrival by querying it (and listening to its state), so both apply the model: whoever
//! is first waits, the UAV lands at `max(a_k, g_k)`, both go on after the landing. A restarted
//! agent reads its last stored progress from the planner service and resumes there.
//!
//! # The rendezvous protocol
//!
//! Each segment ends at a rendezvous `k` (the last one at the end of the mission). On arriving
//! at the planned point a vehicle records its arrival in its book, publishes `AtRendezvous`, and
//! asks the peer's `vehicle/<peer>/rendezvous` queryable about `k` (again every half second,
//! reading the peer's state stream in between) until the peer says it arrived. The UAV lands at
//! the later arrival; the UGV holds through the landing; both go on.
//!
//! **Hold and divert.** A UGV that falls so far behind that the UAV could not land at the
//! planned point within its battery (nor at the UGV's next track point) holds where it stands:
//! a new meeting point ([`decide::new_meeting_point`]), published as `Holding` and answered to
//! queries as `hold`. The UAV, asking at the planned point, learns the hold, says `Holding`
//! itself (so a restarting UGV does not drive off), flies there, lands, and publishes `Diverted`
//! with its landing time; the UGV, waiting for exactly that, goes on (`Resumed`) with the UAV on
//! board, which rides the UGV's planned track to the planned point. Both then count the
//! rendezvous as done at the planned point, late by what the hold took.
//!
//! **A silent UGV.** On a wall clock a UAV waiting at the planned point checks the UGV's
//! liveliness; when the UGV's agent is down and the battery is down to the flight to where the
//! UGV last reported plus the landing ([`decide::must_fly_to_ugv`]), the UAV makes that point
//! its new meeting point and diverts as above.
//!
//! **Restarts.** A restarted agent resumes at its stored segment and point. On a wall clock
//! mission time went on meanwhile: it asks the peer the time, and the vehicle is taken to have
//! stood (or hovered) where it was ([`decide::resume_after_downtime`]); a UGV whose UAV diverted
//! to it meanwhile holds for it.
//!
//! The executor is a loop over [`Step`]: each step is one method, the pure decisions are in
//! `decide`, the rendezvous book in `book`, zenoh in `link`, the vehicle and its battery in
//! `body`, and what only one role does in `uav` and `ugv`.

mod answer;
mod battery;
mod body;
mod book;
mod commanded;
mod contact;
mod decide;
#[cfg(test)]
mod fuzz;
mod inbox;
mod link;
mod sanity;
mod twin;
pub use inbox::{accept_segment, Refused};
mod meet;
mod orders;
mod peer_wait;
mod start;
mod stated;
mod takeover;
mod uav;
mod ugv;

use crate::clock::{Clock, ClockSpec};
use crate::vehicle::{Approach, VehicleBackend};
use agcvg_shared::keys::BadId;
use agcvg_shared::{
    Hold, Mode, Phase, Point, Rendezvous, Segment, TrackPoint, VehicleKind, VehicleState, TIME_EPS,
};
use body::Body;
use book::Book;
use link::Link;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::Duration;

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
    /// How long another agent's liveliness token for the same vehicle may linger before this
    /// one refuses to start (a crashed agent's token goes after zenoh's lease; a running one
    /// never does).
    pub takeover: Duration,
    /// The fleet's public mission key: with one, only segments signed with the fleet's
    /// mission key are taken in; without, unsigned segments are (plain loopback only).
    pub mission_key: Option<crate::security::Verifier>,
    /// The onboard journal's file (every state published, appended before it is sent, and
    /// served on the journal queryable); `None` keeps none.
    pub journal: Option<std::path::PathBuf>,
    /// UAV: seconds of battery its failsafe keeps beyond the landing. The failsafe leaves a
    /// sortie (and flies straight to the UGV) once finishing it as planned would land with less
    /// ([`FAILSAFE_RESERVE`] by default: leave only when the rest no longer fits at all).
    pub failsafe_reserve: f64,
    /// After this long (wall clock) reaching neither its peer nor the planner service, the
    /// vehicle takes its link-loss action (UAV: leaves its sortie for the rendezvous point and
    /// lands on the UGV there; UGV: calls no new meeting point, goes to the planned one and
    /// holds there with its pad free), logged once ([`LINK_LOSS_TIMEOUT`] by default).
    pub link_loss_timeout: Duration,
    /// The zenoh session's lease: a process that did not run for nearly this long may have
    /// lost its liveliness token, and another agent may have taken its vehicle over; it then
    /// checks before it says anything more, and stops if one did ([`LEASE`] by default).
    pub lease: Duration,
}

/// The default [`AgentConfig::lease`]: zenoh's default lease.
pub const LEASE: Duration = Duration::from_secs(10);

/// The default [`AgentConfig::link_loss_timeout`]: 5 s (a silent partition is seen only after
/// zenoh's lease of 10 s; a reset link at once).
pub const LINK_LOSS_TIMEOUT: Duration = Duration::from_secs(5);

/// The default [`AgentConfig::failsafe_reserve`]: 0 s. A plan's sorties already keep the
/// scenario's `[uav] reserve`; the failsafe acts on what the plan did not foresee.
pub const FAILSAFE_RESERVE: f64 = 0.0;

/// The default [`AgentConfig::takeover`]: longer than zenoh's default lease of 10 s.
pub const TAKEOVER: Duration = Duration::from_secs(12);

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
    /// The mission ended on the operator's command (the rest of it not executed).
    pub ended: bool,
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
    /// The shutdown signal came before the mission ended.
    #[error("stopped before the mission ended")]
    Stopped,
    /// The UAV's battery went below zero: the execution is not one a real UAV survives.
    #[error("the UAV's battery went empty at t = {t:.1} s (down to {lowest:.1} s): the mission ran, but not within the battery")]
    BatteryEmpty {
        /// Mission time it first went below zero.
        t: f64,
        /// The lowest it went, seconds.
        lowest: f64,
    },
    /// No mission of the fleet names this vehicle.
    #[error("no mission of this fleet names vehicle `{vehicle}` (its vehicles: {known})")]
    UnknownVehicle {
        /// This agent's vehicle id.
        vehicle: String,
        /// The vehicles the planner service has missions for.
        known: String,
    },
    /// Another agent runs this vehicle.
    #[error(
        "another agent already runs vehicle `{0}` (its liveliness token is up); stop it first"
    )]
    Duplicate(String),
    /// The vehicle could not do what it was told (its autopilot refused, went silent, or
    /// took over).
    #[error("vehicle: {0}")]
    Vehicle(String),
    /// This agent's process stopped, and meanwhile another agent took its vehicle over.
    #[error("another agent took this vehicle over while this one's process was stopped ({0}): this one stops, saying and journaling nothing more")]
    TakenOver(String),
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

/// What the executor does next.
#[derive(Clone, Copy, Debug)]
enum Step {
    /// Wait for the next segment.
    AwaitSegment,
    /// Play the segment's track points from this one to the rendezvous point (or the end).
    Drive { from: usize },
    /// UGV: hold at track point `i`, a new meeting point, until the UAV is on board.
    Hold { i: usize, hold: Hold, ready: f64 },
    /// At the rendezvous point since `arrival`: learn how the rendezvous turns out.
    Meet { arrival: f64 },
    /// Both at the planned point: the UAV lands at the later arrival, the UGV holds through it.
    Land { arrival: f64, peer: f64 },
    /// UAV: the UGV holds at a new meeting point: fly there, land, ride on board.
    Divert { arrival: f64, hold: Hold },
    /// UGV: the UAV landed on board at the new meeting point.
    Aboard { arrival: f64, landed: f64 },
    /// The segment's rendezvous ended with the landing at `landed` (none for the last one).
    EndSegment { landed: Option<f64> },
    /// The mission is over.
    Done,
}

use peer_wait::PeerWait;

/// How long (wall clock) a vehicle's error is given to show as a take-over (a heartbeat comes
/// once a second) before it ends the agent.
const TAKEOVER_SHOWS: Duration = Duration::from_millis(1500);

/// The segment under way and what happened in it so far.
struct Leg {
    seg: Segment,
    /// The index of its rendezvous's arrival point, and the rendezvous.
    rv: Option<(usize, Rendezvous)>,
    /// The last point played before the rendezvous (the track's end without one).
    last_play: usize,
    /// The delay both vehicles carried from the previous rendezvous, or the UAV's take-off's
    /// (the UGV's delay when it brought the UAV there).
    d0: f64,
    /// A new meeting point this UGV held at, with the UAV's landing there.
    held: Option<(Hold, f64)>,
    /// A hold decided at a restart, taken at the first point played.
    forced: Option<Hold>,
    /// Rendezvous completed, for the segment's last state.
    met: Vec<Rendezvous>,
}

/// Where the mission stands.
struct Progress {
    kind: VehicleKind,
    total: u32,
    /// Segments completed.
    seq: u32,
    /// Last point reached in segment `seq`.
    point: Option<u32>,
    /// Delay against the plan.
    delay: f64,
    /// Restarted at a rendezvous point: (index, arrival).
    waiting_at: Option<(u32, f64)>,
    /// Restarted after downtime on a wall clock: (mission time now, the peer's phase), with the
    /// state it stopped in.
    downtime: Option<(f64, Option<Phase>, VehicleState)>,
    /// Segments this run executed.
    done: u32,
    /// UAV: the failsafe's margin at the last check (`None` on board).
    margin: Option<f64>,
    /// UAV: the rendezvous its failsafe left the sortie for (the rest of that sortie was not
    /// flown).
    failsafe: Option<u32>,
    /// UAV: the track point its failsafe left the sortie at.
    failsafe_point: u32,
    /// UAV: its full battery as its autopilot measured it in the flight its failsafe left
    /// ([`body::Body::measured_pack`]), for the ground station's plan of the rest.
    failsafe_pack: Option<f64>,
    /// UAV: its autopilot took it over and handed it back in the air: it leaves the sortie at
    /// the next point (as its failsafe does; the ground station planned the rest).
    leave_sortie: bool,
    /// The mission revision of the segments under way.
    revision: u32,
    /// A mission begun from its start on a wall clock, not resumed: the team starts together
    /// ([`Executor::start_together`]) before the first point.
    team_start: bool,
    /// The mission time of the last state this vehicle published (or resumed from): the
    /// next one's is never earlier ([`Executor::publish`]).
    stated: f64,
    /// The mission ended on the operator's command.
    ended: bool,
}

/// The executor: the link, the clock, the vehicle, the rendezvous book and the progress.
struct Executor<'s> {
    link: Link<'s>,
    clock: Arc<dyn Clock>,
    body: Body,
    book: Arc<Mutex<Book>>,
    /// The operator's commands, shared with their queryable.
    orders: Arc<Mutex<orders::Orders>>,
    progress: Progress,
    patience: Option<Duration>,
    /// Seconds of battery the failsafe keeps beyond the landing.
    failsafe_reserve: f64,
    /// See [`AgentConfig::link_loss_timeout`].
    link_loss_timeout: Duration,
    /// The link loss whose action was logged (when it began), so it is logged once.
    link_loss_said: Option<tokio::time::Instant>,
    /// The onboard journal, shared with its queryable.
    journal: Option<Arc<Mutex<crate::journal::Journal>>>,
    /// The mission instance (its segments' `epoch`): a mission start before it is of another
    /// run.
    epoch: u64,
}

/// Runs the vehicle's mission to its end, or until `shutdown` completes (then every task the
/// agent started is stopped and [`AgentError::Stopped`] returned).
pub async fn run_agent(
    session: &zenoh::Session,
    cfg: AgentConfig,
    clock: ClockSpec,
    backend: Box<dyn VehicleBackend>,
    shutdown: impl Future<Output = ()>,
) -> Result<AgentReport, AgentError> {
    tokio::select! {
        r = execute(session, cfg, clock, backend) => r,
        _ = shutdown => Err(AgentError::Stopped),
    }
}

async fn execute(
    session: &zenoh::Session,
    cfg: AgentConfig,
    clock: ClockSpec,
    backend: Box<dyn VehicleBackend>,
) -> Result<AgentReport, AgentError> {
    let (mut ex, stored) = Executor::start(session, &cfg, clock, backend).await?;
    let twin = ex.link.twin();
    tokio::select! {
        r = ex.run(stored) => r,
        why = twin.stopped() => Err(AgentError::TakenOver(why)),
    }
}

impl Executor<'_> {
    /// The mission from where [`Executor::start`] left it (`stored`: resumed) to its end.
    async fn run(&mut self, stored: bool) -> Result<AgentReport, AgentError> {
        let ex = self;
        let resumed_at = ex.progress.seq;
        let mut leg: Option<Leg> = None;
        let mut step = if ex.progress.seq < ex.progress.total {
            Step::AwaitSegment
        } else {
            Step::Done
        };
        loop {
            step = match step {
                Step::AwaitSegment => {
                    let (l, next) = ex.await_segment().await?;
                    leg = Some(l);
                    next
                }
                Step::Done => break,
                step => {
                    let l = leg.as_mut().expect("a segment under way");
                    match ex.step(step, l).await {
                        Err(AgentError::Vehicle(why)) => {
                            match ex.body.taken_over_within(TAKEOVER_SHOWS).await {
                                Some(by) => ex.taken_over(l, step, by, why).await?,
                                None => return Err(AgentError::Vehicle(why)),
                            }
                        }
                        r => r?,
                    }
                }
            };
        }
        if ex.journal.is_some() {
            // The service reads the journal of a finished mission before it records it: wait
            // (briefly) for that read. Also when the service is out of reach: a ground station
            // that restarts as the mission ends reads it once this agent is connected again (the
            // service killed 4.3 s before the end, a chaos run: both agents ended before it was
            // back, and it waited for their journals for ever).
            if !ex.link.reaches("planner") {
                tracing::info!(
                vehicle = ex.link.me(),
                linger_s = JOURNAL_LINGER.as_secs(),
                "mission done with the ground station out of reach: serving the journal a while for it to read"
            );
            }
            ex.link.journal_read(JOURNAL_LINGER).await;
        }
        if let Some((t, lowest)) = ex.body.emptied() {
            return Err(AgentError::BatteryEmpty { t, lowest });
        }
        let offset = ex.link.clock_offset();
        if ex.progress.ended {
            tracing::warn!(
                vehicle = ex.link.me(),
                mission = %ex.link.mission(),
                t = ex.clock.now(),
                "mission ended by the operator"
            );
        } else {
            tracing::info!(
                vehicle = ex.link.me(),
                mission = %ex.link.mission(),
                t = ex.clock.now(),
                start_ms = ?ex.clock.start_ms(),
                clock_offset_s = ?offset.map(|o| o.offset),
                clock_offset_within_s = ?offset.map(|o| o.within),
                "mission complete"
            );
        }
        Ok(AgentReport {
            mission: ex.link.mission().to_string(),
            segments: ex.progress.done,
            resumed_at,
            resumed: stored,
            t_end: ex.clock.now(),
            ended: ex.progress.ended,
        })
    }
}

impl<'s> Executor<'s> {
    /// One step of the segment under way.
    async fn step(&mut self, step: Step, leg: &mut Leg) -> Result<Step, AgentError> {
        match step {
            Step::Drive { from } => self.drive(leg, from).await,
            Step::Hold { i, hold, ready } => self.hold(leg, i, hold, ready).await,
            Step::Meet { arrival } => self.meet(leg, arrival).await,
            Step::Land { arrival, peer } => self.land(leg, arrival, peer).await,
            Step::Divert { arrival, hold } => self.divert(leg, arrival, hold).await,
            Step::Aboard { arrival, landed } => self.aboard(leg, arrival, landed).await,
            Step::EndSegment { landed } => self.end_segment(leg, landed).await,
            Step::AwaitSegment | Step::Done => unreachable!("handled by the loop"),
        }
    }

    /// Plays the track from point `from` to the last point before the rendezvous; a UGV too late
    /// for its UAV stops at a new meeting point.
    async fn drive(&mut self, leg: &mut Leg, from: usize) -> Result<Step, AgentError> {
        if from == 0 && std::mem::take(&mut self.progress.team_start) {
            self.start_together(leg).await?;
        }
        for i in from..=leg.last_play {
            // Says so once when the links have been down past the timeout (the actions are
            // the UAV's sortie check's and the UGV's hold decision's).
            let _ = self.link_lost();
            if let Some(step) = self.orders_at_point(leg, i).await? {
                return Ok(step);
            }
            if let Some(step) = self.sortie_check(leg, i).await? {
                return Ok(step);
            }
            self.await_carrier(leg, i).await?;
            self.await_lift_off(leg, i).await?;
            // An end the operator sent while this vehicle waited for its peer.
            if self.ending() {
                return self.end_mission().await;
            }
            let p = leg.seg.track[i];
            let tp = TrackPoint {
                t: p.t + self.progress.delay,
                mode: self.arrival_mode(leg, i, p.mode),
                ..p
            };
            tracing::trace!(
                vehicle = self.link.me(),
                i,
                t = tp.t,
                now = self.clock.now(),
                "to point"
            );
            // The plan's speed on the way there (a late vehicle stays late by as much).
            let speed = i
                .checked_sub(1)
                .map(|k| leg.seg.track[k])
                .filter(|q| p.t - q.t > TIME_EPS)
                .map(|q| q.pos().dist(p.pos()) / (p.t - q.t));
            // A UAV's corners only: a UGV's cost it time at every lane's end (a rover that
            // stops short by its waypoint radius never gets onto one), which its UAV pays
            // hovering at the rendezvous.
            let uav = self.progress.kind == VehicleKind::Uav;
            let approach = if uav && decide::coverage_corner(&leg.seg.track, i) {
                Approach::Onto
            } else {
                Approach::Near
            };
            self.body.head_for(tp, speed, approach).await?;
            self.clock.sleep_until(tp.t).await;
            let ready = self.body.go_to(&leg.seg, tp).await?;
            if ready > tp.t + TIME_EPS {
                tracing::warn!(
                    vehicle = self.link.me(),
                    t = tp.t,
                    held_up = ready - tp.t,
                    "held up: late from here on"
                );
                self.progress.delay += ready - tp.t;
            }
            self.progress.point = Some(i as u32);
            self.book.lock().expect("book").pos = tp.pos();
            let hold = self.hold_here(leg, i, tp.t, ready);
            if !self.clock.is_virtual() || hold.is_some() {
                self.publish(tp.t, tp.pos(), Phase::Executing, vec![])
                    .await?;
            }
            if let Some(hold) = hold {
                return Ok(Step::Hold { i, hold, ready });
            }
        }
        Ok(match leg.rv {
            Some((i, _)) => Step::Meet {
                arrival: leg.seg.track[i].t + self.progress.delay,
            },
            None => Step::EndSegment { landed: None },
        })
    }

    /// The mode the vehicle goes on in from point `i` of its segment (planned `mode`). On a
    /// wall clock a UAV whose plan lands as it reaches the rendezvous point hovers there
    /// instead: its landing begins once it knows the UGV stands at the point, and over the UGV
    /// where it reports itself (`uav::land`). Before, a UAV on an autopilot began its descent
    /// at the planned point as it got there, UGV or not. In virtual time the plan's mode.
    fn arrival_mode(&self, leg: &Leg, i: usize, mode: Mode) -> Mode {
        let arriving = leg.rv.is_some_and(|(a, _)| a == i);
        if arriving
            && mode == Mode::Landing
            && self.progress.kind == VehicleKind::Uav
            && !self.clock.is_virtual()
        {
            Mode::Hover
        } else {
            mode
        }
    }

    /// Whether this vehicle holds at point `i` (reached at `t_i`, free to go on at `ready`): a
    /// UGV that has not held yet in this segment, at a hold decided at its restart or too late
    /// for its UAV.
    fn hold_here(&mut self, leg: &mut Leg, i: usize, t_i: f64, ready: f64) -> Option<Hold> {
        let forced = leg.forced.take();
        let (VehicleKind::Ugv, Some((arrival, r)), None) = (self.progress.kind, leg.rv, leg.held)
        else {
            return None;
        };
        leg.d0 = decide::sortie_delay(&leg.seg, i, self.progress.delay, leg.d0);
        if forced.is_some() {
            return forced;
        }
        if i >= leg.last_play {
            return None;
        }
        let at = decide::UgvAt {
            i,
            t_i,
            ready,
            delay: self.progress.delay,
        };
        if self.link_lost() {
            // No news can reach the UAV: it comes to the planned point, where this UGV holds.
            return None;
        }
        // In virtual time only the plan counts (the news arrive at wall-clock moments, and a
        // virtual-time mission must play the same on every run).
        let uav_empty = (!self.clock.is_virtual())
            .then(|| self.link.peer_news())
            .flatten()
            .filter(|(st, _)| st.completed == self.progress.seq && st.mode.airborne())
            .map(|(st, _)| st.t + st.battery);
        let lag = crate::clock::lag(self.clock.as_ref());
        decide::new_meeting_point(&leg.seg, &r, arrival, at, leg.d0, uav_empty, lag)
    }

    /// Whether this vehicle's links have been down for longer than the link-loss timeout (wall
    /// clock only); the first time in each loss, its action is logged.
    fn link_lost(&mut self) -> bool {
        if self.clock.is_virtual() {
            return false;
        }
        let Some(d) = self.link.link_lost() else {
            return false;
        };
        if d < self.link_loss_timeout {
            return false;
        }
        let began = tokio::time::Instant::now() - d;
        let said = self
            .link_loss_said
            .is_some_and(|t| t.duration_since(began) < Duration::from_millis(100));
        if !said {
            self.link_loss_said = Some(began);
            let action = match self.progress.kind {
                VehicleKind::Uav => "leaving the sortie for the rendezvous point, to land on the UGV there",
                VehicleKind::Ugv => "no new meeting point: to the planned rendezvous point, holding there with the pad free",
            };
            tracing::warn!(
                vehicle = self.link.me(),
                lost_s = d.as_secs_f64(),
                timeout_s = self.link_loss_timeout.as_secs_f64(),
                action,
                "link lost: neither the peer nor the ground station reachable"
            );
        }
        true
    }

    /// Publishes this vehicle's state: segment and point, mission time `t`, position (`pos`,
    /// or where the vehicle reports itself if it does), mode, battery, `phase`, delay, the
    /// points reached since the last state and `rendezvous`.
    async fn publish(
        &mut self,
        t: f64,
        pos: Point,
        phase: Phase,
        rendezvous: Vec<Rendezvous>,
    ) -> Result<(), AgentError> {
        // Nothing journaled or said while this agent may not be the one running its vehicle
        // (its process stopped for a lease or longer, and another may have taken over).
        self.link
            .twin()
            .settled()
            .await
            .map_err(AgentError::TakenOver)?;
        if let Some((peer, _)) = self.link.peer_news() {
            self.adopt_peer_start(&peer);
        }
        // A vehicle that reports its position is where it says (an autopilot on its way, or
        // standing off the point by up to the acceptance radius), not where the plan puts it.
        let pos = self.body.reported_position().unwrap_or(pos);
        // Mission time never goes back in what a vehicle says: a point its plan timed before
        // its last state (a segment's first point, due a moment before the state that ended
        // the last segment went out; a late vehicle playing points it is behind on) is said
        // at the last state's time, with the battery an airborne UAV has spent since
        // (docs/runtime.md). The executed points keep their own times.
        let (t, battery) = stated::monotonic(
            t,
            self.progress.stated,
            self.body.battery(),
            self.body.meter.mode,
        );
        self.progress.stated = t;
        let st = VehicleState {
            mission: self.link.mission().to_string(),
            vehicle: self.link.me().to_string(),
            completed: self.progress.seq,
            point: self.progress.point,
            t,
            x: pos.x,
            y: pos.y,
            mode: self.body.meter.mode,
            battery,
            margin: self.progress.margin,
            phase,
            delay: self.progress.delay,
            executed: self.body.take_executed(),
            rendezvous,
            start_ms: self.clock.start_ms(),
            commands: std::mem::take(&mut self.orders().accepted),
        };
        if let Some(j) = &self.journal {
            let r = j.lock().unwrap_or_else(|e| e.into_inner()).append(&st);
            if let Err(e) = r {
                if let Some(held) = JOURNAL_ERRORS.allow() {
                    tracing::error!(vehicle = self.link.me(), error = %e, held_back = held, "the journal could not be written");
                }
            }
        }
        self.link.publish(&st).await
    }
}

/// Errors writing the journal: at most one line a second.
static JOURNAL_ERRORS: crate::session::Throttle = crate::session::Throttle::new();

/// How long (wall clock) both vehicles wait at a rendezvous whose sortie the failsafe left for
/// the ground station's plan of the rest of the mission before they go on with the old plan.
pub const REVISION_WAIT: Duration = Duration::from_secs(20);

/// How long a finished agent keeps serving its journal for the planner service to read it
/// (it goes as soon as the service read it; a router with hundreds of clients may take seconds
/// to pass the read on; a restarted service needs the agent to reconnect first, zenoh's retry
/// period growing to 4 s).
const JOURNAL_LINGER: Duration = Duration::from_secs(20);

/// The track point at rendezvous `r`'s planned point at `t` in `mode`.
fn at(r: Rendezvous, t: f64, mode: Mode) -> TrackPoint {
    at_point(Point::new(r.x, r.y), t, mode)
}

/// The track point at `p` at `t` in `mode`.
fn at_point(p: Point, t: f64, mode: Mode) -> TrackPoint {
    TrackPoint {
        t,
        x: p.x,
        y: p.y,
        mode,
    }
}
