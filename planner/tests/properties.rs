//! Property tests on seeded random maps: the planner returns a valid plan or a clear refusal,
//! never an invalid plan and never a panic.

use agcvg_planner::synthetic::random_world;
use agcvg_planner::{validate, Method, PlanError, PlanOptions, Prepared, ValidateOptions};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    /// Random layouts, speeds and batteries: valid plans for both methods, or a named refusal.
    #[test]
    fn random_maps_give_valid_plans_or_clear_refusals(seed in any::<u64>(), side in 24usize..90) {
        let world = match random_world(seed, side) {
            Ok(w) => w,
            Err(e) => {
                // A refusal must say where.
                prop_assert!(e.to_string().contains("synthetic"), "{e}");
                return Ok(());
            }
        };
        let prep = match Prepared::new(&world, &PlanOptions::default()) {
            Ok(p) => p,
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                return Ok(());
            }
        };
        let mut agcvg = None;
        for m in Method::ALL {
            match prep.plan(m) {
                Ok(plan) => {
                    let r = validate(&plan, &world, ValidateOptions::default());
                    prop_assert!(r.is_valid(), "seed {seed} side {side} {}: {:?}", m.name(), r.violations);
                    let got = (plan.metrics.overhead, plan.metrics.makespan);
                    if m == Method::Agcvg {
                        agcvg = Some(got);
                    }
                    if let (Method::AgcvgPlus, Some(base)) = (m, agcvg) {
                        prop_assert!(got.0 <= base.0 + 1e-12 && got.1 <= base.1 + 1e-9,
                            "seed {seed}: agcvg+ {got:?} worse than agcvg {base:?}");
                    }
                }
                Err(PlanError::Infeasible { reason, .. }) => {
                    // agcvg+ plans whenever agcvg does: AG-Cvg is one of its candidates.
                    prop_assert!(m != Method::AgcvgPlus || agcvg.is_none());
                    prop_assert!(!reason.is_empty())
                }
                Err(PlanError::Scenario(e)) => prop_assert!(e.to_string().contains("uav.battery"), "{e}"),
                Err(e) => prop_assert!(false, "unexpected error {e}"),
            }
        }
    }
}
