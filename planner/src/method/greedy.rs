//! The greedy baseline of the paper: AG-Cvg's clusters in path order; after each, the UAV lands
//! at the closest UGV leg end the UGV can still reach in time, recharges, and flies back to where
//! it left off. A cluster no reachable leg end can close is repaired where it stands (`repair`):
//! landing at any point of the UGV's path, split at the longest piece one battery can fly, or
//! flown from the ground nearest to it.
//!
//! Where `t_max` leaves AG-Cvg no cluster budget (`T - t_off - t_lnd <= 2 t_max`), the baseline's
//! clusters are half a battery of flight instead, so it still plans.

use crate::error::PlanError;
use crate::method::agcvg::sortie;
use crate::method::repair::Repairer;
use crate::prepare::{Outcome, Prepared};
use crate::rendezvous::cluster::cut;
use crate::rendezvous::schedule::Simulator;
use agcvg_shared::TIME_EPS;

/// Plans by the greedy baseline.
pub fn plan_greedy(prep: &Prepared) -> Result<Outcome, PlanError> {
    let m = prep.model;
    let budget = match prep.cluster_budget() {
        Ok(b) => b,
        Err(e) => {
            let half = 0.5 * m.flight_budget().map_err(|_| e)?;
            tracing::info!(
                cluster = half,
                "t_max leaves no AG-Cvg cluster budget: greedy clusters are half a battery"
            );
            half
        }
    };
    let cuts = cut(prep.uav_path.length(), budget * m.uav_speed);
    let legs = prep.legs();
    let mut sim = Simulator::new(m, &prep.ugv_path);
    let mut fix = Repairer::new(prep, "greedy");
    for i in 0..cuts.len() - 1 {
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
            Some(so) if !(sim.is_off_base() && sim.coverage_done()) => {
                sim.fly(&so);
            }
            _ => fix.fly_piece(&mut sim, cuts[i], cuts[i + 1], None)?,
        }
    }
    Ok(Outcome {
        timeline: sim.finish(),
        repairs: fix.repairs,
    })
}
