//! The sortie program of `agcvg+`: `pi_a'` flown in order, cut where the real detour is cheapest,
//! each sortie landing at any waypoint of the UGV's base path it can reach in time.
//!
//! States are (cut waypoint of `pi_a'`, UGV waypoint where the UAV stands docked). From a state
//! a sortie takes off where the UGV stands, covers `pi_a'` up to a later cut and lands at a UGV
//! waypoint no earlier along the base, one the UGV reaches within one battery: the one it stands
//! at (the UGV holds for the UAV), the farthest it can reach, and those nearest to the cut. The
//! cost of a sortie is the time the UGV loses to the UAV (take-off, landing, waiting for a late
//! UAV, recharging before the next take-off), plus the time it drives beyond its coverage path
//! (on an extended base), plus `w` times the transit flight time: the first two sum to the
//! makespan minus the UGV's coverage driving, `w` trades makespan for overhead.
//!
//! Bounded time: the program first runs over cuts every `k` waypoints (`k` so that one sortie
//! spans about [`CUTS_PER_SORTIE`] of them), then again over every waypoint within `k` of the
//! coarse solution's cuts. Each run keeps the [`KEEP`] cheapest states per cut, so both are
//! linear in the number of waypoints.

use crate::coverage::path::{ArcPath, Path};
use crate::prepare::{Outcome, Prepared};
use crate::rendezvous::kdtree::{KdTree, PathIndex};
use crate::rendezvous::schedule::{Simulator, Sortie};
use agcvg_shared::{Mode, TIME_EPS};

/// Rendezvous candidates per cut: this many nearest UGV waypoints.
const NEAREST: usize = 4;
/// States kept per cut waypoint (the cheapest).
pub const KEEP: usize = 8;
/// Coarse cuts per sortie's worth of `pi_a'`.
pub const CUTS_PER_SORTIE: f64 = 40.0;

#[derive(Clone, Copy)]
struct State {
    /// Where the next sortie takes off.
    j: usize,
    /// Where the sortie that led here landed (`j`, or before it when the UAV rode on docked).
    land: usize,
    cost: f64,
    /// (position in the allowed cuts, index among that position's states).
    prev: Option<(usize, usize)>,
}

/// Where a plan's UGV stands still for many sorties (what the moving base improves on).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    /// Distance along `pi_a'` from which every sortie is flown from near the base's end (the
    /// length of `pi_a'` when the UGV never parks there).
    pub parked: f64,
    /// The longest run of sorties flown from one stretch of the base.
    pub hold: Option<Hold>,
}

/// A run of sorties flown while the UGV holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hold {
    /// Where, along the base.
    pub at: f64,
    /// The stretch of `pi_a'` those sorties cover.
    pub from: f64,
    /// Its end.
    pub to: f64,
    /// How many sorties.
    pub sorties: usize,
}

/// The program over one base path, ready to run for any transit weight.
pub struct SortieProgram<'a> {
    prep: &'a Prepared<'a>,
    base: &'a ArcPath,
    coverage_end: f64,
    nearest: Vec<Vec<u32>>,
    j_max: Vec<usize>,
    index: PathIndex<'a>,
}

/// The sortie program with transit weight `w` over `base` (whose first `coverage_end` metres
/// are the UGV's coverage path); `None` when it finds no feasible plan. With the plan comes where
/// its UGV stands still for many sorties.
pub fn sortie_dp(
    prep: &Prepared,
    base: &ArcPath,
    coverage_end: f64,
    w: f64,
) -> Option<(Outcome, Shape)> {
    SortieProgram::new(prep, base, coverage_end)?.run(w)
}

impl<'a> SortieProgram<'a> {
    /// The program over `base`; `None` when a path is empty or the battery allows no flight.
    pub fn new(prep: &'a Prepared<'a>, base: &'a ArcPath, coverage_end: f64) -> Option<Self> {
        let m = prep.model;
        let (na, ng) = (prep.uav_path.path.points.len(), base.path.points.len());
        if na < 2 || ng < 1 {
            return None;
        }
        let reach = m.flight_budget().ok()? * m.ugv_speed;
        let tree = KdTree::new(&base.path.points);
        Some(SortieProgram {
            prep,
            base,
            coverage_end,
            nearest: prep
                .uav_path
                .path
                .points
                .iter()
                .map(|&p| tree.k_nearest(p, NEAREST))
                .collect(),
            j_max: (0..ng)
                .map(|j| {
                    base.cum
                        .partition_point(|&s| s <= base.cum[j] + reach + 1e-9)
                        - 1
                })
                .collect(),
            index: PathIndex::new(&base.path.points),
        })
    }

    /// Runs the program with transit weight `w` (see [`sortie_dp`]).
    pub fn run(&self, w: f64) -> Option<(Outcome, Shape)> {
        let prep = self.prep;
        let m = prep.model;
        let a = &prep.uav_path;
        let na = a.path.points.len();
        let ng = self.base.path.points.len();
        let flight = m.flight_budget().ok()?;
        // Coarse cuts, then the neighbourhood of the coarse solution.
        let per_sortie = flight * m.uav_speed / (a.length() / (na - 1) as f64).max(1e-9);
        let k = ((per_sortie / CUTS_PER_SORTIE).floor() as usize).max(1);
        let mut allowed: Vec<usize> = (0..na).step_by(k).collect();
        if *allowed.last().expect("na >= 2") != na - 1 {
            allowed.push(na - 1);
        }
        let mut chain = self.solve(&allowed, w)?;
        if k > 1 {
            let mut fine: Vec<usize> = chain
                .iter()
                .flat_map(|&(i, _, _)| i.saturating_sub(k)..=(i + k).min(na - 1))
                .chain([0, na - 1])
                .collect();
            fine.sort_unstable();
            fine.dedup();
            if let Some(better) = self.solve(&fine, w) {
                chain = better;
            }
        }
        // Where the UGV, its coverage done, stays near its path's end for every sortie left.
        let near_end = self.coverage_end - 5.0 * prep.world.file.ugv.footprint;
        let g_s = &self.base.cum;
        let parked = (0..chain.len())
            .find(|&c| chain[c..].iter().all(|&(_, _, j)| g_s[j] >= near_end))
            .filter(|&c| c + 1 < chain.len())
            .map_or(a.length(), |c| a.cum[chain[c].0]);
        // The longest run of sorties flown from one stretch of the base (a UGV holding).
        let near = 2.0 * prep.world.file.ugv.footprint;
        let mut hold: Option<Hold> = None;
        let mut c = 0;
        while c < chain.len() {
            let j = chain[c].2;
            let mut e = c;
            while e + 1 < chain.len() && (g_s[chain[e + 1].2] - g_s[j]).abs() <= near {
                e += 1;
            }
            let sorties = e - c;
            if sorties >= 3 && hold.is_none_or(|h| sorties > h.sorties) {
                hold = Some(Hold {
                    at: g_s[j],
                    from: a.cum[chain[c].0],
                    to: a.cum[chain[e].0],
                    sorties,
                });
            }
            c = e + 1;
        }
        let _ = ng;
        Some((self.play(&chain)?, Shape { parked, hold }))
    }
    /// The cheapest chain of (cut waypoint, landing waypoint, next take-off waypoint) over the
    /// `allowed` cuts (sorted, the first 0 and the last the final waypoint).
    fn solve(&self, allowed: &[usize], w: f64) -> Option<Vec<(usize, usize, usize)>> {
        let prep = self.prep;
        let m = prep.model;
        let a_pts = &prep.uav_path.path.points;
        let a_s = &prep.uav_path.cum;
        let g_pts = &self.base.path.points;
        let g_s = &self.base.cum;
        let na = a_pts.len();
        let limit = m.flight_budget().ok()? - 1e-9;
        let ng = g_pts.len();
        let beyond = |s: f64| (s - self.coverage_end).max(0.0);
        let mut states: Vec<Vec<State>> = vec![Vec::new(); allowed.len()];
        states[0].push(State {
            j: 0,
            land: 0,
            cost: 0.0,
            prev: None,
        });
        let mut cands: Vec<usize> = Vec::with_capacity(NEAREST + 2);
        for p in 0..allowed.len() - 1 {
            let i = allowed[p];
            let mut here = std::mem::take(&mut states[p]);
            here.sort_by(|x, y| x.cost.total_cmp(&y.cost).then(x.j.cmp(&y.j)));
            // Keep the cheapest states, and the two that keep the most options open: the UGV
            // least far along, and the UGV nearest this cut (a beam of cheap states alone can
            // run the UGV ahead of the UAV's work and leave no way on).
            if here.len() > KEEP {
                let least = (0..here.len())
                    .min_by_key(|&k| (here[k].j, k))
                    .expect("not empty");
                let nearest = (0..here.len())
                    .min_by(|&x, &y| {
                        let (dx, dy) = (
                            g_pts[here[x].j].dist(a_pts[i]),
                            g_pts[here[y].j].dist(a_pts[i]),
                        );
                        dx.total_cmp(&dy).then(x.cmp(&y))
                    })
                    .expect("not empty");
                let (sl, sn) = (here[least], here[nearest]);
                here.truncate(KEEP);
                for st in [sl, sn] {
                    if !here.iter().any(|x| x.j == st.j) {
                        here.push(st);
                    }
                }
            }
            // Or the UAV rides on docked to the waypoint still ahead that is nearest this cut.
            let margin = prep.world.file.uav.footprint;
            let mut rides: Vec<State> = Vec::new();
            for st in &here {
                let Some(r) = self.index.nearest_in(a_pts[i], st.j + 1, ng) else {
                    continue;
                };
                if g_pts[r].dist(a_pts[i]) + margin < g_pts[st.j].dist(a_pts[i])
                    && !here.iter().chain(&rides).any(|x| x.j == r)
                {
                    let extra = m.ugv_time(beyond(g_s[r]) - beyond(g_s[st.j]));
                    rides.push(State {
                        j: r,
                        cost: st.cost + extra,
                        ..*st
                    });
                }
            }
            here.extend(rides);
            for (si, st) in here.iter().enumerate() {
                let j = st.j;
                let d_in = g_pts[j].dist(a_pts[i]);
                for q in p + 1..allowed.len() {
                    let ip = allowed[q];
                    let cover = a_s[ip] - a_s[i];
                    if m.uav_time(d_in + cover) > limit {
                        break;
                    }
                    cands.clear();
                    cands.push(j);
                    cands.push(self.j_max[j]);
                    for &g in &self.nearest[ip] {
                        cands.push((g as usize).clamp(j, self.j_max[j]));
                    }
                    cands.sort_unstable();
                    cands.dedup();
                    let last = ip == na - 1;
                    for &jp in &cands {
                        let d_out = a_pts[ip].dist(g_pts[jp]);
                        let fly = m.uav_time(d_in + cover + d_out);
                        let drive = m.ugv_time(g_s[jp] - g_s[j]);
                        if fly > limit || drive > limit {
                            continue;
                        }
                        let airborne = m.takeoff + fly.max(drive) + m.landing;
                        let lost = m.takeoff + (fly - drive).max(0.0) + m.landing;
                        let base_cost = st.cost + lost + w * m.uav_time(d_in + d_out);
                        // Before the next take-off the UAV recharges: the UGV holds for it, or
                        // carries it on (charging) as far as it drives meanwhile.
                        let charge = if last {
                            0.0
                        } else {
                            m.time_to_full(m.battery - airborne)
                        };
                        let mut next = [(jp, charge), (jp, f64::NAN)];
                        if charge > 0.0 {
                            let to = g_s[jp] + m.ugv_speed * charge;
                            let k = g_s.partition_point(|&s| s < to - 1e-9).min(ng - 1);
                            next[1] = (k, (charge - m.ugv_time(g_s[k] - g_s[jp])).max(0.0));
                        }
                        for (jn, hold) in next {
                            if hold.is_nan() {
                                continue;
                            }
                            let extra = m.ugv_time(beyond(g_s[jn]) - beyond(g_s[j]));
                            let cost = base_cost + hold + extra;
                            let slot = &mut states[q];
                            let new = State {
                                j: jn,
                                land: jp,
                                cost,
                                prev: Some((p, si)),
                            };
                            match slot.iter_mut().find(|s| s.j == jn) {
                                Some(s) if s.cost <= cost => {}
                                Some(s) => *s = new,
                                None => slot.push(new),
                            }
                        }
                    }
                }
            }
            states[p] = here;
        }
        // Trace back from the cheapest final state.
        let end = allowed.len() - 1;
        let (mut si, _) = states[end]
            .iter()
            .enumerate()
            .min_by(|x, y| x.1.cost.total_cmp(&y.1.cost).then(x.1.j.cmp(&y.1.j)))?;
        let mut p = end;
        let mut chain = Vec::new();
        loop {
            let st = states[p][si];
            chain.push((allowed[p], st.land, st.j));
            match st.prev {
                Some((pp, psi)) => {
                    p = pp;
                    si = psi;
                }
                None => break,
            }
        }
        chain.reverse();
        Some(chain)
    }

    /// Plays a chain through the schedule; `None` if a sortie breaks the battery.
    fn play(&self, chain: &[(usize, usize, usize)]) -> Option<Outcome> {
        let prep = self.prep;
        let m = prep.model;
        let a_s = &prep.uav_path.cum;
        let (g_pts, g_s) = (&self.base.path.points, &self.base.cum);
        let mut sim = Simulator::new(m, self.base).with_coverage_end(self.coverage_end);
        for w in chain.windows(2) {
            let ((i0, _, j0), (i1, land, _)) = (w[0], w[1]);
            let mut route = Path::start(g_pts[j0]);
            route.extend(&prep.uav_path.slice(a_s[i0], a_s[i1]), Mode::Fly);
            route.line_to(g_pts[land], Mode::Fly);
            let t = sim.fly(&Sortie {
                takeoff_s: g_s[j0],
                route,
                rendezvous_s: g_s[land],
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
}
