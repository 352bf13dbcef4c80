//! `plan`: one scenario to a checked plan file.

use super::{check_outputs, emit, one_stdio, write_file, MethodArg};
use crate::cli::Result;
use agcvg_planner::{render_svg, PlanOptions};
use agcvg_station::is_stdio;
use agcvg_station::plan_mission;
use anyhow::bail;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Plan one scenario and write the plan file (stdout without --out).
///
/// A summary line (rendezvous, sorties, overhead, makespan, coverage, planning time) goes to
/// stderr, or as JSON to stdout with --json. `-` reads the scenario from stdin (its relative
/// paths then start at the working directory) or writes a file to stdout.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// The scenario file (TOML); `-` for stdin.
    scenario: PathBuf,
    /// Planning method: agcvg (the paper's), greedy (its baseline) or agcvg+ (beyond the
    /// paper: never worse than agcvg in overhead or makespan).
    #[arg(long, value_enum, default_value = "agcvg")]
    method: MethodArg,
    /// Where to write the plan (JSON); stdout when absent or `-`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also draw the plan as an SVG picture here (`-`: stdout).
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Print the summary as JSON on stdout (`scenario`, `method`, `metrics`, the files
    /// written) instead of a line on stderr; needs --out for the plan itself.
    #[arg(long)]
    json: bool,
    /// Seconds of battery to keep in reserve (overrides `[uav] reserve`): every sortie is
    /// planned to last at most battery - reserve, so the runtime can meet a late UGV.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true, value_parser = super::parse_reserve)]
    reserve: Option<f64>,
    /// agcvg+ only: stop trying constructions after this many seconds and keep the best
    /// plan found so far (without it every construction is tried and the plan is
    /// deterministic).
    #[arg(long, value_name = "S")]
    time_limit: Option<f64>,
}

impl PlanArgs {
    pub fn run(self) -> Result<()> {
        let stdout_plan = self.out.as_deref().is_none_or(is_stdio);
        one_stdio(&[
            ("the plan (--out)", stdout_plan.then_some(Path::new("-"))),
            ("--svg", self.svg.as_deref()),
            ("--json", self.json.then_some(Path::new("-"))),
        ])?;
        check_outputs(&[
            ("--out", self.out.as_deref()),
            ("--svg", self.svg.as_deref()),
        ])?;
        let method = self.method.into();
        let started = Instant::now();
        let mut options = PlanOptions::default();
        if let Some(t) = self.time_limit {
            if !(t.is_finite() && t > 0.0) {
                bail!("--time-limit must be a positive number of seconds, got {t}");
            }
            options.time_limit = Some(std::time::Duration::from_secs_f64(t));
        }
        options.progress = Some(std::sync::Arc::new(|line: &str| eprintln!("{line}")));
        let (world, mut plan) = plan_mission(&self.scenario, self.reserve, method, &options)?;
        plan.metrics.planning_ms = started.elapsed().as_secs_f64() * 1e3;
        if let Some(p) = &self.svg {
            let title = format!("{} ({})", world.file.name, method.name());
            write_file(p, &render_svg(&world, &plan, &title))?;
        }
        let json = serde_json::to_string_pretty(&plan)?;
        match &self.out {
            Some(p) => write_file(p, &json)?,
            None => emit(&(json + "\n"))?,
        }
        let m = &plan.metrics;
        if self.json {
            let v = serde_json::json!({
                "scenario": plan.scenario,
                "method": plan.method,
                "out": self.out,
                "svg": self.svg,
                "metrics": m,
            });
            return emit(&(serde_json::to_string_pretty(&v)? + "\n"));
        }
        eprintln!(
            "{} / {}: {} rendezvous, {} sorties (largest {:.1} s of {:.0} s), overhead {:.2}% (lower bound {:.2}%), makespan {:.1} s (lower bound {:.1} s), UAV hover {:.1} s, UGV wait {:.1} s, coverage UAV {:.2}% UGV {:.2}%, t_max {:.1} s, {} repairs, planned in {:.0} ms",
            plan.scenario,
            plan.method,
            m.rendezvous,
            m.sorties,
            m.max_airborne,
            plan.params.uav.battery,
            m.overhead * 100.0,
            m.overhead_lower_bound.unwrap_or(0.0) * 100.0,
            m.makespan,
            m.makespan_lower_bound.unwrap_or(0.0),
            m.uav_hover,
            m.ugv_wait,
            m.uav_coverage * 100.0,
            m.ugv_coverage * 100.0,
            m.t_max.unwrap_or(0.0),
            m.repairs.unwrap_or(0),
            m.planning_ms
        );
        Ok(())
    }
}
