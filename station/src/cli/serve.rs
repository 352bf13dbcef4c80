//! `serve`: the ground-station planner service.

use super::{runtime, MethodArg};
use agcvg_agent::cli::stop_signal;
use agcvg_agent::{CommonArgs, TaskGuard};
use agcvg_planner::PlanOptions;
use agcvg_station::durable::Stored;
use agcvg_station::{serve, Mission, ServeConfig, ServeOutcome};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Plan a mission and serve it to a fleet over zenoh (the ground-station planner service).
///
/// Stores the mission's segments under agcvg/<fleet>/mission/<mission>/segment/<vehicle>/<seq>,
/// publishes them, answers queries from its store (late or restarted agents fetch their
/// mission and last progress), keeps every vehicle's last state and records the execution.
#[derive(clap::Args, Clone)]
pub struct ServeArgs {
    /// The scenario file of a mission (repeatable: one fleet can run several missions, as
    /// long as their vehicle ids differ).
    #[arg(long, required = true)]
    mission: Vec<PathBuf>,
    /// Fleet id.
    #[arg(long)]
    fleet: String,
    /// Planning method.
    #[arg(long, value_enum, default_value = "agcvg")]
    method: MethodArg,
    #[command(flatten)]
    zenoh: CommonArgs,
    /// Write the execution, as it happened, in the plan file format (`-`: stdout; with
    /// several missions: a directory, one `<mission>.json` each).
    #[arg(long)]
    record: Option<PathBuf>,
    /// The vehicles report where they are (agents on autopilots, `agcvg-agent --autopilot`):
    /// the record holds what they reported and validates within METRES of the model (the
    /// agents' --acceptance-radius) and SECONDS (default 0) of every time the model fixes (the
    /// start, a take-off's or a landing's duration); the record says so (`tolerance`). Without
    /// it, the model exactly (the simulated vehicle is where it is told).
    #[arg(long, value_name = "METRES[,SECONDS]", value_parser = parse_tolerance)]
    tolerance: Option<agcvg_shared::Tolerance>,
    /// Exit once every mission is complete (status 0 if every execution validates). Without
    /// it the service serves until SIGINT or SIGTERM, and exits 1 then if a mission had not
    /// completed.
    #[arg(long)]
    exit_when_done: bool,
    /// Serve the live view in a browser here, e.g. 127.0.0.1:8080 (the page at `/`, the JSON
    /// API under `/api/`; docs/web.md). Off by default.
    #[arg(long, value_name = "ADDR")]
    http: Option<String>,
    /// At the end, print every mission's outcome as JSON on stdout (`missions`: id, `status`
    /// complete, partial or not started, `valid`, `violations`, makespans, rendezvous).
    #[arg(long)]
    json: bool,
    /// Seconds of battery to keep in reserve (overrides `[uav] reserve`; see `plan`).
    /// With a wall clock a late UGV can only be met with a reserve.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true, value_parser = super::parse_reserve)]
    reserve: Option<f64>,
    /// The fleet's mission signing key (`ground-station/mission-signing.key` from
    /// `agcvg-planner fleet init`): every segment is served signed with it, and agents given
    /// the fleet's public key refuse anything else.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
    /// Serve over plain TCP, without mutual TLS, the access control or signed segments:
    /// anyone who reaches the port can read the plan and every state, speak for any vehicle,
    /// end the mission with forged states and move a vehicle with a forged segment. For a
    /// closed bench network or a test. Without it and without --config, `serve` runs the
    /// fleet on this machine over mutual TLS: it makes the fleet's credentials on first use
    /// (`fleet init`'s files for the missions' vehicles, naming 127.0.0.1 and localhost, under
    /// ~/.local/state/agcvg/<fleet>/fleet/), reuses them after, listens on
    /// quic/127.0.0.1:7447 unless --listen says otherwise, and signs every segment; agents
    /// started for the fleet on this machine find their credentials there.
    #[arg(long)]
    insecure: bool,
    /// The service's durable store (an embedded database: the plans and every state taken
    /// in). A `serve` started again with the same folder and scenarios serves the same plan
    /// instead of planning again, and goes on with the same record. Default: beside the record
    /// (`executed.json` -> `executed.state/`; a record folder D -> `D/state/`); `none` keeps none.
    #[arg(long, value_name = "DIR|none")]
    state: Option<PathBuf>,
    /// Plan and start the missions anew although the durable store holds them under way with
    /// other options (a changed scenario file, method or reserve). Without it such a `serve`
    /// is refused, naming what changed: the mission under way is resumed only with the options
    /// it was planned with. The agents keep their earlier journals aside (`<journal>.<ms>.prev`).
    #[arg(long)]
    new_mission: bool,
}

impl ServeArgs {
    pub fn run(mut self) -> Result<()> {
        super::one_stdio(&[
            ("--record", self.record.as_deref()),
            ("--json", self.json.then_some(std::path::Path::new("-"))),
        ])?;
        if self.mission.len() > 1 && self.record.as_deref().is_some_and(agcvg_station::is_stdio) {
            bail!("--record -: with several missions --record names a directory");
        }
        if self.zenoh.config.is_none() && !self.insecure {
            self.secure_by_default()?;
        }
        let zconfig = self
            .zenoh
            .zenoh_config("router")
            .map_err(anyhow::Error::msg)?;
        let signer = match &self.signing_key {
            Some(f) => Some(std::sync::Arc::new(
                agcvg_agent::security::Signer::read(f).context("--signing-key")?,
            )),
            None => None,
        };
        let tls = agcvg_agent::security::tls_configured(&zconfig);
        if !(tls && signer.is_some()) && !self.insecure && !loopback_only(&zconfig) {
            bail!(
                "serving a fleet on a network address without {}: give the ground station's \
                 files from `agcvg-planner fleet init` (--config ground-station/zenoh.json5 \
                 --signing-key ground-station/mission-signing.key), listen on loopback only, \
                 or pass --insecure for a closed bench network",
                if tls { "a signing key" } else { "mutual TLS" }
            );
        }
        if signer.is_none() {
            tracing::warn!("no --signing-key: segments are served unsigned");
        }
        runtime()?.block_on(async move {
            let session = zenoh::open(zconfig).await.map_err(|e| {
                anyhow::anyhow!(
                    "cannot open the zenoh session: {}",
                    agcvg_agent::without_source_paths(&e.to_string())
                )
            })?;
            let locators: Vec<String> = session
                .info()
                .locators()
                .await
                .into_iter()
                .map(|l| l.to_string())
                .collect();
            // Listen first, plan next: agents that start with the service find it up, and
            // their queries get "not ready" until the missions are stored.
            eprintln!("planner service listening on {}", locators.join(", "));
            let stop = stop_signal();
            let durable = match self.state_dir() {
                Some(dir) => {
                    let d = agcvg_station::durable::Durable::open(&dir)?;
                    eprintln!("durable store in {}", dir.display());
                    Some(std::sync::Arc::new(d))
                }
                None => None,
            };
            let missions = {
                let _not_ready = not_ready(&session, &self.fleet).await?;
                let this = self.clone();
                let d = durable.clone();
                tokio::task::spawn_blocking(move || this.missions(d)).await??
            };
            let feed = match &self.http {
                Some(addr) => {
                    let feed = agcvg_station::web::Feed::new(&missions);
                    let commander =
                        agcvg_station::web::Commander::new(&session, &self.fleet, &missions);
                    let (at, _task) =
                        agcvg_station::web::start(addr, feed.clone(), Some(commander)).await?;
                    eprintln!("web view on http://{at}/");
                    Some(feed)
                }
                None => None,
            };
            let cfg = ServeConfig {
                fleet: self.fleet.clone(),
                exit_when_done: self.exit_when_done,
                progress: None,
                feed,
                signer,
                durable,
            };
            let outcome = serve(&session, &missions, cfg, stop).await?;
            let _ = session.close().await;
            if self.json {
                super::emit(
                    &(serde_json::to_string_pretty(&summary(&missions, &outcome))? + "\n"),
                )?;
            }
            report(&missions, &outcome)
        })
    }

    /// The fleet on this machine (`agcvg_station::local_fleet`): its router configuration
    /// and signing key in place of `--config` and `--signing-key`, listening on
    /// `quic/127.0.0.1:7447` unless `--listen` names a `quic/` endpoint.
    fn secure_by_default(&mut self) -> Result<()> {
        let endpoints = [self.zenoh.connect.clone(), self.zenoh.listen.clone()].concat();
        if let Some(e) = agcvg_agent::local::plain_endpoint(&endpoints) {
            bail!(
                "`{e}` is plain TCP: `serve` runs its fleet over mutual TLS unless told otherwise (give quic/ endpoints, --config with the ground station's file from `agcvg-planner fleet init`, or --insecure for plain TCP on a closed bench network)"
            );
        }
        if self.mission.iter().any(|m| agcvg_station::is_stdio(m)) {
            bail!(
                "a mission from stdin (`-`) and the fleet on this machine: the fleet's credentials are made for the missions' vehicles before the missions are read; give the scenario as a file, or --config, or --insecure"
            );
        }
        if self.zenoh.listen.is_empty() {
            self.zenoh.listen = vec!["quic/127.0.0.1:7447".into()];
        }
        let port = self.zenoh.listen[0]
            .rsplit(':')
            .next()
            .and_then(|p| p.parse::<u16>().ok())
            .unwrap_or(7447);
        let mut teams = Vec::new();
        for m in &self.mission {
            let world = agcvg_station::load_world(m, self.reserve)?;
            teams.push(vec![
                world.file.uav_id().to_string(),
                world.file.ugv_id().to_string(),
            ]);
        }
        let local = agcvg_station::local_fleet::ensure(&self.fleet, &teams, port)
            .context("the fleet on this machine")?;
        eprintln!(
            "secure by default: mutual TLS, access control and signed segments with the fleet's credentials in {} ({}); agents on this machine find theirs there (--insecure: plain TCP)",
            local.dir.display(),
            if local.made { "made now" } else { "reused" }
        );
        self.zenoh.config = Some(local.router_config());
        if self.signing_key.is_none() {
            self.signing_key = Some(local.signing_key());
        }
        Ok(())
    }

    /// Where the durable store goes, if anywhere.
    fn state_dir(&self) -> Option<PathBuf> {
        match (&self.state, &self.record) {
            (Some(d), _) if d.as_os_str() == "none" => None,
            (Some(d), _) => Some(d.clone()),
            (None, Some(r)) if agcvg_station::is_stdio(r) => None,
            (None, Some(r)) if self.mission.len() > 1 => Some(r.join("state")),
            (None, Some(r)) => Some(r.with_extension("state")),
            (None, None) => None,
        }
    }

    /// Every scenario planned and checked (or its plan read from the durable store, when it
    /// was planned there from the same scenario, method and reserve), with where its record
    /// goes.
    fn missions(
        self,
        stored_in: Option<std::sync::Arc<agcvg_station::durable::Durable>>,
    ) -> Result<Vec<Mission>> {
        let durable = stored_in.as_deref();
        let mut missions = Vec::new();
        for scenario in &self.mission {
            let world = agcvg_station::load_world(scenario, self.reserve)?;
            for w in world.implausible() {
                tracing::warn!(scenario = %scenario.display(), "implausible: {w}");
            }
            // What the plan depends on: the scenario's text, the method and the reserve it
            // is planned with (`--reserve` giving the scenario's own value changes nothing).
            let fingerprint = match (durable, agcvg_station::is_stdio(scenario)) {
                (Some(_), false) => Some(format!(
                    "{}\nmethod={:?}\nreserve={:?}",
                    agcvg_planner::read_text_limited(scenario, agcvg_planner::MAX_TEXT)
                        .with_context(|| format!("{}: cannot read", scenario.display()))?,
                    self.method,
                    world.file.uav.reserve
                )),
                _ => None,
            };
            let id = world.file.name.clone();
            let stored = match (durable, &fingerprint) {
                (Some(d), Some(fp)) => match d.plan(&id, fp)? {
                    Stored::Same(plan, epoch) => Some((plan, epoch)),
                    Stored::None => None,
                    Stored::Other(old) => {
                        let changed = fingerprint_changes(&old, fp);
                        if !self.new_mission {
                            bail!(
                                "mission `{id}` is under way in the durable store {} with other \
                                 options ({changed}): run `serve` with the options it was planned \
                                 with to resume it, or give --new-mission to plan and start it anew",
                                d.path().display()
                            );
                        }
                        tracing::warn!(mission = %id, changed, "--new-mission: the mission under way is replaced by a new one");
                        None
                    }
                },
                _ => None,
            };
            let (plan, epoch) = match stored {
                Some((plan, epoch)) => {
                    tracing::info!(mission = %id, epoch, "plan read from the durable store: resuming the mission, not planning it again");
                    (plan, epoch)
                }
                None => {
                    let plan = agcvg_planner::plan_checked(
                        &world,
                        self.method.into(),
                        &PlanOptions::default(),
                    )
                    .map_err(|source| agcvg_station::MissionError::Plan {
                        path: scenario.clone(),
                        source: Box::new(source),
                    })?;
                    let epoch = agcvg_station::service::new_epoch();
                    if let (Some(d), Some(fp)) = (&stored_in, &fingerprint) {
                        if let Err(e) = d.put_plan(&id, fp, &plan, epoch) {
                            // Agents depend on this service: a full disk does not stop it.
                            tracing::error!(mission = %id, error = %e, "the plan cannot be written to the durable store (a full disk?): the mission is served from memory; the plan is written once the store takes it");
                            write_plan_later(
                                d.clone(),
                                id.clone(),
                                fp.clone(),
                                plan.clone(),
                                epoch,
                            );
                        }
                    }
                    (plan, epoch)
                }
            };
            let record = match (&self.record, self.mission.len()) {
                (None, _) => None,
                (Some(p), 1) => Some(p.clone()),
                (Some(dir), _) => {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("{}: cannot create", dir.display()))?;
                    Some(dir.join(format!("{id}.json")))
                }
            };
            missions.push(Mission {
                id,
                world,
                plan,
                record,
                epoch,
                tolerance: self.tolerance,
            });
        }
        Ok(missions)
    }
}

/// `METRES[,SECONDS]`, both zero or more.
fn parse_tolerance(s: &str) -> std::result::Result<agcvg_shared::Tolerance, String> {
    let bad = || format!("expected METRES[,SECONDS] (zero or more each, e.g. 0.3,2), got `{s}`");
    let (m, t) = s.split_once(',').unwrap_or((s, "0"));
    let num = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or_else(bad)
    };
    Ok(agcvg_shared::Tolerance {
        position_m: num(m)?,
        time_s: num(t)?,
    })
}

/// The outcome of every mission as JSON.
fn summary(missions: &[Mission], outcome: &ServeOutcome) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = missions
        .iter()
        .map(|m| {
            let exec = outcome.executions.get(&m.id);
            let partial = outcome.partial.get(&m.id);
            let violations: Vec<String> = outcome
                .invalid
                .get(&m.id)
                .into_iter()
                .flatten()
                .map(|v| v.to_string())
                .collect();
            let status = match (exec, partial) {
                (Some(_), _) => "complete",
                (None, Some(_)) => "partial",
                (None, None) => "not started",
            };
            serde_json::json!({
                "id": m.id,
                "status": status,
                "valid": exec.map(|_| violations.is_empty()),
                "violations": violations,
                "planned_makespan_s": m.plan.metrics.makespan,
                "executed_makespan_s": exec.map(|e| e.metrics.makespan),
                "rendezvous_planned": m.plan.rendezvous.len(),
                "rendezvous_executed": exec.or(partial).map(|e| e.rendezvous.len()),
                "record": m.record,
            })
        })
        .collect();
    serde_json::json!({ "missions": rows })
}

/// What the service says at its end; an error when a mission did not complete (stopped by a
/// signal before its end) or its execution fails validation.
fn report(missions: &[Mission], outcome: &ServeOutcome) -> Result<()> {
    for m in missions {
        if let Some(exec) = outcome.executions.get(&m.id) {
            let verdict = match outcome.invalid.get(&m.id) {
                None => "valid".to_string(),
                Some(v) => format!("INVALID ({} violations)", v.len()),
            };
            eprintln!(
                "mission {} complete: makespan {:.1} s (planned {:.1} s), {} rendezvous, execution {verdict}",
                m.id,
                exec.metrics.makespan,
                m.plan.metrics.makespan,
                exec.rendezvous.len()
            );
            for v in outcome.invalid.get(&m.id).into_iter().flatten().take(5) {
                eprintln!("    violation: {v}");
            }
        }
        if let Some(p) = outcome.partial.get(&m.id) {
            eprintln!(
                "mission {} stopped before its end: {} track points recorded, marked partial{}",
                m.id,
                p.vehicles.iter().map(|v| v.track.len()).sum::<usize>(),
                m.record
                    .as_ref()
                    .map(|r| format!(" in {}", r.display()))
                    .unwrap_or_default()
            );
        }
    }
    if !outcome.invalid.is_empty() {
        bail!(
            "{} of {} executions fail validation",
            outcome.invalid.len(),
            missions.len()
        );
    }
    // Stopped (SIGINT, SIGTERM) with a mission not complete: exit status 1, with or without
    // --exit-when-done (docs/runtime.md). Before, a service stopped mid-mission without it
    // exited 0.
    if outcome.executions.len() < missions.len() {
        bail!(
            "stopped before every mission completed ({} of {} completed)",
            outcome.executions.len(),
            missions.len()
        );
    }
    Ok(())
}

/// Answers every mission query with an error reply until dropped (while the missions are
/// planned).
async fn not_ready(session: &zenoh::Session, fleet: &str) -> Result<TaskGuard> {
    agcvg_shared::keys::check_id(fleet).context("--fleet")?;
    let q = session
        .declare_queryable(agcvg_shared::keys::missions_all(fleet))
        .await
        .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
    Ok(TaskGuard(tokio::spawn(async move {
        while let Ok(query) = q.recv_async().await {
            let _ = query
                .reply_err("not ready: the planner service is still planning its missions")
                .await;
        }
    })))
}

/// Whether every endpoint the configuration listens on and connects to is a loopback address
/// (`tcp/127.x.x.x:port`, `tcp/[::1]:port`, `tcp/localhost:port`).
fn loopback_only(c: &zenoh::Config) -> bool {
    let mut all = agcvg_agent::security::endpoints(c, "listen/endpoints");
    all.extend(agcvg_agent::security::endpoints(c, "connect/endpoints"));
    all.iter().all(|e| {
        let addr = e.split_once('/').map(|(_, a)| a).unwrap_or(e);
        let host = addr.rsplit_once(':').map(|(h, _)| h).unwrap_or(addr);
        let host = host.trim_start_matches('[').trim_end_matches(']');
        host == "localhost"
            || host
                .parse::<std::net::IpAddr>()
                .is_ok_and(|ip| ip.is_loopback())
    })
}

/// What differs between two plan fingerprints (scenario text, `method=`, `reserve=` lines):
/// "the scenario file", "method Agcvg -> Greedy", "reserve None -> Some(12.0)".
fn fingerprint_changes(old: &str, new: &str) -> String {
    let split = |fp: &str| -> (String, String, String) {
        let mut lines: Vec<&str> = fp.lines().collect();
        let reserve = lines.pop().unwrap_or_default().to_string();
        let method = lines.pop().unwrap_or_default().to_string();
        (lines.join("\n"), method, reserve)
    };
    let (a, b) = (split(old), split(new));
    let mut changes = Vec::new();
    if a.0 != b.0 {
        changes.push("the scenario file changed".to_string());
    }
    for (name, x, y) in [("method", &a.1, &b.1), ("reserve", &a.2, &b.2)] {
        if x != y {
            let strip = |v: &str| v.split_once('=').map_or(v, |(_, r)| r).to_string();
            changes.push(format!("{name} {} -> {}", strip(x), strip(y)));
        }
    }
    if changes.is_empty() {
        "its fingerprint".to_string()
    } else {
        changes.join(", ")
    }
}

/// Writes a plan the durable store refused (a full disk) every 3 s until it takes it, in a
/// thread of its own (the store is closed after a failed write and opened again at the next).
fn write_plan_later(
    durable: std::sync::Arc<agcvg_station::durable::Durable>,
    mission: String,
    fingerprint: String,
    plan: agcvg_shared::Plan,
    epoch: u64,
) {
    std::thread::spawn(move || loop {
        std::thread::sleep(std::time::Duration::from_secs(3));
        match durable.put_plan(&mission, &fingerprint, &plan, epoch) {
            Ok(()) => {
                tracing::warn!(mission = %mission, "the plan is in the durable store now");
                return;
            }
            Err(e) => {
                tracing::debug!(mission = %mission, error = %e, "the durable store still refuses the plan")
            }
        }
    });
}
