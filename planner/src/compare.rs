//! The paper's experiment: every method on every scenario, rendezvous overhead and makespan side
//! by side, with AG-Cvg's relative reduction of the overhead against greedy.

use crate::planner::{Method, PlanOptions, Prepared};
use crate::validate::{validate, ValidateOptions};
use crate::world::World;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// One method on one scenario.
#[derive(Clone, Debug, Serialize)]
pub struct MethodResult {
    /// Method name.
    pub method: String,
    /// Rendezvous overhead `(L1 - L2) / L1`, when a plan exists.
    pub overhead: Option<f64>,
    /// Makespan, seconds.
    pub makespan: Option<f64>,
    /// Sorties.
    pub sorties: Option<usize>,
    /// Repairs made.
    pub repairs: Option<usize>,
    /// Coverage of `M_a` and of `M_g` (fractions of their pixels).
    pub coverage: Option<(f64, f64)>,
    /// Whether the plan passed the validator.
    pub valid: bool,
    /// Why there is no plan, or what the validator found.
    pub error: Option<String>,
}

/// All methods on one scenario.
#[derive(Clone, Debug, Serialize)]
pub struct CompareRow {
    /// Scenario name (or file, when it did not load).
    pub scenario: String,
    /// One entry per method, in [`Method::ALL`] order.
    pub results: Vec<MethodResult>,
    /// `(greedy - agcvg) / greedy` overhead, when both exist and greedy's is positive.
    pub reduction: Option<f64>,
}

/// Runs every method on each scenario file.
pub fn compare(paths: &[impl AsRef<Path>]) -> Vec<CompareRow> {
    paths.iter().map(|p| compare_one(p.as_ref())).collect()
}

fn failed(method: &str, e: String) -> MethodResult {
    MethodResult {
        method: method.into(),
        overhead: None,
        makespan: None,
        sorties: None,
        repairs: None,
        coverage: None,
        valid: false,
        error: Some(e),
    }
}

fn compare_one(path: &Path) -> CompareRow {
    let world = match World::load(path) {
        Ok(w) => w,
        Err(e) => {
            return CompareRow {
                scenario: path.display().to_string(),
                results: Method::ALL
                    .iter()
                    .map(|m| failed(m.name(), e.to_string()))
                    .collect(),
                reduction: None,
            }
        }
    };
    let prep = Prepared::new(&world, &PlanOptions::default());
    let results: Vec<MethodResult> = Method::ALL
        .iter()
        .map(|&m| match &prep {
            Err(e) => failed(m.name(), e.to_string()),
            Ok(prep) => match prep.plan(m) {
                Err(e) => failed(m.name(), e.to_string()),
                Ok(plan) => {
                    let report = validate(&plan, &world, ValidateOptions::default());
                    MethodResult {
                        method: m.name().into(),
                        overhead: Some(plan.metrics.overhead),
                        makespan: Some(plan.metrics.makespan),
                        sorties: Some(plan.metrics.sorties),
                        repairs: plan.metrics.repairs,
                        coverage: Some((report.metrics.uav_coverage, report.metrics.ugv_coverage)),
                        valid: report.is_valid(),
                        error: report.violations.first().cloned(),
                    }
                }
            },
        })
        .collect();
    let reduction = match (results[0].overhead, results[1].overhead) {
        (Some(a), Some(g)) if g > 0.0 => Some((g - a) / g),
        _ => None,
    };
    CompareRow {
        scenario: world.file.name.clone(),
        results,
        reduction,
    }
}

/// The comparison as a text table with a mean row.
pub fn format_table(rows: &[CompareRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<24} {:>12} {:>12} {:>10} {:>12} {:>12} {:>8} {:>8}",
        "scenario",
        "ovh agcvg",
        "ovh greedy",
        "reduction",
        "mk agcvg s",
        "mk greedy s",
        "sorties",
        "valid"
    );
    let pct = |v: Option<f64>| {
        v.map(|x| format!("{:.2}%", x * 100.0))
            .unwrap_or("-".into())
    };
    let secs = |v: Option<f64>| v.map(|x| format!("{x:.0}")).unwrap_or("-".into());
    for r in rows {
        let (a, g) = (&r.results[0], &r.results[1]);
        let sorties = format!(
            "{}/{}",
            a.sorties.map(|x| x.to_string()).unwrap_or("-".into()),
            g.sorties.map(|x| x.to_string()).unwrap_or("-".into())
        );
        let valid = format!(
            "{}/{}",
            if a.valid { "yes" } else { "NO" },
            if g.valid { "yes" } else { "NO" }
        );
        let min_cov = r
            .results
            .iter()
            .filter_map(|m| m.coverage)
            .map(|(a, b)| a.min(b))
            .reduce(f64::min);
        let _ = writeln!(
            s,
            "{:<24} {:>10} {:>10} {:>10} {:>11} {:>11} {:>8} {:>8} {:>8}",
            truncate(&r.scenario, 24),
            pct(a.overhead),
            pct(g.overhead),
            pct(r.reduction),
            secs(a.makespan),
            secs(g.makespan),
            sorties,
            pct(min_cov),
            valid
        );
    }
    let mean = |f: &dyn Fn(&CompareRow) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = rows.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let _ = writeln!(
        s,
        "{:<24} {:>10} {:>10} {:>10}",
        "mean",
        pct(mean(&|r| r.results[0].overhead)),
        pct(mean(&|r| r.results[1].overhead)),
        pct(mean(&|r| r.reduction)),
    );
    for r in rows {
        for m in &r.results {
            if let Some(e) = &m.error {
                let _ = writeln!(s, "  {} / {}: {e}", r.scenario, m.method);
            }
        }
    }
    s
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.into()
    } else {
        s.chars().take(n - 1).collect::<String>() + "~"
    }
}
