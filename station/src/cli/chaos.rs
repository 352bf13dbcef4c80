//! `chaos`: seeded faults against whole missions, run after run.

use super::vehicles::VehicleArgs;
use super::{emit, runtime, write_file, MethodArg};
use agcvg_station::chaos::{self, ChaosOptions, FaultKind};
use anyhow::{bail, Result};
use std::path::PathBuf;

/// Run a chaos campaign: missions with seeded faults, every record checked.
///
/// Each run is a deployment in miniature on loopback: `serve` as a process of its own (with
/// its durable store), the UAV's and the UGV's agents as processes (zenoh peers with the team
/// link), and a TCP proxy of this command's own on each of the three links (UAV-ground,
/// UGV-ground, team). The mission runs on a scaled clock (about --wall seconds for the planned
/// makespan) and one fault is injected, drawn from --seed and the run's number: the UAV's agent
/// or the UGV's or both together SIGKILLed and started again, the UAV cut off from everyone,
/// or either agent frozen (SIGSTOP, then SIGCONT), each within half the battery reserve (the
/// UAV may have to hover through the outage, and the record counts every second of it), the
/// service SIGKILLed and started again 0.5 to 5 s later (its durable store cut to half its
/// size meanwhile, or not), the service frozen 0.5 to 10 s, the service's disk full 0.5 to 6 s
/// (its store on a tmpfs of its own, filled: root only), the service killed for good, a
/// link cut or black-holed for 0.5 to 6 s, the UGV stalled 2 to 30 s of mission time; the
/// kinds take turns. A run passes when it ends by itself within its bound (3 x the planned wall time +
/// 90 s), every process exits 0, the record (the service's, or the vehicles' journals when the
/// service is gone for good) is complete and validates, and the UAV's battery never went below
/// zero. The report is a table per kind of fault (runs, valid, invalid, hangs, negative
/// batteries, minimum battery margin, worst extra makespan) and every run that did not pass,
/// with its files kept under --dir. Exit status 0 only if every run passed.
#[derive(clap::Args)]
pub struct ChaosArgs {
    /// Scenario files; run N flies the (N mod count)-th.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// How many runs.
    #[arg(long, default_value_t = 10)]
    runs: usize,
    /// The campaign's seed (the same seed and run number inject the same fault).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Only run N of the campaign (repeatable): replays a run the report names.
    #[arg(long = "run", value_name = "N")]
    only: Vec<usize>,
    /// Only these kinds of fault, in turn (repeatable): uav-killed, ugv-killed,
    /// service-killed, service-lost, link-cut, black-hole, ugv-stall, uav-isolated,
    /// uav-frozen, ugv-frozen, both-killed, service-frozen, store-damaged, disk-full (the
    /// default: all of these; disk-full only where `serve` can be given a tmpfs of its own, as
    /// root), and ugv-isolated (only when asked: see docs/runtime.md); with --vehicles mavlink
    /// also autopilot-silent, pilot, weak-pack, gust (the UAV's simulated autopilot's own).
    #[arg(long = "fault", value_name = "KIND")]
    kinds: Vec<FaultKind>,
    /// Wall seconds a mission lasts as planned (the clock is scaled to it, but never faster
    /// than half the reserve per 0.15 s, the runtime's own lag after a fault: a large mission
    /// then takes longer).
    #[arg(long, default_value_t = 20.0)]
    wall: f64,
    /// Runs at once (each is three processes and three proxies).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Planning method.
    #[arg(long, value_enum, default_value = "agcvg")]
    method: MethodArg,
    /// Seconds of battery every mission keeps in reserve (overrides `[uav] reserve`; a
    /// scenario without one is planned with a quarter of its battery in reserve).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true, value_parser = super::parse_reserve)]
    reserve: Option<f64>,
    /// Where each run's files go (`run-NNN/`: logs, journals, record, durable store); those
    /// of runs that passed are removed unless --keep. Default: a folder in the temporary
    /// directory.
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Keep the files of runs that passed too.
    #[arg(long)]
    keep: bool,
    /// The agcvg-agent binary (default: next to this one, else on PATH).
    #[arg(long)]
    agent: Option<PathBuf>,
    /// Print the report as JSON on stdout (every run, and the table).
    #[arg(long)]
    json: bool,
    /// Also write the JSON report here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The vehicles the agents drive: with `--vehicles mavlink` every run flies on two
    /// simulated autopilots (the clock at most `scaled:4`: a lost MAVLink command costs its 1 s
    /// of wall time, which the clock multiplies), the record judged with the
    /// autopilots' tolerance, and the campaign also draws the autopilot's own faults:
    /// autopilot-silent, pilot, weak-pack and gust (not ugv-stall, the built-in vehicle's).
    #[command(flatten)]
    vehicles: VehicleArgs,
}

impl ChaosArgs {
    pub fn run(self) -> Result<()> {
        if !(self.wall.is_finite() && self.wall >= 1.0) {
            bail!("--wall must be at least 1 s, got {}", self.wall);
        }
        super::check_outputs(&[("--report", self.report.as_deref())])?;
        let planner = std::env::current_exe()?;
        let dir = self.dir.unwrap_or_else(|| {
            std::env::temp_dir().join(format!("agcvg-chaos-{}", std::process::id()))
        });
        let agent = self.agent.unwrap_or_else(agcvg_station::sim::default_agent);
        // A campaign's clock is always scaled (by --wall), and stalls are a fault kind.
        let autopilots =
            self.vehicles
                .autopilots(agcvg_agent::ClockSpec::Real, &[], Some(agent.as_path()))?;
        let opts = ChaosOptions {
            scenarios: self.scenarios,
            runs: self.runs,
            seed: self.seed,
            only: self.only,
            kinds: self.kinds,
            wall: self.wall,
            jobs: self.jobs.max(1),
            method: self.method.into(),
            reserve: self.reserve,
            planner,
            agent,
            dir,
            keep: self.keep,
            autopilots,
        };
        eprintln!(
            "chaos campaign: {} runs, seed {}, {} at once; files in {}",
            if opts.only.is_empty() {
                opts.runs
            } else {
                opts.only.len()
            },
            opts.seed,
            opts.jobs,
            opts.dir.display()
        );
        let progress = |r: &chaos::RunOutcome| {
            eprintln!(
                "run {:>3} {}: {} ({:.1} s){}",
                r.run,
                if r.passed { "passed" } else { "FAILED" },
                r.fault,
                r.wall_s,
                if r.passed {
                    String::new()
                } else {
                    format!(": {}", r.problems.join("; "))
                }
            );
        };
        let report = runtime()?.block_on(async {
            let stop = agcvg_agent::cli::stop_signal();
            chaos::run_campaign(&opts, progress, stop).await
        })?;
        if let Some(path) = &self.report {
            write_file(path, &serde_json::to_string_pretty(&report)?)?;
        }
        if self.json {
            emit(&(serde_json::to_string_pretty(&report)? + "\n"))?;
        } else {
            emit(&chaos::format_report(&report))?;
        }
        if let Some(why) = &report.stopped {
            bail!(
                "campaign {why} after {} runs ({} did not pass)",
                report.runs.len(),
                report.runs.iter().filter(|r| !r.passed).count()
            );
        }
        if !report.ok {
            bail!(
                "{} of {} runs did not pass",
                report.runs.iter().filter(|r| !r.passed).count(),
                report.runs.len()
            );
        }
        Ok(())
    }
}
