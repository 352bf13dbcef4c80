//! What the tests of a secure fleet share: `fleet init` into a folder, a client configuration
//! from its files, the replies to a get, and `serve` of a scenario over mutual TLS with the
//! fleet's signing key.

use std::path::Path;
use std::process::{Child, Command};
use std::time::Duration;

/// `fleet init` of `fleet` (vehicles uav1 and ugv1) into `dir`, with `extra` flags.
pub fn fleet_init_with(dir: &Path, fleet: &str, extra: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .args([
            "fleet",
            "init",
            "--fleet",
            fleet,
            "--vehicles",
            "uav1,ugv1",
            "--out",
        ])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The zenoh configuration `file` from `fleet init`, connected to `locator`.
pub fn config_of(file: &Path, locator: &str) -> zenoh::Config {
    let mut c = zenoh::Config::from_file(file).unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{locator}\"]"))
        .unwrap();
    c.insert_json5("connect/timeout_ms", "3000").unwrap();
    c.insert_json5("connect/exit_on_failure", "true").unwrap();
    c
}

/// Every sample answering a get on `key` within 1.5 s: (key, payload).
pub async fn replies(session: &zenoh::Session, key: &str) -> Vec<(String, Vec<u8>)> {
    let r = session
        .get(key)
        .timeout(Duration::from_millis(1500))
        .await
        .unwrap();
    let mut out = Vec::new();
    while let Ok(reply) = r.recv_async().await {
        if let Ok(s) = reply.result() {
            out.push((
                s.key_expr().to_string(),
                s.payload().to_bytes().into_owned(),
            ));
        }
    }
    out
}

/// `serve` of the shipped scenario `name` for the fleet `fleet init` wrote into `dir`: the
/// ground station's router on `quic/127.0.0.1:0` with its access control, segments signed,
/// its durable store in `state` (`none`: none), the record in `dir/executed.json`, with
/// `extra` flags. Returns the child, its locator and the rest of its standard error.
pub fn secure_serve(
    dir: &Path,
    fleet: &str,
    name: &str,
    state: &str,
    extra: &[&str],
) -> (Child, String, std::thread::JoinHandle<String>) {
    let gs = dir.join("ground-station");
    let config = gs.join("zenoh.json5");
    let key = gs.join("mission-signing.key");
    let mut flags = vec![
        "--config",
        config.to_str().unwrap(),
        "--signing-key",
        key.to_str().unwrap(),
        "--state",
        state,
    ];
    flags.extend_from_slice(extra);
    super::serve_with_log(
        &super::scenario(name),
        fleet,
        "quic/127.0.0.1:0",
        &dir.join("executed.json"),
        &flags,
    )
}

/// State number `k` of a flood from uav1 of field-trial-small: one the service takes for a
/// state of its mission (within the map and the mission's time, `dt` seconds after the last),
/// and different from every other.
pub fn flood_state(k: u64, dt: f64) -> agcvg_shared::VehicleState {
    use agcvg_shared::{Mode, Phase, TrackPoint};
    let t = 1.0 + k as f64 * dt;
    agcvg_shared::VehicleState {
        mission: "field-trial-small".into(),
        vehicle: "uav1".into(),
        completed: 0,
        point: None,
        t,
        x: 1.0,
        y: 1.0,
        mode: Mode::Docked,
        battery: 48.0,
        margin: None,
        phase: Phase::Executing,
        delay: 0.0,
        executed: vec![TrackPoint {
            t,
            x: 1.0,
            y: 1.0,
            mode: Mode::Docked,
        }],
        rendezvous: vec![],
        start_ms: None,
        commands: Vec::new(),
    }
}

/// A secure agent for `v` on `clock`: its vehicle's configuration from `dir`, its standard
/// error appended to `dir/<v>.log`.
pub fn secure_agent(
    dir: &Path,
    locator: &str,
    fleet: &str,
    v: &str,
    clock: &str,
) -> std::process::Child {
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join(format!("{v}.log")))
        .unwrap();
    super::agent_cmd(locator, fleet, v, clock)
        .arg("--config")
        .arg(dir.join(v).join("zenoh.json5"))
        .stdout(std::process::Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap()
}

/// Both agents of a `fleet_init_with` fleet (uav1 and ugv1) as [`secure_agent`]s on `clock`.
pub fn secure_agents(
    dir: &std::path::Path,
    locator: &str,
    fleet: &str,
    clock: &str,
) -> Vec<std::process::Child> {
    ["uav1", "ugv1"]
        .into_iter()
        .map(|v| secure_agent(dir, locator, fleet, v, clock))
        .collect()
}
