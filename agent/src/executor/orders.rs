//! The operator's commands (docs/runtime.md, "Commands from the ground station"): the
//! `vehicle/<V>/command` queryable takes each [`Command`] in, decides at once whether this
//! vehicle can act on it ([`Orders::take`], pure and unit-tested) and answers with a
//! [`CommandReply`]; the executor acts on what was accepted at its next track point (hold,
//! end), at its next sortie check (abort) and in its waits, and lists every accepted command in
//! its next state, so each one is in the journal and the record.
//!
//! Only a wall clock takes commands: in virtual time a mission plays the same on every run, and
//! mission time jumps ahead of any operator.

use crate::clock::Clock;
use crate::session::TaskGuard;
use agcvg_shared::{
    decode, decode_json, Command, CommandReply, Commanded, Order, VehicleKind, JSON,
};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// How many answered commands are kept to answer a repeat (a sender asking again after a lost
/// reply gets the same answer, and the command is acted on once).
const REMEMBERED: usize = 64;

/// What the operator asked and this vehicle took on.
pub(super) struct Orders {
    /// The mission this vehicle runs.
    mission: String,
    kind: VehicleKind,
    /// Whether the mission runs on a virtual clock (then every command is refused).
    virtual_clock: bool,
    /// A hold in force, by this command id.
    pub held: Option<u64>,
    /// An abort not yet acted on (the UAV's next sortie check leaves the sortie).
    pub abort: Option<u64>,
    /// The mission is to end (the UAV lands on the UGV first if it is in the air).
    pub end: Option<u64>,
    /// The UAV is to leave its sortie at its next check, for this reason (a hold in the air
    /// that its battery no longer allows).
    pub leave: Option<&'static str>,
    /// The mission has ended on the operator's command.
    pub ended: bool,
    /// The rendezvous of the sortie this UAV flies, as its last sortie check saw it (`None`
    /// on board): what an abort can leave.
    pub sortie: Option<u32>,
    /// The UAV has left that sortie already (its failsafe, an abort): it flies straight to the
    /// rendezvous.
    pub leaving: bool,
    /// Accepted since the last state, for the next one.
    pub accepted: Vec<Commanded>,
    /// The latest answers, to answer a repeat the same.
    answered: VecDeque<CommandReply>,
}

impl Orders {
    /// No command yet, for `mission` run by a vehicle of `kind`.
    pub fn new(mission: &str, kind: VehicleKind, virtual_clock: bool) -> Self {
        Orders {
            mission: mission.into(),
            kind,
            virtual_clock,
            held: None,
            abort: None,
            end: None,
            leave: None,
            ended: false,
            sortie: None,
            leaving: false,
            accepted: Vec::new(),
            answered: VecDeque::new(),
        }
    }

    /// Takes `cmd` in (this vehicle is `me`, its mission time `now`): accepted or refused, and
    /// what the vehicle does about it. A repeat of a command already answered gets the same
    /// answer and changes nothing.
    pub fn take(&mut self, cmd: &Command, me: &str, now: f64) -> CommandReply {
        if let Some(r) = self.answered.iter().find(|r| r.id == cmd.id) {
            return r.clone();
        }
        let refuse = |why: String| (false, why);
        let uav = self.kind == VehicleKind::Uav;
        let (accepted, message) = if self.virtual_clock {
            refuse("this mission runs on a virtual clock (sim's default), which no operator can follow: commands need --clock scaled:K or real".into())
        } else if cmd.mission != self.mission {
            refuse(format!(
                "this vehicle runs mission `{}`, not `{}`",
                self.mission, cmd.mission
            ))
        } else if self.ended {
            refuse("the mission has ended".into())
        } else if self.end.is_some() && cmd.order != Order::End {
            refuse("the mission is ending (an `end` was accepted)".into())
        } else {
            match cmd.order {
                Order::Hold if self.held.is_some() => (true, "already holding".into()),
                Order::Hold => {
                    self.held = Some(cmd.id);
                    (true, match uav {
                        true => "holding at the next track point (hovering if in the air; the failsafe still leaves the hold for the UGV when the battery needs it)".into(),
                        false => "holding at the next track point, standing until resume".into(),
                    })
                }
                Order::Resume if self.held.is_none() => refuse("not holding".into()),
                Order::Resume => {
                    self.held = None;
                    (true, "resuming the plan, late by the hold".into())
                }
                Order::Abort if !uav => (
                    true,
                    "nothing changes for a UGV: it goes on to the rendezvous, where its UAV lands"
                        .into(),
                ),
                Order::Abort if self.abort.is_some() => (true, "already aborting".into()),
                Order::Abort => match self.sortie {
                    None => refuse("on board: no sortie under way to abort".into()),
                    Some(k) if self.leaving => (
                        true,
                        format!("already out of its sortie, flying straight to rendezvous {k}"),
                    ),
                    Some(k) => {
                        self.abort = Some(cmd.id);
                        self.held = None;
                        (true, format!("leaving the sortie at the next track point, flying straight to rendezvous {k} to land on the UGV; the ground station plans the rest from there"))
                    }
                },
                Order::End if self.end.is_some() => (true, "already ending".into()),
                Order::End => {
                    self.end = Some(cmd.id);
                    self.held = None;
                    let what = match (uav, self.sortie) {
                        (true, Some(k)) if self.leaving => format!("in the air, out of its sortie: landing on the UGV at rendezvous {k}, then ending the mission"),
                        (true, Some(k)) => format!("in the air: leaving the sortie for rendezvous {k}, landing on the UGV there, then ending the mission"),
                        (true, None) => "on board: ending the mission at once, staying on the UGV".into(),
                        (false, _) => "ending the mission once the UAV is on board (standing there)".into(),
                    };
                    (true, what)
                }
            }
        };
        if accepted {
            self.accepted.push(Commanded {
                id: cmd.id,
                order: cmd.order,
                t: now,
            });
        }
        let reply = CommandReply {
            vehicle: me.into(),
            id: cmd.id,
            order: cmd.order,
            accepted,
            t: now,
            message,
        };
        if self.answered.len() == REMEMBERED {
            self.answered.pop_front();
        }
        self.answered.push_back(reply.clone());
        reply
    }
}

/// Warnings about malformed commands: at most one a second.
static MALFORMED: crate::session::Throttle = crate::session::Throttle::new();

/// Answers the command queryable `q` until it closes: each command decoded (postcard, or JSON
/// from a tool, answered in kind), taken in and answered; a malformed one refused with why.
pub(super) fn serve(
    q: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    orders: Arc<Mutex<Orders>>,
    clock: Arc<dyn Clock>,
    me: String,
    twin: Arc<super::twin::Twin>,
) -> TaskGuard {
    TaskGuard(tokio::spawn(async move {
        while let Ok(q) = q.recv_async().await {
            // Nothing said while this agent may not be the one running its vehicle.
            if twin.suspect() {
                continue;
            }
            let enc = q.encoding().map(|e| e.to_string()).unwrap_or_default();
            let bytes = q
                .payload()
                .map(|p| p.to_bytes().to_vec())
                .unwrap_or_default();
            let cmd = match enc == JSON {
                true => decode_json::<Command>(&bytes),
                false => decode::<Command>(&enc, &bytes),
            };
            let cmd = match cmd {
                Ok(c) => c,
                Err(e) => {
                    if let Some(held) = MALFORMED.allow() {
                        tracing::warn!(vehicle = %me, error = %e, held_back = held, "malformed command refused");
                    }
                    let _ = q.reply_err(format!("malformed command: {e}")).await;
                    continue;
                }
            };
            let reply =
                orders
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .take(&cmd, &me, clock.now());
            if reply.accepted {
                tracing::warn!(vehicle = %me, id = cmd.id, order = %cmd.order, "operator's command accepted: {}", reply.message);
            } else {
                tracing::warn!(vehicle = %me, id = cmd.id, order = %cmd.order, "operator's command refused: {}", reply.message);
            }
            super::answer::reply_in_kind(&q, enc == JSON, &reply, &me, "command").await;
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(id: u64, order: Order) -> Command {
        Command {
            mission: "m".into(),
            id,
            order,
        }
    }

    #[test]
    fn a_virtual_clock_or_another_mission_refuses_every_command() {
        let mut o = Orders::new("m", VehicleKind::Uav, true);
        let r = o.take(&cmd(1, Order::Hold), "uav1", 3.0);
        assert!(!r.accepted && r.message.contains("virtual clock"), "{r:?}");
        let mut o = Orders::new("m", VehicleKind::Uav, false);
        let other = Command {
            mission: "x".into(),
            ..cmd(2, Order::Hold)
        };
        let r = o.take(&other, "uav1", 3.0);
        assert!(!r.accepted && r.message.contains("not `x`"), "{r:?}");
        assert!(o.held.is_none() && o.accepted.is_empty());
    }

    #[test]
    fn hold_and_resume_pair_and_a_repeat_is_acted_on_once() {
        let mut o = Orders::new("m", VehicleKind::Ugv, false);
        assert!(!o.take(&cmd(1, Order::Resume), "ugv1", 1.0).accepted);
        let r = o.take(&cmd(2, Order::Hold), "ugv1", 2.0);
        assert!(r.accepted && o.held == Some(2));
        assert_eq!(o.take(&cmd(2, Order::Hold), "ugv1", 9.0), r);
        assert!(o.take(&cmd(3, Order::Resume), "ugv1", 4.0).accepted);
        assert!(o.held.is_none());
        let ids: Vec<u64> = o.accepted.iter().map(|c| c.id).collect();
        assert_eq!(ids, [2, 3]);
        assert_eq!(o.accepted[1].t, 4.0);
    }

    #[test]
    fn abort_needs_a_uav_in_a_sortie_and_changes_nothing_for_a_ugv() {
        let mut ugv = Orders::new("m", VehicleKind::Ugv, false);
        let r = ugv.take(&cmd(1, Order::Abort), "ugv1", 0.0);
        assert!(r.accepted && r.message.contains("nothing changes"), "{r:?}");
        assert!(ugv.abort.is_none());
        let mut uav = Orders::new("m", VehicleKind::Uav, false);
        let r = uav.take(&cmd(2, Order::Abort), "uav1", 0.0);
        assert!(!r.accepted && r.message.contains("on board"), "{r:?}");
        uav.sortie = Some(4);
        uav.held = Some(1);
        let r = uav.take(&cmd(3, Order::Abort), "uav1", 0.0);
        assert!(r.accepted && r.message.contains("rendezvous 4"), "{r:?}");
        assert_eq!((uav.abort, uav.held), (Some(3), None));
        let mut out = Orders::new("m", VehicleKind::Uav, false);
        (out.sortie, out.leaving) = (Some(2), true);
        let r = out.take(&cmd(4, Order::Abort), "uav1", 0.0);
        assert!(r.accepted && r.message.contains("already out"), "{r:?}");
        assert!(out.abort.is_none());
    }

    #[test]
    fn after_end_only_end_is_taken() {
        let mut o = Orders::new("m", VehicleKind::Uav, false);
        o.sortie = Some(2);
        let r = o.take(&cmd(1, Order::End), "uav1", 5.0);
        assert!(r.accepted && r.message.contains("rendezvous 2"), "{r:?}");
        assert!(!o.take(&cmd(2, Order::Hold), "uav1", 6.0).accepted);
        assert!(o.take(&cmd(3, Order::End), "uav1", 6.0).accepted);
        o.ended = true;
        assert!(!o.take(&cmd(4, Order::End), "uav1", 7.0).accepted);
    }
}
