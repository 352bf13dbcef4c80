//! The segment inbox: every segment sample this agent receives is checked (signature, decode,
//! key, mission instance and revision) and kept the moment it arrives, by the subscriber's own
//! callback. Nothing queues behind the executor: a flood of samples on a segment key (hundreds,
//! empty or replayed) costs a check each and never stalls the agent, which reads the segments
//! it needs from here whenever it needs them.
//!
//! Replays: a segment names its mission instance (`epoch`, made when the mission was first
//! planned) and revision, both under the signature. The inbox keeps the newest instance it
//! accepted and refuses a segment of an older one, and refuses a revision of a segment older
//! than the one it holds; each refusal is logged (at most one line a second).

use crate::security::Verifier;
use agcvg_shared::{decode, Segment};
use std::collections::BTreeMap;
use std::sync::Mutex;
use tokio::sync::Notify;
use zenoh::sample::Sample;

/// Warnings about refused segments: at most one a second for each kind of refusal (the rest
/// counted), so a flood of junk does not hide a replay behind it.
static REFUSED: [crate::session::Throttle; 4] = [
    crate::session::Throttle::new(),
    crate::session::Throttle::new(),
    crate::session::Throttle::new(),
    crate::session::Throttle::new(),
];

/// Why a segment sample is not taken in.
#[derive(Debug, thiserror::Error)]
pub enum Refused {
    /// Its signature does not verify.
    #[error("{0}")]
    Signature(#[from] crate::security::SecurityError),
    /// It does not decode, or a value in it is implausible.
    #[error("{0}")]
    Wire(#[from] agcvg_shared::WireError),
    /// What it says does not match the key it came on.
    #[error("{0}")]
    Key(String),
    /// It is older than what this agent already accepted: an earlier instance of the mission,
    /// or an earlier revision of the segment (a replay, or a put that came late).
    #[error("{0}")]
    Stale(String),
}

/// Takes in one segment sample: its signature checked first (when a mission key is known),
/// then decoded and checked, then matched against its key (`.../mission/<mission>/segment/
/// <vehicle>/<seq>`): a segment for another vehicle, mission or sequence number under this key
/// is refused.
pub fn accept_segment(
    verifier: Option<&Verifier>,
    key: &str,
    encoding: &str,
    bytes: &[u8],
    attachment: Option<&[u8]>,
) -> Result<Segment, Refused> {
    if let Some(v) = verifier {
        v.verify(key, bytes, attachment)?;
    }
    let s = decode::<Segment>(encoding, bytes)?;
    let parts: Vec<&str> = key.split('/').collect();
    let expected = match parts.as_slice() {
        ["agcvg", _, "mission", m, "segment", v, seq] => Some((*m, *v, *seq)),
        _ => None,
    };
    match expected {
        Some((m, v, seq)) if m == s.mission && v == s.vehicle && seq == s.seq.to_string() => Ok(s),
        _ => Err(Refused::Key(format!(
            "segment {} of {} in mission {} arrived on `{key}`",
            s.seq, s.vehicle, s.mission
        ))),
    }
}

/// The segments held: the newest mission instance accepted and its segments by seq.
#[derive(Debug, Default)]
pub struct Held {
    /// The newest mission instance accepted (`None` before the first segment).
    pub epoch: Option<u64>,
    /// Its segments, by seq (the highest revision of each).
    pub segments: BTreeMap<u32, Segment>,
}

impl Held {
    /// Keeps `seg` if it is not older than what is held: a newer mission instance replaces
    /// every segment of the older one; within an instance, a segment's revision may only grow
    /// (the same revision again is the same segment, signed once by the ground station).
    pub fn keep(&mut self, seg: Segment) -> Result<(), Refused> {
        match self.epoch {
            Some(e) if seg.epoch < e => {
                return Err(Refused::Stale(format!(
                    "segment {} of mission {} is of an earlier instance of the mission (planned at epoch {}, this agent runs {e})",
                    seg.seq, seg.mission, seg.epoch
                )))
            }
            Some(e) if seg.epoch > e => {
                tracing::info!(mission = %seg.mission, from = e, to = seg.epoch, "a newer instance of the mission: its segments replace the held ones");
                self.segments.clear();
            }
            _ => {}
        }
        self.epoch = Some(seg.epoch);
        if let Some(held) = self.segments.get(&seg.seq) {
            if seg.revision < held.revision {
                return Err(Refused::Stale(format!(
                    "segment {} of mission {} is of revision {}, this agent holds revision {}",
                    seg.seq, seg.mission, seg.revision, held.revision
                )));
            }
        }
        self.segments.insert(seg.seq, seg);
        Ok(())
    }
}

/// This agent's segments, filled by the subscriber's callback and by store queries, read by
/// the executor.
pub struct Inbox {
    me: String,
    verifier: Option<Verifier>,
    held: Mutex<Held>,
    /// Woken whenever a segment is kept.
    arrived: Notify,
}

impl Inbox {
    /// An empty inbox for vehicle `me`; with a verifier, only signed segments are taken.
    pub fn new(me: &str, verifier: Option<Verifier>) -> Inbox {
        Inbox {
            me: me.into(),
            verifier,
            held: Mutex::new(Held::default()),
            arrived: Notify::new(),
        }
    }

    /// [`accept_segment`] on a sample, with a (rate-limited) warning when it is refused.
    pub fn check(&self, s: &Sample) -> Option<Segment> {
        let bytes = s.payload().to_bytes();
        let attachment = s.attachment().map(|a| a.to_bytes().into_owned());
        let key = s.key_expr().as_str();
        match accept_segment(
            self.verifier.as_ref(),
            key,
            &s.encoding().to_string(),
            &bytes,
            attachment.as_deref(),
        ) {
            Ok(seg) => Some(seg),
            Err(e) => {
                refused(&self.me, key, &e);
                None
            }
        }
    }

    /// Checks a sample and keeps its segment (the subscriber's callback).
    pub fn offer(&self, s: &Sample) {
        if let Some(seg) = self.check(s) {
            self.keep(seg, s.key_expr().as_str());
        }
    }

    /// Keeps an accepted segment unless it is stale (logged), and wakes the waiters.
    pub fn keep(&self, seg: Segment, key: &str) {
        let kept = self
            .held
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .keep(seg);
        match kept {
            Ok(()) => self.arrived.notify_waiters(),
            Err(e) => refused(&self.me, key, &e),
        }
    }

    /// Segment `seq` if it is held and `pass` says it is the one wanted.
    pub fn get(&self, seq: u32, pass: impl Fn(&Segment) -> bool) -> Option<Segment> {
        self.held
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .segments
            .get(&seq)
            .filter(|s| pass(s))
            .cloned()
    }

    /// The mission instance held, if any segment is.
    pub fn epoch(&self) -> Option<u64> {
        self.held.lock().unwrap_or_else(|e| e.into_inner()).epoch
    }

    /// Waits until segment `seq` is held and `pass` says it is the one wanted, at most until
    /// `deadline` (`None`: for ever); `None` at the deadline.
    pub async fn wait_for(
        &self,
        seq: u32,
        pass: impl Fn(&Segment) -> bool,
        deadline: Option<tokio::time::Instant>,
    ) -> Option<Segment> {
        loop {
            // Registered before the look, so a segment kept in between still wakes it.
            let arrived = self.arrived.notified();
            tokio::pin!(arrived);
            arrived.as_mut().enable();
            if let Some(s) = self.get(seq, &pass) {
                return Some(s);
            }
            match deadline {
                Some(d) => {
                    if tokio::time::timeout_at(d, arrived).await.is_err() {
                        return self.get(seq, &pass);
                    }
                }
                None => arrived.await,
            }
        }
    }
}

/// Logs a refused segment, at most once a second for each kind of refusal.
fn refused(me: &str, key: &str, e: &Refused) {
    let kind = match e {
        Refused::Signature(_) => 0,
        Refused::Wire(_) => 1,
        Refused::Key(_) => 2,
        Refused::Stale(_) => 3,
    };
    if let Some(held) = REFUSED[kind].allow() {
        tracing::warn!(vehicle = %me, key, error = %e, held_back = held, "segment refused");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agcvg_shared::{TrackPoint, VehicleKind};

    fn seg(seq: u32, epoch: u64, revision: u32) -> Segment {
        Segment {
            mission: "m".into(),
            vehicle: "uav1".into(),
            kind: VehicleKind::Uav,
            seq,
            total: 3,
            epoch,
            revision,
            peer: "ugv1".into(),
            track: vec![TrackPoint {
                t: 0.0,
                x: 0.0,
                y: 0.0,
                mode: agcvg_shared::Mode::Docked,
            }],
            rendezvous: None,
            landing: 1.0,
            battery: 100.0,
            recharge: 10.0,
            sortie_start: None,
            uav_speed: 1.0,
        }
    }

    /// A replay of an earlier instance of the mission is refused, whatever its revision; an
    /// earlier revision of a held segment is refused; the same revision again and a newer one
    /// are kept.
    #[test]
    fn older_instances_and_revisions_are_refused() {
        let mut h = Held::default();
        h.keep(seg(0, 20, 0)).unwrap();
        h.keep(seg(1, 20, 1)).unwrap();
        assert!(matches!(h.keep(seg(0, 19, 5)), Err(Refused::Stale(_))));
        assert!(matches!(h.keep(seg(1, 20, 0)), Err(Refused::Stale(_))));
        h.keep(seg(1, 20, 1)).unwrap();
        h.keep(seg(1, 20, 2)).unwrap();
        assert_eq!(h.segments[&1].revision, 2);
        assert_eq!(h.epoch, Some(20));
    }

    /// A newer instance replaces every held segment of the older one.
    #[test]
    fn a_newer_instance_replaces_the_older() {
        let mut h = Held::default();
        h.keep(seg(0, 20, 0)).unwrap();
        h.keep(seg(1, 20, 3)).unwrap();
        h.keep(seg(0, 21, 0)).unwrap();
        assert_eq!(h.segments.len(), 1);
        assert_eq!(h.segments[&0].epoch, 21);
        assert!(h.keep(seg(1, 20, 3)).is_err());
    }

    /// A waiter is woken by a segment kept after it started waiting, and gives up at its
    /// deadline otherwise.
    #[tokio::test]
    async fn a_waiter_wakes_on_arrival_and_stops_at_its_deadline() {
        let inbox = std::sync::Arc::new(Inbox::new("uav1", None));
        let late = tokio::time::Instant::now() + std::time::Duration::from_millis(50);
        assert!(inbox.wait_for(1, |_| true, Some(late)).await.is_none());
        let i = inbox.clone();
        let waiter = tokio::spawn(async move { i.wait_for(1, |_| true, None).await });
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        inbox.keep(seg(1, 1, 0), "k");
        let got = tokio::time::timeout(std::time::Duration::from_secs(5), waiter)
            .await
            .expect("woken")
            .unwrap();
        assert_eq!(got.map(|s| s.seq), Some(1));
    }
}
