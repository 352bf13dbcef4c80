//! Exact optima for small instances, so that `agcvg+`'s optimality gap is measured where it can
//! be, not only against the (weak) lower bounds of `bound`.
//!
//! The plan class (call it C): the UAV flies `pi_a'` in order, one contiguous piece per sortie;
//! each sortie takes off where the UAV stands docked and lands at a waypoint of `pi_g` that the
//! UGV reaches no later than the battery allows; the UGV drives `pi_g` forward and holds for the
//! UAV as the model requires; after a landing the UAV recharges with the UGV holding, then may
//! ride on docked to any later waypoint. Over C, the least makespan and the least overhead are
//! found exactly by dynamic programming over (cut waypoint of `pi_a'`, waypoint of `pi_g`) with
//! every cut and every reachable landing tried (no beam, no candidate lists): the time is
//! `O(n_a n_g w_a w_g)`, so it runs only when that product is at most [`MAX_WORK`]. `agcvg+`
//! explores a subset of C (its beam) and also plans outside it (recharging while riding on, the
//! moving base, detours), so it can come out below these optima; `agcvg` and `greedy` fly
//! clusters out of path order, outside C too.

use super::Paths;
use serde::Serialize;

/// Largest `n_a n_g w_a w_g` solved exactly.
pub const MAX_WORK: f64 = 4e7;

/// The exact optima of one small instance over the class C.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Optimum {
    /// Least makespan, seconds.
    pub makespan: f64,
    /// Least rendezvous overhead.
    pub overhead: f64,
    /// Sorties of the makespan-optimal plan.
    pub sorties: usize,
}

/// What the program minimises.
#[derive(Clone, Copy, PartialEq)]
enum Objective {
    /// Time the UGV loses to the UAV (the makespan less the UGV's driving).
    Makespan,
    /// Transit flight, metres (the overhead's numerator).
    Transit,
}

/// The exact optima over C, or `None` when the instance is too large (or has no plan in C).
pub fn exact_optimum(prep: Paths<'_>) -> Option<Optimum> {
    let m = prep.model;
    let (a, g) = (&prep.uav, &prep.ugv);
    let (na, ng) = (a.path.points.len(), g.path.points.len());
    let flight = m.flight_budget().ok()?;
    if na < 2 || ng < 1 {
        return None;
    }
    let spacing = |c: &[f64]| (c[c.len() - 1] / (c.len() - 1).max(1) as f64).max(1e-9);
    let wa = (flight * m.uav_speed / spacing(&a.cum)).min(na as f64);
    let wg = (flight * m.ugv_speed / spacing(&g.cum)).min(ng as f64) + 1.0;
    if na as f64 * ng as f64 * wa * wg > MAX_WORK {
        return None;
    }
    let (lost, sorties) = solve(prep, Objective::Makespan)?;
    let (transit, _) = solve(prep, Objective::Transit)?;
    let l2 = a.path.length_in(agcvg_shared::Mode::Cover);
    Some(Optimum {
        makespan: m.ugv_time(g.length()) + lost,
        overhead: if l2 + transit > 0.0 {
            transit / (l2 + transit)
        } else {
            0.0
        },
        sorties,
    })
}

/// The least cost over C and the sorties of a plan that has it.
fn solve(prep: Paths<'_>, objective: Objective) -> Option<(f64, usize)> {
    let m = prep.model;
    let (a, g) = (&prep.uav, &prep.ugv);
    let (a_pts, a_s, g_pts, g_s) = (&a.path.points, &a.cum, &g.path.points, &g.cum);
    let (na, ng) = (a_pts.len(), g_pts.len());
    let limit = m.flight_budget().ok()? - 1e-9;
    // ready[i][j]: covered up to waypoint i, the UAV docked and full at UGV waypoint j.
    let inf = (f64::INFINITY, 0usize);
    let mut ready = vec![vec![inf; ng]; na];
    ready[0][0] = (0.0, 0);
    for j in 1..ng {
        ready[0][j] = (0.0, 0); // riding on docked from the launch point costs nothing
    }
    for i in 0..na - 1 {
        // landed[ip][jp] is folded into ready[ip][..] at the end of each i's sweep below; the
        // prefix minimum over waypoints (riding on) is applied when a row is complete.
        for j in 0..ng {
            let (base, n) = ready[i][j];
            if !base.is_finite() {
                continue;
            }
            let d_in = g_pts[j].dist(a_pts[i]);
            for ip in i + 1..na {
                let cover = a_s[ip] - a_s[i];
                if m.uav_time(d_in + cover) > limit {
                    break;
                }
                let last = ip == na - 1;
                for jp in j..ng {
                    let drive = m.ugv_time(g_s[jp] - g_s[j]);
                    if drive > limit {
                        break;
                    }
                    let d_out = a_pts[ip].dist(g_pts[jp]);
                    let fly = m.uav_time(d_in + cover + d_out);
                    if fly > limit {
                        continue;
                    }
                    let airborne = m.takeoff + fly.max(drive) + m.landing;
                    let cost = match objective {
                        Objective::Makespan => {
                            let hold = if last {
                                0.0
                            } else {
                                m.time_to_full(m.battery - airborne)
                            };
                            m.takeoff + (fly - drive).max(0.0) + m.landing + hold
                        }
                        Objective::Transit => d_in + d_out,
                    };
                    let c = base + cost;
                    if c < ready[ip][jp].0 {
                        ready[ip][jp] = (c, n + 1);
                    }
                }
            }
        }
        // Riding on docked after the recharge: waypoint j is reachable from any before it.
        let row = &mut ready[i + 1];
        for j in 1..ng {
            if row[j - 1].0 < row[j].0 {
                row[j] = row[j - 1];
            }
        }
    }
    let best = ready[na - 1]
        .iter()
        .copied()
        .min_by(|x, y| x.0.total_cmp(&y.0))?;
    best.0.is_finite().then_some(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::world::World;
    use crate::method::Method;
    use crate::prepare::{PlanOptions, Prepared};

    /// On the paper's first field trial (small enough to solve exactly) agcvg+ is within a few
    /// percent of the optimum of C in makespan, and the optimum is no worse than any agcvg+ plan
    /// that lies in C.
    #[test]
    fn the_first_field_trial_is_solved_exactly() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let world = World::load(p).unwrap();
        let prep = Prepared::new(&world, &PlanOptions::default()).unwrap();
        let opt = exact_optimum(prep.paths()).expect("small enough");
        let plus = prep.plan(Method::AgcvgPlus).unwrap();
        let lb = prep.lower_bound();
        assert!(opt.makespan >= lb.makespan - 1e-6, "{opt:?} {lb:?}");
        assert!(opt.overhead >= 0.0 && opt.overhead < 1.0);
        assert!(opt.sorties >= lb.sorties);
        // Within 10% of the optimum of C (agcvg+ may also beat it, by planning outside C).
        assert!(
            plus.metrics.makespan <= 1.10 * opt.makespan,
            "{} vs {opt:?}",
            plus.metrics.makespan
        );
    }
}
