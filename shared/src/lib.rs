//! Types shared by every part of agcvg: the planner, the agents and the tests.
//!
//! Layout:
//! - `geometry`: points in the map frame (metres, x east, y north) and polylines.
//! - `georef`: map frame to WGS-84 latitude/longitude and back.
//! - `scenario`: the scenario file's schema (docs/scenario.md), parsed strictly.
//! - `model`: the one time and energy model (docs/model.md).
//! - `plan`: the plan file (docs/plan-file.md): tracks, rendezvous, metrics.
//! - `keys`: the runtime's key expressions; `wire`: its messages and their encoding.
//!
//! This crate does no I/O and knows nothing of zenoh sessions or the planner's algorithms.
#![deny(missing_docs)]

pub mod autopilot;
pub mod geodesy;
mod geometry;
mod georef;
pub mod keys;
mod model;
mod plan;
mod scenario;
mod wire;

pub use geometry::{polyline_length, Point};
pub use georef::{haversine, Georef, EARTH_RADIUS};
pub use model::{EnergyModel, ModelError, TIME_EPS};
pub use plan::plan_schema;
pub use plan::{
    CommandRecord, Metrics, Mode, Plan, PlanLaunch, PlanParams, Provenance, Rendezvous, Tolerance,
    TrackPoint, Vehicle, VehicleKind, PLAN_FORMAT, PLAN_VERSION,
};
pub use scenario::{
    Launch, MapSection, RendezvousStyle, ScenarioFile, UavSection, UgvSection, DEFAULT_UAV_ID,
    DEFAULT_UGV_ID,
};
pub use wire::{
    decode, decode_json, encode, schema, schemas, Ask, Command, CommandReply, Commanded, Hold,
    Message, Order, Phase, RendezvousQuery, RendezvousReply, Segment, Takeover, VehicleState,
    WireError, JSON, MAX_MESSAGE_BYTES, PLAUSIBLE,
};

/// Now on this machine's wall clock, milliseconds since the Unix epoch (0 for a clock set
/// before 1970): mission instances, journal frames, the names of files set aside.
pub fn wall_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// `x` with `decimals` decimals, as a person reads it: a value that rounds to zero is `0.0`,
/// never `-0.0` (a UGV 0.02 m west of the origin, a delay of -0.001 s).
pub fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::fixed;

    #[test]
    fn fixed_never_says_minus_zero() {
        assert_eq!(fixed(-0.02, 1), "0.0");
        assert_eq!(fixed(-0.0, 0), "0");
        assert_eq!(fixed(-0.06, 1), "-0.1");
        assert_eq!(fixed(2.26, 1), "2.3");
        assert_eq!(fixed(-12.0, 2), "-12.00");
    }
}
