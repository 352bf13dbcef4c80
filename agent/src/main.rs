//! `agcvg-agent`: the onboard agent of one vehicle.

use agcvg_agent::{run_agent, zenoh_config, AgentConfig, ClockSpec, Endpoints, SimulatedVehicle};
use agcvg_shared::Point;
use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;

/// Onboard agent of an agcvg fleet: fetches this vehicle's mission segments from the planner
/// service over zenoh, executes them on the vehicle (the built-in simulated vehicle), publishes
/// its progress, and negotiates every rendezvous with its peer. Restarted, it resumes from its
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
    /// zenoh endpoints to connect to, e.g. tcp/192.168.1.10:7447 (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// zenoh endpoints to listen on (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// zenoh mode: client (with a router on the ground station) or peer. Default: the
    /// configuration file's mode, or client without one.
    #[arg(long)]
    mode: Option<String>,
    /// A zenoh configuration file (json5); flags given here override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Give up after this many seconds without a segment or an answer from the peer
    /// (default: wait for ever).
    #[arg(long)]
    patience: Option<f64>,
    /// Fault injection for rehearsals: the simulated vehicle is held up SECONDS at the first
    /// point it drives or flies on from at or after mission time T (repeatable), e.g.
    /// `--stall 120:45`. A late UGV then calls the UAV to a new meeting point.
    #[arg(long, value_name = "T:SECONDS", value_parser = parse_stall)]
    stall: Vec<(f64, f64)>,
    /// Stop (exit status 3) when standard input closes: a supervisor such as
    /// `agcvg-planner sim` keeps the pipe open, so no agent outlives it, however it ends.
    #[arg(long)]
    supervised: bool,
}

/// `T:SECONDS`, both non-negative numbers.
fn parse_stall(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("expected T:SECONDS (mission time and duration, e.g. 120:45), got `{s}`");
    let (t, d) = s.split_once(':').ok_or_else(bad)?;
    let t: f64 = t.trim().parse().map_err(|_| bad())?;
    let d: f64 = d.trim().parse().map_err(|_| bad())?;
    if !(t.is_finite() && d.is_finite() && t >= 0.0 && d >= 0.0) {
        return Err(bad());
    }
    Ok((t, d))
}

/// Exit status of an agent stopped by its supervisor before its mission ended.
const STOPPED: i32 = 3;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    let supervised = cli.supervised;
    let stdin_closed = async move {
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
    };
    tokio::select! {
        r = run(cli) => {
            if let Err(e) = r {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
        }
        _ = stdin_closed => {
            tracing::warn!("standard input closed: the supervisor is gone or stopping us; stopping");
            std::process::exit(STOPPED);
        }
    }
}

async fn run(cli: Cli) -> Result<()> {
    let mode = match (&cli.mode, &cli.config) {
        (Some(m), _) => m.clone(),
        (None, Some(_)) => String::new(),
        (None, None) => "client".into(),
    };
    let endpoints = Endpoints {
        mode,
        connect: cli.connect,
        listen: cli.listen,
    };
    let config = zenoh_config(&endpoints, cli.config.as_deref()).map_err(anyhow::Error::msg)?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("cannot open the zenoh session: {e}"))?;
    let cfg = AgentConfig {
        fleet: cli.fleet,
        vehicle: cli.vehicle,
        patience: cli.patience.map(Duration::from_secs_f64),
    };
    let report = run_agent(
        &session,
        cfg,
        cli.clock,
        Box::new(
            cli.stall
                .iter()
                .fold(SimulatedVehicle::at(Point::default()), |v, &(t, d)| {
                    v.with_stall(t, d)
                }),
        ),
    )
    .await
    .context("mission stopped")?;
    tracing::info!(mission = %report.mission, segments = report.segments, t_end = report.t_end, "agent done");
    let _ = session.close().await;
    Ok(())
}
