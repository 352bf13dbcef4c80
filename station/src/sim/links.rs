//! How a simulation's processes reach each other. By default as a deployment does: the run
//! makes a fleet of its own (`fleet init`'s files for its teams, in the run's folder: a CA, a
//! certificate per vehicle), its router listens on `quic/127.0.0.1:0` with mutual TLS and the
//! access control, and each agent connects with its vehicle's certificate; segments are signed
//! with the run's key. With `--insecure`, plain loopback TCP (the 300-team load test runs
//! secure: 600 handshakes over quic/ and an access control of 7,000 rules). Both carry [`SIM_ZENOH`]'s timings and the run's `--lease`.

use super::{SimError, SimOptions, Team};
use agcvg_agent::CommonArgs;
use std::path::PathBuf;

/// zenoh's timings for hundreds of processes on two cores: a process the scheduler starves for
/// seconds must not lose its transport (zenoh's lease is 10 s), its handshake (10 s to accept,
/// at most 100 pending) or its view of the routes (an interest not answered within 10 s leaves
/// a client's discovery incomplete for good: its puts and queries go nowhere, and its team's
/// rendezvous never ends). The lease is the run's `--lease` ([`SimOptions::lease`]).
const SIM_ZENOH: &[(&str, &str)] = &[
    ("transport/link/tx/keep_alive", "4"),
    ("transport/unicast/accept_timeout", "60000"),
    ("transport/unicast/open_timeout", "60000"),
    ("transport/unicast/accept_pending", "2000"),
    ("routing/interests/timeout", "120000"),
];

/// The run's fleet (secure runs).
fn fleet_dir() -> PathBuf {
    super::journal_dir().join("fleet")
}

/// The operator's configuration of a secure run (for `status --config`).
pub(crate) fn operator_config() -> PathBuf {
    fleet_dir().join("ground-station").join("operator.json5")
}

/// The zenoh configuration file agent `name` is started with (in this run's folder).
pub(crate) fn agent_config(opts: &SimOptions, name: &str) -> PathBuf {
    match opts.insecure {
        true => super::journal_dir().join("agent-zenoh.json5"),
        false => super::journal_dir().join(format!("{name}-zenoh.json5")),
    }
}

/// Writes the agents' configuration files and returns the router's configuration.
pub(crate) fn prepare(opts: &SimOptions, teams: &[Team]) -> Result<zenoh::Config, SimError> {
    let listeners = opts.listeners.max(1);
    let dir = super::journal_dir();
    std::fs::create_dir_all(&dir).map_err(|source| SimError::Io {
        path: dir.clone(),
        source,
    })?;
    if opts.insecure {
        let args = CommonArgs {
            listen: vec!["tcp/127.0.0.1:0".into(); listeners],
            ..CommonArgs::default()
        };
        let mut router = args.zenoh_config("router").map_err(SimError::Zenoh)?;
        for (k, v) in timings(opts) {
            router
                .insert_json5(k, &v)
                .map_err(|e| SimError::Zenoh(format!("zenoh config {k} = {v}: {e}")))?;
        }
        let agent = serde_json::json!({
            "mode": "client",
            "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false }, "delay": 0 },
        });
        write_config(&agent_config(opts, ""), agent, opts)?;
        return Ok(router);
    }
    let spec = crate::fleet::FleetSpec {
        fleet: opts.fleet.clone(),
        teams: teams
            .iter()
            .map(|t| t.plan.vehicles.iter().map(|v| v.id.clone()).collect())
            .collect(),
        hosts: vec!["127.0.0.1".into(), "localhost".into()],
        port: 0,
        days: 2,
        team_hosts: Vec::new(),
        team_port: 7448,
        lease_ms: crate::fleet::DEFAULT_LEASE_MS,
    };
    let files = crate::fleet::fleet_files(&spec)?;
    crate::fleet::write_fleet(&fleet_dir(), &files, true)?;
    for t in teams {
        for v in &t.plan.vehicles {
            let mut c = read_fleet_file(&fleet_dir().join(&v.id).join("zenoh.json5"))?;
            // Each agent gets `--connect` with the router's locator, known once it listens:
            // the file's own endpoint (port 0) is no link to keep (and the agent would warn
            // that `--connect` drops it).
            c["connect"]["endpoints"] = serde_json::json!([]);
            write_config(&agent_config(opts, &v.id), c, opts)?;
        }
    }
    let mut router = read_fleet_file(&fleet_dir().join("ground-station").join("zenoh.json5"))?;
    router["listen"]["endpoints"] = serde_json::json!(vec!["quic/127.0.0.1:0"; listeners]);
    with_timings(&mut router, opts);
    zenoh::Config::from_json5(&router.to_string())
        .map_err(|e| SimError::Zenoh(format!("the run's router configuration: {e}")))
}

/// A configuration `fleet init` wrote: its comment lines, then one JSON object.
fn read_fleet_file(path: &std::path::Path) -> Result<serde_json::Value, SimError> {
    let io = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let text = std::fs::read_to_string(path).map_err(io)?;
    let json: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    serde_json::from_str(&json).map_err(|e| {
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not the JSON fleet init writes: {e}"),
        ))
    })
}

/// [`SIM_ZENOH`] and the run's lease (ms), each a zenoh configuration key and its JSON value.
fn timings(opts: &SimOptions) -> Vec<(&'static str, String)> {
    let lease = (
        "transport/link/tx/lease",
        opts.lease.as_millis().to_string(),
    );
    SIM_ZENOH
        .iter()
        .map(|(k, v)| (*k, v.to_string()))
        .chain([lease])
        .collect()
}

/// [`timings`] set in the configuration `c`.
fn with_timings(c: &mut serde_json::Value, opts: &SimOptions) {
    for (k, v) in timings(opts) {
        let mut at = &mut *c;
        for part in k.split('/') {
            at = &mut at[part];
        }
        *at = serde_json::from_str(&v).expect("SIM_ZENOH values are JSON");
    }
}

/// An agent's configuration with [`SIM_ZENOH`], checked as zenoh reads it (a key it does not
/// know is an error here, not in 600 agents), written to `path`.
fn write_config(
    path: &std::path::Path,
    mut c: serde_json::Value,
    opts: &SimOptions,
) -> Result<(), SimError> {
    with_timings(&mut c, opts);
    zenoh::Config::from_json5(&c.to_string())
        .map_err(|e| SimError::Zenoh(format!("the agents' zenoh configuration: {e}")))?;
    crate::files::write_atomic(
        path,
        serde_json::to_string_pretty(&c).expect("JSON").as_bytes(),
    )
    .map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The planner service's zenoh router (on free loopback ports), and those ports' locators.
pub(crate) async fn open_router(
    config: zenoh::Config,
) -> Result<(zenoh::Session, Vec<String>), SimError> {
    let session = zenoh::open(config)
        .await
        .map_err(|e| SimError::Zenoh(agcvg_agent::without_source_paths(&e.to_string())))?;
    let locators: Vec<String> = session
        .info()
        .locators()
        .await
        .into_iter()
        .map(|l| l.to_string())
        .filter(|l| l.starts_with("tcp/127.0.0.1:") || l.starts_with("quic/127.0.0.1:"))
        .collect();
    if locators.is_empty() {
        return Err(SimError::Zenoh("the router has no loopback locator".into()));
    }
    Ok((session, locators))
}
