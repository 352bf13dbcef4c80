//! Lower bounds on the rendezvous overhead and on the makespan, for plans over the prepared
//! coverage paths (`pi_a'`, `pi_g`) in which each sortie covers one contiguous piece of `pi_a'`
//! (true of every method here).
//!
//! **Overhead.** A sortie takes off from `pi_g` and lands on `pi_g`, so its transit is at least the
//! distance from `pi_g` to its piece's start plus that from its piece's end. Pieces tile `pi_a'`:
//! the path's two ends are met once, every interior cut twice (an end and the next start). No
//! piece covers more than `nu_a (T - t_off - t_lnd)`. The cheapest admissible set of cuts is found
//! by a dynamic program over the waypoints of `pi_a'` (a sliding-window minimum, linear time).
//! Waypoints stand in for arbitrary cut points: the distance to `pi_g` is 1-Lipschitz, so each is
//! charged half a UAV waypoint spacing less, the distance to the nearest UGV waypoint is charged
//! half a UGV waypoint spacing less, and the piece length limit is relaxed by one spacing: the
//! result stays a lower bound `D` on the total transit. Then `overhead >= D / (L2 + D)`.
//!
//! **Makespan.** The UGV stands still during every take-off and landing and drives `pi_g` at
//! `nu_g`: `makespan >= L_g / nu_g + N (t_off + t_lnd)` with `N = ceil(L2 / (nu_a (T - t_off -
//! t_lnd)))` sorties at least. The UAV flies `E >= N (t_off + t_lnd) + (L2 + D) / nu_a` seconds and
//! must recharge all but one battery of it: `makespan >= E + max(0, E - T) recharge / T`.

use crate::coverage::path::ArcPath;
use crate::rendezvous::bottleneck::Buckets;
use agcvg_shared::EnergyModel;
use serde::Serialize;
use std::collections::VecDeque;

/// Lower bounds of one scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LowerBound {
    /// Least total transit flight, metres.
    pub transit: f64,
    /// Least rendezvous overhead.
    pub overhead: f64,
    /// Least number of sorties.
    pub sorties: usize,
    /// Least makespan, seconds.
    pub makespan: f64,
}

pub mod optimum;

/// What the bounds and the exact optima read: the model and the two densified coverage paths.
#[derive(Clone, Copy)]
pub struct Paths<'a> {
    /// The planning model.
    pub model: EnergyModel,
    /// `pi_a'`.
    pub uav: &'a ArcPath,
    /// `pi_g`.
    pub ugv: &'a ArcPath,
}

/// The lower bounds for these coverage paths and model.
pub fn lower_bound(prep: Paths<'_>) -> LowerBound {
    let m = prep.model;
    let a = prep.uav;
    let g = prep.ugv;
    let pts = &a.path.points;
    let l2 = a.length();
    let spacing =
        |p: &[agcvg_shared::Point]| p.windows(2).map(|w| w[0].dist(w[1])).fold(0.0, f64::max);
    let (h_a, h_g) = (spacing(pts), spacing(&g.path.points));
    let buckets = Buckets::new(&g.path.points, h_g.max(1e-6) * 2.0);
    let c: Vec<f64> = pts
        .iter()
        .map(|&p| (buckets.nearest(&g.path.points, p) - h_g / 2.0 - h_a / 2.0).max(0.0))
        .collect();
    let flight = m.flight_budget().unwrap_or(0.0);
    let piece = m.uav_speed * flight;
    let window = piece + h_a;
    let n = pts.len();
    let transit = if n < 2 || piece <= 0.0 {
        0.0
    } else {
        // dp[i]: least charge with a cut at waypoint i (the first piece starting at 0).
        let mut dp = vec![f64::INFINITY; n];
        dp[0] = c[0];
        let mut q: VecDeque<usize> = VecDeque::from([0]);
        let mut best_end = f64::INFINITY;
        for i in 1..n {
            while let Some(&f) = q.front() {
                if a.cum[i] - a.cum[f] > window {
                    q.pop_front();
                } else {
                    break;
                }
            }
            let Some(&f) = q.front() else { break };
            if i == n - 1 {
                best_end = dp[f] + c[i];
            }
            dp[i] = dp[f] + 2.0 * c[i];
            while let Some(&b) = q.back() {
                if dp[b] >= dp[i] {
                    q.pop_back();
                } else {
                    break;
                }
            }
            q.push_back(i);
        }
        best_end
    };
    let transit = if transit.is_finite() { transit } else { 0.0 };
    let sorties = if piece > 0.0 {
        (l2 / piece - 1e-9).ceil().max(1.0) as usize
    } else {
        0
    };
    let per = m.takeoff + m.landing;
    let ugv_side = m.ugv_time(g.length()) + sorties as f64 * per;
    let e = sorties as f64 * per + m.uav_time(l2 + transit);
    let uav_side = e + if m.recharge > 0.0 {
        (e - m.battery).max(0.0) * m.recharge / m.battery
    } else {
        0.0
    };
    LowerBound {
        transit,
        overhead: if l2 + transit > 0.0 {
            transit / (l2 + transit)
        } else {
            0.0
        },
        sorties,
        makespan: ugv_side.max(uav_side),
    }
}
