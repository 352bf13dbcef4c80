//! AG-Cvg (Karapetyan et al., ICRA 2024, Algorithm 1), steps 3 to 6, on prepared coverage paths.
//!
//! UAV clusters of flight time `T - t_off - t_lnd - 2 t_max`, UGV legs of `T - t_off - t_lnd`;
//! a Hungarian assignment of clusters to leg ends (cost: flight time from the cluster's end to the
//! leg's end); the paper's three cases: equal counts; more clusters (the rest are flown from the
//! UGV parked at the end of its path: extra columns at that point); fewer (unassigned legs carry
//! the UAV docked). Sorties follow the UGV's order. A sortie over the battery is repaired where
//! it stands (`repair`): landing at any point of the UGV's path it can reach in time, splitting
//! its cluster at the longest piece one battery can fly, riding further, or, with the UGV parked
//! at its end, driving the UGV to the ground nearest the cluster. Repairs are local: nothing
//! else is assigned again.

use crate::coverage::path::Path;
use crate::error::PlanError;
use crate::method::repair::Repairer;
use crate::prepare::{Outcome, Prepared};
use crate::rendezvous::cluster::cut;
use crate::rendezvous::hungarian::assign;
use crate::rendezvous::schedule::{Simulator, Sortie};
use agcvg_shared::Mode;

/// What the cluster-to-leg assignment counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AssignmentCost {
    /// The paper's: flight from the cluster's end to the leg's end.
    OneLeg,
    /// Both legs of the sortie (take-off point to cluster, cluster to rendezvous), with the
    /// cluster flown in whichever direction is shorter.
    BothLegs,
}

/// Plans by AG-Cvg.
pub fn plan_agcvg(prep: &Prepared) -> Result<Outcome, PlanError> {
    plan_assigned(prep, AssignmentCost::OneLeg)
}

/// AG-Cvg's steps 3 to 6 with the given assignment cost.
pub fn plan_assigned(prep: &Prepared, costs: AssignmentCost) -> Result<Outcome, PlanError> {
    let method = match costs {
        AssignmentCost::OneLeg => "agcvg",
        AssignmentCost::BothLegs => "agcvg-two-legs",
    };
    let m = prep.model;
    let budget = prep.cluster_budget().map_err(|e| paper_limit(e, method))?;
    let cuts = cut(prep.uav_path.length(), budget * m.uav_speed);
    let legs = prep.legs();
    let l_g = prep.ugv_path.length();
    let k_g = legs.len() - 1;
    let k_a = cuts.len() - 1;
    let cols = k_g.max(k_a);
    let ends = |k: usize| {
        (
            prep.uav_path.point_at(cuts[k]),
            prep.uav_path.point_at(cuts[k + 1]),
        )
    };
    let leg = |j: usize| {
        if j < k_g {
            (
                prep.ugv_path.point_at(legs[j]),
                prep.ugv_path.point_at(legs[j + 1]),
            )
        } else {
            let p = prep.ugv_path.point_at(l_g);
            (p, p)
        }
    };
    let mut cost = Vec::with_capacity(k_a * cols);
    let mut reversed = Vec::with_capacity(k_a * cols);
    for i in 0..k_a {
        let (c0, c1) = ends(i);
        for j in 0..cols {
            let (g0, g1) = leg(j);
            let (c, rev) = match costs {
                AssignmentCost::OneLeg => (c1.dist(g1), false),
                AssignmentCost::BothLegs => {
                    let fwd = g0.dist(c0) + c1.dist(g1);
                    let back = g0.dist(c1) + c0.dist(g1);
                    if back < fwd {
                        (back, true)
                    } else {
                        (fwd, false)
                    }
                }
            };
            cost.push(m.uav_time(c));
            reversed.push(rev);
        }
    }
    let of_cluster = assign(&cost, k_a, cols);
    let mut by_leg: Vec<Option<usize>> = vec![None; k_g];
    let mut parked = Vec::new();
    for (i, &j) in of_cluster.iter().enumerate() {
        if j < k_g {
            by_leg[j] = Some(i);
        } else {
            parked.push(i);
        }
    }
    let mut plan: Vec<(usize, Sortie)> = Vec::new();
    for (j, cl) in by_leg.iter().enumerate() {
        if let Some(i) = *cl {
            let rev = reversed[i * cols + j];
            plan.push((i, sortie(prep, &cuts, i, legs[j], legs[j + 1], rev)));
        }
    }
    for &i in &parked {
        let rev = reversed[i * cols + of_cluster[i]];
        plan.push((i, sortie(prep, &cuts, i, l_g, l_g, rev)));
    }
    // Step 6: play the sorties in the UGV's order; one over the battery is repaired where it
    // stands (see `repair`), the others keep their assignment.
    let mut sim = Simulator::new(m, &prep.ugv_path);
    let mut fix = Repairer::new(prep, method);
    for (i, s) in &plan {
        fix.fly_piece(&mut sim, cuts[*i], cuts[*i + 1], Some(s))?;
    }
    tracing::debug!(
        repairs = fix.repairs,
        clusters = k_a,
        parked = parked.len(),
        "{method} scheduled"
    );
    Ok(Outcome {
        timeline: sim.finish(),
        repairs: fix.repairs,
    })
}

/// The paper's own limit, with a pointer to the method that does not have it.
fn paper_limit(e: PlanError, method: &str) -> PlanError {
    PlanError::Infeasible {
        method: method.into(),
        reason: format!(
            "{e}; AG-Cvg cuts the UAV path into clusters of T - t_off - t_lnd - 2 t_max seconds of flight, so it cannot plan here: try --method agcvg+, whose sorties are cut at their real detour"
        ),
    }
}

/// The sortie covering cluster `i` (backwards when `reversed`), taking off at `from_s` and
/// landing at `to_s` on `pi_g`.
pub fn sortie(
    prep: &Prepared,
    cuts: &[f64],
    i: usize,
    from_s: f64,
    to_s: f64,
    reversed: bool,
) -> Sortie {
    let takeoff = prep.ugv_path.point_at(from_s);
    let mut cluster = prep.uav_path.slice(cuts[i], cuts[i + 1]);
    if reversed {
        cluster = cluster.reversed();
    }
    let mut route = Path::start(takeoff);
    route.extend(&cluster, Mode::Fly);
    route.line_to(prep.ugv_path.point_at(to_s), Mode::Fly);
    Sortie {
        takeoff_s: from_s,
        route,
        rendezvous_s: to_s,
    }
}
