//! `compare`: the paper's experiment, every method on every scenario.

use super::{emit, read_text};
use agcvg_planner::World;
use agcvg_station::is_stdio;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Run every method on each scenario and print the paper's comparison table.
#[derive(clap::Args)]
pub struct CompareArgs {
    /// Scenario files (`-`: one read from stdin).
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Print the comparison as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

impl CompareArgs {
    pub fn run(self) -> Result<()> {
        if self.scenarios.iter().filter(|p| is_stdio(p)).count() > 1 {
            anyhow::bail!("`-` (stdin) can be only one of the scenarios");
        }
        let mut worlds = Vec::new();
        for p in &self.scenarios {
            if is_stdio(p) {
                let text = read_text(p)?;
                let w = World::parse(&text, Path::new("<stdin>"), Path::new("."));
                worlds.push(("<stdin>".to_string(), w));
            } else {
                worlds.push((p.display().to_string(), World::load(p)));
            }
        }
        let rows = agcvg_planner::compare_loaded(worlds);
        if self.json {
            emit(&(serde_json::to_string_pretty(&rows)? + "\n"))
        } else {
            emit(&agcvg_planner::format_table(&rows))
        }
    }
}
