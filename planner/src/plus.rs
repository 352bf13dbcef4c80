//! `agcvg+`: rendezvous planning beyond the paper, on the same coverage paths and model.
//!
//! Ideas, each measurable on its own (see `ablation`):
//! 1. **Both legs, either direction** (`agcvg-two-legs`): AG-Cvg's assignment with a cost that
//!    counts the flight from the take-off point to the cluster and from the cluster to the
//!    rendezvous, the cluster flown in the shorter direction.
//! 2. **Per-sortie cuts, rendezvous anywhere** (`sortie-dp`): the UAV path is flown in order and
//!    cut where the actual detour is cheapest, not at fixed lengths sized by one global `2 t_max`;
//!    each sortie lands at any UGV waypoint the UGV reaches in time (not only at leg ends). A
//!    dynamic program over (cut waypoint, rendezvous waypoint) states picks the cuts, with the
//!    rendezvous candidates of a cut the UGV waypoints nearest to it, clamped into the stretch of
//!    path the UGV can drive during the sortie.
//! 3. **Makespan objective**: the program minimises the time the UGV loses to the UAV (take-off,
//!    landing, waiting for a late UAV, recharging before the next take-off), which is exactly the
//!    makespan minus the UGV's driving time when each sortie takes off where the last one landed,
//!    plus `w` times the transit flight time, so distance still breaks ties.
//! 4. **Local search over the result**: the program runs for several weights `w`; every candidate
//!    (AG-Cvg itself included) is played through the schedule, and the plan with the smallest
//!    makespan among those no worse than AG-Cvg in both makespan and overhead is kept. So
//!    `agcvg+` is never worse than `agcvg` on either measure, by construction.

use crate::agcvg::{plan_agcvg, plan_assigned, AssignmentCost};
use crate::greedy::plan_greedy;
use crate::bottleneck::Buckets;
use crate::error::PlanError;
use crate::metrics;
use crate::path::Path;
use crate::planner::{Outcome, Prepared};
use crate::schedule::{Simulator, Sortie};
use agcvg_shared::{Mode, TIME_EPS};

/// Transit weights tried by the local search (seconds of makespan per second of transit).
pub const WEIGHTS: [f64; 5] = [0.0, 0.25, 1.0, 4.0, 16.0];

/// Rendezvous candidates per cut: this many nearest UGV waypoints.
const NEAREST: usize = 4;
/// States kept per cut waypoint (the cheapest).
const KEEP: usize = 8;

/// One candidate construction's result.
pub struct Candidate {
    /// Construction name (`agcvg`, `agcvg-two-legs`, `sortie-dp(w)`).
    pub name: String,
    /// Its schedule.
    pub outcome: Outcome,
    /// Makespan, seconds.
    pub makespan: f64,
    /// Rendezvous overhead.
    pub overhead: f64,
}

fn candidate(name: String, outcome: Outcome) -> Candidate {
    let (overhead, makespan) =
        metrics::overhead_and_makespan(&outcome.timeline.uav, &outcome.timeline.ugv);
    Candidate {
        name,
        makespan,
        overhead,
        outcome,
    }
}

/// Every construction `agcvg+` considers: the paper's method and baseline (its references),
/// AG-Cvg with both-leg costs, and the sortie program for each transit weight. A construction
/// that finds no plan is left out; the list is empty only when none plans.
pub fn candidates(prep: &Prepared) -> Vec<Candidate> {
    let mut out = Vec::new();
    for (name, o) in [
        ("agcvg", plan_agcvg(prep)),
        ("greedy", plan_greedy(prep)),
        ("agcvg-two-legs", plan_assigned(prep, AssignmentCost::BothLegs)),
    ] {
        match o {
            Ok(o) => out.push(candidate(name.into(), o)),
            Err(e) => tracing::debug!(construction = name, error = %e, "agcvg+ candidate refused"),
        }
    }
    for w in WEIGHTS {
        if let Some(o) = sortie_dp(prep, w) {
            out.push(candidate(format!("sortie-dp({w})"), o));
        }
    }
    out
}

/// Plans by `agcvg+`: the candidate with the least makespan (then overhead) among those no worse
/// than AG-Cvg and the greedy baseline on both makespan and overhead; when no candidate beats
/// both references on both, the best one no worse than AG-Cvg (or than greedy where AG-Cvg
/// does not plan).
pub fn plan_plus(prep: &Prepared) -> Result<(Outcome, String), PlanError> {
    let all = candidates(prep);
    let reference = |name: &str| all.iter().find(|c| c.name == name).map(|c| (c.makespan, c.overhead));
    let refs: Vec<(f64, f64)> = ["agcvg", "greedy"].iter().filter_map(|n| reference(n)).collect();
    let no_worse = |c: &Candidate, r: &(f64, f64)| c.makespan <= r.0 + 1e-9 && c.overhead <= r.1 + 1e-12;
    let best_of = |keep: &dyn Fn(&Candidate) -> bool| {
        all.iter()
            .enumerate()
            .filter(|(_, c)| keep(c))
            .min_by(|(_, a), (_, b)| {
                a.makespan
                    .total_cmp(&b.makespan)
                    .then(a.overhead.total_cmp(&b.overhead))
            })
            .map(|(k, _)| k)
    };
    let pick = best_of(&|c| refs.iter().all(|r| no_worse(c, r)))
        .or_else(|| {
            tracing::warn!("no agcvg+ candidate is as good as both agcvg and greedy on makespan and overhead");
            best_of(&|c| refs.first().is_none_or(|r| no_worse(c, r)))
        })
        .or_else(|| best_of(&|_| true));
    let Some(k) = pick else {
        return Err(PlanError::Infeasible {
            method: "agcvg+".into(),
            reason: "no construction (agcvg, greedy, the sortie program) finds a plan".into(),
        });
    };
    let best = all.into_iter().nth(k).expect("picked from the list");
    tracing::info!(construction = %best.name, makespan = best.makespan, overhead = best.overhead, "agcvg+ chose");
    Ok((best.outcome, best.name))
}

#[derive(Clone, Copy)]
struct State {
    j: usize,
    cost: f64,
    prev: Option<(usize, usize)>, // (cut waypoint, index in that waypoint's states)
}

/// The sortie dynamic program with transit weight `w`; `None` when it finds no feasible plan.
pub fn sortie_dp(prep: &Prepared, w: f64) -> Option<Outcome> {
    let m = prep.model;
    let a_pts = &prep.uav_path.path.points;
    let a_s = &prep.uav_path.cum;
    let g_pts = &prep.ugv_path.path.points;
    let g_s = &prep.ugv_path.cum;
    let (na, ng) = (a_pts.len(), g_pts.len());
    if na < 2 || ng < 1 {
        return None;
    }
    let flight = m.flight_budget().ok()?;
    let reach = flight * m.ugv_speed;
    let spacing = g_pts
        .windows(2)
        .map(|p| p[0].dist(p[1]))
        .fold(0.0, f64::max)
        .max(1e-6);
    let buckets = Buckets::new(g_pts, spacing * 2.0);
    let nearest: Vec<Vec<u32>> = a_pts
        .iter()
        .map(|&p| buckets.k_nearest(g_pts, p, NEAREST))
        .collect();
    // Farthest UGV waypoint reachable from j within one sortie.
    let j_max: Vec<usize> = (0..ng)
        .map(|j| g_s.partition_point(|&s| s <= g_s[j] + reach + 1e-9) - 1)
        .collect();
    let mut states: Vec<Vec<State>> = vec![Vec::new(); na];
    states[0].push(State {
        j: 0,
        cost: 0.0,
        prev: None,
    });
    let limit = flight - 1e-9;
    for i in 0..na - 1 {
        let mut here = std::mem::take(&mut states[i]);
        here.sort_by(|a, b| a.cost.total_cmp(&b.cost).then(a.j.cmp(&b.j)));
        here.truncate(KEEP);
        for (si, st) in here.iter().enumerate() {
            let j = st.j;
            let start = g_pts[j];
            let d_in = start.dist(a_pts[i]);
            let mut cands: Vec<usize> = Vec::with_capacity(NEAREST * 2 + 3);
            for ip in i + 1..na {
                let cover = a_s[ip] - a_s[i];
                if m.uav_time(d_in + cover) > limit {
                    break;
                }
                cands.clear();
                cands.push(j);
                cands.push(j_max[j]);
                for &g in &nearest[ip] {
                    cands.push((g as usize).clamp(j, j_max[j]));
                }
                cands.sort_unstable();
                cands.dedup();
                for &jp in &cands {
                    let d_out = a_pts[ip].dist(g_pts[jp]);
                    let a = m.uav_time(d_in + cover + d_out);
                    let g = m.ugv_time(g_s[jp] - g_s[j]);
                    if a > limit || g > limit {
                        continue;
                    }
                    let airborne = m.takeoff + a.max(g) + m.landing;
                    let last = ip == na - 1;
                    let hold = if last {
                        0.0
                    } else {
                        m.time_to_full(m.battery - airborne)
                    };
                    let lost = m.takeoff + (a - g).max(0.0) + m.landing + hold;
                    let cost = st.cost + lost + w * m.uav_time(d_in + d_out);
                    let slot = &mut states[ip];
                    match slot.iter_mut().find(|s| s.j == jp) {
                        Some(s) if s.cost <= cost => {}
                        Some(s) => {
                            *s = State {
                                j: jp,
                                cost,
                                prev: Some((i, si)),
                            }
                        }
                        None => slot.push(State {
                            j: jp,
                            cost,
                            prev: Some((i, si)),
                        }),
                    }
                }
            }
        }
        states[i] = here;
    }
    // Trace back from the cheapest final state.
    let end = &states[na - 1];
    let (mut si, _) = end
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.1.j.cmp(&b.1.j)))?;
    let mut i = na - 1;
    let mut cuts: Vec<(usize, usize)> = Vec::new();
    loop {
        let st = states[i][si];
        cuts.push((i, st.j));
        match st.prev {
            Some((pi, psi)) => {
                i = pi;
                si = psi;
            }
            None => break,
        }
    }
    cuts.reverse();
    let mut sim = Simulator::new(m, &prep.ugv_path);
    for w in cuts.windows(2) {
        let ((i0, j0), (i1, j1)) = (w[0], w[1]);
        let mut route = Path::start(g_pts[j0]);
        route.extend(&prep.uav_path.slice(a_s[i0], a_s[i1]), Mode::Fly);
        route.line_to(g_pts[j1], Mode::Fly);
        let t = sim.fly(&Sortie {
            takeoff_s: g_s[j0],
            route,
            rendezvous_s: g_s[j1],
        });
        if t.airborne() > m.battery + TIME_EPS {
            return None;
        }
    }
    Some(Outcome {
        timeline: sim.finish(),
        repairs: 0,
    })
}
