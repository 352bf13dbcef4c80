//! The run loop: the planner service in a task of its own, the agents as processes, progress
//! to the board, and every child stopped and reaped at the end.

use super::board::Board;
use super::report::{team_report, SimReport};
use super::supervisor::{describe, peak_rss_kb, spawn_agent, Child, Exit, Stop};
use super::{SimError, SimOptions, Team};
use crate::service::{serve, Mission, ServeConfig, ServeError, ServeOutcome};
use agcvg_agent::{ClockSpec, EXIT_STOPPED};
use agcvg_shared::{Phase, VehicleState};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

type ServiceTask = JoinHandle<Result<ServeOutcome, ServeError>>;

/// Everything a running simulation watches.
struct Run {
    children: Vec<Child>,
    exits: mpsc::UnboundedReceiver<Exit>,
    progress: mpsc::UnboundedReceiver<VehicleState>,
    service: Option<ServiceTask>,
    board: Board,
    failures: Vec<super::ProcessFailure>,
    stopped: Option<String>,
    outcome: Option<ServeOutcome>,
    /// Mission time at which each vehicle reported done.
    finals: BTreeMap<String, f64>,
    /// Each vehicle's delay at its first point (its first state there): the team's start wait.
    starts: BTreeMap<String, f64>,
    self_peak: u64,
    /// What a restart needs: the options, the router's locators, the exit channel.
    opts: SimOptions,
    locators: Vec<String>,
    exit_tx: mpsc::UnboundedSender<Exit>,
    /// Restarts used, per child.
    restarts_used: Vec<u32>,
    /// Children to start again, and when.
    pending: Vec<(usize, tokio::time::Instant)>,
    restarts: Vec<super::ProcessFailure>,
    /// Each agent's autopilot flags (`--vehicles mavlink`), for its starts.
    vehicle_args: BTreeMap<String, Vec<String>>,
}

/// How long the planner service may take to stop once asked (its records written).
const SERVICE_STOP: Duration = Duration::from_secs(30);

/// How long the router's session may take to close.
const SESSION_CLOSE: Duration = Duration::from_secs(10);

/// Runs the simulation to its end (every mission complete), a failure, or `interrupt`, showing
/// progress on `board`.
pub async fn run_sim(
    opts: &SimOptions,
    teams: Vec<Team>,
    planning_s: f64,
    mut board: Board,
    interrupt: watch::Receiver<bool>,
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
    let router = super::links::prepare(opts, &teams)?;
    let (session, locators) = super::links::open_router(router).await?;
    let (locator, listeners) = (&locators[0], locators.len());
    match opts.insecure {
        true => {
            tracing::info!(%locator, listeners, fleet = %opts.fleet, teams = teams.len(), "planner service up (plain TCP: --insecure)")
        }
        false => {
            tracing::info!(%locator, listeners, fleet = %opts.fleet, teams = teams.len(), operator = %super::links::operator_config().display(), "planner service up (mutual TLS, access control; `status --config` with the operator's file)")
        }
    }
    let (progress_tx, progress) = mpsc::unbounded_channel::<VehicleState>();
    let (stop_service, stop_rx) = watch::channel(false);
    let missions = missions(opts, &teams);
    let (feed, web) = match &opts.http {
        Some(addr) => {
            let feed = crate::web::Feed::new(&missions);
            // The server's task lives as long as the runtime: with `--http-stay` the page
            // outlives the simulation until the user quits.
            let commander = crate::web::Commander::new(&session, &opts.fleet, &missions);
            let (at, _task) = crate::web::start(addr, feed.clone(), Some(commander)).await?;
            let url = format!("http://{at}/");
            board.say(&format!("web view: {url}"));
            (Some(feed), Some(url))
        }
        None => (None, None),
    };
    let service = start_service(&session, opts, missions, progress_tx, feed, stop_rx);
    board.add_teams(&teams);
    let (exit_tx, exits) = mpsc::unbounded_channel::<Exit>();
    let exec_started = Instant::now();
    let mut run = Run {
        children: Vec::new(),
        exits,
        progress,
        service: Some(service),
        board,
        failures: Vec::new(),
        stopped: None,
        outcome: None,
        finals: BTreeMap::new(),
        starts: BTreeMap::new(),
        self_peak: 0,
        opts: opts.clone(),
        locators: locators.clone(),
        exit_tx: exit_tx.clone(),
        restarts_used: Vec::new(),
        pending: Vec::new(),
        restarts: Vec::new(),
        vehicle_args: BTreeMap::new(),
    };
    let simulators = run.start_autopilots(&teams);
    let names = teams
        .iter()
        .flat_map(|t| t.plan.vehicles.iter().map(|v| v.id.clone()));
    let ramp = super::ramp::Ramp::new(&session, &opts.fleet, opts.start_window).await?;
    for (i, name) in names.enumerate() {
        ramp.room(i, &interrupt).await;
        if run.stopped.is_some() || *interrupt.borrow() {
            break;
        }
        let logs = run.board.agent_logs();
        let vehicle = run.vehicle_args.get(&name).cloned().unwrap_or_default();
        match spawn_agent(
            opts,
            run.locator(i),
            &name,
            &vehicle,
            i,
            exit_tx.clone(),
            logs,
        ) {
            Ok(c) => {
                run.children.push(c);
                run.restarts_used.push(0);
            }
            Err(e) => {
                run.stopped = Some(format!("cannot start an agent: {e}"));
                break;
            }
        }
    }
    tracing::info!(
        agents = run.children.len(),
        up = ramp.up(),
        window = opts.start_window,
        "every agent started"
    );
    drop(ramp);
    run.watch(opts.clock, interrupt).await;
    let execution_s = exec_started.elapsed().as_secs_f64();
    run.stop_children().await;
    if let Some(s) = simulators {
        s.stop().await;
    }
    run.stop_service(stop_service).await;
    run.self_peak = run.self_peak.max(peak_rss_kb(std::process::id()));
    if tokio::time::timeout(SESSION_CLOSE, session.close())
        .await
        .is_err()
    {
        tracing::warn!(
            waited_s = SESSION_CLOSE.as_secs(),
            "the router's session did not close: left to the process's exit"
        );
    }
    let mut report = run.report(opts, &teams, planning_s, execution_s, started)?;
    report.web = web;
    Ok(report)
}

/// Every team's mission, with where its record goes.
fn missions(opts: &SimOptions, teams: &[Team]) -> Vec<Mission> {
    let epoch = crate::service::new_epoch();
    teams
        .iter()
        .map(|t| Mission {
            id: t.name.clone(),
            world: t.world.clone(),
            plan: t.plan.clone(),
            record: opts
                .record_dir
                .as_ref()
                .map(|d| d.join(format!("{}.json", t.name))),
            epoch,
            // What real vehicles report: within the acceptance radius, climbs and descents of
            // their own.
            tolerance: opts.autopilots.as_ref().map(|a| agcvg_shared::Tolerance {
                position_m: a.acceptance_radius,
                time_s: super::autopilots::TIME_TOLERANCE_S,
            }),
        })
        .collect()
}

/// Serves the missions in a task of its own, every state also sent to `progress` (and the web
/// view's feed).
fn start_service(
    session: &zenoh::Session,
    opts: &SimOptions,
    missions: Vec<Mission>,
    progress: mpsc::UnboundedSender<VehicleState>,
    feed: Option<std::sync::Arc<crate::web::Feed>>,
    stop: watch::Receiver<bool>,
) -> ServiceTask {
    let cfg = ServeConfig {
        fleet: opts.fleet.clone(),
        exit_when_done: true,
        progress: Some(progress),
        feed,
        signer: Some(super::mission_key()),
        durable: None,
    };
    let session = session.clone();
    tokio::spawn(async move { serve(&session, &missions, cfg, stop).await })
}

impl Run {
    /// With `--vehicles mavlink`, every team's simulated autopilots, started (their logs with
    /// the records, else with the journals), and the agents' flags for them.
    fn start_autopilots(&mut self, teams: &[Team]) -> Option<super::autopilots::Simulators> {
        let a = self.opts.autopilots.as_ref()?;
        let scale = match self.opts.clock {
            ClockSpec::Scaled(k) => k,
            _ => 1.0,
        };
        let logs = self
            .opts
            .record_dir
            .clone()
            .unwrap_or_else(super::journal_dir);
        match super::autopilots::Simulators::start(a, teams, scale, &logs) {
            Ok(s) => {
                self.vehicle_args = s.agent_args.clone();
                Some(s)
            }
            Err(e) => {
                self.stopped = Some(format!("cannot start the simulated autopilots: {e}"));
                None
            }
        }
    }

    /// Until every mission completed, an agent died, the service ended or `interrupt`.
    /// The router endpoint child `i` connects to: the endpoints in turn.
    fn locator(&self, i: usize) -> &str {
        &self.locators[i % self.locators.len()]
    }

    async fn watch(&mut self, clock: ClockSpec, mut interrupt: watch::Receiver<bool>) {
        let tick = if clock == ClockSpec::Virtual {
            Duration::from_millis(20)
        } else {
            Duration::from_millis(250)
        };
        let mut ticker = tokio::time::interval(tick);
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        while self.stopped.is_none() && self.outcome.is_none() {
            tokio::select! {
                r = self.service.as_mut().expect("service running") => {
                    self.service = None;
                    match r {
                        Ok(Ok(o)) => self.outcome = Some(o),
                        Ok(Err(e)) => self.stopped = Some(format!("planner service failed: {e}")),
                        Err(e) => self.stopped = Some(format!("planner service panicked: {e}")),
                    }
                }
                Some(exit) = self.exits.recv() => self.on_exit_while_running(exit),
                Some(st) = self.progress.recv() => self.on_progress(st),
                _ = interrupt.changed() => {
                    self.stopped = Some("interrupted".into());
                }
                _ = ticker.tick() => {
                    self.restart_due();
                    for c in self.children.iter_mut().filter(|c| !c.exited) {
                        c.peak_kb = c.peak_kb.max(peak_rss_kb(c.pid));
                    }
                    self.self_peak = self.self_peak.max(peak_rss_kb(std::process::id()));
                    self.board.draw(false);
                }
            }
        }
        while let Ok(st) = self.progress.try_recv() {
            self.on_progress(st);
        }
        self.board.draw(true);
    }

    fn on_progress(&mut self, st: VehicleState) {
        if st.phase == Phase::Done {
            self.finals.insert(st.vehicle.clone(), st.t);
        }
        if st.completed == 0 && st.point == Some(0) {
            self.starts.entry(st.vehicle.clone()).or_insert(st.delay);
        }
        self.board.update(st);
    }

    /// An agent that ends before the missions do must have succeeded; otherwise it is started
    /// again if the restart policy allows, else the run stops.
    fn on_exit_while_running(&mut self, exit: Exit) {
        let i = exit.child;
        let c = &mut self.children[i];
        c.exited = true;
        if matches!(&exit.status, Ok(s) if s.success()) {
            return;
        }
        let status = describe(&exit.status);
        if self.restarts_used[i] < self.opts.restart_agents {
            self.restarts_used[i] += 1;
            // Over quic/ (UDP) the fleet sees a dead agent gone only when its lease runs out;
            // a new agent's token before then would hide the death from everyone watching.
            let after = match self.opts.insecure {
                true => Duration::from_secs(1),
                false => self.opts.lease + Duration::from_secs(1),
            };
            tracing::warn!(vehicle = %c.name, pid = c.pid, %status, restart = self.restarts_used[i], of = self.opts.restart_agents, after_s = after.as_secs_f64(), "agent died; starting it again (on a secure run once the lease has run out, so the fleet sees it gone)");
            self.restarts.push(c.failure(status));
            self.pending.push((i, tokio::time::Instant::now() + after));
            return;
        }
        tracing::error!(vehicle = %c.name, pid = c.pid, %status, "agent died");
        self.failures.push(c.failure(status.clone()));
        self.stopped = Some(format!("agent {} (pid {}) ended: {status}", c.name, c.pid));
    }

    /// Starts again the agents whose restart is due.
    fn restart_due(&mut self) {
        let now = tokio::time::Instant::now();
        let due: Vec<usize> = self
            .pending
            .iter()
            .filter(|(_, at)| *at <= now)
            .map(|(i, _)| *i)
            .collect();
        self.pending.retain(|(_, at)| *at > now);
        for i in due {
            let name = self.children[i].name.clone();
            let logs = self.board.agent_logs();
            let vehicle = self.vehicle_args.get(&name).cloned().unwrap_or_default();
            match spawn_agent(
                &self.opts,
                self.locator(i),
                &name,
                &vehicle,
                i,
                self.exit_tx.clone(),
                logs,
            ) {
                Ok(c) => self.children[i] = c,
                Err(e) => self.stopped = Some(format!("cannot start agent {name} again: {e}")),
            }
        }
    }

    /// Stops every child. After a complete run each agent ends by itself; otherwise (or if one
    /// lingers) close its standard input, then kill what is left. Every child is reaped.
    async fn stop_children(&mut self) {
        let mut phase = if self.outcome.is_some() && self.stopped.is_none() {
            Stop::Natural
        } else {
            Stop::Closed
        };
        if phase == Stop::Closed {
            for c in self.children.iter_mut() {
                c.stdin = None;
            }
        }
        let mut deadline = tokio::time::Instant::now() + phase.grace();
        while self.children.iter().any(|c| !c.exited) {
            let exit = if phase == Stop::Killed {
                match tokio::time::timeout(phase.grace(), self.exits.recv()).await {
                    Ok(e) => e,
                    Err(_) => {
                        for c in self.children.iter().filter(|c| !c.exited) {
                            tracing::error!(vehicle = %c.name, pid = c.pid, "agent not reaped after it was killed: left behind");
                        }
                        break;
                    }
                }
            } else {
                match tokio::time::timeout_at(deadline, self.exits.recv()).await {
                    Ok(e) => e,
                    Err(_) => {
                        phase = phase.next();
                        self.escalate(phase);
                        deadline = tokio::time::Instant::now() + phase.grace();
                        continue;
                    }
                }
            };
            let Some(exit) = exit else { break };
            self.on_exit_while_stopping(exit, phase);
        }
    }

    /// The next stage of stopping, for every child still running.
    fn escalate(&mut self, phase: Stop) {
        for c in self.children.iter_mut().filter(|c| !c.exited) {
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
    }

    fn on_exit_while_stopping(&mut self, exit: Exit, phase: Stop) {
        let c = &mut self.children[exit.child];
        if c.exited {
            return;
        }
        c.exited = true;
        let fine = match &exit.status {
            Ok(s) => s.success() || (phase != Stop::Natural && s.code() == Some(EXIT_STOPPED)),
            Err(_) => false,
        };
        // After a failure the others are stopped on purpose: only their own failures count.
        if !fine && self.stopped.is_none() {
            self.failures.push(c.failure(describe(&exit.status)));
        }
    }

    /// Asks the planner service to stop and waits for its outcome, at most [`SERVICE_STOP`]:
    /// a service that does not stop (a store write or a zenoh call that never returns) is left
    /// behind, and the report says so, rather than the simulation never ending.
    async fn stop_service(&mut self, stop: watch::Sender<bool>) {
        if let Some(mut s) = self.service.take() {
            let _ = stop.send(true);
            match tokio::time::timeout(SERVICE_STOP, &mut s).await {
                Ok(Ok(Ok(o))) => self.outcome = self.outcome.take().or(Some(o)),
                Ok(Ok(Err(e))) => {
                    self.stopped = self
                        .stopped
                        .take()
                        .or(Some(format!("planner service failed: {e}")))
                }
                Ok(Err(_)) => {}
                Err(_) => {
                    s.abort();
                    tracing::error!(
                        waited_s = SERVICE_STOP.as_secs(),
                        "the planner service did not stop: left behind (records it had not written yet are missing)"
                    );
                    self.stopped = self.stopped.take().or(Some(format!(
                        "the planner service did not stop within {} s",
                        SERVICE_STOP.as_secs()
                    )));
                }
            }
        }
    }

    fn report(
        self,
        opts: &SimOptions,
        teams: &[Team],
        planning_s: f64,
        execution_s: f64,
        started: Instant,
    ) -> Result<SimReport, SimError> {
        let executions = self.outcome.map(|o| o.executions).unwrap_or_default();
        let mut reports = Vec::new();
        for t in teams {
            reports.push(team_report(
                t,
                executions.get(&t.name),
                &self.finals,
                &self.starts,
                opts,
            )?);
        }
        let peak_kb: u64 = self.self_peak + self.children.iter().map(|c| c.peak_kb).sum::<u64>();
        let ok = self.stopped.is_none()
            && self.pending.is_empty()
            && self.failures.is_empty()
            && reports.iter().all(|r| r.completed && r.valid == Some(true));
        Ok(SimReport {
            fleet: opts.fleet.clone(),
            clock: opts.clock.to_string(),
            teams: reports,
            processes: 1 + self.children.len(),
            listeners: self.locators.len(),
            planning_s,
            execution_s,
            wall_s: planning_s + started.elapsed().as_secs_f64(),
            peak_rss_mb: peak_kb as f64 / 1024.0,
            failures: self.failures,
            restarts: self.restarts,
            stopped: self.stopped,
            ok,
            web: None,
        })
    }
}
