//! `agcvg-planner sim`: a real deployment in miniature. One team (a UAV and its UGV) per scenario,
//! all in one fleet; this process plans every mission and is the planner service (a zenoh router
//! on a free loopback port), and every vehicle is a separate `agcvg-agent` process connected to
//! it as a client, exactly as on a ground station with vehicles over Wi-Fi.
//!
//! The supervisor owns its children: each agent runs `--supervised` (it exits when its standard
//! input closes, so no agent outlives this process however it ends), in its own process group
//! (a Ctrl-C in the terminal reaches the supervisor, which stops the agents itself), and is
//! killed on drop. An agent that dies is reported with its name and exit status and every other
//! process is stopped (or, with a restart policy, it is started again and the restart reported).
//!
//! The rooms: `teams` (planning one team per scenario), `supervisor` (the agent processes),
//! `autopilots` (`--vehicles mavlink`: each team's simulated autopilots),
//! `run` (the loop that watches service, agents and progress), `report` (what happened, as a
//! table or JSON) and `board` (live progress, written where the binary says).

mod autopilots;
mod board;
mod links;
mod ramp;
mod report;
mod run;
mod supervisor;
mod teams;

pub(crate) use autopilots::Simulators;
pub use autopilots::{default_simulator, Autopilots, TIME_TOLERANCE_S};
pub use board::{Board, BoardStyle};
pub use report::{format_report, ProcessFailure, SimReport, TeamReport};
pub use run::run_sim;
pub use supervisor::default_agent;
pub use teams::{name_teams, plan_teams, Team};

use agcvg_agent::{ClockSpec, VehicleStall};
use agcvg_planner::Method;
use std::path::PathBuf;
use std::time::Duration;

/// This process's mission key: `sim` signs the segments it serves with a key made for the run,
/// and gives its agents the public half, so every simulation runs the verification the field
/// runs.
pub(crate) fn mission_key() -> std::sync::Arc<agcvg_agent::security::Signer> {
    static KEY: std::sync::OnceLock<std::sync::Arc<agcvg_agent::security::Signer>> =
        std::sync::OnceLock::new();
    KEY.get_or_init(|| std::sync::Arc::new(agcvg_agent::security::Signer::generate()))
        .clone()
}

/// The folder of this run's agent journals (in the temporary directory, one per process).
pub(crate) fn journal_dir() -> PathBuf {
    std::env::temp_dir().join(format!("agcvg-sim-{}-journals", std::process::id()))
}

/// How a simulation is run.
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// One team per scenario file.
    pub scenarios: Vec<PathBuf>,
    /// Planning method.
    pub method: Method,
    /// The agents' clock.
    pub clock: ClockSpec,
    /// Fleet id.
    pub fleet: String,
    /// Where to write each team's execution and picture.
    pub record_dir: Option<PathBuf>,
    /// The `agcvg-agent` binary.
    pub agent: PathBuf,
    /// Agents give up after this long without a segment or an answer from their peer.
    pub patience: Duration,
    /// Filter for the agents' logs (`AGCVG_LOG` of the children, or `RUST_LOG` when it names
    /// zenoh); their last lines are shown when one fails.
    pub agent_log: String,
    /// Faults to inject, passed to that agent's simulated vehicle as `--stall`.
    pub stalls: Vec<VehicleStall>,
    /// Serve the web view here (`--http`).
    pub http: Option<String>,
    /// How many times an agent that dies is started again (after a second) before the run
    /// stops: a supervisor's restart policy, as systemd's `Restart=on-failure`.
    pub restart_agents: u32,
    /// Plain loopback TCP between the router and the agents, instead of the run's own fleet
    /// over mutual TLS with the access control (`links`).
    pub insecure: bool,
    /// The links' lease (`--lease`): a link silent this long is closed. Over `quic/` (the
    /// secure runs) it is also how long the fleet takes to see a dead agent gone.
    pub lease: Duration,
    /// How many endpoints the router listens on (`--listeners`, at least 1), the agents
    /// spread over them: zenoh accepts the connections of one endpoint one at a time.
    pub listeners: usize,
    /// How many agents may be coming up at once (`--start-window`; 0: all at once): the next
    /// starts once fewer than this many of those started have been seen up
    /// ([`DEFAULT_START_WINDOW`] unless told).
    pub start_window: usize,
    /// The teams fly on simulated MAVLink autopilots (`--vehicles mavlink`), not the agents'
    /// built-in vehicle.
    pub autopilots: Option<Autopilots>,
}

/// [`SimOptions::lease`] unless told otherwise: hundreds of processes on two cores starve one
/// another for seconds, and a transport lost to starvation loses its routes for good.
pub const DEFAULT_SIM_LEASE_S: f64 = 60.0;

/// [`SimOptions::start_window`] unless told otherwise.
pub const DEFAULT_START_WINDOW: usize = 50;

/// Why a simulation could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Loading or planning a scenario failed.
    #[error(transparent)]
    Mission(Box<crate::mission::MissionError>),
    /// The agent binary is missing.
    #[error("{0}: no agcvg-agent binary there (build it, or give --agent PATH)")]
    NoAgent(PathBuf),
    /// zenoh refused something.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The service failed.
    #[error(transparent)]
    Serve(#[from] crate::ServeError),
    /// The web view cannot listen.
    #[error(transparent)]
    Web(#[from] crate::web::WebError),
    /// The simulated autopilots could not be set up.
    #[error("the simulated autopilots: {0}")]
    Autopilots(String),
    /// The run's fleet (certificates, configurations) could not be made.
    #[error("the run's fleet: {0}")]
    Fleet(#[from] crate::fleet::FleetError),
}

impl From<crate::mission::MissionError> for SimError {
    fn from(e: crate::mission::MissionError) -> Self {
        SimError::Mission(Box::new(e))
    }
}
