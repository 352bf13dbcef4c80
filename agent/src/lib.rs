//! agcvg-agent: the onboard agent of the fleet runtime (docs/runtime.md).
//!
//! Layout:
//! - `clock`: the one injected clock (virtual, scaled, real); nothing else reads the wall clock.
//! - `vehicle`: the vehicle backend trait and the simulated vehicle that implements the model.
//! - `executor`: fetches the vehicle's segments, plays them on the backend, publishes progress,
//!   resumes from stored progress, and negotiates each rendezvous with the peer.
//! - `session`: zenoh configuration from the common command-line flags.
//! - `security`: the mission key (segments signed by the ground station, verified here) and
//!   the check that a session has mutual-TLS credentials.
//! - `cli`: what both binaries share on their command lines (zenoh flags, stalls, logs,
//!   signals, exit statuses).
#![deny(missing_docs)]

pub mod cli;
mod clock;
mod executor;
pub mod journal;
pub mod local;
pub mod security;
mod session;
mod vehicle;

pub use cli::{CommonArgs, Stall, VehicleStall, EXIT_STOPPED};
pub use clock::{Clock, ClockSpec, RealClock, ScaledClock, VirtualClock};
pub use executor::{
    accept_segment, run_agent, AgentConfig, AgentError, AgentReport, Refused, FAILSAFE_RESERVE,
    LEASE, LINK_LOSS_TIMEOUT, TAKEOVER,
};
pub use session::{
    get_all, get_until, reconnect_json, without_source_paths, zenoh_config, Endpoints, Replies,
    TaskGuard, Throttle, RECONNECT_MS,
};
pub use vehicle::{mavlink, SimulatedVehicle, VehicleArgs, VehicleBackend};
