//! `validate`: any plan file (or recorded execution) checked against its scenario.

use super::{emit, one_stdio, read_plan};
use agcvg_planner::{validate, ValidateOptions};
use agcvg_station::load_world;
use anyhow::{bail, Result};
use std::path::PathBuf;

/// Check a plan file against its scenario and the time and energy model.
#[derive(clap::Args)]
pub struct ValidateArgs {
    /// The scenario file the plan was made for; `-` for stdin.
    scenario: PathBuf,
    /// The plan file (JSON); `-` for stdin.
    plan: PathBuf,
    /// Smallest accepted coverage of each region, as a fraction (default 0.99; 0 for the
    /// record of a mission the operator ended, `executed-ended`: what did not run is not
    /// missing).
    #[arg(long)]
    min_coverage: Option<f64>,
    /// Print the verdict as JSON (`valid`, `violations`, the recomputed `metrics`) on stdout.
    #[arg(long)]
    json: bool,
    /// Print at most this many violations (then how many more there are): a broken plan of
    /// millions of points would otherwise print millions of lines.
    #[arg(long, value_name = "N", default_value_t = 100)]
    max_violations: usize,
}

impl ValidateArgs {
    pub fn run(self) -> Result<()> {
        one_stdio(&[
            ("the scenario", Some(self.scenario.as_path())),
            ("the plan", Some(self.plan.as_path())),
        ])?;
        let world = load_world(&self.scenario, None)?;
        let plan = read_plan(&self.plan)?;
        let ended = plan.method == agcvg_station::record::ENDED;
        let min_coverage = self.min_coverage.unwrap_or(if ended { 0.0 } else { 0.99 });
        if ended && self.min_coverage.is_none() {
            eprintln!("the operator ended this mission (method `executed-ended`): coverage not checked (give --min-coverage to check it)");
        }
        let options = ValidateOptions {
            min_coverage,
            check_metrics: true,
        };
        let report = validate(&plan, &world, options);
        // A plan of another scenario fails in many ways; the reason comes first. The name alone
        // is not a violation: a scenario renamed or copied still validates its plans.
        let mismatch = (plan.scenario != world.file.name).then(|| {
            format!(
                "the plan names scenario `{}`, and {} is scenario `{}`",
                plan.scenario,
                self.scenario.display(),
                world.file.name
            )
        });
        if self.json {
            let shown = &report.violations[..report.violations.len().min(self.max_violations)];
            let v = serde_json::json!({
                "valid": report.is_valid(),
                "scenario_mismatch": mismatch,
                "violations": shown,
                "violations_total": report.violations.len(),
                "metrics": report.metrics,
            });
            emit(&(serde_json::to_string_pretty(&v)? + "\n"))?;
            if !report.is_valid() {
                bail!("{} violations", report.violations.len());
            }
            return Ok(());
        }
        if let Some(m) = &mismatch {
            if report.is_valid() {
                eprintln!("warning: {m}");
            } else {
                emit(&format!("{m}: is it the scenario the plan was made for?\n"))?;
            }
        }
        if report.is_valid() {
            return emit(&format!(
                "valid: {} sorties, makespan {:.1} s, coverage UAV {:.2}% UGV {:.2}%\n",
                report.metrics.sorties,
                report.metrics.makespan,
                report.metrics.uav_coverage * 100.0,
                report.metrics.ugv_coverage * 100.0
            ));
        }
        let mut list: String = report
            .violations
            .iter()
            .take(self.max_violations)
            .map(|v| format!("violation: {v}\n"))
            .collect();
        if let Some(more) = report.violations.len().checked_sub(self.max_violations) {
            if more > 0 {
                list += &format!("... and {more} more violations (--max-violations)\n");
            }
        }
        emit(&list)?;
        bail!("{} violations", report.violations.len())
    }
}
