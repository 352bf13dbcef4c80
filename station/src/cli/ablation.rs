//! `ablation`: what each construction of agcvg+ contributes.

use super::emit;
use agcvg_planner::{candidates, PlanOptions, Prepared};
use agcvg_station::load_world;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Measure what each idea of agcvg+ contributes: every construction it considers, on each
/// scenario, with the mean over all of them.
#[derive(clap::Args)]
pub struct AblationArgs {
    /// Scenario files (`-`: one read from stdin).
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// Print the rows and the means as JSON (`rows`, `means`) instead of tables.
    #[arg(long)]
    json: bool,
}

/// One construction on one scenario.
#[derive(Serialize)]
struct Row {
    scenario: String,
    construction: String,
    overhead: f64,
    makespan_s: f64,
    sorties: usize,
    /// Makespan over agcvg's on the same scenario.
    makespan_vs_agcvg: f64,
}

/// One construction over every scenario it planned.
#[derive(Serialize)]
struct Mean {
    construction: String,
    overhead: f64,
    makespan_vs_agcvg: f64,
    scenarios: usize,
}

impl AblationArgs {
    pub fn run(self) -> Result<()> {
        if self
            .scenarios
            .iter()
            .filter(|p| agcvg_station::is_stdio(p))
            .count()
            > 1
        {
            anyhow::bail!("`-` (stdin) can be only one of the scenarios");
        }
        let mut rows = Vec::new();
        let n = self.scenarios.len();
        for (k, path) in self.scenarios.iter().enumerate() {
            let began = std::time::Instant::now();
            rows.extend(scenario_rows(path)?);
            // Progress on stderr (the tables go to stdout): a scenario takes seconds.
            eprintln!(
                "ablation: {}/{n} {} ({:.1} s)",
                k + 1,
                path.display(),
                began.elapsed().as_secs_f64()
            );
        }
        let means = means(&rows);
        if self.json {
            let v = serde_json::json!({ "rows": rows, "means": means });
            return emit(&(serde_json::to_string_pretty(&v)? + "\n"));
        }
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<20} {:<18} {:>9} {:>11} {:>8}",
            "scenario", "construction", "overhead", "makespan s", "sorties"
        );
        for r in &rows {
            let _ = writeln!(
                out,
                "{:<20} {:<18} {:>8.2}% {:>11.0} {:>8}",
                r.scenario,
                r.construction,
                r.overhead * 100.0,
                r.makespan_s,
                r.sorties
            );
        }
        let _ = writeln!(out, "\nmean over {} scenarios:", self.scenarios.len());
        let _ = writeln!(
            out,
            "{:<18} {:>9} {:>22} {:>10}",
            "construction", "overhead", "makespan / agcvg's", "scenarios"
        );
        for m in &means {
            let _ = writeln!(
                out,
                "{:<18} {:>8.2}% {:>22.4} {:>10}",
                m.construction,
                m.overhead * 100.0,
                m.makespan_vs_agcvg,
                m.scenarios
            );
        }
        emit(&out)
    }
}

/// Every construction on one scenario.
fn scenario_rows(path: &Path) -> Result<Vec<Row>> {
    let world = load_world(path, None)?;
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
    Ok(cands
        .iter()
        .map(|c| Row {
            scenario: world.file.name.clone(),
            construction: c.name.clone(),
            overhead: c.overhead,
            makespan_s: c.makespan,
            sorties: c.outcome.timeline.sorties.len(),
            makespan_vs_agcvg: c.makespan / base,
        })
        .collect())
}

/// Per construction, in the order first seen: mean overhead and makespan ratio.
fn means(rows: &[Row]) -> Vec<Mean> {
    let mut out: Vec<(String, Vec<&Row>)> = Vec::new();
    for r in rows {
        match out.iter_mut().find(|(n, _)| *n == r.construction) {
            Some((_, v)) => v.push(r),
            None => out.push((r.construction.clone(), vec![r])),
        }
    }
    out.into_iter()
        .map(|(construction, v)| {
            let n = v.len() as f64;
            Mean {
                construction,
                overhead: v.iter().map(|r| r.overhead).sum::<f64>() / n,
                makespan_vs_agcvg: v.iter().map(|r| r.makespan_vs_agcvg).sum::<f64>() / n,
                scenarios: v.len(),
            }
        })
        .collect()
}
