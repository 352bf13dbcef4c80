//! What this agent sees of its peer and the planner service: the liveliness tokens its
//! subscribers last heard (each on its exact key, as the access control allows), since when it
//! sees neither (the link-loss action's clock), and when the peer's tokens went and came back.

/// The tokens this agent sees of its peer and the planner service, since when it sees
/// neither, and when the peer's tokens last went and came back.
#[derive(Default)]
pub(super) struct Contact {
    pub(super) up: std::collections::BTreeSet<String>,
    pub(super) lost_since: Option<tokio::time::Instant>,
    /// Since when neither the peer's token nor the service's `seen` of it is up.
    pub(super) peer_gone_at: Option<tokio::time::Instant>,
    /// When one of them came back after both had gone (while this agent reached the service).
    pub(super) peer_back_at: Option<tokio::time::Instant>,
    /// Whether this agent reached no one at some moment while the peer's tokens were gone.
    pub(super) cut_off: bool,
}

impl Contact {
    /// Token `key` heard up (`up`) or gone; `watched` are the peer's token, the planner's and
    /// the service's `seen` of the peer. Returns whether `key` is one of them.
    pub(super) fn heard(&mut self, watched: &[String; 3], key: &str, up: bool) -> bool {
        if !watched.iter().any(|w| w == key) {
            return false;
        }
        if up {
            self.up.insert(key.to_string());
        } else {
            self.up.remove(key);
        }
        if self.up.is_empty() {
            self.lost_since
                .get_or_insert_with(tokio::time::Instant::now);
        } else {
            self.lost_since = None;
        }
        // The peer's own token or the service's `seen` of it: gone, or back after a loss.
        let peer_up = self.up.contains(&watched[0]) || self.up.contains(&watched[2]);
        match (peer_up, self.peer_gone_at.is_some()) {
            (false, false) => {
                self.peer_gone_at = Some(tokio::time::Instant::now());
                self.cut_off = false;
            }
            (true, true) => {
                self.peer_gone_at = None;
                // Only the peer's own comeback (this agent reached the service all along):
                // after this agent's own links were down, the peer just came back in view.
                if !self.cut_off {
                    self.peer_back_at = Some(tokio::time::Instant::now());
                }
            }
            _ => {}
        }
        if self.up.is_empty() && self.peer_gone_at.is_some() {
            self.cut_off = true;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watched() -> [String; 3] {
        ["alive/ugv1", "alive/planner", "seen/ugv1"].map(String::from)
    }

    /// The peer gone while the service is in view is a peer gone, and its token back is a
    /// comeback; every token gone is a lost link, and the peer seen again after it is not a
    /// comeback (this agent was the one cut off); other tokens are not this agent's business.
    #[tokio::test]
    async fn tokens_make_the_link_and_the_peer() {
        let w = watched();
        let mut c = Contact::default();
        assert!(!c.heard(&w, "alive/uav9", true));
        c.heard(&w, "alive/planner", true);
        c.heard(&w, "alive/ugv1", true);
        assert!(c.lost_since.is_none() && c.peer_gone_at.is_none());
        c.heard(&w, "alive/ugv1", false);
        assert!(c.peer_gone_at.is_some() && c.lost_since.is_none());
        c.heard(&w, "alive/ugv1", true);
        assert!(c.peer_gone_at.is_none() && c.peer_back_at.is_some());
        c.peer_back_at = None;
        c.heard(&w, "alive/ugv1", false);
        c.heard(&w, "alive/planner", false);
        assert!(c.lost_since.is_some() && c.cut_off);
        c.heard(&w, "alive/planner", true);
        c.heard(&w, "alive/ugv1", true);
        assert!(c.lost_since.is_none() && c.peer_back_at.is_none());
    }
}
