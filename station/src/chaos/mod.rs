//! `agcvg-planner chaos`: a campaign of seeded faults against whole missions, each run a real
//! deployment in miniature on a scaled clock: `serve` as a process of its own (with its durable
//! store), both agents as processes with the team link, and a TCP proxy of the harness's own on
//! every vehicle link. Each run injects one fault drawn from its seed (an agent or the service
//! killed with SIGKILL and maybe started again, a link cut or black-holed, the UGV stalled) and
//! then checks what the field would: the mission ended by itself within a bound, every process
//! exited 0, the record (the service's, or the vehicles' journals where the ground station is
//! gone for good) validates, and the UAV's battery never went below zero.
//!
//! The rooms: `faults` (what can go wrong, drawn from the seed), `proxy` (the links), `run` (one
//! run: processes, timeline, verdict) and this file (the campaign and its report).

mod autopilots;
mod faults;
mod proxy;
mod run;
mod verdict;

pub use faults::{clock_scale, reconnected_after, Fault, FaultKind, Link, Rng, RUNTIME_LAG};
pub use proxy::{LinkState, Proxy};
use run::run_one;
pub use run::RunOutcome;

use agcvg_planner::Method;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// How a campaign is run.
#[derive(Clone, Debug)]
pub struct ChaosOptions {
    /// The missions; run `i` flies `scenarios[i % len]`.
    pub scenarios: Vec<PathBuf>,
    /// How many runs.
    pub runs: usize,
    /// The campaign's seed: run `i`'s fault is drawn from `(seed, i)` alone.
    pub seed: u64,
    /// Only these runs (to replay one a report names); all when empty.
    pub only: Vec<usize>,
    /// Only these kinds of fault; all when empty.
    pub kinds: Vec<FaultKind>,
    /// Wall seconds a mission lasts as planned: each run's clock is `scaled:K` with
    /// K = planned makespan / this, capped by [`clock_scale`].
    pub wall: f64,
    /// Runs at once.
    pub jobs: usize,
    /// Planning method.
    pub method: Method,
    /// Battery reserve, s (overrides `[uav] reserve`; without either, [`DEFAULT_RESERVE`] of
    /// the battery).
    pub reserve: Option<f64>,
    /// The `agcvg-planner` binary (it runs `serve`).
    pub planner: PathBuf,
    /// The `agcvg-agent` binary.
    pub agent: PathBuf,
    /// Each run's files (logs, journals, record, durable store) under `run-NNN/` here.
    pub dir: PathBuf,
    /// Keep the files of runs that passed too.
    pub keep: bool,
    /// Fly every run on simulated MAVLink autopilots (`--vehicles mavlink`), or on the
    /// agents' built-in vehicle (none).
    pub autopilots: Option<crate::sim::Autopilots>,
}

/// The fastest clock a run on simulated autopilots gets. The MAVLink command protocol's own
/// times are wall time: a command lost on the link is sent again after
/// [`agcvg_agent::mavlink::link::ACK_WAIT`] (1 s), which a scaled clock multiplies into mission time,
/// and the record allows an autopilot's landing [`crate::sim::TIME_TOLERANCE_S`] (5 s) beyond
/// the model's. At `scaled:4` a lost landing command costs 4 s of mission time, as a real
/// clock's 1 s does within the tolerance; at `scaled:10` it cost 10 s (a landing of 13.7 s
/// for the model's 4 s: seed 20261224, `autopilot-silent`), which no vehicle would.
pub const AUTOPILOT_MAX_SCALE: f64 = 4.0;

/// Why a campaign could not run.
#[derive(Debug, thiserror::Error)]
pub enum ChaosError {
    /// Loading or planning a scenario failed.
    #[error(transparent)]
    Mission(Box<crate::mission::MissionError>),
    /// A file or process could not be made.
    #[error("{what}: {source}")]
    Io {
        /// What it was.
        what: String,
        /// The error.
        source: std::io::Error,
    },
    /// Nothing to run.
    #[error("{0}")]
    Options(String),
}

/// The kinds a campaign draws unless told: [`FaultKind::DEFAULT`], without `disk-full` on a
/// machine that cannot give `serve` a small disk of its own (said in the log); on simulated
/// autopilots (`autopilots`) without `ugv-stall` (the built-in vehicle's) and with the
/// autopilot's own faults ([`FaultKind::AUTOPILOT`]).
pub fn default_kinds(autopilots: bool) -> Vec<FaultKind> {
    let mut kinds = FaultKind::DEFAULT.to_vec();
    if autopilots {
        kinds.retain(|k| *k != FaultKind::UgvStall);
        kinds.extend_from_slice(FaultKind::AUTOPILOT);
    }
    if !run::small_disk_possible() {
        tracing::warn!("the disk-full fault is left out: it gives `serve` a tmpfs in a mount namespace of its own (root, util-linux's unshare and nsenter)");
        kinds.retain(|k| *k != FaultKind::DiskFull);
    }
    kinds
}

/// A campaign's outcome: every run, and the table per kind of fault.
#[derive(Clone, Debug, Serialize)]
pub struct ChaosReport {
    /// The seed.
    pub seed: u64,
    /// Every run, in order.
    pub runs: Vec<RunOutcome>,
    /// Per kind of fault.
    pub kinds: Vec<KindRow>,
    /// Whether every run passed (and the campaign was not stopped).
    pub ok: bool,
    /// Why the campaign stopped before its last run, if it did (its runs then are those that
    /// ended before).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
}

/// One line of the table: the runs of one kind of fault.
#[derive(Clone, Debug, Serialize)]
pub struct KindRow {
    /// The kind.
    pub kind: FaultKind,
    /// Runs.
    pub runs: usize,
    /// Runs that completed with a valid record and honest exits.
    pub valid: usize,
    /// Records that did not validate (or were missing).
    pub invalid: usize,
    /// Runs that did not end within the bound.
    pub hangs: usize,
    /// Runs whose UAV battery went below zero.
    pub negative_battery: usize,
    /// Smallest battery left at a landing over the kind's runs, s.
    pub min_margin: Option<f64>,
    /// Largest executed minus planned makespan, s.
    pub worst_extra_makespan: Option<f64>,
    /// Mean wall time of a run, s.
    pub mean_wall_s: f64,
}

/// The planned missions, one per scenario, loaded once.
pub(crate) struct Planned {
    pub(crate) path: PathBuf,
    pub(crate) world: agcvg_planner::World,
    pub(crate) plan: agcvg_shared::Plan,
    /// Its battery reserve, s.
    pub(crate) reserve: f64,
}

/// The battery reserve of a scenario that names none, as a fraction of the battery: what the
/// campaign plans with unless `--reserve` says otherwise (a wall-clock mission without one has
/// no second to give to any fault).
pub const DEFAULT_RESERVE: f64 = 0.25;

/// Runs the campaign, `jobs` runs at a time; `progress` hears of each run as it ends. When
/// `stop` turns true (SIGINT, SIGTERM) the runs under way are dropped, which kills their
/// processes (`serve` and the agents: the children of a run die with it), and the report has
/// the runs that ended before.
pub async fn run_campaign(
    opts: &ChaosOptions,
    progress: impl Fn(&RunOutcome) + Send + Sync + 'static,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<ChaosReport, ChaosError> {
    if opts.scenarios.is_empty() || opts.runs == 0 {
        return Err(ChaosError::Options("no scenario or no run".into()));
    }
    if let Some(bad) = opts.only.iter().find(|&&i| i >= opts.runs) {
        return Err(ChaosError::Options(format!(
            "--run {bad}: the campaign has runs 0 to {}",
            opts.runs - 1
        )));
    }
    let mut planned = Vec::new();
    for path in &opts.scenarios {
        let own =
            crate::mission::load_world(path, None).map_err(|e| ChaosError::Mission(Box::new(e)))?;
        let reserve = opts.reserve.or(own.file.uav.reserve).unwrap_or(
            // A field team never plans its battery to the last second.
            DEFAULT_RESERVE * own.file.uav.battery,
        );
        let (world, plan) = crate::mission::plan_mission(
            path,
            Some(reserve),
            opts.method,
            &agcvg_planner::PlanOptions::default(),
        )
        .map_err(|e| ChaosError::Mission(Box::new(e)))?;
        planned.push(Planned {
            path: path.clone(),
            world,
            plan,
            reserve,
        });
    }
    std::fs::create_dir_all(&opts.dir).map_err(|source| ChaosError::Io {
        what: opts.dir.display().to_string(),
        source,
    })?;
    let todo: Vec<usize> = if opts.only.is_empty() {
        (0..opts.runs).collect()
    } else {
        opts.only.clone()
    };
    let kinds = if opts.kinds.is_empty() {
        default_kinds(opts.autopilots.is_some())
    } else {
        opts.kinds.clone()
    };
    match (&opts.autopilots, kinds.iter().find(|k| k.of_autopilot())) {
        (None, Some(k)) => {
            return Err(ChaosError::Options(format!(
                "the {k} fault is a simulated autopilot's: give --vehicles mavlink"
            )))
        }
        (Some(_), _) if kinds.contains(&FaultKind::UgvStall) => {
            return Err(ChaosError::Options(
                "ugv-stall holds up the agents' built-in vehicle; on --vehicles mavlink an autopilot's faults are autopilot-silent, pilot, weak-pack and gust".into(),
            ))
        }
        _ => {}
    }
    let max_scale = match opts.autopilots {
        Some(_) => AUTOPILOT_MAX_SCALE,
        None => f64::INFINITY,
    };
    if kinds.contains(&FaultKind::DiskFull) && !run::small_disk_possible() {
        return Err(ChaosError::Options(
            "the disk-full fault gives `serve` a tmpfs in a mount namespace of its own: run as root, with util-linux's unshare and nsenter".into(),
        ));
    }
    let planned = Arc::new(planned);
    let next = Arc::new(AtomicUsize::new(0));
    let results = Arc::new(Mutex::new(BTreeMap::new()));
    let progress = Arc::new(progress);
    let mut workers = Vec::new();
    for _ in 0..opts.jobs.max(1) {
        let (planned, next, results, progress) = (
            planned.clone(),
            next.clone(),
            results.clone(),
            progress.clone(),
        );
        let (opts, todo, kinds) = (opts.clone(), todo.clone(), kinds.clone());
        workers.push(tokio::spawn(async move {
            loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&i) = todo.get(k) else { break };
                let mission = &planned[i % planned.len()];
                let fault = Fault::draw(
                    opts.seed,
                    i,
                    &kinds,
                    &mission.plan,
                    mission.reserve,
                    opts.wall,
                    max_scale,
                );
                let out = run_one(&opts, i, mission, fault).await;
                progress(&out);
                results.lock().expect("results").insert(i, out);
            }
        }));
    }
    let all = each_ended(&mut workers);
    let stopped = tokio::select! {
        _ = all => None,
        // Only a signal stops it (a watch whose sender is gone says nothing).
        Ok(_) = stop.wait_for(|s| *s) => {
            for w in &workers {
                w.abort();
            }
            // Each aborted run drops its processes (killed on drop) before its task ends.
            for w in workers {
                let _ = w.await;
            }
            Some("stopped by a signal".to_string())
        }
    };
    let runs: Vec<RunOutcome> = std::mem::take(&mut *results.lock().expect("results"))
        .into_values()
        .collect();
    let kinds = table(&runs);
    let ok = stopped.is_none() && runs.iter().all(|r| r.passed);
    Ok(ChaosReport {
        seed: opts.seed,
        runs,
        kinds,
        ok,
        stopped,
    })
}

/// Waits for every worker in turn (leaving the handles, to abort them when the wait is
/// dropped).
async fn each_ended(workers: &mut [tokio::task::JoinHandle<()>]) {
    for w in workers.iter_mut() {
        let _ = w.await;
    }
}

/// The table per kind of fault.
fn table(runs: &[RunOutcome]) -> Vec<KindRow> {
    let mut rows = Vec::new();
    for kind in FaultKind::ALL {
        let of: Vec<&RunOutcome> = runs.iter().filter(|r| r.fault.kind == kind).collect();
        if of.is_empty() {
            continue;
        }
        let min = |v: Vec<f64>| v.into_iter().reduce(f64::min);
        let max = |v: Vec<f64>| v.into_iter().reduce(f64::max);
        rows.push(KindRow {
            kind,
            runs: of.len(),
            valid: of.iter().filter(|r| r.passed).count(),
            invalid: of.iter().filter(|r| r.valid != Some(true)).count(),
            hangs: of.iter().filter(|r| r.hung).count(),
            negative_battery: of
                .iter()
                .filter(|r| {
                    r.battery_margin
                        .is_some_and(|m| m < -agcvg_shared::TIME_EPS)
                })
                .count(),
            min_margin: min(of.iter().filter_map(|r| r.battery_margin).collect()),
            worst_extra_makespan: max(of.iter().filter_map(|r| r.extra_makespan).collect()),
            mean_wall_s: of.iter().map(|r| r.wall_s).sum::<f64>() / of.len() as f64,
        });
    }
    rows
}

/// Under `title`, each of `runs` with `what` of it and its files (nothing when there is none).
fn list_runs(
    s: &mut String,
    title: &str,
    runs: &[&RunOutcome],
    what: impl Fn(&RunOutcome) -> String,
) {
    if runs.is_empty() {
        return;
    }
    s.push_str(&format!("\n{title}:\n"));
    for x in runs {
        s.push_str(&format!(
            "  run {} ({}): {}: {}\n    files: {}\n",
            x.run,
            x.scenario,
            x.fault,
            what(x),
            x.dir.display()
        ));
    }
}

/// The report as text: the table per kind, then every run that passed slowly and every run
/// that did not pass.
pub fn format_report(r: &ChaosReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "chaos campaign, seed {}: {} runs, {} passed\n\n",
        r.seed,
        r.runs.len(),
        r.runs.iter().filter(|x| x.passed).count()
    ));
    if let Some(why) = &r.stopped {
        s.push_str(&format!(
            "campaign {why}: the runs below are those that ended before\n\n"
        ));
    }
    s.push_str("| fault | runs | valid | invalid | hangs | battery < 0 | min margin s | worst extra makespan s | mean wall s |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    for k in &r.kinds {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |\n",
            k.kind,
            k.runs,
            k.valid,
            k.invalid,
            k.hangs,
            k.negative_battery,
            f(k.min_margin),
            f(k.worst_extra_makespan),
            k.mean_wall_s
        ));
    }
    let slow: Vec<&RunOutcome> = r.runs.iter().filter(|x| x.slow).collect();
    list_runs(
        &mut s,
        "runs that passed slowly (over twice the plan's wall time and 30 s; files kept)",
        &slow,
        |x| {
            format!(
                "{:.1} s (bound {:.1} s)",
                x.wall_s,
                run::slow_bound(x.planned_makespan, x.fault.scale)
            )
        },
    );
    let failed: Vec<&RunOutcome> = r.runs.iter().filter(|x| !x.passed).collect();
    list_runs(
        &mut s,
        "runs that did not pass (replay one with --run N and the same --seed and --runs)",
        &failed,
        |x| x.problems.join("; "),
    );
    s
}
