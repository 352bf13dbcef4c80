//! zenoh configuration from the common flags: mode, endpoints to connect to and to listen on.
//! Without a configuration file, multicast and gossip scouting are off (endpoints are always
//! given, and a session reaches only those) and a session opens without waiting for scouting.

/// Where a session connects and listens.
#[derive(Clone, Debug, Default)]
pub struct Endpoints {
    /// `peer`, `client` or `router`.
    pub mode: String,
    /// Endpoints to connect to (`tcp/127.0.0.1:7447`).
    pub connect: Vec<String>,
    /// Endpoints to listen on (`tcp/127.0.0.1:0` picks a free port).
    pub listen: Vec<String>,
}

/// The zenoh configuration for `e`, starting from `file` when given.
pub fn zenoh_config(
    e: &Endpoints,
    file: Option<&std::path::Path>,
) -> Result<zenoh::Config, String> {
    let mut c = match file {
        Some(f) => zenoh::Config::from_file(f).map_err(|err| format!("{}: {err}", f.display()))?,
        None => zenoh::Config::default(),
    };
    let json = |v: &[String]| serde_json_list(v);
    let set = |c: &mut zenoh::Config, k: &str, v: String| {
        c.insert_json5(k, &v)
            .map_err(|err| format!("zenoh config {k} = {v}: {err}"))
    };
    if !e.mode.is_empty() {
        set(&mut c, "mode", format!("\"{}\"", e.mode))?;
    }
    if !e.connect.is_empty() {
        // The file's endpoints are replaced, a team link's among them: say which are dropped.
        if let Some(f) = file {
            let had: Vec<String> = c
                .get_json("connect/endpoints")
                .ok()
                .and_then(|j| serde_json::from_str(&j).ok())
                .unwrap_or_default();
            let dropped: Vec<&String> = had.iter().filter(|h| !e.connect.contains(h)).collect();
            if !dropped.is_empty() {
                tracing::warn!(
                    file = %f.display(),
                    ?dropped,
                    given = ?e.connect,
                    "--connect replaces the configuration's endpoints: these are not connected (a team link among them is lost; give it with --connect too)"
                );
            }
        }
        set(&mut c, "connect/endpoints", json(&e.connect))?;
    }
    if !e.listen.is_empty() {
        set(&mut c, "listen/endpoints", json(&e.listen))?;
    }
    if c.get_json("transport/link/rx/max_message_size")
        .is_ok_and(|v| {
            v.parse::<u64>()
                .is_ok_and(|n| n > agcvg_shared::MAX_MESSAGE_BYTES as u64)
        })
    {
        // zenoh's default is 1 GiB: a message the runtime would refuse anyway.
        set(
            &mut c,
            "transport/link/rx/max_message_size",
            agcvg_shared::MAX_MESSAGE_BYTES.to_string(),
        )?;
    }
    if file.is_none() {
        set(&mut c, "scouting/multicast/enabled", "false".into())?;
        // Nor gossip: the links are the ones given (a peer that learnt its team mate's
        // listening address through the router would connect to it around a team link, as
        // the deployment's configuration files say too).
        set(&mut c, "scouting/gossip/enabled", "false".into())?;
        // Without multicast there is nothing to scout for: do not wait for it on open.
        set(&mut c, "scouting/delay", "0".into())?;
        // A peer gone (its agent restarted, the link cut) is tried again after 100 ms, then
        // at most every 500 ms. zenoh's default (1 s, doubling to 4 s) kept a restarted UGV
        // from its UAV up to 2 s after it listened again: at the chaos campaign's fast clocks,
        // hundreds of seconds of mission time lost at the next rendezvous.
        set(&mut c, "connect/retry", reconnect_json().to_string())?;
    }
    refuse_unsupported(&c)?;
    Ok(c)
}

/// How often a session tries an endpoint it lost (or never reached) again: first after
/// `.0` ms, then twice as long each time up to every `.1` ms. Built in without a configuration
/// file; `fleet init` writes it and the shipped `deploy/*.json5` say the same (tested).
pub const RECONNECT_MS: (u64, u64) = (100, 500);

/// [`RECONNECT_MS`] as zenoh's `connect/retry` block.
#[must_use]
pub fn reconnect_json() -> serde_json::Value {
    serde_json::json!({
        "period_init_ms": RECONNECT_MS.0,
        "period_max_ms": RECONNECT_MS.1,
        "period_increase_factor": 2,
    })
}

/// Why a `tls/` endpoint is refused: the mutual TLS of a fleet runs on zenoh's `quic/` link.
pub const TLS_UNSOUND: &str = "zenoh 1.10's tls/ link reads and writes one rustls connection from two tasks at once (eclipse-zenoh/zenoh#2557: memory corruption, seen here as an agent aborting), so this build does not include it; give the same address as quic/ (mutual TLS over QUIC, the same certificates and `transport/link/tls` settings, UDP instead of TCP)";

/// Refuses what this build of zenoh would not do, rather than let it be ignored or fail later
/// with a message about zenoh's insides: endpoints of another protocol than `tcp/` and `quic/`
/// (zenoh is built with `transport_tcp` and `transport_quic` only; `tls/` is named with its
/// reason, [`TLS_UNSOUND`]), and a user/password block (accepted by zenoh's parser, but this
/// build has no such authentication: the link would be open to anyone).
fn refuse_unsupported(c: &zenoh::Config) -> Result<(), String> {
    for key in ["connect/endpoints", "listen/endpoints"] {
        let Ok(text) = c.get_json(key) else { continue };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
        let lists: Vec<&serde_json::Value> = match &v {
            serde_json::Value::Object(per_mode) => per_mode.values().collect(),
            other => vec![other],
        };
        for e in lists.iter().filter_map(|l| l.as_array()).flatten() {
            let e = e.as_str().unwrap_or_default();
            if e.starts_with("tls/") {
                return Err(format!("{key}: `{e}`: {TLS_UNSOUND}"));
            }
            if !(e.starts_with("tcp/") || e.starts_with("quic/")) {
                return Err(format!(
                    "{key}: `{e}`: this build speaks tcp/ and quic/ only (zenoh is built with its TCP and QUIC transports alone)"
                ));
            }
        }
    }
    // Every authentication block (`usrpwd`, `pubkey`, any other): this build has none of
    // zenoh's authentication features, so zenoh would ignore the block and let anyone connect.
    // Mutual TLS (`transport/link/tls`) is how a fleet authenticates.
    let auth: serde_json::Value = c
        .get_json("transport/auth")
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    fn set_leaf(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::Null => false,
            serde_json::Value::Object(m) => m.values().any(set_leaf),
            _ => true,
        }
    }
    if let serde_json::Value::Object(blocks) = &auth {
        if let Some((name, _)) = blocks.iter().find(|(_, b)| set_leaf(b)) {
            return Err(format!(
                "transport/auth/{name} is set, but this build has no `{name}` authentication: zenoh would ignore it and let anyone connect, so it is refused (a fleet authenticates with mutual TLS: `agcvg-planner fleet init`)"
            ));
        }
    }
    Ok(())
}

/// Aborts a spawned task (and drops what it owns: a queryable, a subscriber) when dropped, so
/// a task never outlives the scope that started it, however that scope ends.
pub struct TaskGuard(pub tokio::task::JoinHandle<()>);

impl Drop for TaskGuard {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// What a get brought back: the replies that decode as `M` (with their keys) and those that do
/// not (with the reason).
pub struct Replies<M> {
    /// Decoded replies: key, message.
    pub ok: Vec<(String, M)>,
    /// Replies that did not decode: key, why.
    pub malformed: Vec<(String, agcvg_shared::WireError)>,
}

/// A warning said at most once a second, with how many like it were not said: a flood of bad
/// samples (from a faulty or rogue client) must not flood the log.
pub struct Throttle {
    last: std::sync::Mutex<Option<std::time::Instant>>,
    skipped: std::sync::atomic::AtomicU64,
}

impl Throttle {
    /// A throttle that lets the first warning through.
    pub const fn new() -> Throttle {
        Throttle {
            last: std::sync::Mutex::new(None),
            skipped: std::sync::atomic::AtomicU64::new(0),
        }
    }

    /// `Some(n)` when this warning is to be said (`n` like it were held back since the last
    /// one), `None` when it is held back.
    pub fn allow(&self) -> Option<u64> {
        use std::sync::atomic::Ordering;
        let now = std::time::Instant::now();
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if last.is_some_and(|t| now.duration_since(t) < std::time::Duration::from_secs(1)) {
            self.skipped.fetch_add(1, Ordering::Relaxed);
            return None;
        }
        *last = Some(now);
        Some(self.skipped.swap(0, Ordering::Relaxed))
    }
}

impl Default for Throttle {
    fn default() -> Self {
        Throttle::new()
    }
}

/// A zenoh error message without the source locations zenoh appends (` at /.../file.rs:123.`)
/// and the doubled blanks they leave: what an operator reads.
pub fn without_source_paths(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(i) = rest.find(" at /") {
        out.push_str(&rest[..i]);
        let tail = &rest[i + 4..];
        // The location ends at `.rs:<line>` and an optional full stop.
        match tail.find(".rs:") {
            Some(j) => {
                let after = &tail[j + 4..];
                let digits =
                    after.len() - after.trim_start_matches(|c: char| c.is_ascii_digit()).len();
                let after = &after[digits..];
                rest = after.strip_prefix('.').unwrap_or(after);
            }
            None => {
                out.push_str(&rest[i..]);
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Gets `key` (with `payload`, bytes and encoding, when given) and decodes every reply as `M`
/// (error replies are skipped). The one get-and-decode loop of the runtime.
pub async fn get_all<M: agcvg_shared::Message>(
    session: &zenoh::Session,
    key: &str,
    payload: Option<(Vec<u8>, String)>,
    timeout: std::time::Duration,
) -> Result<Replies<M>, String> {
    get_until(session, key, payload, timeout, |_: &M| false).await
}

/// As [`get_all`], but returns at the first reply `enough` accepts instead of waiting for the
/// query to end: a query that reaches its one answerer by two routes (a team link and the
/// router) may end only at its timeout, though the answer came within a round trip.
pub async fn get_until<M: agcvg_shared::Message>(
    session: &zenoh::Session,
    key: &str,
    payload: Option<(Vec<u8>, String)>,
    timeout: std::time::Duration,
    enough: impl Fn(&M) -> bool,
) -> Result<Replies<M>, String> {
    let get = session.get(key).timeout(timeout);
    let replies = match payload {
        Some((bytes, enc)) => get.payload(bytes).encoding(enc).await,
        None => get.await,
    }
    .map_err(|e| e.to_string())?;
    let mut out = Replies {
        ok: Vec::new(),
        malformed: Vec::new(),
    };
    while let Ok(reply) = replies.recv_async().await {
        let Ok(s) = reply.result() else { continue };
        let key = s.key_expr().to_string();
        match agcvg_shared::decode::<M>(&s.encoding().to_string(), &s.payload().to_bytes()) {
            Ok(m) => {
                let stop = enough(&m);
                out.ok.push((key, m));
                if stop {
                    break;
                }
            }
            Err(e) => out.malformed.push((key, e)),
        }
    }
    Ok(out)
}

fn serde_json_list(v: &[String]) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|s| format!("\"{}\"", s.replace('"', "")))
        .collect();
    format!("[{}]", items.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_this_build_cannot_do_is_refused() {
        let udp = Endpoints {
            connect: vec!["udp/127.0.0.1:7447".into()],
            ..Endpoints::default()
        };
        let e = zenoh_config(&udp, None).unwrap_err();
        assert!(
            e.contains("udp/127.0.0.1:7447") && e.contains("tcp/ and quic/ only"),
            "{e}"
        );
        let tls = Endpoints {
            connect: vec!["tls/127.0.0.1:7447".into()],
            ..Endpoints::default()
        };
        let e = zenoh_config(&tls, None).unwrap_err();
        assert!(
            e.contains("tls/127.0.0.1:7447") && e.contains("zenoh#2557") && e.contains("quic/"),
            "{e}"
        );
        let quic = Endpoints {
            connect: vec!["quic/127.0.0.1:7447".into()],
            ..Endpoints::default()
        };
        assert!(zenoh_config(&quic, None).is_ok());
        let dir = std::env::temp_dir().join(format!("agcvg-usrpwd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("router.json5");
        std::fs::write(
            &f,
            r#"{ mode: "router", transport: { auth: { usrpwd: { user: "gs", password: "secret" } } } }"#,
        )
        .unwrap();
        let e = zenoh_config(&Endpoints::default(), Some(&f)).unwrap_err();
        assert!(e.contains("usrpwd") && e.contains("refused"), "{e}");
        std::fs::write(
            &f,
            r#"{ mode: "router", transport: { auth: { pubkey: { key_size: 2048 } } } }"#,
        )
        .unwrap();
        let e = zenoh_config(&Endpoints::default(), Some(&f)).unwrap_err();
        assert!(e.contains("pubkey") && e.contains("refused"), "{e}");
        let fine = Endpoints {
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..Endpoints::default()
        };
        assert!(zenoh_config(&fine, None).is_ok());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn without_a_file_a_lost_peer_is_tried_again_within_half_a_second() {
        let e = Endpoints {
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..Endpoints::default()
        };
        let c = zenoh_config(&e, None).unwrap();
        let retry = retry_of(&c);
        assert_eq!(retry["period_init_ms"], 100, "{retry}");
        assert_eq!(retry["period_max_ms"], 500, "{retry}");
        // The shipped configurations say the same.
        for f in ["vehicle.json5", "ugv.json5", "uav.json5"] {
            let c = zenoh_config(&Endpoints::default(), Some(&deploy(f))).unwrap();
            assert_eq!(retry_of(&c), retry, "{f}");
        }
    }

    fn retry_of(c: &zenoh::Config) -> serde_json::Value {
        let v: serde_json::Value =
            serde_json::from_str(&c.get_json("connect/retry").unwrap()).unwrap();
        // Only what the shipped files set: zenoh fills in the rest.
        serde_json::json!({
            "period_init_ms": v["period_init_ms"],
            "period_max_ms": v["period_max_ms"],
            "period_increase_factor": v["period_increase_factor"],
        })
    }

    #[test]
    fn a_throttle_says_once_a_second_and_counts_the_rest() {
        let t = Throttle::new();
        assert_eq!(t.allow(), Some(0));
        for _ in 0..500 {
            assert_eq!(t.allow(), None);
        }
        *t.last.lock().unwrap() =
            Some(std::time::Instant::now() - std::time::Duration::from_secs(2));
        assert_eq!(t.allow(), Some(500));
    }

    #[test]
    fn zenoh_source_paths_are_cut() {
        let e = "Unable to connect to tcp/127.0.0.1:1! Can not create a new TCP link bound to tcp/127.0.0.1:1: [127.0.0.1:1: Connection refused (os error 111) at /root/.cargo/registry/src/x/zenoh-link-commons-1.10.2/src/tcp.rs:105.] at /root/.cargo/registry/src/x/zenoh-link-commons-1.10.2/src/tcp.rs:133. at /root/.cargo/registry/src/x/zenoh-link-tcp-1.10.2/src/unicast.rs:287.";
        assert_eq!(
            without_source_paths(e),
            "Unable to connect to tcp/127.0.0.1:1! Can not create a new TCP link bound to tcp/127.0.0.1:1: [127.0.0.1:1: Connection refused (os error 111)]"
        );
        assert_eq!(
            without_source_paths("Unable to connect to any of [Single(tcp/127.0.0.1:1)]!  at /r/zenoh-1.10.2/src/net/runtime/orchestrator.rs:447."),
            "Unable to connect to any of [Single(tcp/127.0.0.1:1)]!"
        );
        assert_eq!(without_source_paths("plain"), "plain");
    }
    use std::path::Path;

    fn deploy(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../deploy")
            .join(name)
    }

    /// The deployment files in the repository are zenoh 1.10 configurations (zenoh refuses
    /// unknown keys) with the roles README.md describes, and the command line still wins.
    #[test]
    fn the_deployment_configurations_load() {
        let gs =
            zenoh_config(&Endpoints::default(), Some(&deploy("ground-station.json5"))).unwrap();
        assert_eq!(gs.get_json("mode").unwrap(), "\"router\"");
        assert!(gs
            .get_json("listen/endpoints")
            .unwrap()
            .contains("0.0.0.0:7447"));
        let v = zenoh_config(&Endpoints::default(), Some(&deploy("vehicle.json5"))).unwrap();
        assert_eq!(v.get_json("mode").unwrap(), "\"client\"");
        assert!(v.get_json("connect/endpoints").unwrap().contains("7447"));
        assert_eq!(v.get_json("scouting/multicast/enabled").unwrap(), "false");
        let over = Endpoints {
            mode: String::new(),
            connect: vec!["tcp/10.0.0.2:7447".into()],
            listen: vec![],
        };
        let v = zenoh_config(&over, Some(&deploy("vehicle.json5"))).unwrap();
        assert!(v
            .get_json("connect/endpoints")
            .unwrap()
            .contains("10.0.0.2"));
        // The team link: the UGV listens for its UAV, the UAV connects to it and to the
        // ground station.
        let g = zenoh_config(&Endpoints::default(), Some(&deploy("ugv.json5"))).unwrap();
        assert_eq!(g.get_json("mode").unwrap(), "\"peer\"");
        assert!(g.get_json("listen/endpoints").unwrap().contains(":7448"));
        assert!(g.get_json("connect/endpoints").unwrap().contains(":7447"));
        let a = zenoh_config(&Endpoints::default(), Some(&deploy("uav.json5"))).unwrap();
        assert_eq!(a.get_json("mode").unwrap(), "\"peer\"");
        let to = a.get_json("connect/endpoints").unwrap();
        assert!(to.contains(":7447") && to.contains(":7448"), "{to}");
        assert!(
            zenoh_config(&Endpoints::default(), Some(Path::new("no/such.json5")))
                .unwrap_err()
                .contains("no/such.json5")
        );
    }
}
