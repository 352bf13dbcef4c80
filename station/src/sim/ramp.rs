//! Agents started a window at a time: the next agent starts once fewer than the window of
//! those started have come up (their liveliness token seen by the router). A thousand agents
//! started at once on two cores starve the router's handshakes: over `quic/` a client whose
//! handshake is not answered within 30 s gives up, and zenoh's listener, which accepts one
//! connection at a time, then waits out that abandoned handshake with every client behind it
//! (500 teams failed 3 of 4 runs so, and again with the agents spread over 20 endpoints).

use agcvg_shared::keys;
use std::collections::HashSet;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::watch;

/// How long the window may stay full with no agent coming up before the next one is started
/// anyway (an agent that cannot connect at all is reported by its own patience, not here).
const STALL: Duration = Duration::from_secs(20);

/// Agents seen up, and how many of the started may be still coming up.
pub(crate) struct Ramp {
    up: Arc<Mutex<HashSet<String>>>,
    window: usize,
    _tokens: zenoh::pubsub::Subscriber<()>,
}

impl Ramp {
    /// Watches `fleet`'s agents' tokens on the router's `session`; `window` agents may be
    /// coming up at once (0: no limit).
    pub(crate) async fn new(
        session: &zenoh::Session,
        fleet: &str,
        window: usize,
    ) -> Result<Ramp, super::SimError> {
        let up = Arc::new(Mutex::new(HashSet::new()));
        let seen = up.clone();
        let tokens = session
            .liveliness()
            .declare_subscriber(keys::alive_all(fleet))
            .history(true)
            .callback(move |s: zenoh::sample::Sample| {
                if s.kind() != zenoh::sample::SampleKind::Put {
                    return;
                }
                let Some(id) = s.key_expr().as_str().rsplit('/').next() else {
                    return;
                };
                if id != "planner" {
                    let mut up = seen.lock().unwrap_or_else(|e| e.into_inner());
                    up.insert(id.to_string());
                }
            })
            .await
            .map_err(|e| super::SimError::Zenoh(e.to_string()))?;
        Ok(Ramp {
            up,
            window,
            _tokens: tokens,
        })
    }

    /// Agents seen up so far (those done since count too).
    pub(crate) fn up(&self) -> usize {
        self.up.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Waits until another agent may start, `started` of them started so far: fewer than the
    /// window are still coming up, or none came up for [`STALL`] (said once per stall), or
    /// the run is interrupted.
    pub(crate) async fn room(&self, started: usize, interrupt: &watch::Receiver<bool>) {
        if self.window == 0 {
            return;
        }
        let mut last = self.up();
        let mut since = tokio::time::Instant::now();
        loop {
            let up = self.up();
            if started < up + self.window || *interrupt.borrow() {
                return;
            }
            if up != last {
                (last, since) = (up, tokio::time::Instant::now());
            }
            if since.elapsed() >= STALL {
                tracing::warn!(
                    started,
                    up,
                    window = self.window,
                    stalled_s = STALL.as_secs(),
                    "no agent came up for a while: starting the next one anyway"
                );
                return;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}
