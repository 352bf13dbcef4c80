//! `ablation`: what each construction of agcvg+ contributes.

use super::emit;
use agcvg_planner::{candidates, PlanOptions, Prepared, World};
use anyhow::Result;
use std::fmt::Write;
use std::path::PathBuf;

/// Measure what each idea of agcvg+ contributes: every construction it considers, on each
/// scenario, with the mean over all of them.
#[derive(clap::Args)]
pub struct AblationArgs {
    /// Scenario files.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
}

/// Per construction: overheads, and makespans relative to agcvg's.
type Table = Vec<(String, Vec<f64>, Vec<f64>)>;

impl AblationArgs {
    pub fn run(self) -> Result<()> {
        let mut out = String::new();
        let mut table: Table = Vec::new();
        let _ = writeln!(
            out,
            "{:<20} {:<18} {:>9} {:>11} {:>8}",
            "scenario", "construction", "overhead", "makespan s", "sorties"
        );
        for path in &self.scenarios {
            scenario_rows(path, &mut out, &mut table)?;
        }
        let _ = writeln!(out, "\nmean over {} scenarios:", self.scenarios.len());
        let _ = writeln!(
            out,
            "{:<18} {:>9} {:>22} {:>10}",
            "construction", "overhead", "makespan / agcvg's", "scenarios"
        );
        for (name, o, mk) in &table {
            let _ = writeln!(
                out,
                "{:<18} {:>8.2}% {:>22.4} {:>10}",
                name,
                o.iter().sum::<f64>() / o.len() as f64 * 100.0,
                mk.iter().sum::<f64>() / mk.len() as f64,
                o.len()
            );
        }
        emit(&out)
    }
}

/// One scenario's rows, and its constructions added to the table.
fn scenario_rows(path: &std::path::Path, out: &mut String, table: &mut Table) -> Result<()> {
    let world = World::load(path)?;
    let prep = Prepared::new(&world, &PlanOptions::default())?;
    let cands = candidates(&prep);
    let Some(base) = cands
        .iter()
        .find(|c| c.name == "agcvg")
        .or(cands.first())
        .map(|c| c.makespan)
    else {
        anyhow::bail!("{}: no construction plans this scenario", path.display());
    };
    for c in &cands {
        let _ = writeln!(
            out,
            "{:<20} {:<18} {:>8.2}% {:>11.0} {:>8}",
            world.file.name,
            c.name,
            c.overhead * 100.0,
            c.makespan,
            c.outcome.timeline.sorties.len()
        );
        match table.iter_mut().find(|t| t.0 == c.name) {
            Some(t) => {
                t.1.push(c.overhead);
                t.2.push(c.makespan / base);
            }
            None => table.push((c.name.clone(), vec![c.overhead], vec![c.makespan / base])),
        }
    }
    Ok(())
}
