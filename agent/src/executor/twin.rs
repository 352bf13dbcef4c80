//! A second agent for the same vehicle. An agent whose process stops (SIGSTOP, a hung
//! companion computer) loses its liveliness token once zenoh's lease runs out, and a second
//! agent may then take the vehicle over; when the first runs again it must not drive the
//! vehicle beside the second. The watchdog here notices that this process did not run for a
//! lease or longer (its ticks came late) and checks, before this agent says or answers
//! anything more, whether another agent publishes this vehicle's states further on in the
//! mission than this one's last: the state of its vehicle the planner service stored, if this
//! agent did not publish it. If one does, this agent stops itself (the one that woke is
//! behind: the one that took over resumed from its journal and went on).

use super::link::progress_key;
use crate::session::TaskGuard;
use agcvg_shared::{keys, VehicleState};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::time::Instant;

/// How often the watchdog ticks.
const TICK: Duration = Duration::from_millis(100);

/// This agent's own states kept to tell them from another agent's.
const MINE: usize = 64;

/// How long a check after a freeze looks for another agent's states (the session reconnects
/// first: its router closed it when the lease ran out).
const CHECK: Duration = Duration::from_secs(3);

/// What the agent knows of other agents that run its vehicle.
pub struct Twin {
    me: String,
    mission: Mutex<String>,
    /// A process that did not run for this long may have lost its token (zenoh's lease, a
    /// little less).
    freeze: Duration,
    /// The states this agent published last, newest last.
    mine: Mutex<VecDeque<VehicleState>>,
    /// When the watchdog last ticked.
    tick: Mutex<Instant>,
    /// A freeze seen and not yet checked.
    suspect: AtomicBool,
    /// Why this agent stops: another agent runs its vehicle further on.
    verdict: Mutex<Option<String>>,
    settled: tokio::sync::Notify,
    /// Another agent's state behind this agent's was said once.
    said_behind: AtomicBool,
}

impl Twin {
    /// For vehicle `me`, whose session's lease is `lease`.
    pub fn new(me: &str, lease: Duration) -> Arc<Twin> {
        Arc::new(Twin {
            me: me.into(),
            mission: Mutex::new(String::new()),
            freeze: lease.mul_f64(0.9),
            mine: Mutex::new(VecDeque::new()),
            tick: Mutex::new(Instant::now()),
            suspect: AtomicBool::new(false),
            verdict: Mutex::new(None),
            settled: tokio::sync::Notify::new(),
            said_behind: AtomicBool::new(false),
        })
    }

    /// This agent is about to publish `st` (kept before it goes out, so that it is known as
    /// this agent's when it comes back on the subscriber).
    pub fn published(&self, st: &VehicleState) {
        let mut mine = lock(&self.mine);
        if mine.len() == MINE {
            mine.pop_front();
        }
        mine.push_back(st.clone());
    }

    /// A state of this vehicle heard from the store: another agent's if this one did not
    /// publish it. One further on than this agent's last makes it stop.
    fn heard(&self, st: VehicleState, from: &str) {
        if st.vehicle != self.me || st.mission != *lock(&self.mission) {
            return;
        }
        let mine = lock(&self.mine);
        if mine.contains(&st) {
            return;
        }
        // Nothing published yet: a state before this agent's first is a predecessor's.
        let Some(last) = mine.back().cloned() else {
            return;
        };
        drop(mine);
        if progress_key(&st) > progress_key(&last) {
            let why = format!(
                "{from} holds a state of it that this agent did not publish, further on than this one's last (segment {} point {:?} at t = {:.1} s; this one's: segment {} point {:?} at t = {:.1} s)",
                st.completed, st.point, st.t, last.completed, last.point, last.t
            );
            let mut verdict = lock(&self.verdict);
            if verdict.is_none() {
                *verdict = Some(why);
            }
            drop(verdict);
            self.settled.notify_waiters();
        } else if !self.said_behind.swap(true, Ordering::Relaxed) {
            tracing::warn!(
                vehicle = %self.me,
                t = st.t,
                mine = last.t,
                "another agent published a state of this vehicle behind this one's: it is expected to stop itself"
            );
        }
    }

    /// How long this process has not run, if longer than a lease could last (the watchdog's
    /// last tick that long ago).
    fn frozen(&self) -> Option<Duration> {
        let gap = lock(&self.tick).elapsed();
        (gap > self.freeze).then_some(gap)
    }

    /// Whether this agent must not say anything now: a freeze not yet checked, or another
    /// agent found running its vehicle.
    pub fn suspect(&self) -> bool {
        self.suspect.load(Ordering::SeqCst)
            || self.frozen().is_some()
            || lock(&self.verdict).is_some()
    }

    /// Waits until no freeze is left to check; `Err` with the reason when another agent runs
    /// this vehicle.
    pub async fn settled(&self) -> Result<(), String> {
        loop {
            let notified = self.settled.notified();
            if let Some(why) = lock(&self.verdict).clone() {
                return Err(why);
            }
            if !self.suspect() {
                return Ok(());
            }
            let _ = tokio::time::timeout(TICK, notified).await;
        }
    }

    /// Completes when another agent is found running this vehicle, with the reason.
    pub async fn stopped(&self) -> String {
        loop {
            let notified = self.settled.notified();
            if let Some(why) = lock(&self.verdict).clone() {
                return why;
            }
            notified.await;
        }
    }
}

/// Watches for a second agent of `twin`'s vehicle in `mission`: a task that ticks and, after a
/// freeze, asks the planner service's store for the vehicle's state. It ends with the guard
/// returned.
///
/// No subscriber on the vehicle's own state key: with one, under the load of 300 teams on two
/// cores, states of a few vehicles never reached the planner service (their records began
/// minutes into the mission; 3 to 4 teams in 300, every run; none without it). The store's copy
/// is the evidence; a twin that reaches only the team link is not seen.
pub fn watch(session: &zenoh::Session, fleet: &str, mission: &str, twin: Arc<Twin>) -> TaskGuard {
    *lock(&twin.mission) = mission.to_string();
    *lock(&twin.tick) = Instant::now();
    let key = keys::state(fleet, &twin.me);
    let session = session.clone();
    let task = tokio::spawn(async move {
        loop {
            tokio::time::sleep(TICK).await;
            let gap = {
                let mut tick = lock(&twin.tick);
                let gap = tick.elapsed();
                *tick = Instant::now();
                gap
            };
            if gap <= twin.freeze {
                continue;
            }
            twin.suspect.store(true, Ordering::SeqCst);
            tracing::warn!(
                vehicle = %twin.me,
                stopped_s = gap.as_secs_f64(),
                "this agent's process did not run for longer than a lease (stopped, or starved of CPU): checking that no other agent took its vehicle over before it says anything more"
            );
            let until = Instant::now() + CHECK;
            while Instant::now() < until && lock(&twin.verdict).is_none() {
                if let Ok(r) = crate::session::get_all::<VehicleState>(
                    &session,
                    &key,
                    None,
                    Duration::from_millis(500),
                )
                .await
                {
                    for (_, st) in r.ok {
                        twin.heard(st, "the planner service's store");
                    }
                }
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
            *lock(&twin.tick) = Instant::now();
            twin.suspect.store(false, Ordering::SeqCst);
            if let Some(why) = lock(&twin.verdict).clone() {
                tracing::error!(vehicle = %twin.me, why, "another agent runs this vehicle now: this one stops");
                twin.settled.notify_waiters();
                return;
            }
            tracing::info!(vehicle = %twin.me, "no other agent runs this vehicle: going on");
            twin.settled.notify_waiters();
        }
    });
    TaskGuard(task)
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use agcvg_shared::{Mode, Phase};

    fn state(t: f64, point: u32) -> VehicleState {
        VehicleState {
            mission: "m".into(),
            vehicle: "ugv1".into(),
            completed: 0,
            point: Some(point),
            t,
            x: 0.0,
            y: 0.0,
            mode: Mode::Cover,
            battery: 48.0,
            margin: None,
            phase: Phase::Executing,
            delay: 0.0,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        }
    }

    #[test]
    fn a_state_further_on_that_this_agent_did_not_publish_stops_it() {
        let twin = Twin::new("ugv1", Duration::from_secs(10));
        *lock(&twin.mission) = "m".into();
        // Before this agent's first state: a predecessor's, not a twin's.
        twin.heard(state(5.0, 3), "test");
        assert!(lock(&twin.verdict).is_none());
        twin.published(&state(10.0, 4));
        // Its own, heard back; one behind it; one of another vehicle or mission.
        twin.heard(state(10.0, 4), "test");
        twin.heard(state(8.0, 3), "test");
        let mut other = state(30.0, 9);
        other.vehicle = "ugv2".into();
        twin.heard(other.clone(), "test");
        other.vehicle = "ugv1".into();
        other.mission = "m2".into();
        twin.heard(other, "test");
        assert!(lock(&twin.verdict).is_none());
        assert!(!twin.suspect());
        twin.heard(state(30.0, 9), "test");
        let why = lock(&twin.verdict).clone().unwrap();
        assert!(
            why.contains("segment 0 point Some(9) at t = 30.0 s"),
            "{why}"
        );
        assert!(twin.suspect());
    }
}
