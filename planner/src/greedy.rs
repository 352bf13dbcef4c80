//! The greedy baseline of the paper: AG-Cvg's clusters in path order; after each, the UAV lands
//! at the closest UGV leg end the UGV can still reach in time, recharges, and flies back to where
//! it left off. A cluster no reachable leg end can close is split in two (a repair).

use crate::agcvg::sortie;
use crate::cluster::{cut, split};
use crate::error::PlanError;
use crate::planner::{Outcome, Prepared};
use crate::schedule::Simulator;
use agcvg_shared::TIME_EPS;

/// Plans by the greedy baseline.
pub fn plan_greedy(prep: &Prepared) -> Result<Outcome, PlanError> {
    let m = prep.model;
    let budget = prep.cluster_budget()?;
    let mut cuts = cut(prep.uav_path.length(), budget * m.uav_speed);
    let legs = prep.legs();
    let limit = 4 * cuts.len() + 64;
    let mut repairs = 0;
    let mut sim = Simulator::new(m, &prep.ugv_path);
    let mut i = 0;
    while i + 1 < cuts.len() {
        let here = sim.position_s();
        let end = prep.uav_path.point_at(cuts[i + 1]);
        // Leg ends not yet passed, closest to where the cluster ends first.
        let mut cands: Vec<f64> = legs.iter().copied().filter(|&s| s >= here - 1e-9).collect();
        cands.sort_by(|a, b| {
            let da = prep.ugv_path.point_at(*a).dist(end);
            let db = prep.ugv_path.point_at(*b).dist(end);
            da.total_cmp(&db).then(a.total_cmp(b))
        });
        let chosen = cands.into_iter().find_map(|s| {
            let so = sortie(prep, &cuts, i, here, s.max(here), false);
            (sim.preview(&so).airborne() <= m.battery + TIME_EPS).then_some(so)
        });
        match chosen {
            Some(so) => {
                sim.fly(&so);
                i += 1;
            }
            None => {
                if cuts[i + 1] - cuts[i] < prep.min_cluster() || repairs >= limit {
                    let p = prep.uav_path.point_at(cuts[i]);
                    return Err(PlanError::Infeasible {
                        method: "greedy".into(),
                        reason: format!(
                            "no leg end the UGV can reach in time closes the sortie near ({:.1}, {:.1}) within the {} s a sortie may last (uav.battery less uav.reserve)",
                            p.x, p.y, m.battery
                        ),
                    });
                }
                split(&mut cuts, i);
                repairs += 1;
            }
        }
    }
    Ok(Outcome {
        timeline: sim.finish(),
        repairs,
    })
}
