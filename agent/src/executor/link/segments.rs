//! The link's segments: this vehicle's, waited for in the inbox and fetched from the planner
//! service's store, the fleet's rosters, and the peer's (fetched, kept for when the service is
//! out of reach).

use super::{z, Link};
use crate::executor::AgentError;
use agcvg_shared::{keys, Segment};
use std::time::Duration;

impl Link<'_> {
    /// Every segment answering `key` that [`accept_segment`] takes (the others are refused
    /// with a warning).
    async fn get_segments(&self, key: &str) -> Result<Vec<Segment>, AgentError> {
        let replies = self
            .session
            .get(key)
            .timeout(SEGMENT_TIMEOUT)
            .await
            .map_err(z)?;
        let mut out = Vec::new();
        let t0 = std::time::Instant::now();
        while let Ok(reply) = replies.recv_async().await {
            let Ok(s) = reply.result() else {
                tracing::debug!(
                    key,
                    after_ms = t0.elapsed().as_millis() as u64,
                    "segment error reply"
                );
                continue;
            };
            tracing::debug!(
                key,
                after_ms = t0.elapsed().as_millis() as u64,
                "segment reply"
            );
            if let Some(seg) = self.inbox.check(s) {
                out.push(seg);
            }
        }
        tracing::debug!(
            key,
            after_ms = t0.elapsed().as_millis() as u64,
            n = out.len(),
            "segment query done"
        );
        Ok(out)
    }

    /// Segment `seq` of this vehicle, waiting for it up to `patience`.
    pub async fn next_segment(
        &mut self,
        seq: u32,
        patience: Option<Duration>,
    ) -> Result<Segment, AgentError> {
        let deadline = patience.map(|p| tokio::time::Instant::now() + p);
        self.inbox
            .wait_for(seq, |_| true, deadline)
            .await
            .ok_or_else(|| AgentError::Timeout(format!("segment {seq}")))
    }

    /// Asks the store for this vehicle's segments and takes them in.
    pub(super) async fn fetch_stored(&mut self) -> Result<(), AgentError> {
        let key = keys::segments_of(&self.fleet, &self.me);
        for s in self.get_segments(&key).await? {
            let key = keys::segment(&self.fleet, &s.mission, &s.vehicle, s.seq);
            self.inbox.keep(s, &key);
        }
        Ok(())
    }

    /// Segment `seq` of a revision above `above` (the ground station planned the rest of the
    /// mission again), waiting up to `limit` for it: `None` when none came (no ground station,
    /// or it could not plan the rest).
    pub async fn revised_segment(
        &mut self,
        seq: u32,
        above: u32,
        limit: Duration,
    ) -> Result<Option<Segment>, AgentError> {
        let deadline = tokio::time::Instant::now() + limit;
        let newer = |s: &Segment| s.revision > above;
        loop {
            // The store too, every 2 s: a put may have been missed on a link that came back.
            let step = (tokio::time::Instant::now() + Duration::from_secs(2)).min(deadline);
            if let Some(s) = self.inbox.wait_for(seq, newer, Some(step)).await {
                return Ok(Some(s));
            }
            if tokio::time::Instant::now() >= deadline {
                return Ok(None);
            }
            self.fetch_stored().await?;
        }
    }

    /// Segment 0, waiting up to `patience`; asking the store again after 50 ms, then twice as
    /// long each time up to every 2 s, and checking that some mission of the fleet names this
    /// vehicle (an agent with a wrong `--vehicle` says so instead of waiting for ever). A
    /// peer-mode session opens before its links do: a restarted agent's first query may go
    /// nowhere, and each second it waits is a second its vehicle hovers.
    pub async fn first_segment(
        &mut self,
        patience: Option<Duration>,
    ) -> Result<Segment, AgentError> {
        let deadline = patience.map(|p| tokio::time::Instant::now() + p);
        let mut next_step = Duration::from_millis(50);
        loop {
            let mut step = next_step;
            next_step = (next_step * 2).min(Duration::from_secs(2));
            if let Some(d) = deadline {
                step = step.min(d.saturating_duration_since(tokio::time::Instant::now()));
            }
            match self.next_segment(0, Some(step)).await {
                Ok(s) => return Ok(s),
                Err(AgentError::Timeout(_)) => {}
                Err(e) => return Err(e),
            }
            // Ask the store again: a peer-mode session opens before its links do, so the
            // first query may have gone nowhere (and a service may have come up since).
            self.fetch_stored().await?;
            if let Some(s) = self.inbox.get(0, |_| true) {
                return Ok(s);
            }
            let known = self.fleet_vehicles().await?;
            if !known.is_empty() && !known.iter().any(|v| v == &self.me) {
                return Err(AgentError::UnknownVehicle {
                    vehicle: self.me.clone(),
                    known: known.join(", "),
                });
            }
            if deadline.is_some_and(|d| tokio::time::Instant::now() >= d) {
                return Err(AgentError::Timeout("segment 0".into()));
            }
        }
    }

    /// The vehicles the planner service has missions for (from every mission's roster, which
    /// the access control lets every vehicle read).
    async fn fleet_vehicles(&self) -> Result<Vec<String>, AgentError> {
        let replies = self
            .session
            .get(keys::rosters(&self.fleet))
            .timeout(Duration::from_secs(5))
            .await
            .map_err(z)?;
        let mut v = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            let Ok(s) = reply.result() else { continue };
            let text = String::from_utf8_lossy(&s.payload().to_bytes()).into_owned();
            v.extend(
                text.split(',')
                    .filter(|id| keys::check_id(id).is_ok())
                    .map(String::from),
            );
        }
        v.sort();
        v.dedup();
        Ok(v)
    }

    /// Fetches the peer's segments from the seq of `mine` on in the background, for
    /// [`Link::peer_segment`] to find at hand when it matters (at the take-off and the
    /// rendezvous point, where a query to a service going away, or frozen with its links up,
    /// would wait for its timeout, 5 s, with the UAV hovering: 90 s of mission time at
    /// `scaled:18`, chaos `service-frozen`). Every later segment comes with the first fetch, so
    /// the service is asked again only after a plan of the rest (a newer revision). It asks
    /// whether or not the service's token is in yet (at the mission's first segment it may not
    /// be): a query that finds nobody costs nothing but its task.
    pub fn prefetch_peer_segment(&self, mine: &Segment) {
        if self.peer.is_empty() || self.peer_segment_at_hand(mine).is_some() {
            return;
        }
        let key = keys::segments_in(&self.fleet, &self.mission, &self.peer);
        let (session, inbox, cache) = (
            self.session.clone(),
            self.inbox.clone(),
            self.peer_segments.clone(),
        );
        let (from, at_least) = (mine.seq, (mine.epoch, mine.revision));
        let task = tokio::spawn(async move {
            let Ok(replies) = session.get(&key).timeout(SEGMENT_TIMEOUT).await else {
                return;
            };
            while let Ok(reply) = replies.recv_async().await {
                let Some(seg) = reply.result().ok().and_then(|s| inbox.check(s)) else {
                    continue;
                };
                if seg.seq < from || (seg.epoch, seg.revision) < at_least {
                    continue;
                }
                let mut c = cache.lock().unwrap_or_else(|e| e.into_inner());
                if c.get(&seg.seq)
                    .is_none_or(|h| (h.epoch, h.revision) < (seg.epoch, seg.revision))
                {
                    c.insert(seg.seq, seg);
                }
            }
        });
        *self.prefetching.lock().unwrap_or_else(|e| e.into_inner()) =
            Some(crate::session::TaskGuard(task));
    }

    /// The peer's segment of the same seq as `mine`, if a copy of its mission instance and
    /// revision (or newer) is at hand: no query, so no wait.
    pub fn peer_segment_at_hand(&self, mine: &Segment) -> Option<Segment> {
        self.peer_segments
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&mine.seq)
            .filter(|s| (s.epoch, s.revision) >= (mine.epoch, mine.revision))
            .cloned()
    }

    /// The peer's segment of the same seq as `mine` (this vehicle's), from the planner
    /// service's store.
    ///
    /// A copy fetched before is taken without asking when it is of `mine`'s mission instance
    /// and revision or newer (a plan of the rest gives both vehicles' segments from the same
    /// point on the same revision; before it, they are the same as fetched): a query to a
    /// service that is going away (its link kept until the lease) waits for its timeout, 5 s,
    /// the vehicle hovering meanwhile. While the service is out of reach no query is made: the
    /// copy fetched last time is used, if any.
    pub async fn peer_segment(&self, mine: &Segment) -> Result<Segment, AgentError> {
        let seq = mine.seq;
        let key = keys::segment(&self.fleet, &self.mission, &self.peer, seq);
        let cached = || {
            self.peer_segments
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .get(&seq)
                .cloned()
        };
        if let Some(s) = self.peer_segment_at_hand(mine) {
            return Ok(s);
        }
        if !self.reaches("planner") {
            return cached().ok_or_else(|| {
                AgentError::Protocol(format!(
                    "the planner service is out of reach: no segment {seq} of {}",
                    self.peer
                ))
            });
        }
        // Of the mission instance this agent runs (or a newer one), not a replay of an older.
        let epoch = self.inbox.epoch();
        let fetched = self
            .get_segments(&key)
            .await?
            .into_iter()
            .find(|s| epoch.is_none_or(|e| s.epoch >= e));
        match fetched {
            Some(s) => {
                self.peer_segments
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .insert(seq, s.clone());
                Ok(s)
            }
            None => cached().ok_or_else(|| {
                AgentError::Protocol(format!(
                    "the planner service has no segment {seq} of {} ({key})",
                    self.peer
                ))
            }),
        }
    }
}

/// How long a query for segments waits for the store's replies.
const SEGMENT_TIMEOUT: Duration = Duration::from_secs(5);
