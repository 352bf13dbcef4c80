//! `status`: every vehicle of a running fleet, read from zenoh.

use super::{emit, runtime};
use agcvg_agent::CommonArgs;
use agcvg_station::status::{fleet_status, format_status};
use anyhow::{bail, Result};
use std::io::IsTerminal;
use std::time::Duration;

/// Show the state of every vehicle of a running fleet, read from zenoh.
///
/// Connects to a router (the planner service) as a client, asks for every vehicle's last
/// state and liveliness, and prints one line per vehicle. Works from any machine that
/// reaches the router. Exits 1 when nothing of the fleet answers (no planner service, no
/// vehicle: a fleet id the router does not carry).
#[derive(clap::Args)]
pub struct StatusArgs {
    #[command(flatten)]
    zenoh: CommonArgs,
    /// Fleet id.
    #[arg(long)]
    fleet: String,
    /// Keep updating (every --interval seconds) until Ctrl-C.
    #[arg(long)]
    watch: bool,
    /// Seconds between updates with --watch.
    #[arg(long, default_value_t = 1.0)]
    interval: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

impl StatusArgs {
    pub fn run(self) -> Result<()> {
        if self.zenoh.connect.is_empty() && self.zenoh.config.is_none() {
            bail!("give the router's endpoint with --connect (e.g. tcp/192.168.1.10:7447) or a --config file");
        }
        if !(self.interval.is_finite() && self.interval > 0.0) {
            bail!(
                "--interval must be a positive number of seconds, got {}",
                self.interval
            );
        }
        let zconfig = self
            .zenoh
            .zenoh_config("client")
            .map_err(anyhow::Error::msg)?;
        let to = self.zenoh.connect.join(", ");
        runtime()?.block_on(async move {
            let session = tokio::time::timeout(Duration::from_secs(10), async {
                zenoh::open(zconfig).await
            })
            .await
            .map_err(|_| anyhow::anyhow!("no router answered at {to} within 10 s"))?
            .map_err(|e| {
                anyhow::anyhow!(
                    "cannot connect to {to}: {}",
                    agcvg_agent::without_source_paths(&e.to_string())
                )
            })?;
            let r = self.show(&session).await;
            let _ = session.close().await;
            r
        })
    }

    /// Prints the status once, or again every interval with `--watch`.
    async fn show(&self, session: &zenoh::Session) -> Result<()> {
        let tty = std::io::stdout().is_terminal();
        let mut stop = agcvg_agent::cli::stop_signal();
        loop {
            let st = fleet_status(session, &self.fleet, Duration::from_secs(2)).await?;
            let text = if self.json {
                serde_json::to_string(&st)? + "\n"
            } else {
                format_status(&st)
            };
            if self.watch && tty && !self.json {
                // Redraw in place: clear the screen, cursor home.
                emit(&format!("\x1b[2J\x1b[H{text}"))?;
            } else {
                emit(&text)?;
                if self.watch && !self.json {
                    emit("\n")?;
                }
            }
            if !self.watch {
                // Nothing of the fleet on the router: most often a fleet id that is not the
                // one `serve --fleet` was given. Before, the table said NOT SEEN and exit 0.
                if !st.planner_alive && st.vehicles.is_empty() {
                    bail!(
                        "fleet `{}`: neither its planner service nor any vehicle answers on this router (is `{}` the id `serve --fleet` was given?)",
                        self.fleet,
                        self.fleet
                    );
                }
                return Ok(());
            }
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_secs_f64(self.interval)) => {}
                _ = stop.changed() => return Ok(()),
            }
        }
    }
}
