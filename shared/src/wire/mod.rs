//! Messages of the fleet runtime and their encoding: postcard bytes, each sample tagged with an
//! encoding string naming its type and version (`application/x-agcvg-<type>;v<version>`). A
//! sample whose tag or bytes do not fit is refused with a [`WireError`], never a panic.

mod codec;
mod command;

use crate::plan::{Mode, Rendezvous, TrackPoint, VehicleKind};
pub use codec::{
    decode, decode_json, encode, schema, schemas, Message, WireError, JSON, MAX_MESSAGE_BYTES,
    PLAUSIBLE,
};
use codec::{hold, id, num, opt, rendezvous, track};
pub use command::{Command, CommandReply, Commanded, Order};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One segment of a vehicle's mission: its track from one rendezvous to the next, with the
/// rendezvous it ends in (none for the last segment).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Segment {
    /// Mission id.
    pub mission: String,
    /// Vehicle id.
    pub vehicle: String,
    /// UAV or UGV.
    pub kind: VehicleKind,
    /// 0-based order.
    pub seq: u32,
    /// Number of segments of this vehicle.
    pub total: u32,
    /// The mission instance: milliseconds since the Unix epoch when the ground station first
    /// planned this mission (kept in its durable store, so a restarted service serves the same
    /// instance). Under the signature with everything else: an agent refuses segments of an
    /// instance older than one it accepted (a replay of an earlier `serve`).
    pub epoch: u64,
    /// The mission's revision this segment belongs to: 0 as first planned, one more each time
    /// the ground station plans the rest of the mission again (after an abandoned sortie). An
    /// agent takes the highest revision of each segment it has.
    pub revision: u32,
    /// Peer vehicle met at the rendezvous.
    pub peer: String,
    /// Planned track points, times planned.
    pub track: Vec<TrackPoint>,
    /// The rendezvous the segment ends in, planned.
    pub rendezvous: Option<Rendezvous>,
    /// Seconds of landing (the UGV holds through it).
    pub landing: f64,
    /// The plan's full battery, seconds.
    pub battery: f64,
    /// Seconds docked from empty to full.
    pub recharge: f64,
    /// Planned start of the UAV's airborne interval that ends with this segment's rendezvous
    /// (its take-off): with `battery`, the latest the UAV can have landed. A UGV that falls
    /// behind uses it to decide on a new meeting point.
    pub sortie_start: Option<f64>,
    /// UAV cruise speed, m/s (to reach a new meeting point).
    pub uav_speed: f64,
}

impl Message for Segment {
    const KIND: &'static str = "segment";
    const VERSION: u32 = 4;

    fn check(&self) -> Result<(), String> {
        id("mission", &self.mission)?;
        id("vehicle", &self.vehicle)?;
        id("peer", &self.peer)?;
        if self.total == 0 || self.seq >= self.total {
            return Err(format!(
                "segment {} of {}: `seq` must be below `total`, and `total` at least 1",
                self.seq, self.total
            ));
        }
        if self.track.is_empty() {
            return Err("`track` is empty".into());
        }
        track("track", &self.track)?;
        if let Some(r) = &self.rendezvous {
            rendezvous("rendezvous", r)?;
        }
        num("landing", self.landing)?;
        num("battery", self.battery)?;
        num("recharge", self.recharge)?;
        num("uav_speed", self.uav_speed)?;
        opt("sortie_start", self.sortie_start)?;
        if self.battery <= 0.0 || self.uav_speed <= 0.0 || self.landing < 0.0 || self.recharge < 0.0
        {
            return Err(
                "`battery` and `uav_speed` must be positive, `landing` and `recharge` not negative"
                    .into(),
            );
        }
        Ok(())
    }
}

/// A new meeting point: the UGV, too late for the planned rendezvous, holds at one of its track
/// points and the UAV comes to it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Hold {
    /// Where the UGV holds (one of its track points).
    pub x: f64,
    /// Where the UGV holds.
    pub y: f64,
    /// Index of that point in the UGV's segment track.
    pub point: u32,
    /// Its planned time there (the UGV's delay after the hold is `landed - planned`).
    pub planned: f64,
    /// Mission time from which the UGV stands there.
    pub since: f64,
    /// Earliest mission time the UAV leaves the planned point for it.
    pub leave: f64,
    /// Earliest mission time the UGV can go on from there (later than `since` when it is held
    /// up there): it goes on at the later of this and the UAV's landing. `None` when the UAV
    /// chose the point itself (the UGV's agent was down).
    pub ready: Option<f64>,
}

/// What took a vehicle over from its agent ([`Phase::TakenOver`]): the mode its autopilot went
/// to, or its link's silence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum Takeover {
    /// The autopilot's return to launch (its failsafe, or a pilot's switch).
    Rtl,
    /// The autopilot's landing where it is.
    Land,
    /// Any other mode: a pilot flying or driving it (a position or manual mode), or a mode the
    /// agent does not know.
    Pilot,
    /// No heartbeat from the autopilot for 3 s: its link is silent (a cable, a radio, the
    /// autopilot itself), and nothing the agent commands reaches it; the autopilot flies on
    /// by itself (its last target, or its own link-loss failsafe).
    Silent,
}

impl Takeover {
    /// How the log and the board name it.
    pub fn name(self) -> &'static str {
        match self {
            Takeover::Rtl => "rtl",
            Takeover::Land => "land",
            Takeover::Pilot => "pilot",
            Takeover::Silent => "silent",
        }
    }
}

/// What a vehicle is doing, as it reports.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum Phase {
    /// Waiting for its mission.
    Idle,
    /// Executing segment `seq`.
    Executing,
    /// At the point of rendezvous `index` since mission time `arrival`.
    AtRendezvous {
        /// Rendezvous index.
        index: u32,
        /// Mission time of arrival.
        arrival: f64,
    },
    /// A UGV holding at a new meeting point for rendezvous `index`, waiting for the UAV.
    Holding {
        /// Rendezvous index.
        index: u32,
        /// The meeting point.
        hold: Hold,
    },
    /// A UAV landed on the UGV at the new meeting point of rendezvous `index`.
    Diverted {
        /// Rendezvous index.
        index: u32,
        /// Mission time the landing ended.
        landed: f64,
    },
    /// A UAV whose failsafe acted: it left its sortie at track point `point` of the segment
    /// (the rest of the sortie not flown) and flies to the point of rendezvous `index`, where
    /// it lands on the UGV. Its state at the end of that landing (the next segment's first) says
    /// so again, so that a UGV that missed the first waits for the plan of the rest too.
    Failsafe {
        /// Rendezvous index.
        index: u32,
        /// The segment's track point it left the sortie at (the last one reached).
        point: u32,
        /// The UAV's full battery, seconds of flight, as its autopilot measured it in this
        /// flight (the scenario's full battery over the rate the pack was seen to drain, where
        /// that is faster than the model's by more than the guard): the ground station plans
        /// the rest with it. `None`: as the model says (no autopilot, or a pack that drains as
        /// modelled).
        pack: Option<f64>,
    },
    /// The vehicle's autopilot took over (its own failsafe, or a pilot) on the way to
    /// rendezvous `index`, after track point `point` of the segment: the agent commands it no
    /// more until the autopilot is handed back. A UAV then leaves the sortie as a failsafe
    /// does (the ground station plans the rest from rendezvous `index` as soon as it reads
    /// this); a UGV goes on late.
    TakenOver {
        /// Rendezvous index (of the segment under way).
        index: u32,
        /// The segment's track point it was taken over after (the last one reached).
        point: u32,
        /// What took it over.
        by: Takeover,
        /// As in [`Phase::Failsafe`]: the UAV's full battery as its autopilot measured it.
        pack: Option<f64>,
    },
    /// A UGV going on from the new meeting point of rendezvous `index`, UAV on board.
    Resumed {
        /// Rendezvous index.
        index: u32,
        /// Mission time it went on.
        at: f64,
    },
    /// Holding where it stands on the operator's command (a UAV in the air hovers) since
    /// mission time `since`, until the operator's `resume`.
    Held {
        /// Rendezvous index of the segment under way (none in the last segment).
        index: Option<u32>,
        /// Mission time the hold began.
        since: f64,
    },
    /// The mission ended on the operator's command at mission time `at`: the vehicle stands
    /// (a UAV on the UGV), the rest of its mission not executed.
    Ended {
        /// Mission time it ended.
        at: f64,
    },
    /// Mission complete.
    Done,
}

impl std::fmt::Display for Phase {
    /// How operators read it (`status`, `sim`'s board): `executing`, `at rendezvous 3`,
    /// `holding for rdv 3`, `diverted at rdv 3`, `resumed for rdv 3`, `failsafe to rdv 3`,
    /// `taken over (rtl) before rdv 3`, `done`, `idle`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Phase::Idle => write!(f, "idle"),
            Phase::Executing => write!(f, "executing"),
            Phase::AtRendezvous { index, .. } => write!(f, "at rendezvous {index}"),
            Phase::Holding { index, .. } => write!(f, "holding for rdv {index}"),
            Phase::Diverted { index, .. } => write!(f, "diverted at rdv {index}"),
            Phase::Resumed { index, .. } => write!(f, "resumed for rdv {index}"),
            Phase::Failsafe { index, .. } => write!(f, "failsafe to rdv {index}"),
            Phase::TakenOver { index, by, .. } => {
                write!(f, "taken over ({}) before rdv {index}", by.name())
            }
            Phase::Held { .. } => write!(f, "held by the operator"),
            Phase::Ended { .. } => write!(f, "ended by the operator"),
            Phase::Done => write!(f, "done"),
        }
    }
}

/// Progress of a vehicle, published on its state key and stored by the planner service.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleState {
    /// Mission id.
    pub mission: String,
    /// Vehicle id.
    pub vehicle: String,
    /// Segments completed.
    pub completed: u32,
    /// Index, in segment `completed`, of the last track point reached (none at its start).
    pub point: Option<u32>,
    /// Mission time, seconds.
    pub t: f64,
    /// Position, map frame.
    pub x: f64,
    /// Position, map frame.
    pub y: f64,
    /// Current mode.
    pub mode: Mode,
    /// Battery left, seconds of flight (UAV); a UGV, which has no battery to count, reports the
    /// UAV's full battery from its segment.
    pub battery: f64,
    /// UAV: seconds of battery beyond what it needs to reach its safe point (the point of the
    /// rendezvous it flies to, waiting there for the UGV's expected arrival) and land; its
    /// failsafe takes it there when this reaches the failsafe reserve. `None` for a UGV, and
    /// for a UAV on board.
    pub margin: Option<f64>,
    /// Phase.
    pub phase: Phase,
    /// Delay against the plan so far, seconds.
    pub delay: f64,
    /// Track points executed since the previous state message.
    pub executed: Vec<TrackPoint>,
    /// Rendezvous completed since the previous state message.
    pub rendezvous: Vec<Rendezvous>,
    /// The mission's start on a wall clock (`scaled:K`, `real`): the instant, ms since the
    /// Unix epoch, at which mission time was 0, on the wall clock of the agent that started
    /// the mission first. Mission time is the wall time since, times the clock's rate, on
    /// every vehicle and after every restart. `None` on a virtual clock.
    pub start_ms: Option<u64>,
    /// The operator's commands this vehicle accepted since its previous state.
    pub commands: Vec<Commanded>,
}

impl Message for VehicleState {
    const KIND: &'static str = "state";
    const VERSION: u32 = 8;

    fn check(&self) -> Result<(), String> {
        id("mission", &self.mission)?;
        id("vehicle", &self.vehicle)?;
        num("t", self.t)?;
        num("x", self.x)?;
        num("y", self.y)?;
        num("battery", self.battery)?;
        opt("margin", self.margin)?;
        num("delay", self.delay)?;
        track("executed", &self.executed)?;
        for (k, r) in self.rendezvous.iter().enumerate() {
            rendezvous(&format!("rendezvous[{k}]"), r)?;
        }
        match &self.phase {
            Phase::AtRendezvous { arrival, .. } => num("phase.arrival", *arrival),
            Phase::Holding { hold: h, .. } => hold("phase.hold", h),
            Phase::Diverted { landed, .. } => num("phase.landed", *landed),
            Phase::Held { since, .. } => num("phase.since", *since),
            Phase::Ended { at } => num("phase.at", *at),
            Phase::Resumed { at, .. } => num("phase.at", *at),
            Phase::Failsafe { pack: Some(b), .. } | Phase::TakenOver { pack: Some(b), .. }
                if !(b.is_finite() && *b > 0.0) =>
            {
                Err(format!(
                    "phase.pack: {b} is not a positive number of seconds"
                ))
            }
            Phase::Idle
            | Phase::Executing
            | Phase::Failsafe { .. }
            | Phase::TakenOver { .. }
            | Phase::Done => Ok(()),
        }
    }
}

/// What a [`RendezvousQuery`] asks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum Ask {
    /// "Where and when will you be at rendezvous `k`?"
    Rendezvous(u32),
    /// "What is your mission time now?" (a restarted agent sets its clock by the answer).
    Time,
}

/// A question to a vehicle's rendezvous queryable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RendezvousQuery {
    /// Mission id.
    pub mission: String,
    /// Who asks.
    pub from: String,
    /// The question.
    pub ask: Ask,
}

impl Message for RendezvousQuery {
    const KIND: &'static str = "rendezvous-query";
    const VERSION: u32 = 2;

    fn check(&self) -> Result<(), String> {
        id("mission", &self.mission)?;
        id("from", &self.from)
    }
}

/// The answer to a [`RendezvousQuery`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RendezvousReply {
    /// Who answers.
    pub vehicle: String,
    /// The question answered.
    pub ask: Ask,
    /// Mission time at which it reached the point, once it has.
    pub arrived: Option<f64>,
    /// Expected arrival (planned plus current delay), mission time, once the vehicle is on
    /// the segment that ends there.
    pub eta: Option<f64>,
    /// Where it is now.
    pub x: f64,
    /// Where it is now.
    pub y: f64,
    /// A UGV's new meeting point for this rendezvous, once it has decided one.
    pub hold: Option<Hold>,
    /// A UAV's landing at the new meeting point, once it has landed.
    pub landed: Option<f64>,
    /// When a UGV went on from the new meeting point, once it has.
    pub resumed: Option<f64>,
    /// The answering agent's mission time now (a restarted agent sets its clock by it).
    pub now: f64,
}

impl Message for RendezvousReply {
    const KIND: &'static str = "rendezvous-reply";
    const VERSION: u32 = 3;

    fn check(&self) -> Result<(), String> {
        id("vehicle", &self.vehicle)?;
        opt("arrived", self.arrived)?;
        opt("eta", self.eta)?;
        num("x", self.x)?;
        num("y", self.y)?;
        if let Some(h) = &self.hold {
            hold("hold", h)?;
        }
        opt("landed", self.landed)?;
        opt("resumed", self.resumed)?;
        num("now", self.now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implausible_messages_are_refused() {
        let reply = RendezvousReply {
            vehicle: "ugv1".into(),
            ask: Ask::Rendezvous(0),
            arrived: Some(1e300),
            eta: None,
            x: 0.0,
            y: 0.0,
            hold: None,
            landed: None,
            resumed: None,
            now: 1.0,
        };
        let e = decode::<RendezvousReply>(&RendezvousReply::encoding(), &encode(&reply));
        assert!(
            matches!(&e, Err(WireError::Invalid { reason, .. }) if reason.contains("arrived")),
            "{e:?}"
        );
        let far = RendezvousReply {
            arrived: None,
            hold: Some(Hold {
                x: 1e30,
                y: 1e30,
                point: 0,
                planned: 0.0,
                since: 0.0,
                leave: 0.0,
                ready: None,
            }),
            ..reply.clone()
        };
        assert!(decode::<RendezvousReply>(&RendezvousReply::encoding(), &encode(&far)).is_err());
        let nan = RendezvousReply {
            arrived: None,
            now: f64::NAN,
            ..reply
        };
        assert!(decode::<RendezvousReply>(&RendezvousReply::encoding(), &encode(&nan)).is_err());
        let seg = Segment {
            mission: "m".into(),
            vehicle: "uav1".into(),
            kind: VehicleKind::Uav,
            seq: 0,
            total: 1,
            epoch: 0,
            revision: 0,
            peer: "ugv1".into(),
            track: vec![],
            rendezvous: None,
            landing: 4.0,
            battery: 48.0,
            recharge: 0.0,
            sortie_start: None,
            uav_speed: 0.5,
        };
        let e = decode::<Segment>(&Segment::encoding(), &encode(&seg));
        assert!(matches!(&e, Err(WireError::Invalid { reason, .. }) if reason.contains("empty")));
        let point = |t: f64| TrackPoint {
            t,
            x: 0.0,
            y: 0.0,
            mode: Mode::Cover,
        };
        let back = Segment {
            track: vec![point(5.0), point(1.0)],
            ..seg.clone()
        };
        assert!(decode::<Segment>(&Segment::encoding(), &encode(&back)).is_err());
        let past_end = Segment {
            track: vec![point(0.0)],
            seq: 3,
            ..seg.clone()
        };
        assert!(decode::<Segment>(&Segment::encoding(), &encode(&past_end)).is_err());
        let fine = Segment {
            track: vec![point(0.0), point(1.0)],
            ..seg
        };
        assert!(decode::<Segment>(&Segment::encoding(), &encode(&fine)).is_ok());
    }

    #[test]
    fn round_trip_and_refusals() {
        let q = RendezvousQuery {
            mission: "m".into(),
            from: "uav1".into(),
            ask: Ask::Rendezvous(4),
        };
        let b = encode(&q);
        assert_eq!(
            decode::<RendezvousQuery>(&RendezvousQuery::encoding(), &b),
            Ok(q)
        );
        assert!(matches!(
            decode::<RendezvousQuery>("application/x-agcvg-rendezvous-query;v1", &b),
            Err(WireError::Encoding { .. })
        ));
        assert!(matches!(
            decode::<VehicleState>(&VehicleState::encoding(), &[0xff, 0x01]),
            Err(WireError::Payload { .. })
        ));
    }
}
