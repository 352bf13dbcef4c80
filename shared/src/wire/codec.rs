//! The encoding of the runtime's messages: the [`Message`] trait (type, version, the
//! plausibility check), postcard bytes and their encoding tag, the JSON form, the schemas.

use super::{Command, CommandReply, Hold, RendezvousQuery, RendezvousReply, Segment, VehicleState};
use crate::plan::{Rendezvous, TrackPoint};
use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// A message type of the runtime.
pub trait Message: Serialize + DeserializeOwned + JsonSchema {
    /// Type name in the encoding tag.
    const KIND: &'static str;
    /// Version in the encoding tag.
    const VERSION: u32;

    /// The encoding tag, for instance `application/x-agcvg-segment;v1`.
    fn encoding() -> String {
        format!("application/x-agcvg-{};v{}", Self::KIND, Self::VERSION)
    }

    /// Whether a decoded message is one a vehicle can act on: numbers finite and within
    /// [`PLAUSIBLE`], ids key chunks, tracks non-empty and time-ordered. [`decode`] refuses
    /// what fails, as it refuses bytes that do not decode: a peer's or a rogue client's
    /// message may be wrong, it must never crash or hang the receiver.
    fn check(&self) -> Result<(), String> {
        Ok(())
    }
}

/// Largest magnitude of any number in a message (mission times in seconds, positions in
/// metres, battery in seconds): about 31 years, or a million kilometres.
pub const PLAUSIBLE: f64 = 1e9;

/// The largest message the runtime takes in, bytes (16 MiB; the sessions' zenoh
/// `max_message_size` is the same). A mission's largest segment is a few hundred kilobytes,
/// its whole plan (JSON) a few megabytes.
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024 * 1024;

pub(super) fn num(field: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v.abs() <= PLAUSIBLE {
        Ok(())
    } else {
        Err(format!(
            "`{field}` = {v} is not a finite number within ±{PLAUSIBLE:e}"
        ))
    }
}

pub(super) fn opt(field: &str, v: Option<f64>) -> Result<(), String> {
    v.map_or(Ok(()), |v| num(field, v))
}

pub(super) fn id(field: &str, v: &str) -> Result<(), String> {
    crate::keys::check_id(v)
        .map(|_| ())
        .map_err(|e| format!("`{field}`: {e}"))
}

pub(super) fn track(field: &str, points: &[TrackPoint]) -> Result<(), String> {
    for (k, p) in points.iter().enumerate() {
        num(&format!("{field}[{k}].t"), p.t)?;
        num(&format!("{field}[{k}].x"), p.x)?;
        num(&format!("{field}[{k}].y"), p.y)?;
        if k > 0 && p.t < points[k - 1].t {
            return Err(format!("`{field}` goes back in time at point {k}"));
        }
    }
    Ok(())
}

pub(super) fn rendezvous(field: &str, r: &Rendezvous) -> Result<(), String> {
    num(&format!("{field}.x"), r.x)?;
    num(&format!("{field}.y"), r.y)?;
    num(&format!("{field}.uav_arrival"), r.uav_arrival)?;
    num(&format!("{field}.ugv_arrival"), r.ugv_arrival)?;
    num(&format!("{field}.landed"), r.landed)?;
    num(&format!("{field}.departure"), r.departure)
}

pub(super) fn hold(field: &str, h: &Hold) -> Result<(), String> {
    num(&format!("{field}.x"), h.x)?;
    num(&format!("{field}.y"), h.y)?;
    num(&format!("{field}.planned"), h.planned)?;
    num(&format!("{field}.since"), h.since)?;
    num(&format!("{field}.leave"), h.leave)?;
    opt(&format!("{field}.ready"), h.ready)
}

/// Why a sample was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WireError {
    /// The encoding tag names another type or version.
    #[error("expected encoding `{expected}`, got `{got}`")]
    Encoding {
        /// What the receiver expects.
        expected: String,
        /// What the sample carries.
        got: String,
    },
    /// The message decodes but cannot be acted on (see [`Message::check`]).
    #[error("refused {kind} message: {reason}")]
    Invalid {
        /// Message type.
        kind: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The bytes do not decode.
    #[error("undecodable {kind} payload of {len} bytes: {message}")]
    Payload {
        /// Message type.
        kind: &'static str,
        /// Payload size.
        len: usize,
        /// The decoder's message.
        message: String,
    },
}

/// The JSON schema of a message's JSON form (what the planner service republishes for
/// dashboards, docs/runtime.md), with its encoding tag: `x-agcvg-encoding` names the postcard
/// sample's tag, and the properties are listed in field order, which is postcard's order.
pub fn schema<M: Message>() -> serde_json::Value {
    let mut v = schemars::schema_for!(M).to_value();
    if let Some(o) = v.as_object_mut() {
        o.insert(
            "$id".into(),
            format!("{}.v{}.json", M::KIND, M::VERSION).into(),
        );
        o.insert("x-agcvg-encoding".into(), M::encoding().into());
    }
    v
}

/// Every wire message's schema, with its file name (`<kind>.v<version>.json`, as checked in
/// under `docs/schemas/`).
pub fn schemas() -> Vec<(String, serde_json::Value)> {
    fn one<M: Message>() -> (String, serde_json::Value) {
        (format!("{}.v{}.json", M::KIND, M::VERSION), schema::<M>())
    }
    vec![
        one::<Segment>(),
        one::<VehicleState>(),
        one::<RendezvousQuery>(),
        one::<RendezvousReply>(),
        one::<Command>(),
        one::<CommandReply>(),
    ]
}

/// Refuses a message of more than [`MAX_MESSAGE_BYTES`], whatever its encoding.
pub(super) fn within_size<M: Message>(bytes: &[u8]) -> Result<(), WireError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(WireError::Invalid {
            kind: M::KIND,
            reason: format!(
                "{} bytes, more than the {MAX_MESSAGE_BYTES} a message may have",
                bytes.len()
            ),
        });
    }
    Ok(())
}

/// Encodes a message.
pub fn encode<M: Message>(m: &M) -> Vec<u8> {
    postcard::to_allocvec(m).expect("postcard encodes plain data")
}

/// Decodes a sample tagged `encoding`.
pub fn decode<M: Message>(encoding: &str, bytes: &[u8]) -> Result<M, WireError> {
    within_size::<M>(bytes)?;
    let expected = M::encoding();
    if encoding != expected {
        return Err(WireError::Encoding {
            expected,
            got: encoding.into(),
        });
    }
    let m: M = postcard::from_bytes(bytes).map_err(|e| WireError::Payload {
        kind: M::KIND,
        len: bytes.len(),
        message: e.to_string(),
    })?;
    m.check().map_err(|reason| WireError::Invalid {
        kind: M::KIND,
        reason,
    })?;
    Ok(m)
}

/// The encoding of a message's JSON form (its schema's, `docs/schemas/`).
pub const JSON: &str = "application/json";

/// Decodes a message's JSON form (a tool's, in any language: the schemas under
/// `docs/schemas/` describe it), with the same size limit and [`Message::check`] as
/// [`decode`].
pub fn decode_json<M: Message>(bytes: &[u8]) -> Result<M, WireError> {
    within_size::<M>(bytes)?;
    let m: M = serde_json::from_slice(bytes).map_err(|e| WireError::Payload {
        kind: M::KIND,
        len: bytes.len(),
        message: format!("JSON: {e}"),
    })?;
    m.check().map_err(|reason| WireError::Invalid {
        kind: M::KIND,
        reason,
    })?;
    Ok(m)
}
