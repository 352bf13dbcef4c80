//! The planner service's store, as the agent reads it: a vehicle's stored state, and the
//! ground station's copy of the peer's state that the waits race against the peer itself,
//! asked in the background so that a store that does not answer (a frozen ground station
//! whose links stay open) holds no wait up longer than a pace.

use super::{progress_key, AgentError, Link, MALFORMED};
use crate::session::{get_all, get_until};
use agcvg_shared::{keys, VehicleState};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// How long a query of the store waits for its answer.
const STORE_TIMEOUT: Duration = Duration::from_secs(5);

/// The query of the ground station's copy of the peer's state under way, and its answer not
/// yet taken.
#[derive(Default)]
pub(super) struct StoreNews {
    in_flight: AtomicBool,
    answer: Mutex<Option<VehicleState>>,
    came: tokio::sync::Notify,
}

impl Link<'_> {
    /// The last state of `vehicle` in `mission` that the planner service stored, if any: the
    /// first answer of that mission ends the query (its final reply may come only at the
    /// timeout when the query found the service by two routes).
    pub async fn stored_state(
        &self,
        vehicle: &str,
        mission: &str,
    ) -> Result<Option<VehicleState>, AgentError> {
        let key = keys::state(&self.fleet, vehicle);
        let r = get_until::<VehicleState>(self.session, &key, None, STORE_TIMEOUT, |s| {
            s.mission == mission
        })
        .await
        .map_err(AgentError::Zenoh)?;
        for (key, e) in &r.malformed {
            if let Some(held) = MALFORMED.allow() {
                tracing::warn!(key, error = %e, held_back = held, "malformed state dropped");
            }
        }
        Ok(r.ok
            .into_iter()
            .map(|(_, s)| s)
            .find(|s| s.mission == mission))
    }

    /// Takes the peer's state from the planner service's store when it is newer than any this
    /// agent heard from the peer itself (the team link may be cut); whether it was.
    ///
    /// The query runs in a task of its own (one at a time), and this waits for its answer at
    /// most a pace ([`Link::pace`]): a ground station frozen with its links open (its token
    /// stays up until the lease) held every wait that asked it for the query's 5 s timeout
    /// before, 835 s of mission time at `scaled:167`, the vehicle standing meanwhile. An
    /// answer that comes later is taken by the next call.
    pub async fn news_from_store(&self) -> bool {
        // Not while the service is out of reach: a query then waits for its timeout.
        if !self.reaches("planner") {
            return false;
        }
        let came = self.store_news.came.notified();
        tokio::pin!(came);
        came.as_mut().enable();
        // An answer that came after its caller stopped waiting is news too; the next query
        // starts either way.
        let early = self.take_store_answer();
        self.ask_store();
        let st = match early {
            Some(st) => st,
            None => {
                let _ = tokio::time::timeout(self.pace, came).await;
                match self.take_store_answer() {
                    Some(st) => st,
                    None => return false,
                }
            }
        };
        let newer = {
            let last = self.last_peer.lock().unwrap_or_else(|e| e.into_inner());
            last.as_ref()
                .is_none_or(|(l, _)| progress_key(&st) > progress_key(l))
        };
        if newer {
            tracing::debug!(vehicle = %self.me, peer = %self.peer, t = st.t, "the peer's news came through the ground station");
            self.take_in(st);
        }
        newer
    }

    /// The store's answer that came and was not taken yet.
    fn take_store_answer(&self) -> Option<VehicleState> {
        self.store_news
            .answer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
    }

    /// Starts a query of the ground station's copy of the peer's state unless one is under way.
    fn ask_store(&self) {
        let news = self.store_news.clone();
        if news.in_flight.swap(true, Ordering::SeqCst) {
            return;
        }
        let session = self.session.clone();
        let key = keys::state(&self.fleet, &self.peer);
        let (me, mission) = (self.me.clone(), self.mission.clone());
        tokio::spawn(async move {
            let asked = tokio::time::Instant::now();
            let r = get_all::<VehicleState>(&session, &key, None, STORE_TIMEOUT).await;
            let st = r.ok().and_then(|r| {
                r.ok.into_iter()
                    .map(|(_, s)| s)
                    .find(|s| s.mission == mission)
            });
            tracing::trace!(vehicle = %me, took_ms = asked.elapsed().as_secs_f64() * 1e3, state = ?st.as_ref().map(|s| (s.completed, s.point, s.mode, s.t)), "the ground station's copy of the peer's state");
            if st.is_some() {
                *news.answer.lock().unwrap_or_else(|e| e.into_inner()) = st;
            }
            news.in_flight.store(false, Ordering::SeqCst);
            news.came.notify_waiters();
        });
    }
}
