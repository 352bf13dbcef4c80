//! The planner service's store, as the agent reads it: a vehicle's stored state, and the
//! ground station's copy of the peer's state that the waits race against the peer itself,
//! asked in the background so that a store that does not answer (a frozen ground station
//! whose links stay open) holds no wait up longer than a pace.

use super::{further_than, AgentError, Link, MALFORMED};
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
            last.as_ref().is_none_or(|(l, _)| further_than(&st, l))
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

#[cfg(test)]
mod tests {
    use super::super::Book;
    use super::*;
    use crate::clock::ScaledClock;
    use agcvg_shared::{encode, Message, Mode, Phase};
    use std::sync::Arc;

    /// The UGV at rendezvous 5's point: first the point's own state, then the arrival's (the
    /// same point and time).
    fn at_point(phase: Phase) -> VehicleState {
        VehicleState {
            mission: "m".into(),
            vehicle: "ugv1".into(),
            completed: 5,
            point: Some(95),
            t: 1760.0,
            x: 162.7,
            y: 89.2,
            mode: Mode::Wait,
            battery: 0.0,
            margin: None,
            phase,
            delay: 0.4,
            executed: vec![],
            rendezvous: vec![],
            start_ms: None,
            commands: Vec::new(),
        }
    }

    /// Asks the ground station's copy until it is news, for at most 10 s (a few ms here).
    async fn news_within(link: &Link<'_>) -> bool {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
        while tokio::time::Instant::now() < deadline {
            if link.news_from_store().await {
                return true;
            }
        }
        false
    }

    /// A real zenoh session in which a queryable plays the ground station's copy of the UGV's
    /// state: the UAV's link reads the point's state from it, then the arrival's at the same
    /// point and time (which the old rule, a later point or time only, took for no news: the
    /// UAV hovered at the rendezvous with its UGV there), and never goes back from the arrival
    /// to the point's state.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn the_arrival_said_at_the_point_already_read_is_news_from_the_store() {
        let loopback = crate::session::Endpoints {
            mode: "peer".into(),
            connect: vec![],
            listen: vec!["tcp/127.0.0.1:0".into()],
        };
        let c = crate::session::zenoh_config(&loopback, None).expect("config");
        let session = zenoh::open(c).await.expect("session");
        let served = Arc::new(Mutex::new(at_point(Phase::Executing)));
        let _planner = session
            .liveliness()
            .declare_token(keys::alive("f", "planner"))
            .await
            .expect("token");
        let copy = session
            .declare_queryable(keys::state("f", "ugv1"))
            .await
            .expect("queryable");
        let serving = served.clone();
        let _store = tokio::spawn(async move {
            while let Ok(q) = copy.recv_async().await {
                let st = serving.lock().expect("served").clone();
                let _ = q
                    .reply(q.key_expr().clone(), encode(&st))
                    .encoding(VehicleState::encoding())
                    .await;
            }
        });
        let mut link = Link::open(
            &session,
            "f",
            "uav1",
            Duration::from_secs(1),
            None,
            Duration::from_secs(10),
        )
        .await
        .expect("link");
        let book = Arc::new(Mutex::new(Book::default()));
        let clock = Arc::new(ScaledClock::new(1700.0, 1.0));
        let orders = Arc::new(Mutex::new(crate::executor::orders::Orders::new(
            "m",
            agcvg_shared::VehicleKind::Uav,
            false,
        )));
        link.join("m", "ugv1", book, orders, clock, None)
            .await
            .expect("join");
        let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
        while !link.reaches("planner") && tokio::time::Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert!(link.reaches("planner"), "the ground station's token");

        assert!(news_within(&link).await, "the point's state");
        let phase = |link: &Link<'_>| link.peer_news().map(|(st, _)| st.phase);
        assert_eq!(phase(&link), Some(Phase::Executing));

        let arrived = Phase::AtRendezvous {
            index: 5,
            arrival: 1760.0,
        };
        *served.lock().expect("served") = at_point(arrived);
        assert!(
            news_within(&link).await,
            "the arrival at the point already read"
        );
        assert_eq!(phase(&link), Some(arrived));

        // The point's state again (an older copy): not news, and the arrival stays the newest.
        *served.lock().expect("served") = at_point(Phase::Executing);
        for _ in 0..5 {
            assert!(!link.news_from_store().await);
        }
        assert_eq!(phase(&link), Some(arrived));
    }
}
