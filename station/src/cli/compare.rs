//! `compare`: the paper's experiment, every method on every scenario.

use super::emit;
use anyhow::Result;
use std::path::PathBuf;

/// Run every method on each scenario and print the paper's comparison table.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// Scenario files.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Print the comparison as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

impl CompareArgs {
    pub fn run(self) -> Result<()> {
        let rows = agcvg_planner::compare(&self.scenarios);
        if self.json {
            emit(&(serde_json::to_string_pretty(&rows)? + "\n"))
        } else {
            emit(&agcvg_planner::format_table(&rows))
        }
    }
}
