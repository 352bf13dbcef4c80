//! The agent processes: started `--supervised` in their own process groups, their last log
//! lines kept, their exits reported, and stopped in stages (wait, close their input, kill).

use super::board::Out;
use super::report::ProcessFailure;
use super::{SimError, SimOptions};
use std::collections::VecDeque;
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::AsyncBufReadExt;
use tokio::process::Command;
use tokio::sync::{mpsc, oneshot};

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
pub(super) fn peak_rss_kb(pid: u32) -> u64 {
    let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return 0;
    };
    text.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// How one child ended.
pub(super) struct Exit {
    pub(super) child: usize,
    pub(super) status: std::io::Result<std::process::ExitStatus>,
}

/// A running agent process.
pub(super) struct Child {
    pub(super) name: String,
    pub(super) pid: u32,
    /// Dropping it closes the agent's standard input: a supervised agent stops.
    pub(super) stdin: Option<tokio::process::ChildStdin>,
    pub(super) kill: Option<oneshot::Sender<()>>,
    tail: Arc<Mutex<VecDeque<String>>>,
    pub(super) peak_kb: u64,
    pub(super) exited: bool,
}

const TAIL: usize = 20;

impl Child {
    /// This child's failure, with its last log lines.
    pub(super) fn failure(&self, status: String) -> ProcessFailure {
        ProcessFailure {
            name: self.name.clone(),
            pid: self.pid,
            status,
            last_lines: self.tail.lock().expect("tail").iter().cloned().collect(),
        }
    }
}

/// An exit status as the system reports it.
pub(super) fn describe(status: &std::io::Result<std::process::ExitStatus>) -> String {
    match status {
        Ok(s) => s.to_string(),
        Err(e) => format!("cannot wait for it: {e}"),
    }
}

/// How far stopping the children has gone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Stop {
    /// Waiting for them to end by themselves.
    Natural,
    /// Their standard input is closed.
    Closed,
    /// Killed.
    Killed,
}

impl Stop {
    pub(super) fn grace(self) -> Duration {
        match self {
            Stop::Natural => Duration::from_secs(10),
            Stop::Closed => Duration::from_secs(3),
            // A killed process is reaped at once; one that is not is left behind.
            Stop::Killed => Duration::from_secs(30),
        }
    }
    pub(super) fn next(self) -> Stop {
        match self {
            Stop::Natural => Stop::Closed,
            _ => Stop::Killed,
        }
    }
}

/// Which environment variable carries the agents' log filter: `RUST_LOG` when it asks for
/// zenoh's own events, else the agents' own ([`agcvg_agent::cli::LOG_ENV`]), with which an agent
/// summarises zenoh's warnings in one line (with 300 teams they ran to megabytes).
fn log_var(filter: &str) -> &'static str {
    if filter.contains("zenoh") {
        "RUST_LOG"
    } else {
        agcvg_agent::cli::LOG_ENV
    }
}

/// Starts agent `name` (child number `index`), connected to `locator`, with `vehicle` (its
/// autopilot's flags; none: the built-in vehicle); its exit goes to `exits`, its log lines to
/// `forward` (when given) and to its tail.
#[allow(clippy::too_many_arguments)]
pub(super) fn spawn_agent(
    opts: &SimOptions,
    locator: &str,
    name: &str,
    vehicle: &[String],
    index: usize,
    exits: mpsc::UnboundedSender<Exit>,
    forward: Option<Out>,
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
        .arg("--config")
        .arg(super::links::agent_config(opts, name))
        .arg("--patience")
        .arg(format!("{}", opts.patience.as_secs_f64()))
        .arg("--supervised")
        // Segments signed with this run's key.
        .arg("--mission-key")
        .arg(super::mission_key().verifier().to_text())
        // Each agent's journal, in a folder of this run (a restarted agent appends to it).
        .arg("--journal")
        .arg(super::journal_dir().join(format!("{name}.journal")))
        // Plain loopback TCP only when the run was asked for it (`links`).
        .args(opts.insecure.then_some("--insecure"))
        .args(vehicle)
        .args(
            opts.stalls
                .iter()
                .filter(|s| s.vehicle == name)
                .flat_map(|s| ["--stall".to_string(), s.stall.to_string()]),
        )
        .env_remove("RUST_LOG")
        .env(log_var(&opts.agent_log), &opts.agent_log)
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
    if let Some(err) = child.stderr.take() {
        let tail = tail.clone();
        let name = name.to_string();
        tokio::spawn(async move {
            let mut lines = tokio::io::BufReader::new(err).lines();
            while let Ok(Some(line)) = lines.next_line().await {
                if let Some(out) = &forward {
                    let _ = writeln!(out.lock().expect("board output"), "[{name}] {line}");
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_is_summarised_unless_the_filter_asks_for_it() {
        assert_eq!(log_var("warn"), agcvg_agent::cli::LOG_ENV);
        assert_eq!(log_var("info,agcvg_agent=debug"), agcvg_agent::cli::LOG_ENV);
        assert_eq!(log_var("info,zenoh=debug"), "RUST_LOG");
    }
}
