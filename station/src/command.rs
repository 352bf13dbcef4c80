//! The operator's commands from the ground station (`agcvg-planner command`, and the web
//! view's buttons): a [`Command`] sent as a query to each vehicle's `vehicle/<V>/command`
//! queryable, each vehicle's [`CommandReply`] (or its silence) collected. In a secure fleet
//! the access control lets only the ground station's certificate send them (docs/security.md).

use agcvg_shared::{
    decode, decode_json, encode, keys, Command, CommandReply, Message, Order, JSON,
};
use schemars::JsonSchema;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// How long a vehicle is given to answer a command by default.
pub const ANSWER_WITHIN: Duration = Duration::from_secs(5);

/// One vehicle's answer to a command: its reply, or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Ack {
    /// The vehicle asked.
    pub vehicle: String,
    /// Its reply (accepted or refused, and what it does), if it answered.
    pub reply: Option<CommandReply>,
    /// Why there is no reply: no answer within the time, an error reply, a reply that does
    /// not decode.
    pub error: Option<String>,
}

impl Ack {
    /// Whether the vehicle accepted the command.
    pub fn accepted(&self) -> bool {
        self.reply.as_ref().is_some_and(|r| r.accepted)
    }

    /// One line for a person: `uav1: accepted: holding at ...`.
    pub fn line(&self) -> String {
        match (&self.reply, &self.error) {
            (Some(r), _) => format!(
                "{}: {} at t = {} s: {}",
                self.vehicle,
                if r.accepted { "accepted" } else { "REFUSED" },
                agcvg_shared::fixed(r.t, 1),
                r.message
            ),
            (None, Some(e)) => format!("{}: NO ANSWER: {e}", self.vehicle),
            (None, None) => format!("{}: NO ANSWER", self.vehicle),
        }
    }
}

/// A fresh command id: milliseconds since the Unix epoch times 1,000, plus a count, so two
/// commands of one process never share an id.
pub fn fresh_id() -> u64 {
    static COUNT: AtomicU64 = AtomicU64::new(0);
    agcvg_shared::wall_ms()
        .saturating_mul(1000)
        .saturating_add(COUNT.fetch_add(1, Ordering::Relaxed) % 1000)
}

/// Every mission of `fleet` the planner service serves, with its vehicles (from the
/// rosters).
pub async fn rosters(
    session: &zenoh::Session,
    fleet: &str,
    within: Duration,
) -> Result<BTreeMap<String, Vec<String>>, String> {
    let replies = session
        .get(keys::rosters(fleet))
        .timeout(within)
        .await
        .map_err(|e| e.to_string())?;
    let mut out = BTreeMap::new();
    while let Ok(reply) = replies.recv_async().await {
        let Ok(s) = reply.result() else { continue };
        let key = s.key_expr().as_str();
        // agcvg/<fleet>/mission/<m>/vehicles
        let Some(m) = key.split('/').nth(3) else {
            continue;
        };
        let text = String::from_utf8_lossy(&s.payload().to_bytes()).into_owned();
        let ids: Vec<String> = text
            .split(',')
            .filter(|id| keys::check_id(id).is_ok())
            .map(String::from)
            .collect();
        out.insert(m.to_string(), ids);
    }
    Ok(out)
}

/// Sends `order` (id `id`) about `mission` to each of `vehicles` of `fleet` at once, and
/// collects each one's answer, waiting at most `within` for each.
pub async fn send(
    session: &zenoh::Session,
    fleet: &str,
    mission: &str,
    vehicles: &[String],
    order: Order,
    id: u64,
    within: Duration,
) -> Vec<Ack> {
    let cmd = Command {
        mission: mission.to_string(),
        id,
        order,
    };
    let asks = vehicles
        .iter()
        .map(|v| ask(session, fleet, v, &cmd, within));
    futures_util::future::join_all(asks).await
}

/// One vehicle's answer to `cmd`.
async fn ask(
    session: &zenoh::Session,
    fleet: &str,
    vehicle: &str,
    cmd: &Command,
    within: Duration,
) -> Ack {
    let ack = |reply, error: Option<String>| Ack {
        vehicle: vehicle.to_string(),
        reply,
        error,
    };
    let get = session
        .get(keys::command(fleet, vehicle))
        .payload(encode(cmd))
        .encoding(Command::encoding())
        .timeout(within)
        .await;
    let replies = match get {
        Ok(r) => r,
        Err(e) => return ack(None, Some(format!("the query could not be sent: {e}"))),
    };
    let mut error = None;
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(s) => {
                let enc = s.encoding().to_string();
                let bytes = s.payload().to_bytes();
                let r = match enc == JSON {
                    true => decode_json::<CommandReply>(&bytes),
                    false => decode::<CommandReply>(&enc, &bytes),
                };
                match r {
                    Ok(r) if r.vehicle == vehicle && r.id == cmd.id => return ack(Some(r), None),
                    Ok(r) => {
                        error = Some(format!(
                            "a reply for vehicle `{}`, command {}, not this one",
                            r.vehicle, r.id
                        ))
                    }
                    Err(e) => error = Some(format!("its reply does not decode: {e}")),
                }
            }
            Err(e) => {
                error = Some(format!(
                    "it answered with an error: {}",
                    String::from_utf8_lossy(&e.payload().to_bytes())
                ))
            }
        }
    }
    ack(
        None,
        Some(error.unwrap_or_else(|| {
            format!(
                "no answer within {} s (its agent is down or out of reach, or this certificate may not command it)",
                within.as_secs_f64()
            )
        })),
    )
}
