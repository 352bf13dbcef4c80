//! Waiting for the peer: a vehicle at a point goes on once the peer's news says it may.

use super::Executor;
use agcvg_shared::{Point, VehicleState};
use std::time::Duration;

/// What a wait for the peer ([`Executor::await_peer`]) says: while it waits past the planned
/// moment, when the peer was late, and when it gives up.
pub(super) struct PeerWait<'a> {
    pub(super) waiting: &'a str,
    pub(super) late: &'a str,
    pub(super) gave_up: &'a str,
    /// Where this vehicle stands while it waits, said again every round (the link's pace, at
    /// least 100 ms) when the peer waits for this one too: at the mission's start each says it
    /// stands there once, and a peer that came up after the first word, or a ground station
    /// that lost its store, heard nothing from either, each waiting for the other (chaos seed
    /// 99991 run 68: 60 s of wall time, the service killed at the start, 15000 s of mission
    /// time at `scaled:250`).
    pub(super) again: Option<Point>,
}

impl Executor<'_> {
    /// Waits (wall clock, at most the patience, 60 s without one) for the peer's news to say
    /// what `w` waits for, at point `point` planned for mission time `planned`. `ready` reads
    /// the peer's newest state and says `Some` when this vehicle may go on, with the peer's
    /// delay to take when the peer was late. No news of the peer at all (this agent just
    /// started again, and neither the peer nor the store has been heard yet) is no news to go
    /// on with: the wait goes on, asking the store every round. Before, one unanswered ask was
    /// taken for "nothing to wait for": a UGV started again with its UAV on board went on with
    /// its own delay, 12 ms of mission time before the UAV's take-off ended (the UAV's agent
    /// came up 0.4 ms of wall time later; chaos in CI, seed 11 run 10, both agents killed).
    /// Says once when the wait runs past the planned moment by more than the news' lag; asks
    /// the store for the peer's state whenever its own news is older than the link's pace (a
    /// mission second, within 20 to 500 ms of wall time: [`link::Link::pace`]; the team link
    /// may be cut).
    pub(super) async fn await_peer(
        &mut self,
        w: PeerWait<'_>,
        point: usize,
        planned: f64,
        mut ready: impl FnMut(&VehicleState) -> Option<Option<f64>>,
    ) {
        let me = self.link.me().to_string();
        let limit = self.patience.unwrap_or(Duration::from_secs(60));
        let start = tokio::time::Instant::now();
        let mut said = false;
        let every = self.link.pace().max(Duration::from_millis(100));
        let mut told = tokio::time::Instant::now();
        loop {
            // The operator's end: the caller ends the mission.
            if self.ending() {
                return;
            }
            if let Some(pos) = w.again.filter(|_| told.elapsed() >= every) {
                told = tokio::time::Instant::now();
                if let Err(e) = self.say_standing(pos).await {
                    tracing::warn!(vehicle = me, error = %e, "could not say where it stands");
                }
            }
            let news = self.link.peer_news();
            if let Some(delay) = news.as_ref().and_then(|(st, _)| ready(st)) {
                if let Some(d) = delay.filter(|d| *d > self.progress.delay + agcvg_shared::TIME_EPS)
                {
                    tracing::warn!(vehicle = me, late = d - self.progress.delay, "{}", w.late);
                    self.progress.delay = d;
                }
                return;
            }
            let waited = start.elapsed();
            if waited >= limit {
                tracing::warn!(
                    vehicle = me,
                    waited_s = waited.as_secs_f64(),
                    "{}",
                    w.gave_up
                );
                return;
            }
            let late = self.clock.now() - (planned + self.progress.delay);
            if late > 2.0 * crate::clock::lag(self.clock.as_ref()) + 1.0
                && !std::mem::replace(&mut said, true)
            {
                tracing::info!(vehicle = me, point, "{}", w.waiting);
            }
            if news.as_ref().is_none_or(|(_, age)| *age > self.link.pace()) {
                let _ = self.link.news_from_store().await;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}
