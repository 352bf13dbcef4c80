//! agcvg-station: the ground station of the agcvg fleet runtime, on top of the planning library
//! (`agcvg-planner`) and the agents' crate (`agcvg-agent`).
//!
//! Layout, one room per job:
//! - `mission`: a scenario loaded, its reserve applied, planned and validated: what every entry
//!   point serves.
//! - `service`: the planner service on zenoh (routing only: store, publish, answer).
//! - `durable`: the service's embedded database (`serve --state`): plans and the log of states,
//!   so a restarted service resumes instead of planning again.
//! - `record`: the execution as the vehicles report it, written in the plan file format.
//! - `status`: an operator's view of a running fleet, from any machine.
//! - `sim`: whole fleets as separate processes (`teams`, `supervisor`, `run`, `report`,
//!   `board`).
//! - `chaos`: seeded faults against whole missions as processes (`faults`, `proxy`, `run`).
//! - `fleet`: a fleet's CA, certificates, mission signing key and zenoh configurations with
//!   mutual TLS and access control (`fleet init`).
//! - `web`: the live view in the browser and its JSON API, fed by the service (`feed`).
//! - the `agcvg-planner` binary (`src/main.rs`, `src/cli/`): one file per command.
#![deny(missing_docs)]

pub mod chaos;
pub mod command;
pub mod durable;
pub mod files;
pub mod fleet;
pub mod intake;
pub mod local_fleet;
pub mod mission;
pub mod ports;
pub mod record;
pub mod service;
pub mod sim;
pub mod status;
pub mod web;

/// Whether a file argument is `-`: stdin where a file is read, stdout where one is written.
pub fn is_stdio(path: &std::path::Path) -> bool {
    path.as_os_str() == "-"
}

pub use mission::{load_world, plan_mission, read_world, MissionError};
pub use record::{execution_plan, write_record, Recorder, PARTIAL};
pub use service::{serve, Mission, ServeConfig, ServeError, ServeOutcome};
