//! States the durable store could not take (a full disk, an I/O error): held in memory in the
//! order they came, and logged when the store takes writes again. The mission goes on
//! meanwhile (the service is the fleet's router; exiting for its own disk would leave the
//! agents without it), and the log says so loudly, at most every few seconds.

use crate::durable::{Durable, DurableError};
use std::time::{Duration, Instant};

/// How often a store that failed is tried again while states wait (each try opens it again).
const RETRY: Duration = Duration::from_secs(1);

/// How often the warning about a store that takes no writes is said again.
const WARN_EVERY: Duration = Duration::from_secs(3);

/// Where states are logged: the durable store (a trait so the backlog's order is tested
/// against a disk that fills up on demand).
pub(super) trait Sink {
    /// One state; on disk when this returns with `sync`.
    fn log(&self, mission: &str, seq: u64, bytes: &[u8], sync: bool) -> Result<(), DurableError>;
    /// Several, in one transaction, on disk when this returns.
    fn log_all(&self, states: &[(&str, u64, &[u8])]) -> Result<(), DurableError>;
}

impl Sink for Durable {
    fn log(&self, mission: &str, seq: u64, bytes: &[u8], sync: bool) -> Result<(), DurableError> {
        Durable::log(self, mission, seq, bytes, sync)
    }
    fn log_all(&self, states: &[(&str, u64, &[u8])]) -> Result<(), DurableError> {
        Durable::log_all(self, states)
    }
}

/// States not yet in the durable store: (mission index, sequence number, wire bytes).
#[derive(Default)]
pub(super) struct Backlog {
    held: Vec<(usize, u64, Vec<u8>)>,
    /// When the store first failed with states waiting.
    since: Option<Instant>,
    tried: Option<Instant>,
    warned: Option<Instant>,
}

impl Backlog {
    /// Logs state `bytes` of mission `m` (id `id(m)`) as number `seq` of its log, after every
    /// state held back; a store that fails keeps it here.
    pub(super) fn log<'a>(
        &mut self,
        d: &impl Sink,
        id: impl Fn(usize) -> &'a str,
        m: usize,
        seq: u64,
        bytes: &[u8],
        sync: bool,
    ) {
        if self.held.is_empty() {
            match d.log(id(m), seq, bytes, sync) {
                Ok(()) => return,
                Err(e) => {
                    self.held.push((m, seq, bytes.to_vec()));
                    let now = Instant::now();
                    (self.since, self.tried) = (Some(now), Some(now));
                    self.warn(&e);
                    return;
                }
            }
        }
        self.held.push((m, seq, bytes.to_vec()));
        if self.tried.is_some_and(|t| t.elapsed() < RETRY) {
            self.warn_again();
            return;
        }
        self.tried = Some(Instant::now());
        let batch: Vec<(&str, u64, &[u8])> = self
            .held
            .iter()
            .map(|(m, s, b)| (id(*m), *s, b.as_slice()))
            .collect();
        match d.log_all(&batch) {
            Ok(()) => {
                tracing::warn!(
                    states = self.held.len(),
                    held_s = self.since.map_or(0.0, |t| t.elapsed().as_secs_f64()),
                    "durable store written again: the states held in memory are logged"
                );
                *self = Backlog::default();
            }
            Err(e) => self.warn(&e),
        }
    }

    /// Mission `m` is forgotten by the store (it completed): its states held back go too.
    pub(super) fn forget(&mut self, m: usize) {
        self.held.retain(|(n, _, _)| *n != m);
        if self.held.is_empty() {
            *self = Backlog::default();
        }
    }

    /// States of mission `m` held back (a service about to exit says what is not on disk).
    pub(super) fn held(&self, m: usize) -> usize {
        self.held.iter().filter(|(n, _, _)| *n == m).count()
    }

    fn warn(&mut self, e: &DurableError) {
        if self.warned.is_some_and(|t| t.elapsed() < WARN_EVERY) {
            return;
        }
        self.warned = Some(Instant::now());
        tracing::error!(
            error = %e,
            states = self.held.len(),
            "durable store cannot be written (a full disk?): the mission goes on in memory; \
             its states are held and logged when the store takes writes again"
        );
    }

    fn warn_again(&mut self) {
        if self.warned.is_some_and(|t| t.elapsed() < WARN_EVERY) {
            return;
        }
        self.warned = Some(Instant::now());
        tracing::error!(
            states = self.held.len(),
            "durable store still cannot be written: the mission goes on in memory"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;

    /// A log that fails while `full` (as a full disk does), else keeps what it is given.
    #[derive(Default)]
    struct Disk {
        full: std::cell::Cell<bool>,
        kept: RefCell<Vec<(String, u64, Vec<u8>)>>,
    }

    impl Sink for Disk {
        fn log(&self, mission: &str, seq: u64, bytes: &[u8], _: bool) -> Result<(), DurableError> {
            self.log_all(&[(mission, seq, bytes)])
        }
        fn log_all(&self, states: &[(&str, u64, &[u8])]) -> Result<(), DurableError> {
            if self.full.get() {
                return Err(DurableError {
                    path: "agcvg.redb".into(),
                    message: "No space left on device (os error 28)".into(),
                });
            }
            let mut k = self.kept.borrow_mut();
            k.extend(
                states
                    .iter()
                    .map(|&(m, s, b)| (m.to_string(), s, b.to_vec())),
            );
            Ok(())
        }
    }

    #[test]
    fn states_wait_for_a_store_that_fails_and_are_logged_in_order() {
        let d = Disk::default();
        let id = |m: usize| ["a", "b"][m];
        let mut b = Backlog::default();
        b.log(&d, id, 0, 0, b"a0", true);
        assert_eq!(b.held(0), 0, "a store that works takes it at once");
        d.full.set(true);
        b.log(&d, id, 0, 1, b"a1", true);
        b.log(&d, id, 1, 0, b"b0", false);
        b.tried = None;
        b.log(&d, id, 0, 2, b"a2", true);
        assert_eq!((b.held(0), b.held(1)), (2, 1), "held while the store fails");
        d.full.set(false);
        // Not tried again within a second of the last try: still held.
        b.log(&d, id, 1, 1, b"b1", true);
        assert_eq!(b.held(1), 2);
        b.tried = None;
        b.log(&d, id, 0, 3, b"a3", true);
        assert_eq!(
            (b.held(0), b.held(1)),
            (0, 0),
            "logged once the store takes writes"
        );
        let kept: Vec<(String, u64)> = d
            .kept
            .borrow()
            .iter()
            .map(|(m, s, _)| (m.clone(), *s))
            .collect();
        let want = [("a", 0), ("a", 1), ("b", 0), ("a", 2), ("b", 1), ("a", 3)];
        assert_eq!(
            kept,
            want.map(|(m, s)| (m.to_string(), s)).to_vec(),
            "in the order they came"
        );
        // A completed mission's held states go with it.
        d.full.set(true);
        b.log(&d, id, 0, 4, b"a4", true);
        b.log(&d, id, 1, 2, b"b2", true);
        b.forget(0);
        assert_eq!((b.held(0), b.held(1)), (0, 1));
    }
}
