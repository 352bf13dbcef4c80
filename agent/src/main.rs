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
    /// zenoh mode: client (default, with a router on the ground station) or peer.
    #[arg(long, default_value = "client")]
    mode: String,
    /// A zenoh configuration file (json5); flags given here override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Give up after this many seconds without a segment or an answer from the peer
    /// (default: wait for ever).
    #[arg(long)]
    patience: Option<f64>,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(e) = run(Cli::parse()).await {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

async fn run(cli: Cli) -> Result<()> {
    let endpoints = Endpoints {
        mode: cli.mode,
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
        Box::new(SimulatedVehicle::at(Point::default())),
    )
    .await
    .context("mission stopped")?;
    tracing::info!(mission = %report.mission, segments = report.segments, t_end = report.t_end, "agent done");
    let _ = session.close().await;
    Ok(())
}
