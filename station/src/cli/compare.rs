//! `compare`: the paper's experiment, every method on every scenario.

use super::{emit, one_stdin};
use agcvg_station::{is_stdio, read_world};
use anyhow::Result;
use std::path::PathBuf;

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
        one_stdin(&self.scenarios)?;
        let worlds = self
            .scenarios
            .iter()
            .map(|p| {
                let name = if is_stdio(p) {
                    "<stdin>".to_string()
                } else {
                    p.display().to_string()
                };
                (name, read_world(p))
            })
            .collect::<Vec<_>>();
        let unread: Vec<String> = worlds
            .iter()
            .filter(|(_, w)| w.is_err())
            .map(|(name, _)| name.clone())
            .collect();
        // One scenario at a time, each said on stderr as it ends (the table goes to stdout):
        // the 12 shipped scenarios take half a minute.
        let n = worlds.len();
        let mut rows = Vec::with_capacity(n);
        for (k, world) in worlds.into_iter().enumerate() {
            let name = world.0.clone();
            let began = std::time::Instant::now();
            rows.extend(agcvg_planner::compare_loaded(vec![world]));
            eprintln!(
                "compare: {}/{n} {name} ({:.1} s)",
                k + 1,
                began.elapsed().as_secs_f64()
            );
        }
        if self.json {
            emit(&(serde_json::to_string_pretty(&rows)? + "\n"))?;
        } else {
            emit(&agcvg_planner::format_table(&rows))?;
        }
        // A scenario that did not load is a failed comparison, whatever the others gave.
        if !unread.is_empty() {
            anyhow::bail!("{} did not load (the table says why)", unread.join(", "));
        }
        Ok(())
    }
}
