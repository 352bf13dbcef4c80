//! The planner on the real-like suite (`synthetic::suite`: rivers, noisy floor plans, fields with
//! roads, a large lake) and on seeded variants of it: every method plans every map (each is
//! feasible by construction, so a refusal would be false), every plan validates, `agcvg+` is no
//! worse than `agcvg` and `greedy` in overhead and makespan, and it stays well below greedy's
//! overhead on average. The full report (planning times, path / ideal, sorties from one point)
//! is `cargo run --release -p agcvg-planner --example suite`.

use agcvg_planner::synthetic::suite::{suite, variant, SiteMap};
use agcvg_planner::{validate, Method, PlanOptions, Prepared, ValidateOptions};

struct Row {
    name: String,
    overhead: [f64; 3],
    makespan: [f64; 3],
}

/// Plans one map with every method and checks what holds for each map.
fn check(site: SiteMap) -> Row {
    let name = site.file.name.clone();
    let world = site.world();
    let prep =
        Prepared::new(&world, &PlanOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut row = Row {
        name: name.clone(),
        overhead: [0.0; 3],
        makespan: [0.0; 3],
    };
    for (k, m) in Method::ALL.into_iter().enumerate() {
        let plan = prep
            .plan(m)
            .unwrap_or_else(|e| panic!("{name} / {}: refused: {e}", m.name()));
        let report = validate(&plan, &world, ValidateOptions::default());
        assert!(
            report.is_valid(),
            "{name} / {}: {:?}",
            m.name(),
            report.violations
        );
        row.overhead[k] = plan.metrics.overhead;
        row.makespan[k] = plan.metrics.makespan;
    }
    // agcvg+ (index 2) against agcvg (0) and greedy (1).
    for r in 0..2 {
        assert!(
            row.overhead[2] <= row.overhead[r] + 1e-9 && row.makespan[2] <= row.makespan[r] + 1e-6,
            "{name}: agcvg+ ({:.4}, {:.1} s) worse than {} ({:.4}, {:.1} s)",
            row.overhead[2],
            row.makespan[2],
            Method::ALL[r].name(),
            row.overhead[r],
            row.makespan[r]
        );
    }
    row
}

fn mean_reduction(rows: &[Row]) -> f64 {
    let red: Vec<f64> = rows
        .iter()
        .filter(|r| r.overhead[1] > 0.0)
        .map(|r| 1.0 - r.overhead[2] / r.overhead[1])
        .collect();
    red.iter().sum::<f64>() / red.len().max(1) as f64
}

/// The eight base maps: no refusal, every plan valid, agcvg+ no worse than either reference on
/// each, and at least 30% below greedy's overhead on average.
#[test]
fn every_real_like_map_plans_valid_and_agcvg_plus_beats_both_references() {
    let rows: Vec<Row> = suite().into_iter().map(check).collect();
    let red = mean_reduction(&rows);
    assert!(
        red >= 0.30,
        "agcvg+ reduces greedy's overhead by {:.1}% on average: {:?}",
        100.0 * red,
        rows.iter()
            .map(|r| (&r.name, r.overhead))
            .collect::<Vec<_>>()
    );
}

/// Seeded variants of every kind (other rivers, buildings, farms, lakes, vehicles): the same
/// guarantees on maps nobody tuned the planner for. More run in the `suite` example.
#[test]
fn seeded_variants_plan_valid_without_refusals() {
    let rows: Vec<Row> = (0..8).map(|seed| check(variant(seed))).collect();
    assert_eq!(rows.len(), 8);
}
