//! `agcvg-planner sim`: a real deployment in miniature. One team (a UAV and its UGV) per scenario,
//! all in one fleet; this process plans every mission and is the planner service (a zenoh router
//! on a free loopback port), and every vehicle is a separate `agcvg-agent` process connected to
//! it as a client, exactly as on a ground station with vehicles over Wi-Fi.
//!
//! The supervisor owns its children: each agent runs `--supervised` (it exits when its standard
//! input closes, so no agent outlives this process however it ends), in its own process group
//! (a Ctrl-C in the terminal reaches the supervisor, which stops the agents itself), and is
//! killed on drop. An agent that dies is reported with its name and exit status and every other
//! process is stopped.

use crate::{render_panels, validate, Method, Mission, PlanOptions, Prepared, ValidateOptions};
use crate::{serve, ServeConfig, World};
use agcvg_agent::ClockSpec;
use agcvg_shared::{Phase, Plan, VehicleKind, VehicleState};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::io::AsyncBufReadExt;
use tokio::process::Command;
use tokio::sync::{mpsc, oneshot};

/// How a simulation is run.
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// One team per scenario file.
    pub scenarios: Vec<PathBuf>,
    /// Planning method.
    pub method: Method,
    /// The agents' clock.
    pub clock: ClockSpec,
    /// Fleet id.
    pub fleet: String,
    /// Where to write each team's execution and picture.
    pub record_dir: Option<PathBuf>,
    /// The `agcvg-agent` binary.
    pub agent: PathBuf,
    /// Live progress lines.
    pub progress: ProgressStyle,
    /// Agents give up after this long without a segment or an answer from their peer.
    pub patience: Duration,
    /// Filter for the agents' logs (`RUST_LOG` of the children); their last lines are shown
    /// when one fails.
    pub agent_log: String,
    /// Faults to inject: (vehicle id, mission time, seconds held up), passed to that agent's
    /// simulated vehicle as `--stall`.
    pub stalls: Vec<(String, f64, f64)>,
}

/// How progress is shown while a simulation runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressStyle {
    /// Bars redrawn in place on a terminal, plain lines otherwise; nothing in virtual time.
    Auto,
    /// Plain lines, one per vehicle and segment.
    Plain,
    /// No progress.
    Off,
}

/// One team of the simulation.
#[derive(Clone, Debug)]
pub struct Team {
    /// Team name (the mission id): the scenario's name, made unique.
    pub name: String,
    /// The scenario file.
    pub scenario: PathBuf,
    /// Its world.
    pub world: World,
    /// Its plan, vehicle ids prefixed with the team name.
    pub plan: Plan,
}

/// Team names from scenario names (a repeated scenario gets `-2`, `-3`, ...) and vehicle ids
/// `<team>-<id>`, so no two teams share a key.
pub fn name_teams(teams: &mut [Team]) {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for t in teams.iter_mut() {
        let base = t.world.file.name.clone();
        let n = seen.entry(base.clone()).or_insert(0);
        *n += 1;
        t.name = if *n == 1 { base } else { format!("{base}-{n}") };
        for v in &mut t.plan.vehicles {
            v.id = format!("{}-{}", t.name, v.id);
        }
    }
}

/// Per-team outcome.
#[derive(Clone, Debug, Serialize)]
pub struct TeamReport {
    /// Team (mission) name.
    pub team: String,
    /// Scenario file.
    pub scenario: PathBuf,
    /// Vehicle ids, UAV first.
    pub vehicles: Vec<String>,
    /// Whether the mission completed.
    pub completed: bool,
    /// Planned makespan, s.
    pub planned_makespan: f64,
    /// Makespan of the recorded execution, s.
    pub executed_makespan: Option<f64>,
    /// Mission time on the agents' clocks when the last vehicle reported done, s. In virtual
    /// time this is the executed makespan; with a scaled or real clock it measures how well
    /// wall-clock pacing kept to the plan.
    pub clock_makespan: Option<f64>,
    /// (clock makespan - planned) / planned.
    pub clock_error: Option<f64>,
    /// Planned overhead (fraction).
    pub planned_overhead: f64,
    /// Executed overhead.
    pub executed_overhead: Option<f64>,
    /// Planned rendezvous.
    pub planned_rendezvous: usize,
    /// Rendezvous that took place.
    pub executed_rendezvous: Option<usize>,
    /// UAV hover in the execution (planned in brackets of the table), s.
    pub uav_hover: Option<f64>,
    /// Planned UAV hover, s.
    pub planned_uav_hover: f64,
    /// UGV wait in the execution, s.
    pub ugv_wait: Option<f64>,
    /// Planned UGV wait, s.
    pub planned_ugv_wait: f64,
    /// Battery capacity T, s.
    pub battery: f64,
    /// Longest airborne interval executed, s.
    pub max_airborne: Option<f64>,
    /// Smallest battery left at a landing: T - longest airborne interval, s.
    pub battery_margin: Option<f64>,
    /// Whether the execution passed the validator.
    pub valid: Option<bool>,
    /// The validator's findings.
    pub violations: Vec<String>,
    /// The recorded execution, when written.
    pub record: Option<PathBuf>,
    /// The planned-against-executed picture, when written.
    pub svg: Option<PathBuf>,
}

/// A process that ended badly.
#[derive(Clone, Debug, Serialize)]
pub struct ProcessFailure {
    /// Its name (the vehicle id).
    pub name: String,
    /// Its process id.
    pub pid: u32,
    /// Its exit status, as the system reports it.
    pub status: String,
    /// Its last log lines.
    pub last_lines: Vec<String>,
}

/// What a simulation did.
#[derive(Clone, Debug, Serialize)]
pub struct SimReport {
    /// Fleet id.
    pub fleet: String,
    /// The agents' clock.
    pub clock: String,
    /// Per team.
    pub teams: Vec<TeamReport>,
    /// Processes: this one (planner service) and one per vehicle.
    pub processes: usize,
    /// Wall time planning, s.
    pub planning_s: f64,
    /// Wall time from the first agent started to the last mission completed, s.
    pub execution_s: f64,
    /// Wall time in all, s.
    pub wall_s: f64,
    /// Sum over every process of its peak resident memory (VmHWM, sampled while it ran), MB:
    /// an upper bound of the peak total.
    pub peak_rss_mb: f64,
    /// Processes that died or failed.
    pub failures: Vec<ProcessFailure>,
    /// Why the simulation stopped early, if it did.
    pub stopped: Option<String>,
    /// Whether every mission completed and validated and no process failed.
    pub ok: bool,
}

/// Why a simulation could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Loading or planning a scenario failed.
    #[error("{path}: {msg}")]
    Scenario {
        /// The scenario file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// The agent binary is missing.
    #[error("{0}: no agcvg-agent binary there (build it, or give --agent PATH)")]
    NoAgent(PathBuf),
    /// zenoh refused something.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The service failed.
    #[error(transparent)]
    Serve(#[from] crate::ServeError),
}

/// Plans every scenario, one team each, on every core (each plan is deterministic on its own,
/// so the teams do not depend on the order or the number of threads).
pub fn plan_teams(
    scenarios: &[PathBuf],
    method: Method,
    reserve: Option<f64>,
) -> Result<Vec<Team>, SimError> {
    let plan_one = |path: &PathBuf| -> Result<Team, SimError> {
        let err = |msg: String| SimError::Scenario {
            path: path.clone(),
            msg,
        };
        let mut world = World::load(path).map_err(|e| err(e.to_string()))?;
        if let Some(r) = reserve {
            world
                .set_reserve(r)
                .map_err(|e| err(format!("--reserve: {e}")))?;
        }
        let plan = Prepared::new(&world, &PlanOptions::default())
            .and_then(|p| p.plan(method))
            .map_err(|e| err(format!("cannot plan: {e}")))?;
        Ok(Team {
            name: String::new(),
            scenario: path.clone(),
            world,
            plan,
        })
    };
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(scenarios.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Team, SimError>>>> =
        Mutex::new((0..scenarios.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(path) = scenarios.get(i) else { break };
                let r = plan_one(path);
                results.lock().expect("results")[i] = Some(r);
            });
        }
    });
    let mut teams = Vec::new();
    for r in results.into_inner().expect("results") {
        teams.push(r.expect("every scenario planned")?);
    }
    name_teams(&mut teams);
    Ok(teams)
}

/// The `agcvg-agent` next to this executable, else the one on `PATH`.
pub fn default_agent() -> PathBuf {
    let sibling = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("agcvg-agent")));
    match sibling {
        Some(p) if p.is_file() => p,
        _ => PathBuf::from("agcvg-agent"),
    }
}

/// Peak resident memory of process `pid` so far, kB (Linux `/proc`; 0 elsewhere).
fn peak_rss_kb(pid: u32) -> u64 {
    let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return 0;
    };
    text.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// How one child ended.
struct Exit {
    child: usize,
    status: std::io::Result<std::process::ExitStatus>,
}

/// A running agent process.
struct Child {
    name: String,
    pid: u32,
    /// Dropping it closes the agent's standard input: a supervised agent stops.
    stdin: Option<tokio::process::ChildStdin>,
    kill: Option<oneshot::Sender<()>>,
    tail: Arc<Mutex<VecDeque<String>>>,
    peak_kb: u64,
    exited: bool,
}

const TAIL: usize = 20;

impl Child {
    /// This child's failure, with its last log lines.
    fn failure(&self, status: String) -> ProcessFailure {
        ProcessFailure {
            name: self.name.clone(),
            pid: self.pid,
            status,
            last_lines: self.tail.lock().expect("tail").iter().cloned().collect(),
        }
    }
}

/// An exit status as the system reports it.
fn describe(status: &std::io::Result<std::process::ExitStatus>) -> String {
    match status {
        Ok(s) => s.to_string(),
        Err(e) => format!("cannot wait for it: {e}"),
    }
}

/// Exit status of a supervised agent whose standard input closed (see `agcvg-agent --help`).
const STOPPED: i32 = 3;

/// How far stopping the children has gone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stop {
    /// Waiting for them to end by themselves.
    Natural,
    /// Their standard input is closed.
    Closed,
    /// Killed.
    Killed,
}

impl Stop {
    fn grace(self) -> Duration {
        match self {
            Stop::Natural => Duration::from_secs(10),
            Stop::Closed => Duration::from_secs(3),
            Stop::Killed => Duration::from_secs(3600),
        }
    }
    fn next(self) -> Stop {
        match self {
            Stop::Natural => Stop::Closed,
            _ => Stop::Killed,
        }
    }
}

fn spawn_agent(
    opts: &SimOptions,
    locator: &str,
    name: &str,
    index: usize,
    exits: mpsc::UnboundedSender<Exit>,
) -> Result<Child, SimError> {
    let mut cmd = Command::new(&opts.agent);
    cmd.arg("--fleet")
        .arg(&opts.fleet)
        .arg("--vehicle")
        .arg(name)
        .arg("--clock")
        .arg(opts.clock.to_string())
        .arg("--connect")
        .arg(locator)
        .arg("--patience")
        .arg(format!("{}", opts.patience.as_secs_f64()))
        .arg("--supervised")
        .args(
            opts.stalls
                .iter()
                .filter(|(v, _, _)| v == name)
                .flat_map(|(_, t, d)| ["--stall".to_string(), format!("{t}:{d}")]),
        )
        .env("RUST_LOG", &opts.agent_log)
        // Small thread pools: many agents share two cores.
        .env(
            "ZENOH_RUNTIME",
            "(app: (worker_threads: 1), acc: (worker_threads: 1), tx: (max_blocking_threads: 1), rx: (max_blocking_threads: 1), net: (max_blocking_threads: 1))",
        )
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .kill_on_drop(true);
    let mut child = cmd.spawn().map_err(|source| SimError::Io {
        path: opts.agent.clone(),
        source,
    })?;
    let pid = child.id().unwrap_or(0);
    let stdin = child.stdin.take();
    let tail = Arc::new(Mutex::new(VecDeque::new()));
    // The agents' own words (warnings by default) go to the operator, unless bars are drawn.
    let forward = !(opts.progress == ProgressStyle::Auto
        && opts.clock != ClockSpec::Virtual
        && std::io::stderr().is_terminal());
    if let Some(err) = child.stderr.take() {
        let tail = tail.clone();
        let name = name.to_string();
        tokio::spawn(async move {
            let mut lines = tokio::io::BufReader::new(err).lines();
            while let Ok(Some(line)) = lines.next_line().await {
                if forward {
                    eprintln!("[{name}] {line}");
                }
                let mut t = tail.lock().expect("tail");
                if t.len() == TAIL {
                    t.pop_front();
                }
                t.push_back(line);
            }
        });
    }
    let (kill_tx, kill_rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        let status = tokio::select! {
            s = child.wait() => s,
            _ = kill_rx => {
                let _ = child.start_kill();
                child.wait().await
            }
        };
        let _ = exits.send(Exit {
            child: index,
            status,
        });
    });
    tracing::info!(vehicle = name, pid, "agent started");
    Ok(Child {
        name: name.to_string(),
        pid,
        stdin,
        kill: Some(kill_tx),
        tail,
        peak_kb: 0,
        exited: false,
    })
}

/// Runs the simulation to its end (every mission complete), a failure, or `interrupt`.
pub async fn run_sim(
    opts: &SimOptions,
    teams: Vec<Team>,
    planning_s: f64,
    mut interrupt: tokio::sync::watch::Receiver<bool>,
) -> Result<SimReport, SimError> {
    let started = Instant::now();
    if !opts.agent.is_file() && opts.agent.components().count() > 1 {
        return Err(SimError::NoAgent(opts.agent.clone()));
    }
    if let Some(dir) = &opts.record_dir {
        std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
            path: dir.clone(),
            source,
        })?;
    }
    let zc = agcvg_agent::zenoh_config(
        &agcvg_agent::Endpoints {
            mode: "router".into(),
            connect: vec![],
            listen: vec!["tcp/127.0.0.1:0".into()],
        },
        None,
    )
    .map_err(SimError::Zenoh)?;
    let session = zenoh::open(zc)
        .await
        .map_err(|e| SimError::Zenoh(e.to_string()))?;
    let locator = session
        .info()
        .locators()
        .await
        .into_iter()
        .map(|l| l.to_string())
        .find(|l| l.starts_with("tcp/127.0.0.1:"))
        .ok_or_else(|| SimError::Zenoh("the router has no loopback locator".into()))?;
    tracing::info!(%locator, fleet = %opts.fleet, teams = teams.len(), "planner service up");

    let missions: Vec<Mission> = teams
        .iter()
        .map(|t| Mission {
            id: t.name.clone(),
            world: t.world.clone(),
            plan: t.plan.clone(),
            record: opts
                .record_dir
                .as_ref()
                .map(|d| d.join(format!("{}.json", t.name))),
        })
        .collect();
    let (progress_tx, mut progress_rx) = mpsc::unbounded_channel::<VehicleState>();
    let (stop_service, stop_rx) = tokio::sync::watch::channel(false);
    let cfg = ServeConfig {
        fleet: opts.fleet.clone(),
        exit_when_done: true,
        progress: Some(progress_tx),
    };
    let service = {
        let session = session.clone();
        tokio::spawn(async move { serve(&session, &missions, cfg, stop_rx).await })
    };
    let mut service = Some(service);

    let names: Vec<(String, VehicleKind, usize)> = teams
        .iter()
        .enumerate()
        .flat_map(|(ti, t)| {
            t.plan
                .vehicles
                .iter()
                .map(move |v| (v.id.clone(), v.kind, ti))
        })
        .collect();
    let mut board = Board::new(&teams, opts);
    let (exit_tx, mut exit_rx) = mpsc::unbounded_channel::<Exit>();
    let exec_started = Instant::now();
    let mut children: Vec<Child> = Vec::new();
    let mut spawn_error = None;
    for (i, (name, _, _)) in names.iter().enumerate() {
        match spawn_agent(opts, &locator, name, i, exit_tx.clone()) {
            Ok(c) => children.push(c),
            Err(e) => {
                spawn_error = Some(e);
                break;
            }
        }
    }
    let mut self_peak = 0;
    let mut failures = Vec::new();
    let mut stopped: Option<String> = None;
    let mut outcome = None;
    let mut finals: BTreeMap<String, f64> = BTreeMap::new();
    let tick = if opts.clock == ClockSpec::Virtual {
        Duration::from_millis(20)
    } else {
        Duration::from_millis(250)
    };
    let mut ticker = tokio::time::interval(tick);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    if let Some(e) = spawn_error.take() {
        stopped = Some(format!("cannot start an agent: {e}"));
    }
    while stopped.is_none() && outcome.is_none() {
        tokio::select! {
            r = service.as_mut().expect("service running") => {
                service = None;
                match r {
                    Ok(Ok(o)) => outcome = Some(o),
                    Ok(Err(e)) => stopped = Some(format!("planner service failed: {e}")),
                    Err(e) => stopped = Some(format!("planner service panicked: {e}")),
                }
            }
            Some(exit) = exit_rx.recv() => {
                let c = &mut children[exit.child];
                c.exited = true;
                let ok = matches!(&exit.status, Ok(s) if s.success());
                if !ok {
                    let status = describe(&exit.status);
                    tracing::error!(vehicle = %c.name, pid = c.pid, %status, "agent died");
                    failures.push(c.failure(status.clone()));
                    stopped = Some(format!("agent {} (pid {}) ended: {status}", c.name, c.pid));
                }
            }
            Some(st) = progress_rx.recv() => {
                if st.phase == Phase::Done {
                    finals.insert(st.vehicle.clone(), st.t);
                }
                board.update(st);
            }
            _ = interrupt.changed() => {
                stopped = Some("interrupted".into());
            }
            _ = ticker.tick() => {
                for c in children.iter_mut().filter(|c| !c.exited) {
                    c.peak_kb = c.peak_kb.max(peak_rss_kb(c.pid));
                }
                self_peak = self_peak.max(peak_rss_kb(std::process::id()));
                board.draw(false);
            }
        }
    }
    while let Ok(st) = progress_rx.try_recv() {
        if st.phase == Phase::Done {
            finals.insert(st.vehicle.clone(), st.t);
        }
        board.update(st);
    }
    board.draw(true);
    let execution_s = exec_started.elapsed().as_secs_f64();

    // Stop every child. After a complete run each agent ends by itself; otherwise (or if one
    // lingers) close its standard input, then kill what is left. Every child is reaped.
    let mut phase = if outcome.is_some() && stopped.is_none() {
        Stop::Natural
    } else {
        Stop::Closed
    };
    if phase == Stop::Closed {
        for c in children.iter_mut() {
            c.stdin = None;
        }
    }
    let mut deadline = tokio::time::Instant::now() + phase.grace();
    while children.iter().any(|c| !c.exited) {
        let exit = if phase == Stop::Killed {
            exit_rx.recv().await.map(Ok).unwrap_or(Err(()))
        } else {
            match tokio::time::timeout_at(deadline, exit_rx.recv()).await {
                Ok(Some(e)) => Ok(e),
                Ok(None) => Err(()),
                Err(_) => {
                    phase = phase.next();
                    for c in children.iter_mut().filter(|c| !c.exited) {
                        match phase {
                            Stop::Closed => {
                                tracing::warn!(vehicle = %c.name, pid = c.pid, "agent still running after its mission; closing its input");
                                c.stdin = None;
                            }
                            _ => {
                                tracing::warn!(vehicle = %c.name, pid = c.pid, "agent did not stop; killing it");
                                if let Some(k) = c.kill.take() {
                                    let _ = k.send(());
                                }
                            }
                        }
                    }
                    deadline = tokio::time::Instant::now() + phase.grace();
                    continue;
                }
            }
        };
        let Ok(exit) = exit else { break };
        let c = &mut children[exit.child];
        if c.exited {
            continue;
        }
        c.exited = true;
        let fine = match &exit.status {
            Ok(s) => s.success() || (phase != Stop::Natural && s.code() == Some(STOPPED)),
            Err(_) => false,
        };
        // After a failure the others are stopped on purpose: only their own failures count.
        if !fine && stopped.is_none() {
            failures.push(c.failure(describe(&exit.status)));
        }
    }
    if let Some(s) = service.take() {
        let _ = stop_service.send(true);
        match s.await {
            Ok(Ok(o)) => outcome = outcome.or(Some(o)),
            Ok(Err(e)) => stopped = stopped.or(Some(format!("planner service failed: {e}"))),
            Err(_) => {}
        }
    }
    self_peak = self_peak.max(peak_rss_kb(std::process::id()));
    let _ = session.close().await;

    let executions = outcome.map(|o| o.executions).unwrap_or_default();
    let mut reports = Vec::new();
    for t in &teams {
        reports.push(team_report(t, executions.get(&t.name), &finals, opts)?);
    }
    let peak_kb: u64 = self_peak + children.iter().map(|c| c.peak_kb).sum::<u64>();
    let ok = stopped.is_none()
        && failures.is_empty()
        && reports.iter().all(|r| r.completed && r.valid == Some(true));
    Ok(SimReport {
        fleet: opts.fleet.clone(),
        clock: opts.clock.to_string(),
        teams: reports,
        processes: 1 + children.len(),
        planning_s,
        execution_s,
        wall_s: planning_s + started.elapsed().as_secs_f64(),
        peak_rss_mb: peak_kb as f64 / 1024.0,
        failures,
        stopped,
        ok,
    })
}

fn team_report(
    t: &Team,
    exec: Option<&Plan>,
    finals: &BTreeMap<String, f64>,
    opts: &SimOptions,
) -> Result<TeamReport, SimError> {
    let pm = &t.plan.metrics;
    let mut vehicles: Vec<(VehicleKind, String)> = t
        .plan
        .vehicles
        .iter()
        .map(|v| (v.kind, v.id.clone()))
        .collect();
    vehicles.sort_by_key(|v| (v.0 != VehicleKind::Uav, v.1.clone()));
    let clock_makespan = exec.and_then(|_| {
        t.plan
            .vehicles
            .iter()
            .map(|v| finals.get(&v.id).copied())
            .collect::<Option<Vec<f64>>>()
            .map(|v| v.into_iter().fold(0.0, f64::max))
    });
    let battery = t.plan.params.uav.battery;
    let mut r = TeamReport {
        team: t.name.clone(),
        scenario: t.scenario.clone(),
        vehicles: vehicles.into_iter().map(|v| v.1).collect(),
        completed: exec.is_some(),
        planned_makespan: pm.makespan,
        executed_makespan: exec.map(|e| e.metrics.makespan),
        clock_makespan,
        clock_error: clock_makespan.map(|c| (c - pm.makespan) / pm.makespan),
        planned_overhead: pm.overhead,
        executed_overhead: exec.map(|e| e.metrics.overhead),
        planned_rendezvous: t.plan.rendezvous.len(),
        executed_rendezvous: exec.map(|e| e.rendezvous.len()),
        uav_hover: exec.map(|e| e.metrics.uav_hover),
        planned_uav_hover: pm.uav_hover,
        ugv_wait: exec.map(|e| e.metrics.ugv_wait),
        planned_ugv_wait: pm.ugv_wait,
        battery,
        max_airborne: exec.map(|e| e.metrics.max_airborne),
        battery_margin: exec.map(|e| battery - e.metrics.max_airborne),
        valid: None,
        violations: vec![],
        record: None,
        svg: None,
    };
    if let Some(e) = exec {
        let report = validate(e, &t.world, ValidateOptions::default());
        r.valid = Some(report.is_valid());
        r.violations = report.violations;
        if let Some(dir) = &opts.record_dir {
            let json = dir.join(format!("{}.json", t.name));
            let svg = dir.join(format!("{}.svg", t.name));
            let picture = render_panels(
                &t.world,
                &[
                    (&format!("{}: planned", t.name), &t.plan),
                    (&format!("{}: executed", t.name), e),
                ],
            );
            std::fs::write(&svg, picture).map_err(|source| SimError::Io {
                path: svg.clone(),
                source,
            })?;
            r.record = Some(json);
            r.svg = Some(svg);
        }
    }
    Ok(r)
}

/// The report as a table.
pub fn format_report(r: &SimReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<22} {:>10} {:>10} {:>10} {:>8} {:>8} {:>7} {:>13} {:>13} {:>9} {:>6}",
        "team",
        "planned s",
        "executed s",
        "clock s",
        "ovh plan",
        "ovh exec",
        "rdv",
        "hover s",
        "wait s",
        "margin s",
        "valid"
    );
    let o = |v: Option<f64>, d: usize| v.map_or("-".into(), |v| format!("{v:.d$}"));
    for t in &r.teams {
        let _ = writeln!(
            s,
            "{:<22} {:>10.1} {:>10} {:>10} {:>7.2}% {:>7}% {:>7} {:>13} {:>13} {:>9} {:>6}",
            t.team,
            t.planned_makespan,
            o(t.executed_makespan, 1),
            o(t.clock_makespan, 1),
            t.planned_overhead * 100.0,
            o(t.executed_overhead.map(|v| v * 100.0), 2),
            format!(
                "{}/{}",
                t.executed_rendezvous
                    .map_or("-".into(), |v: usize| v.to_string()),
                t.planned_rendezvous
            ),
            format!("{} ({:.1})", o(t.uav_hover, 1), t.planned_uav_hover),
            format!("{} ({:.1})", o(t.ugv_wait, 1), t.planned_ugv_wait),
            o(t.battery_margin, 1),
            match t.valid {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "-",
            }
        );
        for v in &t.violations {
            let _ = writeln!(s, "    violation: {v}");
        }
    }
    let _ = writeln!(
        s,
        "\n{} teams, {} processes, clock {}: planning {:.2} s, execution {:.2} s, wall {:.2} s, peak memory {:.0} MB (sum of per-process peaks)",
        r.teams.len(),
        r.processes,
        r.clock,
        r.planning_s,
        r.execution_s,
        r.wall_s,
        r.peak_rss_mb
    );
    let errs: Vec<f64> = r.teams.iter().filter_map(|t| t.clock_error).collect();
    if r.clock != "virtual" && !errs.is_empty() {
        let worst = errs.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        let _ = writeln!(
            s,
            "clock makespan against planned: worst {:.3}%",
            worst * 100.0
        );
    }
    for f in &r.failures {
        let _ = writeln!(s, "FAILED: {} (pid {}): {}", f.name, f.pid, f.status);
        for l in &f.last_lines {
            let _ = writeln!(s, "    | {l}");
        }
    }
    if let Some(why) = &r.stopped {
        let _ = writeln!(s, "stopped early: {why}");
    }
    for t in &r.teams {
        if let Some(p) = &t.record {
            let _ = writeln!(
                s,
                "{}: execution {} , picture {}",
                t.team,
                p.display(),
                t.svg
                    .as_deref()
                    .map(Path::display)
                    .map_or(String::new(), |d| d.to_string())
            );
        }
    }
    s
}

/// Live progress: one line per vehicle.
struct Board {
    rows: Vec<Row>,
    style: Option<bool>,
    drawn: usize,
}

struct Row {
    vehicle: String,
    kind: VehicleKind,
    total: u32,
    end: f64,
    battery: f64,
    state: Option<VehicleState>,
    printed: Option<(u32, bool)>,
}

impl Board {
    /// `style`: Some(true) = redraw bars in place, Some(false) = plain lines, None = silent.
    fn new(teams: &[Team], opts: &SimOptions) -> Board {
        let style = match opts.progress {
            ProgressStyle::Off => None,
            ProgressStyle::Plain => Some(false),
            ProgressStyle::Auto if opts.clock == ClockSpec::Virtual => None,
            ProgressStyle::Auto => Some(std::io::stderr().is_terminal()),
        };
        let mut rows = Vec::new();
        for t in teams {
            let segs = crate::split(&t.plan, &t.name);
            for v in &t.plan.vehicles {
                rows.push(Row {
                    vehicle: v.id.clone(),
                    kind: v.kind,
                    total: segs.iter().filter(|s| s.vehicle == v.id).count() as u32,
                    end: v.track.last().map_or(0.0, |p| p.t),
                    battery: t.plan.params.uav.battery,
                    state: None,
                    printed: None,
                });
            }
        }
        Board {
            rows,
            style,
            drawn: 0,
        }
    }

    fn update(&mut self, st: VehicleState) {
        if let Some(r) = self.rows.iter_mut().find(|r| r.vehicle == st.vehicle) {
            r.state = Some(st);
        }
        if self.style == Some(false) {
            self.plain();
        }
    }

    fn line(r: &Row, bar: bool) -> String {
        let Some(st) = &r.state else {
            return format!("{:<28} waiting for its agent", r.vehicle);
        };
        let frac = if st.phase == Phase::Done {
            1.0
        } else if r.end > 0.0 {
            (st.t / r.end).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let what = match st.phase {
            Phase::Done => "done".to_string(),
            Phase::AtRendezvous { index, .. } => format!("at rendezvous {index}"),
            Phase::Holding { index, .. } => format!("holding for {index}"),
            Phase::Diverted { index, .. } => format!("diverted at {index}"),
            Phase::Resumed { index, .. } => format!("resumed for {index}"),
            Phase::Idle => "idle".into(),
            Phase::Executing => st.mode.name().to_string(),
        };
        let battery = match r.kind {
            VehicleKind::Uav => format!(
                "battery {:>6.1} s ({:>3.0}%)",
                st.battery,
                st.battery / r.battery * 100.0
            ),
            VehicleKind::Ugv => format!("{:<20}", ""),
        };
        let progress = if bar {
            let n = 24;
            let full = (frac * n as f64).round() as usize;
            format!("[{}{}]", "#".repeat(full), "-".repeat(n - full))
        } else {
            String::new()
        };
        format!(
            "{:<28} {:<16} {} {} {:>3.0}%  segment {}/{}  t {:.1} s",
            r.vehicle,
            what,
            battery,
            progress,
            frac * 100.0,
            st.completed.min(r.total),
            r.total,
            st.t
        )
    }

    /// Plain lines: a vehicle's line when it finishes a segment or the mission.
    fn plain(&mut self) {
        let mut out = std::io::stderr().lock();
        for r in &mut self.rows {
            let Some(st) = &r.state else { continue };
            let key = (st.completed, st.phase == Phase::Done);
            if r.printed != Some(key) {
                r.printed = Some(key);
                let _ = writeln!(out, "{}", Board::line(r, false));
            }
        }
    }

    fn draw(&mut self, last: bool) {
        if self.style != Some(true) {
            return;
        }
        let mut out = std::io::stderr().lock();
        if self.drawn > 0 {
            let _ = write!(out, "\x1b[{}A", self.drawn);
        }
        for r in &self.rows {
            let _ = writeln!(out, "\x1b[2K{}", Board::line(r, true));
        }
        self.drawn = self.rows.len();
        if last {
            self.drawn = 0;
        }
        let _ = out.flush();
    }
}
