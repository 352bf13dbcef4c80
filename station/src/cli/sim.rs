//! `sim`: whole teams as separate processes.

use super::vehicles::VehicleArgs;
use super::{emit, runtime, write_file, MethodArg};
use agcvg_agent::{ClockSpec, VehicleStall};
use agcvg_station::sim::{self, Board, BoardStyle, SimOptions};
use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Simulate whole teams as separate processes: a real deployment in miniature.
///
/// One team (a UAV and its UGV) per scenario file, all in one fleet. This process plans
/// every mission and runs the planner service (a zenoh router on a free loopback port); each
/// vehicle is an `agcvg-agent` process connected to it as a client. Vehicle ids are
/// `<team>-<id>` with the team named after its scenario (`-2`, `-3` for repeats). When every
/// mission has ended, a report per team compares plan and execution; every execution is
/// checked by the validator. An agent that dies is reported with its exit status and every
/// other process is stopped; Ctrl-C stops them all. Exit status 0 only if every mission
/// completed and validated.
#[derive(clap::Args)]
pub struct SimArgs {
    /// Scenario files, one team each.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// The agents' clock: virtual (as fast as possible), scaled:K (wall clock times K) or
    /// real.
    #[arg(long, default_value = "virtual")]
    clock: ClockSpec,
    /// Planning method.
    #[arg(long, value_enum, default_value = "agcvg")]
    method: MethodArg,
    /// Fleet id.
    #[arg(long, default_value = "sim")]
    fleet: String,
    /// Write each team's execution (`<team>.json`, plan file format) and a picture of its
    /// planned and executed tracks side by side (`<team>.svg`) here, with `report.json`.
    #[arg(long)]
    record_dir: Option<PathBuf>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Progress while it runs (scaled or real clock).
    #[arg(long, value_enum, default_value = "auto")]
    progress: Progress,
    /// The agcvg-agent binary (default: next to this one, else on PATH).
    #[arg(long)]
    agent: Option<PathBuf>,
    /// Agents give up after this many seconds (wall clock) without a segment or an answer
    /// from their peer.
    #[arg(long, default_value_t = 120.0)]
    patience: f64,
    /// Log filter for the agents (their last lines are shown when one fails). zenoh's own
    /// warnings are summarised in one line per agent unless the filter names zenoh
    /// (`warn,zenoh=warn` shows each).
    #[arg(long, default_value = "warn")]
    agent_log: String,
    /// Seconds of battery every team keeps in reserve (overrides `[uav] reserve`; see
    /// `plan`). With a scaled or real clock a late UGV can only be met with a reserve.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true, value_parser = super::parse_reserve)]
    reserve: Option<f64>,
    /// Serve the live view in a browser here, e.g. 127.0.0.1:8080 (the page at `/`, the JSON
    /// API under `/api/`; docs/web.md). Off by default.
    #[arg(long, value_name = "ADDR")]
    http: Option<String>,
    /// With --http: once the simulation has ended and its report is out, keep the page up
    /// (every mission's end and verdict, the vehicles where they stopped) until SIGINT or
    /// SIGTERM (Ctrl-C), then exit with the simulation's status. Without it the page goes
    /// when `sim` ends. An interrupted simulation does not stay.
    #[arg(long, requires = "http")]
    http_stay: bool,
    /// Start an agent that dies again (after a second), up to N times each, instead of
    /// stopping the simulation; the restarts are reported.
    #[arg(long, value_name = "N", default_value_t = 0)]
    restart_agents: u32,
    /// Plain loopback TCP between the router and the agents. Without it the run makes a fleet
    /// of its own (a CA and a certificate per vehicle, in its temporary folder) and runs as a
    /// deployment does: mutual TLS, the access control, signed segments; `status` then
    /// connects with the operator's file the log names.
    #[arg(long)]
    insecure: bool,
    /// The links' lease, seconds: a link that carries nothing this long is closed (keep-alives
    /// at a quarter of it). Over quic/ (the secure runs; UDP) it is also how long the fleet
    /// takes to see a dead agent gone, and a dead agent is started again (--restart-agents)
    /// only after it. 60 s keeps hundreds of agents that starve one another on two cores
    /// connected; a run of a few teams can see losses sooner (e.g. 2).
    #[arg(long, default_value_t = sim::DEFAULT_SIM_LEASE_S, value_parser = |s: &str| super::lease_seconds(s, 600.0))]
    lease: f64,
    /// How many endpoints the router listens on, the agents spread over them in turn (zenoh
    /// accepts one endpoint's connections one at a time).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    listeners: u16,
    /// How many agents may be coming up at once: the next one starts when fewer than N of
    /// those started have been seen up by the router (0: every agent at once). A thousand
    /// agents started together on two cores starve the router's handshakes; over quic/ a
    /// client not answered within 30 s gives up, and the listener then waits out the abandoned
    /// handshake with every client behind it (docs/runtime.md, "Hundreds of teams").
    #[arg(long, value_name = "N", default_value_t = sim::DEFAULT_START_WINDOW)]
    start_window: usize,
    /// Fault injection: hold vehicle VEHICLE up for SECONDS at mission time T
    /// (`VEHICLE=T:SECONDS`, repeatable; vehicle ids as in the report, e.g.
    /// `field-trial-large-ugv1=200:40`).
    #[arg(long, value_name = "VEHICLE=T:SECONDS")]
    stall: Vec<VehicleStall>,
    /// The vehicles the agents drive.
    #[command(flatten)]
    vehicles: VehicleArgs,
}

/// Progress while a simulation runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Progress {
    /// Bars on a terminal, plain lines otherwise; nothing in virtual time.
    Auto,
    /// Plain lines, one per vehicle and segment.
    Plain,
    /// No progress.
    Off,
}

impl Progress {
    fn style(self, clock: ClockSpec) -> BoardStyle {
        match self {
            Progress::Off => BoardStyle::Off,
            Progress::Plain => BoardStyle::Lines,
            Progress::Auto if clock == ClockSpec::Virtual => BoardStyle::Off,
            Progress::Auto if std::io::stderr().is_terminal() => BoardStyle::Bars,
            Progress::Auto => BoardStyle::Lines,
        }
    }
}

impl SimArgs {
    pub fn run(self) -> Result<()> {
        // The report goes into --record-dir at the end: refused now if it could not be.
        let report_file = self.record_dir.as_ref().map(|d| d.join("report.json"));
        if self.record_dir.as_ref().is_some_and(|d| d.is_dir()) {
            super::check_outputs(&[("--record-dir", report_file.as_deref())])?;
        }
        if !(self.patience.is_finite() && self.patience > 0.0) {
            bail!(
                "--patience must be a positive number of seconds, got {}",
                self.patience
            );
        }
        agcvg_shared::keys::check_id(&self.fleet).context("--fleet")?;
        let autopilots =
            self.vehicles
                .autopilots(self.clock, &self.stall, self.agent.as_deref())?;
        let mut opts = SimOptions {
            scenarios: self.scenarios,
            method: self.method.into(),
            clock: self.clock,
            fleet: self.fleet,
            record_dir: self.record_dir,
            agent: self.agent.unwrap_or_else(sim::default_agent),
            patience: std::time::Duration::from_secs_f64(self.patience),
            agent_log: self.agent_log,
            stalls: self.stall,
            http: self.http,
            restart_agents: self.restart_agents,
            insecure: self.insecure,
            lease: std::time::Duration::from_secs_f64(self.lease),
            listeners: self.listeners.into(),
            start_window: self.start_window,
            autopilots: None,
        };
        opts.autopilots = autopilots;
        let started = Instant::now();
        let teams = sim::plan_teams(&opts.scenarios, opts.method, self.reserve)?;
        check_teams(&opts, &teams)?;
        let planning_s = started.elapsed().as_secs_f64();
        eprintln!(
            "planned {} teams in {:.2} s; starting the planner service and {} agents ({} clock)",
            teams.len(),
            planning_s,
            teams.iter().map(|t| t.plan.vehicles.len()).sum::<usize>(),
            opts.clock
        );
        let board = Board::new(self.progress.style(opts.clock), Box::new(std::io::stderr()));
        let rt = runtime()?;
        let json = self.json;
        let deliver = |report: &sim::SimReport| -> Result<()> {
            if let Some(dir) = &opts.record_dir {
                let path = dir.join("report.json");
                write_file(&path, &serde_json::to_string_pretty(report)?)?;
            }
            match json {
                true => emit(&(serde_json::to_string_pretty(report)? + "\n")),
                false => emit(&sim::format_report(report)),
            }
        };
        let (report, delivered) = rt.block_on(async {
            let stop = agcvg_agent::cli::stop_signal();
            let ended = Arc::new(AtomicBool::new(false));
            exit_on_second_signal(stop.clone(), ended.clone());
            let report = sim::run_sim(&opts, teams, planning_s, board, stop.clone()).await;
            let url = report.as_ref().ok().and_then(|r| r.web.clone());
            match url {
                Some(url) if self.http_stay && !*stop.borrow() => {
                    ended.store(true, Ordering::SeqCst);
                    let out = deliver(report.as_ref().expect("a report"));
                    eprintln!("the simulation has ended; its web view stays up at {url} until Ctrl-C (SIGINT or SIGTERM)");
                    let mut stop = stop;
                    let _ = stop.wait_for(|s| *s).await;
                    (report, Some(out))
                }
                _ => (report, None),
            }
        });
        // Nothing the simulation left running holds its exit up.
        rt.shutdown_timeout(std::time::Duration::from_secs(5));
        let report = report?;
        match delivered {
            Some(out) => out?,
            None => deliver(&report)?,
        }
        if !report.ok {
            bail!(
                "the simulation did not succeed{}",
                report
                    .stopped
                    .as_deref()
                    .map(|s| format!(": {s}"))
                    .unwrap_or_default()
            );
        }
        Ok(())
    }
}

/// The first SIGINT or SIGTERM stops the simulation in order (agents stopped, records and the
/// report written, every stage bounded in time); a second one while it stops exits at once,
/// status 130, without the report.
fn exit_on_second_signal(mut stop: tokio::sync::watch::Receiver<bool>, ended: Arc<AtomicBool>) {
    tokio::spawn(async move {
        // After the end (`--http-stay`), a signal only takes the page down.
        if stop.wait_for(|s| *s).await.is_err() || ended.load(Ordering::SeqCst) {
            return;
        }
        eprintln!("interrupted: stopping the agents and writing the report (interrupt again to exit at once)");
        let mut again = agcvg_agent::cli::stop_signal();
        if again.wait_for(|s| *s).await.is_ok() {
            eprintln!("interrupted again: exiting now, without the report");
            std::process::exit(130);
        }
    });
}

/// Every stall names a vehicle of the simulation; teams without a reserve on a wall clock are
/// warned about.
fn check_teams(opts: &SimOptions, teams: &[sim::Team]) -> Result<()> {
    let ids: Vec<&str> = teams
        .iter()
        .flat_map(|t| t.plan.vehicles.iter().map(|v| v.id.as_str()))
        .collect();
    for s in &opts.stalls {
        if !ids.contains(&s.vehicle.as_str()) {
            bail!(
                "--stall: no vehicle `{}` in this simulation (vehicles: {})",
                s.vehicle,
                ids.join(", ")
            );
        }
    }
    if opts.clock != ClockSpec::Virtual {
        for t in teams.iter().filter(|t| t.world.file.uav.reserve.is_none()) {
            eprintln!(
                "warning: team {} plans without a battery reserve: a UGV late by even a moment would leave its UAV no battery to reach it (give --reserve SECONDS)",
                t.name
            );
        }
    }
    Ok(())
}
