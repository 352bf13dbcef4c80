//! `agcvg+`: rendezvous planning beyond the paper, on the same coverage paths and model.
//!
//! Ideas, each measurable on its own (see `ablation`):
//! 1. **Both legs, either direction** (`agcvg-two-legs`): AG-Cvg's assignment with a cost that
//!    counts the flight from the take-off point to the cluster and from the cluster to the
//!    rendezvous, the cluster flown in the shorter direction.
//! 2. **Per-sortie cuts, rendezvous anywhere** (`sortie-dp`, see `sortie_dp`): the UAV path is
//!    flown in order and cut where the actual detour is cheapest, not at fixed lengths sized by
//!    one global `2 t_max`; each sortie lands at any UGV waypoint the UGV reaches in time, and the
//!    UAV may ride on docked (charging) before its next take-off.
//! 3. **Makespan objective**: the program minimises the time the UGV loses to the UAV (take-off,
//!    landing, waiting for a late UAV, recharging) plus the time it drives beyond its coverage
//!    path, plus `w` times the transit flight time, so distance still breaks ties.
//! 4. **The UGV as a moving base** (`moving-base`, see `moving_base`): when the UAV's work
//!    outlasts the UGV's path, the program runs over the path extended by a drive that follows
//!    the remaining UAV work, instead of flying every last sortie from the path's end.
//! 5. **Local search around the references** (`<reference>-route`): the program over the route
//!    a reference plan's UGV drove (its detours included), tried when the ideas above do not
//!    already beat both references.
//! 6. **Portfolio**: every candidate is played through the schedule, and the plan with the
//!    smallest makespan among those no worse than both AG-Cvg and the greedy baseline in
//!    makespan and overhead is kept. Both references are candidates, so `agcvg+` plans whenever
//!    either does, and is never worse than the better of them where one dominates the other.
//!
//! With a time limit the constructions run in the order above until it is reached, and the best
//! plan found so far is returned (at least the references are always planned); without one the
//! result is deterministic.

use crate::check::metrics;
use crate::coverage::path::{ArcPath, Path};
use crate::error::PlanError;
use crate::method::agcvg::{plan_agcvg, plan_assigned, AssignmentCost};
use crate::method::greedy::plan_greedy;
use crate::method::moving_base::{detour_base, extended_base};
use crate::method::sortie_dp::{Hold, SortieProgram};
use crate::prepare::{Outcome, Prepared};
use std::time::Instant;

/// Transit weights tried when nothing else beats both references, overhead first.
pub const HEAVY_WEIGHTS: [f64; 3] = [64.0, 256.0, 1024.0];

/// Transit weights tried by the local search (seconds of makespan per second of transit).
pub const WEIGHTS: [f64; 5] = [0.0, 0.25, 1.0, 4.0, 16.0];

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

/// What the portfolio has found so far and when it must stop.
struct Portfolio<'p> {
    prep: &'p Prepared<'p>,
    found: Vec<Candidate>,
    started: Instant,
    deadline: Option<Instant>,
    /// Stop as soon as a candidate beats both references.
    until_dominant: bool,
    reported: usize,
}

impl Portfolio<'_> {
    fn add(&mut self, name: String, outcome: Option<Outcome>) {
        tracing::debug!(construction = %name, planned = outcome.is_some(), elapsed = self.started.elapsed().as_secs_f64(), "agcvg+ construction");
        if let Some(o) = outcome {
            self.found.push(candidate(name, o));
        }
        let elapsed = self.started.elapsed().as_secs_f64();
        if elapsed > 2.0 && self.found.len() > self.reported {
            self.reported = self.found.len();
            if let Some(best) = best_index(&self.found) {
                let b = &self.found[best];
                self.prep.options.report(&format!(
                    "agcvg+: {} constructions in {elapsed:.1} s, best so far {} (makespan {:.0} s, overhead {:.1}%)",
                    self.found.len(),
                    b.name,
                    b.makespan,
                    100.0 * b.overhead
                ));
            }
        }
    }

    /// Whether to try no more constructions.
    fn done(&self) -> bool {
        let late = self.deadline.is_some_and(|d| Instant::now() >= d);
        late || (self.until_dominant && dominant(&self.found).is_some())
    }
}

/// Every construction `agcvg+` considers (see the module doc), in order. A construction that
/// finds no plan is left out; the list is empty only when none plans.
pub fn candidates(prep: &Prepared) -> Vec<Candidate> {
    run_portfolio(prep, false)
}

fn run_portfolio(prep: &Prepared, until_dominant: bool) -> Vec<Candidate> {
    let started = Instant::now();
    let mut pf = Portfolio {
        prep,
        found: Vec::new(),
        started,
        deadline: prep.options.time_limit.map(|t| started + t),
        until_dominant,
        reported: 0,
    };
    for (name, o) in [
        ("agcvg", plan_agcvg(prep)),
        ("greedy", plan_greedy(prep)),
        (
            "agcvg-two-legs",
            plan_assigned(prep, AssignmentCost::BothLegs),
        ),
    ] {
        if let Err(e) = &o {
            tracing::debug!(construction = name, error = %e, "agcvg+ candidate refused");
        }
        pf.add(name.into(), o.ok());
    }
    let coverage_end = prep.ugv_path.length();
    let mut parked_from: Option<f64> = None;
    let mut hold: Option<Hold> = None;
    if let Some(program) = SortieProgram::new(prep, &prep.ugv_path, coverage_end) {
        for w in WEIGHTS {
            if pf.deadline.is_some_and(|d| Instant::now() >= d) {
                return pf.found;
            }
            let run = program.run(w);
            if let Some((_, shape)) = &run {
                parked_from = Some(parked_from.map_or(shape.parked, |p: f64| p.min(shape.parked)));
                if let Some(h) = shape.hold {
                    if hold.is_none_or(|b| h.sorties > b.sorties) {
                        hold = Some(h);
                    }
                }
            }
            pf.add(format!("sortie-dp({w})"), run.map(|r| r.0));
        }
    }
    // The UGV as a moving base: its path extended to follow the UAV's work left when it parks,
    // and a detour that follows the work where it would hold longest.
    let bases = [
        (
            "moving-base",
            parked_from.and_then(|from| extended_base(prep, from)),
            coverage_end,
        ),
        (
            "moving-detour",
            hold.and_then(|h| detour_base(prep, h.at, h.from, h.to)),
            f64::INFINITY,
        ),
    ];
    for (name, base, end) in bases {
        let Some(base) = base else { continue };
        let end = end.min(base.length());
        if let Some(program) = SortieProgram::new(prep, &base, end) {
            for w in WEIGHTS {
                if pf.deadline.is_some_and(|d| Instant::now() >= d) {
                    return pf.found;
                }
                pf.add(format!("{name}({w})"), program.run(w).map(|r| r.0));
            }
        }
    }
    // Local search around the references: the program over the route each one's UGV drove
    // (detours included), so its sorties may be cut and closed anywhere along it.
    // A route that is `pi_g` itself (a reference that never left it) would only repeat the
    // sortie program above.
    let routes: Vec<(String, ArcPath)> = ["agcvg", "greedy", "agcvg-two-legs"]
        .iter()
        .filter_map(|n| pf.found.iter().find(|c| c.name == *n))
        .map(|c| (c.name.clone(), driven_route(prep, &c.outcome)))
        .filter(|(_, r)| (r.length() - coverage_end).abs() > 1e-3 * coverage_end.max(1.0))
        .collect();
    for (name, route) in &routes {
        if pf.done() {
            break;
        }
        if let Some(program) = SortieProgram::new(prep, route, route.length()) {
            for w in WEIGHTS {
                if pf.done() {
                    break;
                }
                pf.add(format!("{name}-route({w})"), program.run(w).map(|r| r.0));
            }
        }
    }
    // Still nothing as good as both references: a reference far ahead in overhead is matched
    // by weighing transit much more than makespan.
    let mut heavy: Vec<(String, &ArcPath, f64)> =
        vec![("sortie-dp".into(), &prep.ugv_path, coverage_end)];
    heavy.extend(
        routes
            .iter()
            .map(|(n, r)| (format!("{n}-route"), r, r.length())),
    );
    for (name, base, end) in heavy {
        if pf.done() {
            break;
        }
        if let Some(program) = SortieProgram::new(prep, base, end) {
            for w in HEAVY_WEIGHTS {
                if pf.done() {
                    break;
                }
                pf.add(format!("{name}({w})"), program.run(w).map(|r| r.0));
            }
        }
    }
    pf.found
}

/// The references' makespan and overhead (AG-Cvg's and greedy's, those that planned).
fn references(all: &[Candidate]) -> Vec<(f64, f64)> {
    ["agcvg", "greedy"]
        .iter()
        .filter_map(|n| all.iter().find(|c| c.name == *n))
        .map(|c| (c.makespan, c.overhead))
        .collect()
}

fn no_worse(c: &Candidate, r: &(f64, f64)) -> bool {
    c.makespan <= r.0 + 1e-9 && c.overhead <= r.1 + 1e-12
}

/// The index of the least makespan (then overhead) among the candidates `keep` accepts.
fn least(all: &[Candidate], keep: impl Fn(&Candidate) -> bool) -> Option<usize> {
    all.iter()
        .enumerate()
        .filter(|(_, c)| keep(c))
        .min_by(|(_, a), (_, b)| {
            a.makespan
                .total_cmp(&b.makespan)
                .then(a.overhead.total_cmp(&b.overhead))
        })
        .map(|(k, _)| k)
}

/// The best candidate no worse than both references, if one is.
fn dominant(all: &[Candidate]) -> Option<usize> {
    let refs = references(all);
    least(all, |c| refs.iter().all(|r| no_worse(c, r)))
}

/// The portfolio's choice: the best candidate no worse than both references; failing that, the
/// best no worse than the first reference that planned; failing that, the best.
fn best_index(all: &[Candidate]) -> Option<usize> {
    let refs = references(all);
    dominant(all)
        .or_else(|| least(all, |c| refs.first().is_none_or(|r| no_worse(c, r))))
        .or_else(|| least(all, |_| true))
}

/// The route a schedule's UGV drove, as a base path (densified to its footprint).
fn driven_route(prep: &Prepared, o: &Outcome) -> ArcPath {
    let track = &o.timeline.ugv;
    let mut path = Path::start(track[0].pos());
    for w in track.windows(2) {
        path.line_to(w[1].pos(), w[0].mode);
    }
    ArcPath::new(path.densified(prep.world.file.ugv.footprint))
}

/// Plans by `agcvg+` (see the module doc for the choice).
pub fn plan_plus(prep: &Prepared) -> Result<(Outcome, String), PlanError> {
    let all = run_portfolio(prep, true);
    if dominant(&all).is_none() && references(&all).len() == 2 {
        tracing::warn!(
            "no agcvg+ construction is as good as both agcvg and greedy on makespan and overhead"
        );
    }
    let Some(k) = best_index(&all) else {
        return Err(PlanError::Infeasible {
            method: "agcvg+".into(),
            reason: "no construction (agcvg, greedy, the sortie program) finds a plan".into(),
        });
    };
    let best = all.into_iter().nth(k).expect("picked from the list");
    tracing::info!(construction = %best.name, makespan = best.makespan, overhead = best.overhead, "agcvg+ chose");
    Ok((best.outcome, best.name))
}
