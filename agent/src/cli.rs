//! What both binaries (`agcvg-agent` and `agcvg-planner`) share on their command lines: the zenoh
//! flags ([`CommonArgs`], flattened into each command as zenoh's own examples do), fault
//! injection flags ([`Stall`], [`VehicleStall`]), log set-up, the shutdown signal, and the exit
//! status of a process stopped by its supervisor.

use crate::session::{zenoh_config, Endpoints};
use std::path::PathBuf;
use std::str::FromStr;

/// Exit status of a process stopped before its work was done: a supervised agent whose standard
/// input closed, and what `agcvg-planner sim` accepts from the agents it stops.
pub const EXIT_STOPPED: i32 = 3;

/// The zenoh flags of every command that opens a session.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct CommonArgs {
    /// zenoh endpoints to connect to, e.g. tcp/192.168.1.10:7447 (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// zenoh endpoints to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh mode: router, peer or client. Default: the configuration file's mode, else router
    /// for the planner service and client for agents and `status`. A team link (the UAV and
    /// its UGV talk directly, docs/runtime.md): `peer` for both, the UGV with `--listen
    /// tcp/0.0.0.0:7448`, the UAV with `--connect tcp/UGV:7448` besides the ground station.
    #[arg(long)]
    pub mode: Option<String>,
    /// A zenoh configuration file (json5); flags given here override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl CommonArgs {
    /// The endpoints, with the mode this command runs in when neither `--mode` nor a
    /// configuration file says.
    pub fn endpoints(&self, default_mode: &str) -> Endpoints {
        Endpoints {
            mode: match (&self.mode, &self.config) {
                (Some(m), _) => m.clone(),
                (None, Some(_)) => String::new(),
                (None, None) => default_mode.into(),
            },
            connect: self.connect.clone(),
            listen: self.listen.clone(),
        }
    }

    /// The zenoh configuration (see [`zenoh_config`]).
    pub fn zenoh_config(&self, default_mode: &str) -> Result<zenoh::Config, String> {
        zenoh_config(&self.endpoints(default_mode), self.config.as_deref())
    }
}

/// A fault to inject: the vehicle is held up `seconds` at the first point it moves on from at
/// or after mission time `t`. Written `T:SECONDS`, both non-negative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stall {
    /// Mission time, s.
    pub t: f64,
    /// How long, s.
    pub seconds: f64,
}

impl FromStr for Stall {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad =
            || format!("expected T:SECONDS (mission time and duration, e.g. 120:45), got `{s}`");
        let (t, d) = s.split_once(':').ok_or_else(bad)?;
        let t: f64 = t.trim().parse().map_err(|_| bad())?;
        let d: f64 = d.trim().parse().map_err(|_| bad())?;
        if !(t.is_finite() && d.is_finite() && t >= 0.0 && d >= 0.0) {
            return Err(bad());
        }
        Ok(Stall { t, seconds: d })
    }
}

impl std::fmt::Display for Stall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.t, self.seconds)
    }
}

/// A fault for one vehicle of a simulation: `VEHICLE=T:SECONDS`.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleStall {
    /// Vehicle id.
    pub vehicle: String,
    /// The fault.
    pub stall: Stall,
}

impl FromStr for VehicleStall {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("expected VEHICLE=T:SECONDS, got `{s}`");
        let (v, rest) = s.split_once('=').ok_or_else(bad)?;
        if v.is_empty() {
            return Err(bad());
        }
        Ok(VehicleStall {
            vehicle: v.to_string(),
            stall: rest.parse().map_err(|_| bad())?,
        })
    }
}

/// Logs to standard error, filtered by `RUST_LOG` or else [`LOG_ENV`] or else `default`,
/// coloured on a terminal unless `NO_COLOR` is set. Without `RUST_LOG`, zenoh's own warnings and
/// errors (which repeat what our logs say, with source paths) are summarised: the first one as
/// one line, without its source paths, and the rest counted in silence; `RUST_LOG=zenoh=warn`
/// shows each.
pub fn init_tracing(default: &str) {
    let own = std::env::var(LOG_ENV).ok().filter(|f| !f.trim().is_empty());
    let default = own.as_deref().unwrap_or(default);
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    use tracing_subscriber::{EnvFilter, Layer};
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr())
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(ansi);
    match EnvFilter::try_from_default_env() {
        Ok(asked) => {
            let _ = tracing_subscriber::registry()
                .with(fmt.with_filter(asked))
                .try_init();
        }
        Err(_) => {
            let _ = tracing_subscriber::registry()
                .with(fmt.with_filter(EnvFilter::new(without_zenoh(default))))
                .with(ZenohSummary::default().with_filter(EnvFilter::new("zenoh=warn")))
                .with(
                    LinkRefusals::default()
                        .with_filter(EnvFilter::new("zenoh::net::runtime::orchestrator=debug")),
                )
                .try_init();
        }
    }
}

/// The environment variable with a log filter for agcvg's own events, used when `RUST_LOG` is
/// not set (zenoh's are then summarised). `sim` passes its `--agent-log` to the agents in it.
pub const LOG_ENV: &str = "AGCVG_LOG";

/// A log filter with zenoh's own events turned off.
fn without_zenoh(filter: &str) -> String {
    let mut parts: Vec<&str> = filter
        .split(',')
        .filter(|d| !d.trim().is_empty() && !d.trim().starts_with("zenoh"))
        .collect();
    parts.push("zenoh=off");
    parts.join(",")
}

/// The `message` field of a tracing event.
fn event_message(event: &tracing::Event<'_>) -> String {
    struct Message(String);
    impl tracing::field::Visit for Message {
        fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
            if field.name() == "message" {
                self.0 = format!("{value:?}");
            }
        }
    }
    let mut m = Message(String::new());
    event.record(&mut m);
    m.0
}

/// zenoh's warnings and errors, said once: the first as one line, the others counted.
#[derive(Default)]
struct ZenohSummary {
    seen: std::sync::atomic::AtomicUsize,
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for ZenohSummary {
    fn on_event(
        &self,
        event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        if self.seen.fetch_add(1, std::sync::atomic::Ordering::Relaxed) > 0 {
            return;
        }
        let m = event_message(event);
        eprintln!(
            "zenoh {}: {} (zenoh's own warnings are summarised in this line; RUST_LOG=zenoh=warn shows each)",
            event.metadata().level().as_str().to_lowercase(),
            crate::session::without_source_paths(&m)
        );
    }
}

/// The last reason [`LinkRefusals`] heard (for the error of an agent that gives up).
static LAST_REFUSAL: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Why zenoh last could not open a configured link, as it said (none said yet: `None`).
pub fn last_link_refusal() -> Option<String> {
    LAST_REFUSAL
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
}

/// The reason zenoh could not open a configured link (a TLS handshake refused: a certificate
/// of another CA, a name that does not match; nothing listening), which zenoh logs only at
/// debug level while it retries: said as a warning of ours, each reason at most every 5 s (a
/// vehicle whose network is down retries each of its endpoints, each with its own reason), so
/// an agent that cannot reach its router says why without flooding its log.
#[derive(Default)]
struct LinkRefusals {
    said: std::sync::Mutex<std::collections::HashMap<String, std::time::Instant>>,
}

/// How often [`LinkRefusals`] says one reason again.
const REFUSAL_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for LinkRefusals {
    fn on_event(
        &self,
        event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        let m = event_message(event);
        let Some(at) = m.find("Unable to connect") else {
            return;
        };
        let why = crate::session::without_source_paths(&m[at..]);
        // zenoh ends the message with its next retry's delay, which changes every time.
        let why = match why.find(". Retry in") {
            Some(i) => why[..i].to_string(),
            None => why,
        };
        *LAST_REFUSAL.lock().unwrap_or_else(|e| e.into_inner()) = Some(why.clone());
        let mut said = self.said.lock().unwrap_or_else(|e| e.into_inner());
        if said.get(&why).is_some_and(|t| t.elapsed() < REFUSAL_EVERY) {
            return;
        }
        if said.len() >= 64 {
            // Reasons carry addresses: a long-lived agent keeps only the recent ones.
            said.retain(|_, t| t.elapsed() < REFUSAL_EVERY);
        }
        tracing::warn!(target: "agcvg_agent::link", reason = %why, "a link could not be opened");
        said.insert(why, std::time::Instant::now());
    }
}

/// A watch that turns `true` on Ctrl-C (SIGINT) or SIGTERM: both ask for a clean shutdown (call
/// inside a tokio runtime).
pub fn stop_signal() -> tokio::sync::watch::Receiver<bool> {
    let (tx, rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        #[cfg(unix)]
        let term = async {
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(mut s) => {
                    s.recv().await;
                }
                Err(_) => std::future::pending().await,
            }
        };
        #[cfg(not(unix))]
        let term = std::future::pending::<()>();
        tokio::select! {
            r = tokio::signal::ctrl_c() => if r.is_err() { return },
            _ = term => {}
        }
        let _ = tx.send(true);
    });
    rx
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stalls parse from what `--help` shows and print back the same; bad ones say why.
    #[test]
    fn stalls_round_trip_and_refuse_bad_input() {
        let s: Stall = "120:45".parse().unwrap();
        assert_eq!(
            s,
            Stall {
                t: 120.0,
                seconds: 45.0
            }
        );
        assert_eq!(s.to_string().parse::<Stall>().unwrap(), s);
        for bad in ["120", "a:1", "1:-2", "inf:1", ""] {
            assert!(
                bad.parse::<Stall>().unwrap_err().contains("T:SECONDS"),
                "{bad}"
            );
        }
        let v: VehicleStall = "team-ugv1=137:30".parse().unwrap();
        assert_eq!(v.vehicle, "team-ugv1");
        assert_eq!(
            v.stall,
            Stall {
                t: 137.0,
                seconds: 30.0
            }
        );
        for bad in ["=1:2", "ugv1", "ugv1=1"] {
            assert!(bad
                .parse::<VehicleStall>()
                .unwrap_err()
                .contains("VEHICLE=T:SECONDS"));
        }
    }

    /// The mode comes from the flag, else the configuration file, else the command's default.
    #[test]
    fn the_mode_falls_back_once() {
        let mut a = CommonArgs::default();
        assert_eq!(a.endpoints("router").mode, "router");
        a.config = Some("x.json5".into());
        assert_eq!(a.endpoints("router").mode, "");
        a.mode = Some("peer".into());
        assert_eq!(a.endpoints("router").mode, "peer");
    }
}
