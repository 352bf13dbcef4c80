//! One run of a campaign: `serve` and both agents as processes, every vehicle link through a
//! proxy, the fault applied on its timeline, and the verdict.

use super::proxy::{LinkState, Proxy};
use super::{ChaosOptions, Fault, FaultKind, Link, Planned};
use agcvg_shared::VehicleKind;
use serde::Serialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::io::AsyncBufReadExt;
use tokio::process::{Child, ChildStdin, Command};

/// What one run did.
#[derive(Clone, Debug, Serialize)]
pub struct RunOutcome {
    /// Its number in the campaign.
    pub run: usize,
    /// The mission's name.
    pub scenario: String,
    /// The fault injected.
    pub fault: Fault,
    /// Whether it passed every check.
    pub passed: bool,
    /// Whether the mission completed (every vehicle said it is done and a record is there).
    pub completed: bool,
    /// Whether the record validated.
    pub valid: Option<bool>,
    /// Whether the run went past its bound (everything was killed then).
    pub hung: bool,
    /// Where the record came from: `service` or `journals` (the service gone for good).
    pub record_from: Option<String>,
    /// Smallest battery left at a landing, s (battery - longest airborne interval).
    pub battery_margin: Option<f64>,
    /// Planned makespan, s.
    pub planned_makespan: f64,
    /// Executed minus planned makespan, s.
    pub extra_makespan: Option<f64>,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Every check that failed, and what the processes said about it.
    pub problems: Vec<String>,
    /// The run's files (logs, journals, record), kept when it did not pass.
    pub dir: PathBuf,
    /// Whether it passed but took longer than [`slow_bound`] (its files are kept too).
    pub slow: bool,
}

/// The wall time past which a run that passed is slow: twice its planned makespan's wall time
/// at the run's clock rate (`--wall`, or longer where the rate is capped), and 30 s (a
/// journal's 20 s linger for a ground station gone for good, a restart's downtime). A wait
/// that ran to a limit (the 60 s patience for the peer's news) passes the checks late; its
/// files are kept to find out which.
pub fn slow_bound(makespan: f64, scale: f64) -> f64 {
    2.0 * makespan / scale.max(1e-9) + 30.0
}

/// A process of the run.
struct Proc {
    name: String,
    child: Option<Child>,
    /// Kept open: a `--supervised` agent ends when it closes.
    _stdin: Option<ChildStdin>,
    /// Its last exit, once it ended by itself.
    exit: Option<std::process::ExitStatus>,
}

impl Proc {
    fn new(name: &str, mut child: Child) -> Proc {
        let stdin = child.stdin.take();
        Proc {
            name: name.to_string(),
            child: Some(child),
            _stdin: stdin,
            exit: None,
        }
    }

    /// SIGKILL, and reaped.
    async fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.start_kill();
            let _ = c.wait().await;
        }
    }

    /// Sends it `signal` (`-STOP`, `-CONT`) with kill(1).
    fn signal(&self, signal: &str) {
        if let Some(pid) = self.child.as_ref().and_then(|c| c.id()) {
            let sent = std::process::Command::new("kill")
                .args([signal, &pid.to_string()])
                .status();
            if !sent.is_ok_and(|s| s.success()) {
                tracing::warn!(process = %self.name, signal, "signal not sent");
            }
        }
    }

    /// Runs `script` (sh) in its mount namespace (nsenter); what it printed, stdout then
    /// stderr.
    fn inside(&self, script: &str) -> Result<String, String> {
        let pid = self
            .child
            .as_ref()
            .and_then(|c| c.id())
            .ok_or("not running")?;
        let out = std::process::Command::new("nsenter")
            .args(["-t", &pid.to_string(), "-m", "sh", "-c", script])
            .output()
            .map_err(|e| format!("nsenter: {e}"))?;
        let said = String::from_utf8_lossy(&out.stdout).to_string()
            + &String::from_utf8_lossy(&out.stderr);
        match out.status.success() {
            true => Ok(said),
            false => Err(format!("{script}: {}: {said}", out.status)),
        }
    }

    /// Whether it is running; an exit by itself is kept.
    fn poll(&mut self) -> bool {
        let Some(c) = self.child.as_mut() else {
            return false;
        };
        match c.try_wait() {
            Ok(None) => true,
            Ok(Some(st)) => {
                self.exit = Some(st);
                self.child = None;
                false
            }
            Err(_) => {
                self.child = None;
                false
            }
        }
    }
}

/// A log file opened for appending (a restarted process goes on in the same file).
fn log_file(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
}

/// `sh -c` of a `serve` whose store (`$0`: its folder) is on a 256 MiB tmpfs in a mount
/// namespace of its own (`unshare -m`), exec'd in it: room for the largest plan (satellite's
/// did not fit in 2 MiB); the fault fills whatever is left with `dd`.
const SMALL_DISK: &str = r#"mount -t tmpfs -o size=256m agcvg-chaos "$0" && exec "$@""#;

/// Whether this machine lets the campaign give `serve` a small disk of its own (root, with
/// util-linux's `unshare` and `nsenter`): the `disk-full` fault needs it.
pub fn small_disk_possible() -> bool {
    let probe = std::process::Command::new("unshare")
        .args(["-m", "--propagation", "private", "sh", "-c"])
        .arg("mount -t tmpfs -o size=64k agcvg-probe /mnt")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    let nsenter = std::process::Command::new("nsenter")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    probe.is_ok_and(|s| s.success()) && nsenter.is_ok_and(|s| s.success())
}

/// Small thread pools: many processes share two cores.
const ZENOH_RUNTIME: &str = "(app: (worker_threads: 1), acc: (worker_threads: 1), tx: (max_blocking_threads: 1), rx: (max_blocking_threads: 1), net: (max_blocking_threads: 1))";

/// The run's fixed parts: where things go and how processes start.
pub(super) struct Setup<'a> {
    pub(super) opts: &'a ChaosOptions,
    pub(super) mission: &'a Planned,
    pub(super) dir: PathBuf,
    pub(super) fleet: String,
    pub(super) fault: Fault,
    /// Each vehicle's agent arguments for its simulated autopilot (`--vehicles mavlink`).
    pub(super) autopilot_args: std::collections::BTreeMap<String, Vec<String>>,
}

impl Setup<'_> {
    /// `serve` of the mission with the run's record and durable store; returns it and the
    /// address it listens on (it says so first).
    async fn serve(&self) -> Result<(Proc, SocketAddr), String> {
        let state = self.dir.join("state");
        let mut cmd = if self.fault.kind == FaultKind::DiskFull {
            // The store on a small tmpfs that only this `serve` sees.
            std::fs::create_dir_all(&state).map_err(|e| format!("{}: {e}", state.display()))?;
            let mut c = Command::new("unshare");
            c.args(["-m", "--propagation", "private", "sh", "-c", SMALL_DISK])
                .arg(&state)
                .arg(&self.opts.planner);
            c
        } else {
            Command::new(&self.opts.planner)
        };
        cmd.arg("serve")
            .arg("--mission")
            .arg(&self.mission.path)
            // Plain loopback TCP: the campaign cuts links with TCP proxies of its own.
            .args([
                "--insecure",
                "--fleet",
                &self.fleet,
                "--listen",
                "tcp/127.0.0.1:0",
            ])
            .args(["--method", self.opts.method.name(), "--exit-when-done"])
            .arg("--record")
            .arg(self.dir.join("record.json"))
            .arg("--state")
            .arg(&state)
            .args(["--reserve", &self.mission.reserve.to_string()])
            // A record of autopilots' telemetry: their tolerance (docs/vehicles.md).
            .args(
                super::autopilots::tolerance(self.opts)
                    .map(|t| format!("{},{}", t.position_m, t.time_s))
                    .into_iter()
                    .flat_map(|t| ["--tolerance".to_string(), t]),
            )
            .env("RUST_LOG", child_log())
            .env("ZENOH_RUNTIME", ZENOH_RUNTIME)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .kill_on_drop(true);
        let mut child = cmd
            .spawn()
            .map_err(|e| format!("{}: {e}", self.opts.planner.display()))?;
        let err = child.stderr.take().expect("piped");
        let path = self.dir.join("serve.log");
        let mut log = log_file(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let (tx, rx) = tokio::sync::oneshot::channel::<SocketAddr>();
        tokio::spawn(async move {
            use std::io::Write;
            let mut tx = Some(tx);
            let mut lines = tokio::io::BufReader::new(err).lines();
            while let Ok(Some(line)) = lines.next_line().await {
                let _ = writeln!(log, "{line}");
                if let Some(rest) = line.strip_prefix("planner service listening on ") {
                    let addr = rest
                        .split(", ")
                        .find_map(|l| l.strip_prefix("tcp/127.0.0.1:"))
                        .and_then(|p| format!("127.0.0.1:{p}").parse().ok());
                    if let (Some(a), Some(tx)) = (addr, tx.take()) {
                        let _ = tx.send(a);
                    }
                }
            }
        });
        match tokio::time::timeout(Duration::from_secs(30), rx).await {
            Ok(Ok(at)) => Ok((Proc::new("serve", child), at)),
            _ => {
                let _ = child.start_kill();
                Err("serve did not say where it listens within 30 s".into())
            }
        }
    }

    /// The agent of `vehicle` (a zenoh peer: the ground station through `ground`; the UGV
    /// listens on `team_listen`, the UAV connects to it through `team`).
    fn agent(
        &self,
        vehicle: &str,
        kind: VehicleKind,
        ground: &str,
        team: &str,
        team_listen: &str,
    ) -> Result<Proc, String> {
        let path = self.dir.join(format!("{vehicle}.log"));
        let log = log_file(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut cmd = Command::new(&self.opts.agent);
        cmd.args(["--insecure", "--fleet", &self.fleet, "--vehicle", vehicle])
            .args(["--clock", &format!("scaled:{}", self.fault.scale)])
            .args(["--patience", "60", "--supervised", "--mode", "peer"])
            .args(["--connect", ground])
            .arg("--journal")
            .arg(self.dir.join(format!("{vehicle}.journal")))
            .args(self.autopilot_args.get(vehicle).into_iter().flatten())
            .env("RUST_LOG", child_log())
            .env("ZENOH_RUNTIME", ZENOH_RUNTIME)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::from(log))
            .kill_on_drop(true);
        match kind {
            VehicleKind::Ugv => {
                cmd.args(["--listen", team_listen]);
                if let (FaultKind::UgvStall, Some(s)) = (self.fault.kind, self.fault.stall) {
                    cmd.args(["--stall", &format!("{}:{s}", self.fault.at)]);
                }
            }
            VehicleKind::Uav => {
                cmd.args(["--connect", team]);
            }
        }
        let child = cmd
            .spawn()
            .map_err(|e| format!("{}: {e}", self.opts.agent.display()))?;
        Ok(Proc::new(vehicle, child))
    }
}

/// Runs `fault` against `mission` as run `run` of the campaign.
pub(crate) async fn run_one(
    opts: &ChaosOptions,
    run: usize,
    mission: &Planned,
    fault: Fault,
) -> RunOutcome {
    let started = Instant::now();
    let dir = opts.dir.join(format!("run-{run:03}"));
    let mut out = RunOutcome {
        run,
        scenario: mission.world.file.name.clone(),
        fault: fault.clone(),
        passed: false,
        completed: false,
        valid: None,
        hung: false,
        record_from: None,
        battery_margin: None,
        planned_makespan: mission.plan.metrics.makespan,
        extra_makespan: None,
        wall_s: 0.0,
        problems: Vec::new(),
        dir: dir.clone(),
        slow: false,
    };
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(e) = std::fs::create_dir_all(&dir) {
        out.problems.push(format!("{}: {e}", dir.display()));
        return out;
    }
    let mut setup = Setup {
        opts,
        mission,
        dir: dir.clone(),
        fleet: format!("chaos{run}"),
        fault,
        autopilot_args: Default::default(),
    };
    if let Err(e) = execute(&mut setup, &mut out).await {
        out.problems.push(e);
    }
    out.wall_s = started.elapsed().as_secs_f64();
    out.passed = out.problems.is_empty();
    out.slow = out.passed && out.wall_s > slow_bound(out.planned_makespan, out.fault.scale);
    if out.passed && !out.slow && !opts.keep {
        let _ = std::fs::remove_dir_all(&dir);
    }
    tracing::info!(run, passed = out.passed, fault = %out.fault, wall_s = out.wall_s, "chaos run done");
    out
}

/// What happens at a moment of the run's timeline.
#[derive(Clone, Copy, Debug)]
enum Action {
    Kill(usize),
    /// SIGSTOP (true) or SIGCONT (false) of an agent.
    Freeze(usize, bool),
    Start(usize),
    KillService,
    StartService,
    /// SIGSTOP (true) or SIGCONT (false) of `serve`.
    FreezeService(bool),
    /// The durable store cut to half its size (`serve` is down).
    DamageStore,
    /// `serve`'s small disk filled (true) or emptied (false).
    FillDisk(bool),
    Link(Link, LinkState),
}

/// The processes, the timeline and the verdict.
async fn execute(s: &mut Setup<'_>, out: &mut RunOutcome) -> Result<(), String> {
    // The autopilots first (they boot and get a fix while serve plans), then the rest.
    let sims = super::autopilots::start(s)?;
    let s = &*s;
    let f = &s.fault;
    let plan = &s.mission.plan;
    let io = |e: std::io::Error| format!("proxy: {e}");
    let (mut service, at) = s.serve().await?;
    let uav_ground = Proxy::start(Some(at)).await.map_err(io)?;
    let ugv_ground = Proxy::start(Some(at)).await.map_err(io)?;
    let team_port = crate::ports::loopback_port()?;
    let team_addr: SocketAddr = format!("127.0.0.1:{team_port}").parse().expect("address");
    let team = Proxy::start(Some(team_addr)).await.map_err(io)?;
    let team_listen = format!("tcp/{team_addr}");
    let vehicles: Vec<(String, VehicleKind)> = plan
        .vehicles
        .iter()
        .map(|v| (v.id.clone(), v.kind))
        .collect();
    let start_agent = |k: usize| {
        let (v, kind) = &vehicles[k];
        let ground = match kind {
            VehicleKind::Uav => &uav_ground.endpoint,
            VehicleKind::Ugv => &ugv_ground.endpoint,
        };
        s.agent(v, *kind, ground, &team.endpoint, &team_listen)
    };
    let mut agents = Vec::new();
    for k in 0..vehicles.len() {
        agents.push(start_agent(k)?);
    }
    let t0 = Instant::now();
    // The timeline, in wall seconds from the agents' start.
    let strike = f.at / f.scale;
    let mut events: Vec<(f64, Action)> = Vec::new();
    let which = |kind: VehicleKind| vehicles.iter().position(|v| v.1 == kind).unwrap_or(0);
    match f.kind {
        FaultKind::UavKilled | FaultKind::UgvKilled => {
            let k = which(f.kind.agent().expect("a kill strikes an agent"));
            events.push((strike, Action::Kill(k)));
            events.push((strike + f.down.unwrap_or(1.0), Action::Start(k)));
        }
        FaultKind::ServiceKilled => {
            events.push((strike, Action::KillService));
            events.push((strike + f.down.unwrap_or(1.0), Action::StartService));
        }
        FaultKind::ServiceLost => events.push((strike, Action::KillService)),
        FaultKind::StoreDamaged => {
            events.push((strike, Action::KillService));
            events.push((strike, Action::DamageStore));
            events.push((strike + f.down.unwrap_or(1.0), Action::StartService));
        }
        FaultKind::DiskFull => {
            events.push((strike, Action::FillDisk(true)));
            events.push((strike + f.down.unwrap_or(1.0), Action::FillDisk(false)));
        }
        FaultKind::ServiceFrozen => {
            events.push((strike, Action::FreezeService(true)));
            events.push((strike + f.down.unwrap_or(1.0), Action::FreezeService(false)));
        }
        FaultKind::BothKilled => {
            for k in 0..vehicles.len() {
                events.push((strike, Action::Kill(k)));
            }
            for k in 0..vehicles.len() {
                events.push((strike + f.down.unwrap_or(1.0), Action::Start(k)));
            }
        }
        FaultKind::LinkCut | FaultKind::BlackHole => {
            let l = f.link.unwrap_or(Link::UavGround);
            let st = if f.kind == FaultKind::LinkCut {
                LinkState::Cut
            } else {
                LinkState::BlackHole
            };
            events.push((strike, Action::Link(l, st)));
            events.push((
                strike + f.down.unwrap_or(1.0),
                Action::Link(l, LinkState::Up),
            ));
        }
        FaultKind::UavIsolated | FaultKind::UgvIsolated => {
            let l = f.link.unwrap_or(Link::UavGround);
            let back = strike + f.down.unwrap_or(1.0);
            for l in [l, Link::Team] {
                events.push((strike, Action::Link(l, LinkState::Cut)));
                events.push((back, Action::Link(l, LinkState::Up)));
            }
            events.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        FaultKind::UavFrozen | FaultKind::UgvFrozen => {
            let k = which(f.kind.agent().expect("a freeze strikes an agent"));
            events.push((strike, Action::Freeze(k, true)));
            events.push((strike + f.down.unwrap_or(1.0), Action::Freeze(k, false)));
        }
        // On the agent's command line, or the UAV's simulator's.
        FaultKind::UgvStall
        | FaultKind::AutopilotSilent
        | FaultKind::PilotTakeover
        | FaultKind::WeakPack
        | FaultKind::Gust => {}
    }
    let planned_wall = plan.metrics.makespan / f.scale;
    let bound = Duration::from_secs_f64(3.0 * planned_wall + 90.0);
    let mut service_gone = false;
    let mut service_down = false;
    // Once every process that should end has ended: a little grace for the others.
    let mut settled: Option<Instant> = None;
    loop {
        tokio::time::sleep(Duration::from_millis(50)).await;
        let now = t0.elapsed().as_secs_f64();
        while let Some(&(t, a)) = events.first() {
            if t > now {
                break;
            }
            events.remove(0);
            tracing::debug!(?a, t, "chaos event");
            match a {
                Action::Kill(k) => agents[k].kill().await,
                Action::Freeze(k, stop) => agents[k].signal(if stop { "-STOP" } else { "-CONT" }),
                Action::Start(k) => agents[k] = start_agent(k)?,
                Action::KillService => {
                    service.kill().await;
                    service_down = true;
                    service_gone = f.kind == FaultKind::ServiceLost;
                }
                Action::StartService => {
                    let (again, at) = s.serve().await?;
                    service = again;
                    service_down = false;
                    uav_ground.retarget(at);
                    ugv_ground.retarget(at);
                }
                Action::FreezeService(stop) => service.signal(if stop { "-STOP" } else { "-CONT" }),
                Action::DamageStore => {
                    super::verdict::damage_store(&s.dir.join("state").join("agcvg.redb"))?
                }
                // The disk fills and empties inside serve's own mount namespace: a serve that
                // finished its mission and exited meanwhile took the full tmpfs with it, and
                // there is nothing left to empty (seed 1013 run 69 called that a failure).
                Action::FillDisk(false) if !service.poll() => {}
                Action::FillDisk(fill) => {
                    let state = s.dir.join("state");
                    let fill_file = state.join("fill");
                    let script = match fill {
                        true => format!(
                            "dd if=/dev/zero of='{}' bs=16k 2>&1; df -k '{}'",
                            fill_file.display(),
                            state.display()
                        ),
                        false => format!("rm -f '{}'", fill_file.display()),
                    };
                    match service.inside(&script) {
                        Ok(said) if fill && !said.contains("No space left") => out
                            .problems
                            .push(format!("serve's disk did not fill: {said}")),
                        Ok(_) => {}
                        Err(e) => out.problems.push(format!("serve's disk: {e}")),
                    }
                }
                Action::Link(l, st) => match l {
                    Link::UavGround => uav_ground.set(st),
                    Link::UgvGround => ugv_ground.set(st),
                    Link::Team => team.set(st),
                },
            }
        }
        let pending = !events.is_empty();
        let mut running = 0;
        for a in agents.iter_mut() {
            if a.poll() {
                running += 1;
            }
        }
        let serving = service.poll();
        let failed_agent = agents
            .iter()
            .find(|a| a.exit.is_some_and(|st| !st.success()) && a.child.is_none());
        if let (Some(a), false) = (failed_agent, pending) {
            out.problems.push(format!(
                "agent {} exited with {}",
                a.name,
                a.exit.expect("exit")
            ));
            break;
        }
        if !serving && !service_down && !pending {
            if let Some(st) = service.exit.filter(|st| !st.success()) {
                out.problems.push(format!("serve exited with {st}"));
                break;
            }
        }
        let done = !pending && running == 0 && (service_gone || !serving);
        if done {
            break;
        }
        // serve ended (0) but an agent lingers, or the agents ended but serve lingers.
        if !pending && (running == 0 || (!serving && !service_down)) {
            let since = *settled.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(30) {
                out.hung = true;
                out.problems.push(format!(
                    "{} still running 30 s after the {} ended",
                    if running > 0 { "an agent" } else { "serve" },
                    if running > 0 { "service" } else { "agents" }
                ));
                break;
            }
        }
        if t0.elapsed() > bound {
            out.hung = true;
            out.problems.push(format!(
                "still running after {:.0} s (3 x the planned {:.0} s of wall time + 90 s)",
                bound.as_secs_f64(),
                planned_wall
            ));
            break;
        }
    }
    for a in agents.iter_mut() {
        a.kill().await;
    }
    service.kill().await;
    if let Some(sims) = sims {
        sims.stop().await;
    }
    super::verdict::verdict(s, out, service_gone);
    Ok(())
}

/// The children's log filter: `AGCVG_CHAOS_LOG` when set (for example
/// `info,zenoh=warn,agcvg_agent=debug` to replay a run with the agents' reasoning), else
/// `info,zenoh=warn`.
fn child_log() -> String {
    std::env::var("AGCVG_CHAOS_LOG").unwrap_or_else(|_| "info,zenoh=warn".into())
}
