//! The rendezvous book: what this agent has to say about each rendezvous (its arrival, its
//! expected arrival, a UGV's new meeting point, a UAV's landing there, when the UGV went on),
//! and its position. The executor writes it; the rendezvous queryable answers from it.

use agcvg_shared::{Ask, Hold, Point, RendezvousQuery, RendezvousReply};
use std::collections::HashMap;

/// What the agent knows of each rendezvous of its mission.
#[derive(Default)]
pub struct Book {
    /// The mission the book is about.
    pub mission: String,
    /// Own arrival (mission time) at each rendezvous reached.
    pub arrivals: HashMap<u32, f64>,
    /// Own expected arrival at each rendezvous.
    pub etas: HashMap<u32, f64>,
    /// A UGV's new meeting point per rendezvous.
    pub holds: HashMap<u32, Hold>,
    /// A UAV's landing at a new meeting point per rendezvous.
    pub landed: HashMap<u32, f64>,
    /// When a UGV went on from a new meeting point, per rendezvous.
    pub resumed: HashMap<u32, f64>,
    /// Where the vehicle is.
    pub pos: Point,
}

impl Book {
    /// The answer to `ask` from vehicle `me` at mission time `now`. A question about another
    /// mission gets only the position and the time; a question for the time, only those too.
    pub fn reply(&self, ask: &RendezvousQuery, me: &str, now: f64) -> RendezvousReply {
        let ours = self.mission == ask.mission;
        let index = match ask.ask {
            Ask::Rendezvous(index) if ours => Some(index),
            _ => None,
        };
        let get = |m: &HashMap<u32, f64>| index.and_then(|k| m.get(&k).copied());
        RendezvousReply {
            vehicle: me.to_string(),
            ask: ask.ask,
            arrived: get(&self.arrivals),
            eta: get(&self.etas),
            x: self.pos.x,
            y: self.pos.y,
            hold: index.and_then(|k| self.holds.get(&k).copied()),
            landed: get(&self.landed),
            resumed: get(&self.resumed),
            now,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ask(mission: &str, ask: Ask) -> RendezvousQuery {
        RendezvousQuery {
            mission: mission.into(),
            from: "uav1".into(),
            ask,
        }
    }

    #[test]
    fn a_question_about_a_rendezvous_of_the_mission_gets_what_the_book_holds() {
        let mut b = Book {
            mission: "m".into(),
            pos: Point::new(3.0, 4.0),
            ..Book::default()
        };
        b.arrivals.insert(2, 120.0);
        b.etas.insert(2, 118.0);
        b.resumed.insert(2, 130.0);
        let r = b.reply(&ask("m", Ask::Rendezvous(2)), "ugv1", 125.0);
        assert_eq!(r.vehicle, "ugv1");
        assert_eq!(r.ask, Ask::Rendezvous(2));
        assert_eq!(
            (r.arrived, r.eta, r.resumed),
            (Some(120.0), Some(118.0), Some(130.0))
        );
        assert_eq!((r.hold, r.landed), (None, None));
        assert_eq!((r.x, r.y, r.now), (3.0, 4.0, 125.0));
        let r = b.reply(&ask("m", Ask::Rendezvous(3)), "ugv1", 125.0);
        assert_eq!(
            (r.arrived, r.eta),
            (None, None),
            "nothing known of rendezvous 3 yet"
        );
    }

    #[test]
    fn another_mission_or_the_time_gets_only_the_position_and_the_time() {
        let mut b = Book {
            mission: "m".into(),
            ..Book::default()
        };
        b.arrivals.insert(2, 120.0);
        for q in [ask("other", Ask::Rendezvous(2)), ask("m", Ask::Time)] {
            let r = b.reply(&q, "ugv1", 7.0);
            assert_eq!((r.arrived, r.eta, r.now), (None, None, 7.0));
            assert_eq!(r.ask, q.ask);
        }
    }
}
