//! Asking the peer: a rendezvous wait's queries, its state stream and the ground station's
//! copy of its state, raced; what each says, read by the wait's `want`.

use super::{sample_bytes, AgentError, Link, Offset, PeerView, MALFORMED};
use crate::session::get_until;
use agcvg_shared::keys;
use agcvg_shared::{decode, encode, Ask, Message, RendezvousQuery, RendezvousReply, VehicleState};
use std::time::Duration;
use zenoh::sample::Sample;

impl Link<'_> {
    /// Every reply of the peer's rendezvous queryable to `ask`.
    async fn ask(&self, ask: Ask) -> Result<Vec<RendezvousReply>, AgentError> {
        let q = RendezvousQuery {
            mission: self.mission.clone(),
            from: self.me.clone(),
            ask,
        };
        let key = keys::rendezvous(&self.fleet, &self.peer);
        let payload = Some((encode(&q), RendezvousQuery::encoding()));
        let asked = self.offset.now();
        let r = get_until(
            self.session,
            &key,
            payload,
            ASK_TIMEOUT,
            |r: &RendezvousReply| r.ask == ask,
        )
        .await
        .map_err(AgentError::Zenoh)?;
        for (_, e) in &r.malformed {
            if let Some(held) = MALFORMED.allow() {
                tracing::warn!(error = %e, held_back = held, "malformed rendezvous reply dropped");
            }
        }
        let ok: Vec<RendezvousReply> =
            r.ok.into_iter()
                .map(|(_, r)| r)
                .filter(|r| r.ask == ask)
                .collect();
        if let (Some(asked), Some(came), Some(r)) = (asked, self.offset.now(), ok.last()) {
            self.offset.sample(&self.me, &self.peer, r.now, asked, came);
        }
        Ok(ok)
    }

    /// The tightest measurement so far of the peer's mission clock against this one's.
    pub fn clock_offset(&self) -> Option<Offset> {
        self.offset.best()
    }

    /// Waits for the peer to say what `want` looks for about rendezvous `index`: asked by
    /// query, then learnt from its state stream, asking again every half second. Returns the
    /// answer and whether this agent had to wait for it (the peer's clock then reads about the
    /// same).
    pub async fn ask_peer<T>(
        &self,
        index: u32,
        patience: Option<Duration>,
        want: impl Fn(PeerView<'_>) -> Option<T>,
    ) -> Result<(T, bool), AgentError> {
        let deadline = patience.map(|p| tokio::time::Instant::now() + p);
        let mut waited = false;
        let states = self.peer_states.as_ref().expect("joined a mission");
        loop {
            // What the peer's stream said already (it may have arrived first and stands, saying
            // nothing more): found without a query, which a route through a router that is
            // gone holds up until its timeout.
            let _ = self.peer_news();
            if let Some(v) = self.in_backlog(&want) {
                return Ok((v, waited));
            }
            let replies = match self.first_word(index, &want).await? {
                Heard::Said(v, waited_for) => return Ok((v, waited || waited_for)),
                Heard::Replies(r) => r,
            };
            for r in replies {
                if let Some(v) = want(PeerView::Reply(&r)) {
                    return Ok((v, waited));
                }
            }
            // Not yet: read what the peer reports (for a round of the pace), then ask again.
            let round = tokio::time::Instant::now() + self.pace;
            let round = match deadline {
                Some(d) => {
                    if tokio::time::Instant::now() >= d {
                        return Err(AgentError::Timeout(format!(
                            "{} at rendezvous {index}",
                            self.peer
                        )));
                    }
                    round.min(d)
                }
                None => round,
            };
            waited = true;
            // The ground station's copy of the peer's state (the team link may be cut), asked
            // while the stream is read: a query to a ground station that is going away (its
            // link kept until the lease) waits for its timeout.
            let store = self.news_from_store();
            tokio::pin!(store);
            let mut store_done = false;
            loop {
                tokio::select! {
                    _ = &mut store, if !store_done => {
                        store_done = true;
                        // What was taken off the stream before (by the failsafe, the store, an
                        // earlier wait), read without taking it: the peer may have said it and
                        // gone on, its queryable with it (a UGV that finished and left).
                        if let Some(v) = self.in_backlog(&want) {
                            // Said before this round: it tells nothing of the peer's clock now.
                            return Ok((v, false));
                        }
                    }
                    s = tokio::time::timeout_at(round, states.recv_async()) => match s {
                        Ok(Ok(s)) => {
                            if let Some(v) = self.stream_hit(&s, &want) {
                                return Ok((v, true));
                            }
                        }
                        _ => break,
                    },
                }
            }
        }
    }

    /// The first word of the peer about rendezvous `index` in a round of asking: the replies
    /// to a query, or what `want` looks for as its state stream or the ground station's copy
    /// of its state said it meanwhile (with whether it came while this agent waited).
    ///
    /// A query lost on the way (a team link black-holed, a vehicle cut off for an instant) is
    /// asked again every [`Link::pace`] while the first is still out (at most [`MAX_ASKS`]
    /// at once), and the ground station's copy is asked every pace too: a lost
    /// query holds the wait up one pace, not its whole timeout ([`ASK_TIMEOUT`] is 380 s of
    /// mission time at scaled:759).
    async fn first_word<T>(
        &self,
        index: u32,
        want: &impl Fn(PeerView<'_>) -> Option<T>,
    ) -> Result<Heard<T>, AgentError> {
        use futures_util::stream::{FuturesUnordered, StreamExt};
        let states = self.peer_states.as_ref().expect("joined a mission");
        let mut asks = FuturesUnordered::new();
        asks.push(self.ask(Ask::Rendezvous(index)));
        let start = tokio::time::Instant::now();
        let mut again = tokio::time::interval_at(start + self.pace, self.pace);
        again.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let store = self.store_after(self.pace);
        tokio::pin!(store);
        loop {
            tokio::select! {
                Some(r) = asks.next() => return Ok(Heard::Replies(r?)),
                _ = again.tick(), if self.wall && asks.len() < MAX_ASKS => {
                    asks.push(self.ask(Ask::Rendezvous(index)));
                }
                _ = &mut store, if self.wall => {
                    if let Some(v) = self.in_backlog(want) {
                        // Said before it was asked: nothing of the peer's clock now.
                        return Ok(Heard::Said(v, false));
                    }
                    store.set(self.store_after(self.pace));
                }
                s = states.recv_async() => match s {
                    Ok(s) => {
                        if let Some(v) = self.stream_hit(&s, want) {
                            return Ok(Heard::Said(v, true));
                        }
                    }
                    // The stream is gone (the session closes): the queries out say the rest.
                    Err(_) => {
                        return match asks.next().await {
                            Some(r) => Ok(Heard::Replies(r?)),
                            None => Ok(Heard::Replies(Vec::new())),
                        };
                    }
                },
            }
        }
    }

    /// The ground station's copy of the peer's state, taken in ([`Link::news_from_store`])
    /// `after` from now.
    async fn store_after(&self, after: Duration) -> bool {
        tokio::time::sleep(after).await;
        self.news_from_store().await
    }

    /// A sample of the peer's state stream, taken in (kept for the waits to come: a state this
    /// wait does not look for may be what the next looks for); what `want` makes of it.
    fn stream_hit<T>(&self, s: &Sample, want: &impl Fn(PeerView<'_>) -> Option<T>) -> Option<T> {
        let (enc, bytes) = sample_bytes(s);
        match decode::<VehicleState>(&enc, &bytes) {
            Ok(st) if st.mission == self.mission => {
                let hit = view(&st, want, self.wall);
                self.take_in(st);
                hit
            }
            Ok(_) => None,
            Err(e) => {
                if let Some(held) = MALFORMED.allow() {
                    tracing::warn!(error = %e, held_back = held, "malformed peer state dropped");
                }
                None
            }
        }
    }

    /// The first of the peer's states taken off the stream so far that `want` looks for.
    fn in_backlog<T>(&self, want: &impl Fn(PeerView<'_>) -> Option<T>) -> Option<T> {
        self.backlog
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .find_map(|st| view(st, want, self.wall))
    }
}

/// What `want` makes of a state of the peer: of its phase, else (on a wall clock) of where it
/// is.
fn view<T>(st: &VehicleState, want: &impl Fn(PeerView<'_>) -> Option<T>, wall: bool) -> Option<T> {
    let by_phase = want(PeerView::State(&st.phase));
    match wall {
        true => by_phase.or_else(|| want(PeerView::Progress(st))),
        false => by_phase,
    }
}

/// How long a rendezvous query waits for the peer: it answers within a round trip; a query that
/// goes nowhere (a cut team link) must not hold a rendezvous wait up longer than a round of it.
pub(super) const ASK_TIMEOUT: Duration = Duration::from_millis(500);

/// Rendezvous queries out at once in a round of asking ([`Link::first_word`]).
const MAX_ASKS: usize = 8;

/// How often a rendezvous wait asks the peer again on a clock of `rate` mission seconds per
/// wall second: every mission second, within 20 ms (a loopback round trip with room to spare)
/// and [`ASK_TIMEOUT`] (a real clock: the pace of a wait before this).
pub(super) fn pace(rate: f64) -> Duration {
    if rate.is_nan() || rate <= 0.0 {
        return ASK_TIMEOUT;
    }
    Duration::from_secs_f64((1.0 / rate).clamp(0.02, ASK_TIMEOUT.as_secs_f64()))
}

/// The first word of the peer in a round of asking ([`Link::first_word`]).
enum Heard<T> {
    /// What the wait looks for, and whether it came while this agent waited.
    Said(T, bool),
    /// The replies of the first query to come back.
    Replies(Vec<RendezvousReply>),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wait_asks_again_every_mission_second_within_a_round_trip_and_the_timeout() {
        // A virtual clock (no message takes mission time) and a real one: half a second.
        assert_eq!(pace(0.0), ASK_TIMEOUT);
        assert_eq!(pace(1.0), ASK_TIMEOUT);
        assert_eq!(pace(f64::NAN), ASK_TIMEOUT);
        // scaled:31: a mission second is 32 ms of wall time.
        let p = pace(31.0).as_secs_f64();
        assert!((p - 1.0 / 31.0).abs() < 1e-9, "{p}");
        // scaled:759: no faster than 20 ms (15 s of mission time), not 380 s.
        assert_eq!(pace(759.0), Duration::from_millis(20));
    }
}
