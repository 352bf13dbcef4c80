//! The paper's experiment: every method on every scenario, rendezvous overhead and makespan side
//! by side, each method's relative reduction of the overhead against greedy, the lower bounds and
//! the optimality gaps.

use crate::bound::optimum::Optimum;
use crate::bound::LowerBound;
use crate::check::validate::{validate, ValidateOptions};
use crate::error::ScenarioError;
use crate::map::world::World;
use crate::method::Method;
use crate::prepare::{PlanOptions, Prepared};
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
    /// Optimality gaps `(value - bound) / value` of overhead and makespan.
    pub gaps: Option<(f64, f64)>,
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
    /// `(greedy - agcvg+) / greedy` overhead.
    pub reduction_plus: Option<f64>,
    /// Lower bounds on overhead and makespan for these coverage paths.
    pub lower_bound: Option<LowerBound>,
    /// On small instances, the exact optima over the in-order plan class (see `optimum`).
    pub optimum: Option<Optimum>,
}

/// Runs every method on each scenario file.
pub fn compare(paths: &[impl AsRef<Path>]) -> Vec<CompareRow> {
    compare_loaded(
        paths
            .iter()
            .map(|p| (p.as_ref().display().to_string(), World::load(p.as_ref())))
            .collect(),
    )
}

/// Runs every method on each scenario already read (named for the rows of those that failed).
pub fn compare_loaded(worlds: Vec<(String, Result<World, ScenarioError>)>) -> Vec<CompareRow> {
    worlds
        .into_iter()
        .map(|(name, w)| compare_one(&name, w))
        .collect()
}

fn failed(method: &str, e: String) -> MethodResult {
    MethodResult {
        method: method.into(),
        overhead: None,
        makespan: None,
        sorties: None,
        repairs: None,
        coverage: None,
        gaps: None,
        valid: false,
        error: Some(e),
    }
}

fn compare_one(name: &str, world: Result<World, ScenarioError>) -> CompareRow {
    let world = match world {
        Ok(w) => w,
        Err(e) => {
            return CompareRow {
                scenario: name.to_string(),
                results: Method::ALL
                    .iter()
                    .map(|m| failed(m.name(), e.to_string()))
                    .collect(),
                reduction: None,
                reduction_plus: None,
                lower_bound: None,
                optimum: None,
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
                        gaps: plan.metrics.gaps(),
                        valid: report.is_valid(),
                        error: report.violations.first().cloned(),
                    }
                }
            },
        })
        .collect();
    let against_greedy = |k: usize| match (results[k].overhead, results[1].overhead) {
        (Some(a), Some(g)) if g > 0.0 => Some((g - a) / g),
        _ => None,
    };
    CompareRow {
        scenario: world.file.name.clone(),
        reduction: against_greedy(0),
        reduction_plus: against_greedy(2),
        lower_bound: prep.as_ref().ok().map(Prepared::lower_bound),
        optimum: prep.as_ref().ok().and_then(Prepared::optimum),
        results,
    }
}

/// The comparison as a text table with a mean row.
pub fn format_table(rows: &[CompareRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<19} {:>21} {:>8} {:>15} {:>22} {:>7} {:>13} {:>8} {:>11}",
        "", "overhead", "lower", "reduction", "makespan s", "lower", "sorties", "min", "valid"
    );
    let _ = writeln!(
        s,
        "{:<19} {:>7}{:>7}{:>7} {:>8} {:>7}{:>8} {:>7}{:>8}{:>7} {:>7} {:>13} {:>8} {:>11}",
        "scenario",
        "agcvg",
        "greedy",
        "agcvg+",
        "bound",
        "agcvg",
        "agcvg+",
        "agcvg",
        "greedy",
        "agcvg+",
        "bound",
        "a/g/+",
        "coverage",
        "a/g/+"
    );
    let pct = |v: Option<f64>| {
        v.map(|x| format!("{}%", agcvg_shared::fixed(x * 100.0, 1)))
            .unwrap_or("-".into())
    };
    let secs = |v: Option<f64>| v.map(|x| format!("{x:.0}")).unwrap_or("-".into());
    for r in rows {
        let res = &r.results;
        let sorties: Vec<String> = res
            .iter()
            .map(|m| m.sorties.map(|x| x.to_string()).unwrap_or("-".into()))
            .collect();
        let valid: Vec<&str> = res
            .iter()
            .map(|m| if m.valid { "yes" } else { "NO" })
            .collect();
        let min_cov = res
            .iter()
            .filter_map(|m| m.coverage)
            .map(|(a, b)| a.min(b))
            .reduce(f64::min);
        let lb = r.lower_bound;
        let _ = writeln!(
            s,
            "{:<19} {:>7}{:>7}{:>7} {:>8} {:>7}{:>8} {:>7}{:>8}{:>7} {:>7} {:>13} {:>8} {:>11}",
            truncate(&r.scenario, 19),
            pct(res[0].overhead),
            pct(res[1].overhead),
            pct(res[2].overhead),
            pct(lb.map(|b| b.overhead)),
            pct(r.reduction),
            pct(r.reduction_plus),
            secs(res[0].makespan),
            secs(res[1].makespan),
            secs(res[2].makespan),
            secs(lb.map(|b| b.makespan)),
            sorties.join("/"),
            pct(min_cov),
            valid.join("/")
        );
    }
    let mean = |f: &dyn Fn(&CompareRow) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = rows.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let _ = writeln!(
        s,
        "{:<19} {:>7}{:>7}{:>7} {:>8} {:>7}{:>8}",
        "mean",
        pct(mean(&|r| r.results[0].overhead)),
        pct(mean(&|r| r.results[1].overhead)),
        pct(mean(&|r| r.results[2].overhead)),
        pct(mean(&|r| r.lower_bound.map(|b| b.overhead))),
        pct(mean(&|r| r.reduction)),
        pct(mean(&|r| r.reduction_plus)),
    );
    // Optimality gaps against the bounds, per method: (value - bound) / value.
    for (k, m) in Method::ALL.iter().enumerate() {
        let gaps: Vec<(f64, f64)> = rows.iter().filter_map(|r| r.results.get(k)?.gaps).collect();
        if gaps.is_empty() {
            continue;
        }
        let n = gaps.len() as f64;
        let _ = writeln!(
            s,
            "gap to the lower bound, {:<7} overhead mean {:>5.1}% worst {:>5.1}%; makespan mean {:>4.1}% worst {:>4.1}%",
            m.name(),
            gaps.iter().map(|g| g.0).sum::<f64>() / n * 100.0,
            gaps.iter().map(|g| g.0).fold(0.0, f64::max) * 100.0,
            gaps.iter().map(|g| g.1).sum::<f64>() / n * 100.0,
            gaps.iter().map(|g| g.1).fold(0.0, f64::max) * 100.0,
        );
    }
    // Exact optima of the small instances: how far each method is from them.
    for r in rows {
        let Some(opt) = r.optimum else { continue };
        let gap = |v: Option<f64>, o: f64| {
            // A gap that rounds to zero is +0.0%, never -0.0%.
            v.map(|v| {
                let g = if v > 0.0 { 100.0 * (v - o) / v } else { 0.0 };
                format!("{:+.1}%", if g.abs() < 0.05 { 0.0 } else { g })
            })
            .unwrap_or("-".into())
        };
        let _ = writeln!(
            s,
            "exact optimum of {} (in-order plans): makespan {:.0} s, overhead {:.1}%; gaps agcvg/greedy/agcvg+ makespan {}/{}/{}, overhead {}/{}/{}",
            r.scenario,
            opt.makespan,
            100.0 * opt.overhead,
            gap(r.results[0].makespan, opt.makespan),
            gap(r.results[1].makespan, opt.makespan),
            gap(r.results[2].makespan, opt.makespan),
            gap(r.results[0].overhead, opt.overhead),
            gap(r.results[1].overhead, opt.overhead),
            gap(r.results[2].overhead, opt.overhead),
        );
    }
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
