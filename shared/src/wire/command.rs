//! The operator's commands to a vehicle (docs/runtime.md, "Commands from the ground station"):
//! a [`Command`] is a query on the vehicle's `vehicle/<V>/command` queryable, which only the
//! ground station's certificate may send in a secure fleet; the vehicle answers with a
//! [`CommandReply`] (accepted or refused, and why) and lists what it accepted in its next
//! state ([`Commanded`]), so the command is in its journal and in the execution record.

use super::codec::{id, num, Message};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What the operator tells the team.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    /// Stop where it is (at its next track point) and stay until `resume`; the UAV hovers,
    /// and its failsafe still acts on its battery.
    Hold,
    /// Go on after a hold, late by as long as the hold took.
    Resume,
    /// UAV: leave the sortie under way and fly straight to its rendezvous point, as the
    /// failsafe does; the ground station plans the rest of the mission from there.
    Abort,
    /// End the mission: a UAV in the air leaves its sortie and lands on the UGV at the
    /// rendezvous, a UAV on board stays on board; both vehicles then stand and the agents end.
    End,
}

impl Order {
    /// Every order, in the order the command line lists them.
    pub const ALL: [Order; 4] = [Order::Hold, Order::Resume, Order::Abort, Order::End];

    /// The order's name on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Order::Hold => "hold",
            Order::Resume => "resume",
            Order::Abort => "abort",
            Order::End => "end",
        }
    }
}

impl std::fmt::Display for Order {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Order {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Order::ALL
            .into_iter()
            .find(|o| o.name() == s)
            .ok_or_else(|| format!("unknown order `{s}` (hold, resume, abort, end)"))
    }
}

/// A command from the ground station to one vehicle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Command {
    /// The mission it is about (a vehicle refuses a command for another mission).
    pub mission: String,
    /// The sender's id of the command (milliseconds since the Unix epoch when it was sent,
    /// for instance): the same id sent twice is acknowledged twice and acted on once.
    pub id: u64,
    /// What to do.
    pub order: Order,
}

impl Message for Command {
    const KIND: &'static str = "command";
    const VERSION: u32 = 1;

    fn check(&self) -> Result<(), String> {
        id("mission", &self.mission)
    }
}

/// Longest [`CommandReply::message`], bytes.
pub const REPLY_MESSAGE_MAX: usize = 2000;

/// A vehicle's answer to a [`Command`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CommandReply {
    /// The answering vehicle.
    pub vehicle: String,
    /// The command's id.
    pub id: u64,
    /// The command's order.
    pub order: Order,
    /// Whether the vehicle takes the command on.
    pub accepted: bool,
    /// The vehicle's mission time when it answered.
    pub t: f64,
    /// What it does, or why it refuses.
    pub message: String,
}

impl Message for CommandReply {
    const KIND: &'static str = "command-reply";
    const VERSION: u32 = 1;

    fn check(&self) -> Result<(), String> {
        id("vehicle", &self.vehicle)?;
        num("t", self.t)?;
        if self.message.len() > REPLY_MESSAGE_MAX {
            return Err(format!(
                "message of {} bytes, more than {REPLY_MESSAGE_MAX}",
                self.message.len()
            ));
        }
        Ok(())
    }
}

/// A command a vehicle accepted, as its states list it (and the record keeps it).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Commanded {
    /// The command's id.
    pub id: u64,
    /// Its order.
    pub order: Order,
    /// Mission time the vehicle accepted it.
    pub t: f64,
}
