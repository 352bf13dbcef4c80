//! What a vehicle may send the planner service: each vehicle's states are taken in up to a
//! budget that its mission sets, so a flood from one vehicle's certificate (a faulty agent, or
//! a stolen key) can neither grow the service's memory and durable store without end nor
//! flood its log.
//!
//! The policy: a state byte for byte the same as the vehicle's last one taken in costs
//! nothing and is dropped (a repeat says nothing new); every other state spends one state and
//! its size from the vehicle's budget. A budget is four states per point of the vehicle's
//! planned track plus 2,000 (every restart, hold and divert of a long mission fits many times
//! over: an agent sends about one state per point), and 4 MiB or 2 KiB per point, whichever is
//! more. Once a vehicle's budget is spent, its further states are dropped, with one warning a
//! second; the mission's record then lacks what came after, and the agent's journal (read
//! when the vehicle is done) fills it in.

use std::collections::BTreeMap;

/// Warnings about states over budget: at most one a second.
static OVER: agcvg_agent::Throttle = agcvg_agent::Throttle::new();

/// One vehicle's allowance and what it spent.
#[derive(Debug, Clone, Default)]
struct Account {
    /// The last state taken in (wire bytes).
    last: Vec<u8>,
    states: u64,
    bytes: u64,
    max_states: u64,
    max_bytes: u64,
}

/// What became of a state offered to the intake.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Taken in: it spent from the budget.
    Take,
    /// The same as the vehicle's last state: dropped, free.
    Repeat,
    /// The vehicle's budget is spent: dropped.
    OverBudget,
}

/// Every vehicle's account.
#[derive(Debug, Default)]
pub struct Intake {
    accounts: BTreeMap<String, Account>,
}

impl Intake {
    /// Opens an account for `vehicle`, whose planned track has `points` points.
    pub fn open(&mut self, vehicle: &str, points: usize) {
        let points = points as u64;
        self.accounts.insert(
            vehicle.to_string(),
            Account {
                max_states: 4 * points + 2000,
                max_bytes: (4 << 20).max(2048 * points),
                ..Account::default()
            },
        );
    }

    /// How many states `vehicle` may send in its mission (unbounded without an account).
    pub fn max_states(&self, vehicle: &str) -> usize {
        self.accounts
            .get(vehicle)
            .map_or(usize::MAX, |a| a.max_states as usize)
    }

    /// Whether `vehicle`'s state `bytes` is taken in (spending from its budget). A vehicle
    /// without an account is not this intake's to judge: taken.
    pub fn offer(&mut self, vehicle: &str, bytes: &[u8]) -> Verdict {
        let Some(a) = self.accounts.get_mut(vehicle) else {
            return Verdict::Take;
        };
        if a.last == bytes {
            return Verdict::Repeat;
        }
        let size = bytes.len() as u64;
        if a.states >= a.max_states || a.bytes + size > a.max_bytes {
            if let Some(held) = OVER.allow() {
                tracing::warn!(
                    vehicle,
                    states = a.states,
                    bytes = a.bytes,
                    held_back = held,
                    "the vehicle's state budget is spent: its states are dropped (a flood? the journal fills the record in at the end)"
                );
            }
            return Verdict::OverBudget;
        }
        a.states += 1;
        a.bytes += size;
        a.last = bytes.to_vec();
        Verdict::Take
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Repeats are free; distinct states spend until the budget is gone, then are dropped;
    /// another vehicle's budget is its own.
    #[test]
    fn repeats_are_free_and_a_spent_budget_drops() {
        let mut i = Intake::default();
        i.open("uav1", 0);
        i.open("ugv1", 0);
        assert_eq!(i.offer("uav1", b"a"), Verdict::Take);
        for _ in 0..10_000 {
            assert_eq!(i.offer("uav1", b"a"), Verdict::Repeat);
        }
        for n in 1..2000u32 {
            assert_eq!(i.offer("uav1", &n.to_le_bytes()), Verdict::Take, "{n}");
        }
        assert_eq!(i.offer("uav1", b"b"), Verdict::OverBudget);
        assert_eq!(i.offer("ugv1", b"b"), Verdict::Take);
        assert_eq!(i.offer("other", b"b"), Verdict::Take);
    }

    /// The byte budget holds whatever the count: large states spend it sooner.
    #[test]
    fn large_states_spend_the_byte_budget() {
        let mut i = Intake::default();
        i.open("uav1", 0);
        let big = |n: u8| vec![n; 1 << 20];
        for n in 0..4 {
            assert_eq!(i.offer("uav1", &big(n)), Verdict::Take);
        }
        assert_eq!(i.offer("uav1", &big(9)), Verdict::OverBudget);
    }
}
