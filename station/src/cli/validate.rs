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
    /// Smallest accepted coverage of each region, as a fraction.
    #[arg(long, default_value_t = 0.99)]
    min_coverage: f64,
    /// Print the verdict as JSON (`valid`, `violations`, the recomputed `metrics`) on stdout.
    #[arg(long)]
    json: bool,
}

impl ValidateArgs {
    pub fn run(self) -> Result<()> {
        one_stdio(&[
            ("the scenario", Some(self.scenario.as_path())),
            ("the plan", Some(self.plan.as_path())),
        ])?;
        let world = load_world(&self.scenario, None)?;
        let plan = read_plan(&self.plan)?;
        let options = ValidateOptions {
            min_coverage: self.min_coverage,
            check_metrics: true,
        };
        let report = validate(&plan, &world, options);
        if self.json {
            let v = serde_json::json!({
                "valid": report.is_valid(),
                "violations": report.violations,
                "metrics": report.metrics,
            });
            emit(&(serde_json::to_string_pretty(&v)? + "\n"))?;
            if !report.is_valid() {
                bail!("{} violations", report.violations.len());
            }
            return Ok(());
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
        let list: String = report
            .violations
            .iter()
            .map(|v| format!("violation: {v}\n"))
            .collect();
        emit(&list)?;
        bail!("{} violations", report.violations.len())
    }
}
