//! What the process tests share: the binaries, a reaper that kills what a failed test leaves
//! running, an agent process, and `serve` with the locator it reports.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// The agent binary (built into the same target folder as this crate's binary).
pub fn agent_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_agcvg-planner")).with_file_name("agcvg-agent")
}

/// A shipped scenario file.
pub fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenarios/{name}/scenario.toml"))
}

/// Kills and reaps every child on drop.
pub struct Reaper(pub Vec<Child>);
impl Drop for Reaper {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// An agent process in virtual time with a 60 s patience, its output discarded.
pub fn agent(locator: &str, fleet: &str, vehicle: &str) -> Child {
    agent_cmd(locator, fleet, vehicle, "virtual")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("agcvg-agent")
}

/// The command of an agent process on `clock` with a 60 s patience.
pub fn agent_cmd(locator: &str, fleet: &str, vehicle: &str, clock: &str) -> Command {
    let mut c = Command::new(agent_bin());
    c.args([
        "--fleet",
        fleet,
        "--vehicle",
        vehicle,
        "--clock",
        clock,
        "--patience",
        "60",
        "--connect",
        locator,
    ]);
    c
}

/// `serve --exit-when-done` of `scenario` listening on `listen`, recording to `record`, with
/// `extra` flags; returns the child and the loopback locator it says it listens on.
pub fn serve(
    scenario: &Path,
    fleet: &str,
    listen: &str,
    record: &Path,
    extra: &[&str],
) -> (Child, String) {
    let (child, locator, _) = serve_with_log(scenario, fleet, listen, record, extra);
    (child, locator)
}

/// As [`serve`], with the rest of its standard error (collected until it exits).
pub fn serve_with_log(
    scenario: &Path,
    fleet: &str,
    listen: &str,
    record: &Path,
    extra: &[&str],
) -> (Child, String, std::thread::JoinHandle<String>) {
    let mut serve = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("serve")
        .arg("--mission")
        .arg(scenario)
        .args([
            "--fleet",
            fleet,
            "--listen",
            listen,
            "--exit-when-done",
            "--record",
        ])
        .arg(record)
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .expect("agcvg-planner serve");
    let stderr = serve.stderr.take().unwrap();
    // The service says where it listens.
    let mut lines = BufReader::new(stderr).lines();
    let locator = loop {
        let line = lines.next().expect("service output").unwrap();
        if let Some(rest) = line.strip_prefix("planner service listening on ") {
            break rest
                .split(", ")
                .find(|l| l.starts_with("tcp/127.0.0.1:"))
                .expect("a loopback locator")
                .to_string();
        }
    };
    let rest =
        std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
    (serve, locator, rest)
}
