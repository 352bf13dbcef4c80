//! `agcvg-agent`: the onboard agent of one vehicle.

use agcvg_agent::cli::init_tracing;
use agcvg_agent::security::{tls_configured, Verifier};
use agcvg_agent::{
    run_agent, AgentConfig, AgentError, ClockSpec, CommonArgs, Stall, VehicleArgs, EXIT_STOPPED,
};
use anyhow::{Context, Result};
use clap::Parser;
use std::time::Duration;

/// Onboard agent of an agcvg fleet: fetches this vehicle's mission segments from the planner
/// service over zenoh, executes them on the vehicle (the built-in simulated vehicle, or a PX4 or
/// ArduPilot autopilot over MAVLink with --autopilot), publishes its progress, and negotiates
/// every rendezvous with its peer. Restarted, it resumes from its
/// last stored progress. Set RUST_LOG=info (or debug) to follow it.
#[derive(Parser)]
#[command(name = "agcvg-agent", version)]
struct Cli {
    /// Fleet id.
    #[arg(long)]
    fleet: String,
    /// This vehicle's id (as in the plan: uav1, ugv1, ...).
    #[arg(long)]
    vehicle: String,
    /// Mission clock: virtual (as fast as possible), scaled:K (wall clock times K) or real.
    #[arg(long, default_value = "real")]
    clock: ClockSpec,
    #[command(flatten)]
    zenoh: CommonArgs,
    #[command(flatten)]
    vehicle_args: VehicleArgs,
    /// Give up after this many seconds without a segment or an answer from the peer
    /// (default: wait for ever).
    #[arg(long)]
    patience: Option<f64>,
    /// Fault injection for rehearsals: the simulated vehicle is held up SECONDS at the first
    /// point it drives or flies on from at or after mission time T (repeatable), e.g.
    /// `--stall 120:45`. A late UGV then calls the UAV to a new meeting point.
    #[arg(long, value_name = "T:SECONDS")]
    stall: Vec<Stall>,
    /// Refuse to start while another agent's liveliness token for this vehicle stays up longer
    /// than this many seconds (a crashed agent's token goes after zenoh's lease, 10 s by
    /// default; a running agent's never does).
    #[arg(long, value_name = "S", default_value_t = 12.0)]
    takeover_wait: f64,
    /// UAV failsafe: seconds of battery to keep beyond the landing. Before each point of a
    /// sortie the agent computes the margin (battery left after flying straight to the UGV's
    /// rendezvous point, or to its new meeting point, waiting for it there and landing; it is
    /// published in the state); once finishing the sortie as planned would land with less than
    /// this, the UAV leaves the sortie and flies straight to the UGV, whatever the link says,
    /// and the ground station plans what was left. 0 leaves only when the rest no longer fits.
    #[arg(long, value_name = "S", default_value_t = agcvg_agent::FAILSAFE_RESERVE)]
    failsafe_reserve: f64,
    /// The link-loss action's timeout: after this many seconds (wall clock) reaching neither
    /// its peer nor the ground station, the UAV leaves its sortie for the rendezvous point and
    /// lands on the UGV there, and the UGV calls no new meeting point and holds at the planned
    /// one with its pad free; logged once per loss.
    #[arg(long, value_name = "S", default_value_t = agcvg_agent::LINK_LOSS_TIMEOUT.as_secs_f64())]
    link_loss_timeout: f64,
    /// Give up if no router (or peer) answers within this many seconds; without it the agent
    /// keeps trying, with a log line every few seconds, as a vehicle whose Wi-Fi comes up late.
    #[arg(long, value_name = "S")]
    connect_timeout: Option<f64>,
    /// Stop (exit status 3) when standard input closes: a supervisor such as
    /// `agcvg-planner sim` keeps the pipe open, so no agent outlives it, however it ends.
    #[arg(long)]
    supervised: bool,
    /// The fleet's public mission key (`ed25519:<base64>`, or a file holding it, such as
    /// `mission.pub` from `agcvg-planner fleet init`); overrides the configuration's
    /// `metadata.agcvg.mission_key`. With a key, only segments signed with the fleet's mission
    /// key are taken in.
    #[arg(long, value_name = "KEY|FILE")]
    mission_key: Option<String>,
    /// Run over plain TCP, without mutual TLS, the access control or (without --mission-key)
    /// signed segments: anyone who reaches the router can read the plan and every state, speak
    /// for either vehicle and move it with a forged segment. For a closed bench network or a
    /// test. Without it and without --config, the agent runs over mutual TLS with its vehicle's
    /// credentials from the fleet on this machine (`~/.local/state/agcvg/<fleet>/fleet/`, made
    /// by `agcvg-planner serve --fleet <fleet>` on first use; it waits for them to appear), and
    /// `--clock real` refuses a link without mutual TLS and a mission key.
    #[arg(long)]
    insecure: bool,
    /// The onboard journal: every state is appended here before it is sent, and served on
    /// `agcvg/<fleet>/vehicle/<vehicle>/journal`, so the planner service can fill in what it
    /// missed. Default: `$XDG_STATE_HOME/agcvg/<fleet>/<vehicle>.journal` (else
    /// `~/.local/state/...`, else the working directory); `none` keeps no journal.
    #[arg(long, value_name = "FILE|none")]
    journal: Option<std::path::PathBuf>,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    init_tracing("info,zenoh=warn");
    let cli = Cli::parse();
    match run(cli).await {
        Ok(()) => {}
        Err(e) if matches!(e.downcast_ref::<AgentError>(), Some(AgentError::Stopped)) => {
            tracing::warn!(
                "standard input closed: the supervisor is gone or stopping us; stopping"
            );
            std::process::exit(EXIT_STOPPED);
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}

/// Completes when a supervised agent's standard input closes (never without `--supervised`).
async fn stdin_closed(supervised: bool) {
    if !supervised {
        return std::future::pending().await;
    }
    // A blocking read on a thread of its own (not the runtime's blocking pool, which the
    // runtime would wait for at exit); it returns at end of file or on an error.
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    std::thread::spawn(move || {
        use std::io::Read;
        let mut buf = [0u8; 64];
        let mut stdin = std::io::stdin();
        while matches!(stdin.read(&mut buf), Ok(n) if n > 0) {}
        let _ = tx.send(());
    });
    let _ = rx.await;
}

async fn run(mut cli: Cli) -> Result<()> {
    let shutdown = stdin_closed(cli.supervised);
    tokio::pin!(shutdown);
    if let Some(v) = cli
        .connect_timeout
        .filter(|v| !(v.is_finite() && *v >= 0.0))
    {
        anyhow::bail!("--connect-timeout must be zero or more seconds, got {v}");
    }
    let timeout = cli.connect_timeout.map(Duration::from_secs_f64);
    // Ids first: they name keys, and files of the fleet on this machine.
    for (flag, id) in [("--fleet", &cli.fleet), ("--vehicle", &cli.vehicle)] {
        agcvg_shared::keys::check_id(id).map_err(|e| anyhow::anyhow!("{flag}: {e}"))?;
    }
    if cli.zenoh.config.is_none() && !cli.insecure {
        // Secure by default: this vehicle's credentials from the fleet on this machine.
        let endpoints = [cli.zenoh.connect.clone(), cli.zenoh.listen.clone()].concat();
        if let Some(e) = agcvg_agent::local::plain_endpoint(&endpoints) {
            anyhow::bail!(
                "`{e}` is plain TCP: an agent runs over mutual TLS unless told otherwise (give quic/ endpoints, --config with its vehicle's file from `agcvg-planner fleet init`, or --insecure for plain TCP on a closed bench network)"
            );
        }
        let file = agcvg_agent::local::vehicle_config(&cli.fleet, &cli.vehicle);
        tokio::select! {
            r = wait_for_credentials(&file, timeout) => r?,
            _ = shutdown.as_mut() => return Err(AgentError::Stopped.into()),
        }
        tracing::info!(config = %file.display(), "over mutual TLS with this vehicle's credentials from the fleet on this machine");
        cli.zenoh.config = Some(file);
    }
    let config = cli
        .zenoh
        .zenoh_config("client")
        .map_err(anyhow::Error::msg)?;
    for (flag, v) in [
        ("--takeover-wait", Some(cli.takeover_wait)),
        ("--failsafe-reserve", Some(cli.failsafe_reserve)),
        ("--link-loss-timeout", Some(cli.link_loss_timeout)),
    ] {
        if let Some(v) = v.filter(|v| !(v.is_finite() && *v >= 0.0)) {
            anyhow::bail!("{flag} must be zero or more seconds, got {v}");
        }
    }
    let mission_key = match &cli.mission_key {
        Some(arg) => Some(Verifier::from_arg(arg).context("--mission-key")?),
        None => Verifier::from_config(&config).map_err(anyhow::Error::msg)?,
    };
    let tls = tls_configured(&config);
    if matches!(cli.clock, ClockSpec::Real) && !(tls && mission_key.is_some()) && !cli.insecure {
        anyhow::bail!(
            "--clock real drives a real vehicle, and this link is not secure ({}): give the \
             vehicle's configuration from `agcvg-planner fleet init` (--config), or --insecure \
             for a closed bench network",
            match (tls, mission_key.is_some()) {
                (false, false) => "no mutual TLS and no mission key",
                (false, true) =>
                    "no mutual TLS: quic/ endpoints, a root CA, this vehicle's certificate and key",
                _ => "no mission key to verify segments with",
            }
        );
    }
    if mission_key.is_none() {
        tracing::warn!(
            "no mission key: segments are taken in unsigned (give --mission-key to verify them)"
        );
    }
    // zenoh's lease (ms) as configured: how long a stopped process keeps its token.
    let lease = config
        .get_json("transport/link/tx/lease")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .map_or(agcvg_agent::LEASE, Duration::from_millis);
    let backend = tokio::select! {
        b = cli.vehicle_args.backend(&cli.stall, &cli.clock) => b.map_err(anyhow::Error::msg).context("the vehicle")?,
        _ = shutdown.as_mut() => return Err(AgentError::Stopped.into()),
    };
    let session = tokio::select! {
        s = open_with_retry(config, timeout) => s?,
        _ = shutdown.as_mut() => return Err(AgentError::Stopped.into()),
    };
    let cfg = AgentConfig {
        fleet: cli.fleet.clone(),
        vehicle: cli.vehicle.clone(),
        patience: cli.patience.map(Duration::from_secs_f64),
        takeover: Duration::from_secs_f64(cli.takeover_wait),
        failsafe_reserve: cli.failsafe_reserve,
        link_loss_timeout: Duration::from_secs_f64(cli.link_loss_timeout),
        lease,
        mission_key,
        journal: match cli.journal {
            Some(p) if p.as_os_str() == "none" => None,
            Some(p) => Some(p),
            None => Some(default_journal(&cli.fleet, &cli.vehicle)),
        },
    };
    let report = run_agent(&session, cfg, cli.clock, backend, shutdown).await;
    let report = match report {
        Err(AgentError::Stopped) => return Err(AgentError::Stopped.into()),
        r => r.context("mission stopped")?,
    };
    tracing::info!(mission = %report.mission, segments = report.segments, t_end = report.t_end, "agent done");
    // The mission is done and journaled: closing the session is housekeeping. Over QUIC a
    // reconnect attempt to a router that has gone (UDP: no refusal comes back) holds the close
    // until zenoh's open timeout, 10 s; the process does not wait for it.
    if tokio::time::timeout(Duration::from_secs(2), session.close())
        .await
        .is_err()
    {
        tracing::debug!("the zenoh session was still closing after 2 s; leaving it");
    }
    Ok(())
}

/// Opens the zenoh session, trying again every second while nothing answers (a log line every
/// five seconds), until `timeout` if one is given. A configuration may make zenoh itself retry
/// inside one open for ever (`connect/timeout_ms: -1`, as `fleet init`'s files do): the wait is
/// timed and logged here whatever the configuration says.
async fn open_with_retry(
    config: zenoh::Config,
    timeout: Option<Duration>,
) -> Result<zenoh::Session> {
    let started = tokio::time::Instant::now();
    let deadline = timeout.map(|t| started + t);
    let mut last_said: Option<tokio::time::Instant> = None;
    let mut attempts = 0u32;
    let gave_up = |attempts: u32, err: &str| {
        anyhow::anyhow!(
            "cannot open the zenoh session after {attempts} attempts in {:.1} s: {err}",
            started.elapsed().as_secs_f64()
        )
    };
    loop {
        attempts += 1;
        // A task of its own: zenoh's open may hold the thread that polls it while it retries
        // (a TLS handshake refused, a configuration that retries for ever), and the timer and
        // the log lines below must go on meanwhile.
        let c = config.clone();
        let mut open = tokio::spawn(async move { zenoh::open(c).await });
        let err = loop {
            let say_at = last_said.unwrap_or(started) + Duration::from_secs(5);
            let wake = deadline.map_or(say_at, |d| d.min(say_at));
            tokio::select! {
                r = &mut open => match r.map_err(|e| e.to_string()).and_then(|r| r.map_err(|e| e.to_string())) {
                    Ok(s) => {
                        if attempts > 1 || last_said.is_some() {
                            tracing::info!(attempts, waited_s = started.elapsed().as_secs_f64(), "connected");
                        }
                        return Ok(s);
                    }
                    Err(e) => break agcvg_agent::without_source_paths(&e),
                },
                _ = tokio::time::sleep_until(wake) => {
                    if deadline.is_some_and(|d| tokio::time::Instant::now() >= d) {
                        open.abort();
                        let why = match agcvg_agent::cli::last_link_refusal() {
                            Some(why) => format!("no router or peer answered; the last try: {why}"),
                            None => "no router or peer answered (over quic/, UDP, a router that is not running and a network that drops everything look the same: is the router up, are the address and the port right? a handshake the router refused is in the router's log)".to_string(),
                        };
                        return Err(gave_up(attempts, &why));
                    }
                    tracing::warn!(attempts, waited_s = started.elapsed().as_secs_f64(), "no router answers yet; still trying");
                    last_said = Some(tokio::time::Instant::now());
                }
            }
        };
        if deadline.is_some_and(|d| tokio::time::Instant::now() >= d) {
            return Err(gave_up(attempts, &err));
        }
        if last_said.is_none_or(|t| t.elapsed() >= Duration::from_secs(5)) {
            tracing::warn!(attempts, error = %err, "no router answers yet; trying again every second");
            last_said = Some(tokio::time::Instant::now());
        }
        tokio::time::sleep(Duration::from_secs(1)).await;
    }
}

/// Where a journal goes without `--journal`.
fn default_journal(fleet: &str, vehicle: &str) -> std::path::PathBuf {
    agcvg_agent::local::state_root()
        .join(fleet)
        .join(format!("{vehicle}.journal"))
}

/// Waits until the fleet on this machine has `file` (its `serve` makes it on first use), at
/// most `timeout`; says once a while what it waits for.
async fn wait_for_credentials(file: &std::path::Path, timeout: Option<Duration>) -> Result<()> {
    let started = tokio::time::Instant::now();
    let mut said: Option<tokio::time::Instant> = None;
    while !file.is_file() {
        if timeout.is_some_and(|t| started.elapsed() >= t) {
            anyhow::bail!(
                "no credentials for this vehicle at {} after {:.1} s: start `agcvg-planner serve` for this fleet on this machine first (it makes them), give --config, or --insecure for plain TCP",
                file.display(),
                started.elapsed().as_secs_f64()
            );
        }
        if said.is_none_or(|t| t.elapsed() >= Duration::from_secs(5)) {
            tracing::warn!(file = %file.display(), "waiting for this vehicle's credentials (`agcvg-planner serve` for this fleet on this machine makes them; --insecure runs over plain TCP)");
            said = Some(tokio::time::Instant::now());
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    Ok(())
}
