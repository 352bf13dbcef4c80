//! Property tests on seeded random maps: the planner returns a valid plan or a clear refusal,
//! never an invalid plan and never a panic.

use agcvg_planner::synthetic::random_world;
use agcvg_planner::{validate, Method, PlanError, PlanOptions, Prepared, ValidateOptions};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

proptest! {
    // A fixed seed: the same 128 maps on every run (CI proves what a rerun shows). A map that
    // fails is kept as a named test below.
    #![proptest_config(ProptestConfig {
        cases: 128,
        rng_seed: RngSeed::Fixed(0xA6C7_2024),
        ..ProptestConfig::default()
    })]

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

/// A random map proptest found (unseeded, 2026-12-15) on which AG-Cvg's plan left 2% of the
/// UGV's region uncovered (0.9787, below the validator's 0.99): two corner pixels its path drove
/// over, one a lane of a single pixel (no segment at all), and the whole-region sweep's path was
/// the one candidate that got no touch-up.
#[test]
fn random_map_5992693999282912869_of_side_24_is_covered() {
    let world = random_world(5992693999282912869, 24).expect("a world");
    let prep = Prepared::new(&world, &PlanOptions::default()).expect("prepared");
    let plan = prep.plan(Method::Agcvg).expect("a plan");
    let r = validate(&plan, &world, ValidateOptions::default());
    assert!(r.is_valid(), "{:?}", r.violations);
}

/// More maps a wider search found (3 x 3000 seeded maps, 2026-12-15), each now a test: two whose
/// UAV region is small enough that one pixel missed is more than 1% (the path was judged on the
/// region with its gaps closed, where the same pixel counted less), and one whose UGV lane ended
/// on a pixel's border next to ground it may not drive on (the end read back from an
/// interpolation 2e-15 m beyond it).
#[test]
fn more_random_maps_found_by_a_wider_search_give_valid_plans() {
    for (seed, side) in [
        (1850577975366740994, 24),
        (4427676599297695133, 29),
        (18151613791198654011, 27),
    ] {
        let world = random_world(seed, side).expect("a world");
        let prep = Prepared::new(&world, &PlanOptions::default()).expect("prepared");
        for m in Method::ALL {
            let plan = prep.plan(m).expect("a plan");
            let r = validate(&plan, &world, ValidateOptions::default());
            assert!(r.is_valid(), "seed {seed} {}: {:?}", m.name(), r.violations);
        }
    }
}
