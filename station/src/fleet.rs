//! A fleet's credentials and zenoh configurations (`agcvg-planner fleet init`, docs/security.md):
//! a certificate authority, a certificate and key for the ground station and for each vehicle
//! (the certificate's common name is the vehicle id), the ground station's mission signing key,
//! and the zenoh configurations: the ground station's router with mutual TLS and access control
//! (`default_permission: deny`, one policy per vehicle), and each vehicle's client, every
//! credential inline so one file is all a vehicle needs.

use agcvg_agent::security::Signer;
use agcvg_shared::keys::{check_id, BadId};
use base64::Engine;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose, SanType,
};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The common name of the ground station's certificate (its ACL subject).
pub const GROUND_STATION: &str = "ground-station";

/// The largest zenoh message the fleet's sessions accept, bytes (`max_message_size`): a
/// mission's largest segment is a few hundred kilobytes.
pub const MAX_MESSAGE: u64 = agcvg_shared::MAX_MESSAGE_BYTES as u64;

/// What to make.
#[derive(Clone, Debug)]
pub struct FleetSpec {
    /// Fleet id (one key chunk).
    pub fleet: String,
    /// Teams: each a list of vehicle ids that meet each other (a UAV and its UGV). Vehicles of
    /// a team may query each other's rendezvous, read each other's states and segments.
    pub teams: Vec<Vec<String>>,
    /// Names and addresses the ground station is reached at (the certificate's subject
    /// alternative names; vehicles check the one they connect to).
    pub hosts: Vec<String>,
    /// The ground station's port.
    pub port: u16,
    /// How long the certificates are valid, days from today.
    pub days: u32,
    /// The team links (docs/runtime.md): a vehicle named here, at the address given, listens
    /// for the other vehicles of its team, which connect to it as well as to the ground
    /// station; all of them are then zenoh peers. At most one per team.
    pub team_hosts: Vec<(String, String)>,
    /// The port a team link listens on.
    pub team_port: u16,
    /// The links' lease, milliseconds: a link that has carried nothing for this long is
    /// closed (keep-alives go at a quarter of it). Over `quic/` (UDP: nothing says a vehicle
    /// has died or gone out of range) this is how soon its peers see it gone.
    pub lease_ms: u64,
}

/// The lease of [`FleetSpec::lease_ms`] unless told otherwise: a vehicle gone is seen within
/// 5 s; a radio that drops out for less keeps its links.
pub const DEFAULT_LEASE_MS: u64 = 5000;

/// Why the fleet's files could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// An id is not a key chunk.
    #[error(transparent)]
    BadId(#[from] BadId),
    /// What was asked makes no fleet.
    #[error("{0}")]
    Spec(String),
    /// The certificate library refused.
    #[error("certificate: {0}")]
    Cert(#[from] rcgen::Error),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// One file to write: path inside the output folder, contents, and whether it is secret (a
/// private key: written readable by its owner only).
#[derive(Clone, Debug)]
pub struct FleetFile {
    /// Relative path.
    pub path: PathBuf,
    /// Contents.
    pub contents: String,
    /// A private key.
    pub secret: bool,
}

/// A certificate and its key, PEM.
struct Credential {
    cert: String,
    key: String,
}

fn b64(s: &str) -> String {
    base64::engine::general_purpose::STANDARD.encode(s.as_bytes())
}

/// Today's date (UTC) as (year, month, day), from the system clock.
fn today() -> (i32, u8, u8) {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    civil_from_days((secs / 86_400) as i64)
}

/// The proleptic Gregorian date of a day count since 1970-01-01.
fn civil_from_days(z: i64) -> (i32, u8, u8) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    ((if m <= 2 { y + 1 } else { y }) as i32, m, d)
}

fn validity(p: &mut CertificateParams, days: u32) {
    let (y, m, d) = today();
    // From yesterday (clocks of vehicles in the field drift), for `days` days.
    let start = rcgen::date_time_ymd(y, m, d) - std::time::Duration::from_secs(86_400);
    p.not_before = start;
    p.not_after = start + std::time::Duration::from_secs(86_400 * (u64::from(days) + 1));
}

/// Every file of the fleet, made in memory (nothing written).
pub fn fleet_files(spec: &FleetSpec) -> Result<Vec<FleetFile>, FleetError> {
    check_id(&spec.fleet)?;
    let mut vehicles: Vec<&str> = Vec::new();
    for team in &spec.teams {
        if team.is_empty() {
            return Err(FleetError::Spec("a team with no vehicle".into()));
        }
        for v in team {
            check_id(v)?;
            if v == GROUND_STATION {
                return Err(FleetError::Spec(format!(
                    "`{GROUND_STATION}` is the ground station's name, not a vehicle id"
                )));
            }
            if vehicles.contains(&v.as_str()) {
                return Err(FleetError::Spec(format!("vehicle `{v}` is named twice")));
            }
            vehicles.push(v);
        }
    }
    if vehicles.is_empty() {
        return Err(FleetError::Spec(
            "no vehicles (--vehicles uav1,ugv1)".into(),
        ));
    }
    if spec.hosts.is_empty() {
        return Err(FleetError::Spec(
            "the ground station needs at least one host name or address (--host)".into(),
        ));
    }
    if spec.days == 0 {
        return Err(FleetError::Spec("--days must be at least 1".into()));
    }
    // Each team's listener and the address its teammates reach it at.
    let mut listener_of: Vec<Option<(&str, &str)>> = vec![None; spec.teams.len()];
    for (v, addr) in &spec.team_hosts {
        let Some(t) = spec.teams.iter().position(|team| team.contains(v)) else {
            return Err(FleetError::Spec(format!(
                "--team-host {v}={addr}: `{v}` is not one of the vehicles"
            )));
        };
        if addr.trim().is_empty() || addr.contains(['/', ' ']) {
            return Err(FleetError::Spec(format!(
                "--team-host {v}={addr}: not a host name or address"
            )));
        }
        if let Some((w, _)) = listener_of[t] {
            return Err(FleetError::Spec(format!(
                "--team-host: `{w}` and `{v}` are of the same team; one vehicle of a team listens"
            )));
        }
        listener_of[t] = Some((v.as_str(), addr.as_str()));
    }

    let ca_key = KeyPair::generate()?;
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.distinguished_name
        .push(DnType::CommonName, format!("agcvg fleet {} CA", spec.fleet));
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    validity(&mut ca, spec.days);
    let ca_pem_key = ca_key.serialize_pem();
    let ca = CertifiedIssuer::self_signed(ca, ca_key)?;
    let ca_pem = ca.pem();

    let issue = |cn: &str, sans: &[String], server: bool| -> Result<Credential, FleetError> {
        let key = KeyPair::generate()?;
        let mut p = CertificateParams::new(Vec::<String>::new())?;
        p.distinguished_name.push(DnType::CommonName, cn);
        for h in sans {
            p.subject_alt_names
                .push(match h.parse::<std::net::IpAddr>() {
                    Ok(ip) => SanType::IpAddress(ip),
                    Err(_) => SanType::DnsName(h.clone().try_into()?),
                });
        }
        p.key_usages = vec![
            KeyUsagePurpose::DigitalSignature,
            KeyUsagePurpose::KeyEncipherment,
        ];
        p.extended_key_usages = if server {
            vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ]
        } else {
            vec![ExtendedKeyUsagePurpose::ClientAuth]
        };
        validity(&mut p, spec.days);
        let cert = p.signed_by(&key, &ca)?;
        Ok(Credential {
            cert: cert.pem(),
            key: key.serialize_pem(),
        })
    };

    let signer = Signer::generate();
    let public = signer.verifier().to_text();
    let gs = issue(GROUND_STATION, &spec.hosts, true)?;
    let endpoint = format!("quic/{}:{}", bracket(&spec.hosts[0]), spec.port);

    let mut files = vec![
        file("ca/ca.pem", &ca_pem, false),
        file("ca/ca.key", &ca_pem_key, true),
        file("ground-station/ca.pem", &ca_pem, false),
        file("ground-station/cert.pem", &gs.cert, false),
        file("ground-station/key.pem", &gs.key, true),
        file("ground-station/mission-signing.key", &signer.to_pem(), true),
        file("ground-station/mission.pub", &format!("{public}\n"), false),
        file(
            "ground-station/zenoh.json5",
            &router_config(spec, &ca_pem, &gs),
            true,
        ),
        file(
            "ground-station/operator.json5",
            &client_config(
                spec,
                &endpoint,
                &ca_pem,
                &gs,
                GROUND_STATION,
                &public,
                "an operator's tools on the ground station's side (status, dashboards): the ground station's certificate, every permission",
            ),
            true,
        ),
    ];
    for v in &vehicles {
        let t = spec
            .teams
            .iter()
            .position(|team| team.iter().any(|w| w == v))
            .expect("a vehicle of a team");
        // The team link's listener is a TLS server too: its certificate names its address.
        let listens = listener_of[t].filter(|(w, _)| w == v);
        let c = match listens {
            Some((_, addr)) => issue(v, &[addr.to_string()], true)?,
            None => issue(v, &[], false)?,
        };
        let link = listener_of[t].map(|(w, addr)| TeamLink {
            listener: w == *v,
            to: format!("quic/{}:{}", bracket(addr), spec.team_port),
            team: &spec.teams[t],
        });
        files.push(file(&format!("{v}/ca.pem"), &ca_pem, false));
        files.push(file(&format!("{v}/cert.pem"), &c.cert, false));
        files.push(file(&format!("{v}/key.pem"), &c.key, true));
        files.push(file(
            &format!("{v}/mission.pub"),
            &format!("{public}\n"),
            false,
        ));
        files.push(file(
            &format!("{v}/zenoh.json5"),
            &match link {
                Some(link) => peer_config(spec, &endpoint, &ca_pem, &c, v, &public, &link),
                None => client_config(
                    spec,
                    &endpoint,
                    &ca_pem,
                    &c,
                    v,
                    &public,
                    "the vehicle's onboard computer: a client of the ground station's router over mutual TLS",
                ),
            },
            true,
        ));
    }
    Ok(files)
}

/// A vehicle's side of its team's link.
struct TeamLink<'a> {
    /// This vehicle listens (the UGV); otherwise it connects to `to`.
    listener: bool,
    /// The listener's endpoint.
    to: String,
    /// The team's vehicles.
    team: &'a [String],
}

/// A vehicle of a team with a team link: a zenoh peer connected to the ground station's router
/// over mutual TLS, and either listening for its teammates (with access control: the ground
/// station may do anything, each teammate what the router lets it do) or connected to the
/// listener too.
fn peer_config(
    spec: &FleetSpec,
    endpoint: &str,
    ca: &str,
    own: &Credential,
    who: &str,
    mission_key: &str,
    link: &TeamLink,
) -> String {
    let mut connect = vec![endpoint.to_string()];
    if !link.listener {
        connect.push(link.to.clone());
    }
    let mut c = vehicle_json(spec, &connect, ca, own, who, mission_key);
    c["mode"] = json!("peer");
    c["scouting"]["gossip"] = json!({ "enabled": false });
    let role = if link.listener {
        let tls = &mut c["transport"]["link"]["tls"];
        tls["listen_certificate_base64"] = json!(b64(&own.cert));
        tls["listen_private_key_base64"] = json!(b64(&own.key));
        tls["close_link_on_expiration"] = json!(true);
        c["listen"] = json!({
            "endpoints": [format!("quic/0.0.0.0:{}", spec.team_port)],
            "exit_on_failure": true,
        });
        c["access_control"] = acl(&spec.fleet, &[link.team.to_vec()]);
        format!(
            "the vehicle's onboard computer: a peer connected to the ground station's router and listening for its team on {} (mutual TLS, access control)",
            link.to
        )
    } else {
        format!(
            "the vehicle's onboard computer: a peer connected to the ground station's router and to its team's link at {} (mutual TLS)",
            link.to
        )
    };
    vehicle_file(
        spec,
        who,
        &role,
        "the addresses in connect.endpoints if the ground station or the team's listener is reached at another name (the ground station's certificate names",
        &c,
    )
}

/// A vehicle's (or operator's) configuration file: a comment saying what it is, and `c`.
fn vehicle_file(spec: &FleetSpec, who: &str, role: &str, replace: &str, c: &Value) -> String {
    format!(
        "// zenoh configuration of `{who}` in fleet `{}` (made by `agcvg-planner fleet init`): {role}.\n\
         // It holds {who}'s private key and the fleet's public mission key; replace {replace}:\n\
         // {}).\n\
         //\n\
         //   agcvg-agent --config {who}/zenoh.json5 --fleet {} --vehicle {who} --clock real\n\
         {}\n",
        spec.fleet,
        spec.hosts.join(", "),
        spec.fleet,
        serde_json::to_string_pretty(c).expect("json")
    )
}

fn bracket(host: &str) -> String {
    match host.parse::<std::net::IpAddr>() {
        Ok(std::net::IpAddr::V6(_)) => format!("[{host}]"),
        _ => host.to_string(),
    }
}

fn file(path: &str, contents: &str, secret: bool) -> FleetFile {
    FleetFile {
        path: PathBuf::from(path),
        contents: contents.to_string(),
        secret,
    }
}

/// The ground station's router: mutual TLS only, access control with `default_permission:
/// deny` and the policies of [`acl`].
fn router_config(spec: &FleetSpec, ca: &str, gs: &Credential) -> String {
    let c = json!({
        "mode": "router",
        "listen": {
            "endpoints": [format!("quic/0.0.0.0:{}", spec.port)],
            "exit_on_failure": true,
        },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": { "link": {
            "tx": { "lease": spec.lease_ms, "keep_alive": 4 },
            "rx": { "max_message_size": MAX_MESSAGE },
            "tls": {
                "root_ca_certificate_base64": b64(ca),
                "listen_certificate_base64": b64(&gs.cert),
                "listen_private_key_base64": b64(&gs.key),
                "enable_mtls": true,
                "verify_name_on_connect": true,
                "close_link_on_expiration": true,
            },
        } },
        "access_control": acl(&spec.fleet, &spec.teams),
        "metadata": { "agcvg": { "fleet": spec.fleet, "role": GROUND_STATION } },
    });
    format!(
        "// zenoh configuration of fleet `{}`'s ground station (made by `agcvg-planner fleet init`):\n\
         // the planner service is the fleet's router; vehicles connect over mutual TLS, each with\n\
         // its own certificate, and the access control below gives each only what its agent needs.\n\
         // This file holds the ground station's private key: keep it on the ground station.\n\
         //\n\
         //   agcvg-planner serve --config ground-station/zenoh.json5 \\\n\
         //       --signing-key ground-station/mission-signing.key --fleet {} --mission SCENARIO\n\
         {}\n",
        spec.fleet,
        spec.fleet,
        serde_json::to_string_pretty(&c).expect("json")
    )
}

/// A client connecting to `connect` over mutual TLS with `own` credentials, retrying for ever,
/// with `who`'s identity and the fleet's mission key in its metadata.
fn vehicle_json(
    spec: &FleetSpec,
    connect: &[String],
    ca: &str,
    own: &Credential,
    who: &str,
    mission_key: &str,
) -> Value {
    json!({
        "mode": "client",
        "connect": {
            "endpoints": connect,
            "timeout_ms": -1,
            "exit_on_failure": false,
            "retry": agcvg_agent::reconnect_json(),
        },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "link": {
            "tx": { "lease": spec.lease_ms, "keep_alive": 4 },
            "rx": { "max_message_size": MAX_MESSAGE },
            "tls": {
                "root_ca_certificate_base64": b64(ca),
                "connect_certificate_base64": b64(&own.cert),
                "connect_private_key_base64": b64(&own.key),
                "enable_mtls": true,
                "verify_name_on_connect": true,
            },
        } },
        "metadata": { "agcvg": { "fleet": spec.fleet, "vehicle": who, "mission_key": mission_key } },
    })
}

/// A client of the ground station's router (a vehicle, or an operator's tools).
fn client_config(
    spec: &FleetSpec,
    endpoint: &str,
    ca: &str,
    own: &Credential,
    who: &str,
    mission_key: &str,
    role: &str,
) -> String {
    let c = vehicle_json(spec, &[endpoint.to_string()], ca, own, who, mission_key);
    vehicle_file(
        spec,
        who,
        role,
        "the address in connect.endpoints if the ground station is reached at another name (its certificate names",
        &c,
    )
}

/// Every message type zenoh's access control knows.
const ALL: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
];

/// The access control of the ground station's router: `default_permission: deny`; the ground
/// station (by its certificate's common name) may do anything under `agcvg/<fleet>/`; vehicle
/// V (by its common name) may put only its own state, declare only its own rendezvous (and
/// journal) queryable and reply there, hold only its own liveliness token, take in its own
/// segments, read its own stored state, and query its team peers' rendezvous, states and
/// segments; everything the router sends V is limited to the same keys.
pub fn acl(fleet: &str, teams: &[Vec<String>]) -> Value {
    let k = |rest: String| format!("agcvg/{fleet}/{rest}");
    let mut rules = vec![json!({
        "id": "ground-station",
        "messages": ALL,
        "flows": ["ingress", "egress"],
        "permission": "allow",
        "key_exprs": [k("**".into())],
    })];
    let mut subjects = vec![json!({
        "id": "ground-station",
        "cert_common_names": [GROUND_STATION],
    })];
    let mut policies = vec![json!({
        "id": "ground-station",
        "rules": ["ground-station"],
        "subjects": ["ground-station"],
    })];
    for team in teams {
        for v in team {
            let peers: Vec<&String> = team.iter().filter(|p| *p != v).collect();
            let own_segments = k(format!("mission/*/segment/{v}/*"));
            let own_state = k(format!("vehicle/{v}/state"));
            let own_answers = vec![
                k(format!("vehicle/{v}/rendezvous")),
                k(format!("vehicle/{v}/journal")),
            ];
            let mut alive = vec![k(format!("alive/{v}")), k("alive/planner".into())];
            let mut peer_states = Vec::new();
            // Every mission's roster too: an agent for a vehicle no mission names says so.
            let mut asked = vec![
                own_segments.clone(),
                own_state.clone(),
                k("mission/*/vehicles".into()),
            ];
            for p in &peers {
                alive.push(k(format!("alive/{p}")));
                alive.push(k(format!("seen/{p}")));
                peer_states.push(k(format!("vehicle/{p}/state")));
                asked.push(k(format!("mission/*/segment/{p}/*")));
                asked.push(k(format!("vehicle/{p}/state")));
                asked.push(k(format!("vehicle/{p}/rendezvous")));
                asked.push(k(format!("vehicle/{p}/journal")));
            }
            let mut subscribed = vec![own_segments.clone()];
            subscribed.extend(peer_states.iter().cloned());
            let mut delivered = vec![own_segments.clone()];
            delivered.extend(peer_states.iter().cloned());
            let mut replied = asked.clone();
            replied.extend(alive.iter().cloned());
            let groups: Vec<(&str, Vec<&str>, &str, Vec<String>)> = vec![
                ("put", vec!["put"], "ingress", vec![own_state.clone()]),
                (
                    "subscribe",
                    vec!["declare_subscriber"],
                    "ingress",
                    subscribed,
                ),
                ("query", vec!["query"], "ingress", asked.clone()),
                (
                    "answer",
                    vec!["declare_queryable", "reply"],
                    "ingress",
                    own_answers.clone(),
                ),
                (
                    "token",
                    vec!["liveliness_token"],
                    "ingress",
                    vec![k(format!("alive/{v}"))],
                ),
                (
                    "watch",
                    vec!["liveliness_query", "declare_liveliness_subscriber"],
                    "ingress",
                    alive.clone(),
                ),
                ("deliver", vec!["put"], "egress", delivered),
                ("replies", vec!["reply"], "egress", replied),
                (
                    "subscribers",
                    vec!["declare_subscriber"],
                    "egress",
                    vec![own_state.clone()],
                ),
                ("queryables", vec!["declare_queryable"], "egress", asked),
                ("queries", vec!["query"], "egress", own_answers),
                ("tokens", vec!["liveliness_token"], "egress", alive),
            ];
            let mut ids = Vec::new();
            for (name, messages, flow, keys) in groups {
                let id = format!("{v}-{name}");
                rules.push(json!({
                    "id": id,
                    "messages": messages,
                    "flows": [flow],
                    "permission": "allow",
                    "key_exprs": keys,
                }));
                ids.push(id);
            }
            subjects.push(json!({ "id": v, "cert_common_names": [v] }));
            policies.push(json!({ "id": v, "rules": ids, "subjects": [v] }));
        }
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Writes `files` under `dir` (made if missing). Refuses a folder that already holds any of
/// them, unless `force`: a fleet's CA is not replaced by accident. Private keys are readable
/// by their owner only.
pub fn write_fleet(dir: &Path, files: &[FleetFile], force: bool) -> Result<(), FleetError> {
    if !force {
        if let Some(f) = files.iter().find(|f| dir.join(&f.path).exists()) {
            return Err(FleetError::Spec(format!(
                "{} exists: a fleet is already there (--force replaces it, and with it the fleet's CA)",
                dir.join(&f.path).display()
            )));
        }
    }
    for f in files {
        let path = dir.join(&f.path);
        let io = |source| FleetError::Io {
            path: path.clone(),
            source,
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        // Never through a symlink: remove what is there, then create.
        if std::fs::symlink_metadata(&path).is_ok() {
            std::fs::remove_file(&path).map_err(io)?;
        }
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            opts.mode(if f.secret { 0o600 } else { 0o644 });
        }
        use std::io::Write;
        let mut out = opts.open(&path).map_err(io)?;
        out.write_all(f.contents.as_bytes()).map_err(io)?;
        out.sync_all().map_err(io)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn days_convert_to_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_801), (2026, 12, 14));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    fn spec() -> FleetSpec {
        FleetSpec {
            fleet: "f1".into(),
            teams: vec![vec!["uav1".into(), "ugv1".into()]],
            hosts: vec!["127.0.0.1".into(), "localhost".into()],
            port: 7447,
            days: 30,
            team_hosts: vec![],
            team_port: 7448,
            lease_ms: DEFAULT_LEASE_MS,
        }
    }

    #[test]
    fn a_fleet_has_its_files_and_its_configurations_load() {
        let files = fleet_files(&spec()).unwrap();
        let names: Vec<String> = files.iter().map(|f| f.path.display().to_string()).collect();
        for want in [
            "ca/ca.pem",
            "ground-station/zenoh.json5",
            "ground-station/mission-signing.key",
            "uav1/zenoh.json5",
            "ugv1/key.pem",
        ] {
            assert!(names.iter().any(|n| n == want), "{want} in {names:?}");
        }
        for f in files
            .iter()
            .filter(|f| f.path.extension() == Some("json5".as_ref()))
        {
            let c = zenoh::Config::from_json5(&f.contents)
                .unwrap_or_else(|e| panic!("{}: {e}", f.path.display()));
            assert!(
                agcvg_agent::security::tls_configured(&c),
                "{}",
                f.path.display()
            );
        }
        let uav = files
            .iter()
            .find(|f| f.path == Path::new("uav1/zenoh.json5"))
            .unwrap();
        let c = zenoh::Config::from_json5(&uav.contents).unwrap();
        assert!(agcvg_agent::security::Verifier::from_config(&c)
            .unwrap()
            .is_some());
        assert!(files
            .iter()
            .filter(|f| f.secret)
            .all(|f| f.path.ends_with("key.pem")
                || f.path.ends_with("ca.key")
                || f.path.ends_with("mission-signing.key")
                || f.path.extension() == Some("json5".as_ref())));
    }

    #[test]
    fn bad_fleets_are_refused() {
        let mut s = spec();
        s.teams = vec![vec!["uav1".into(), "uav1".into()]];
        assert!(fleet_files(&s).unwrap_err().to_string().contains("twice"));
        let mut s = spec();
        s.teams = vec![vec!["a/b".into()]];
        assert!(fleet_files(&s).is_err());
        let mut s = spec();
        s.hosts.clear();
        assert!(fleet_files(&s).unwrap_err().to_string().contains("--host"));
        let mut s = spec();
        s.team_hosts = vec![("ugv9".into(), "10.0.0.2".into())];
        assert!(fleet_files(&s)
            .unwrap_err()
            .to_string()
            .contains("not one of the vehicles"));
        let mut s = spec();
        s.team_hosts = vec![
            ("ugv1".into(), "10.0.0.2".into()),
            ("uav1".into(), "10.0.0.3".into()),
        ];
        assert!(fleet_files(&s)
            .unwrap_err()
            .to_string()
            .contains("same team"));
    }

    /// With a team link the team's vehicles are peers: the listener (its certificate naming
    /// its address) listens over mutual TLS behind its own access control, the other connects
    /// to it and to the ground station; a team without one keeps its clients.
    #[test]
    fn a_team_link_makes_the_team_peers() {
        let mut s = spec();
        s.teams.push(vec!["uav2".into(), "ugv2".into()]);
        s.team_hosts = vec![("ugv1".into(), "10.0.0.21".into())];
        s.team_port = 7450;
        let files = fleet_files(&s).unwrap();
        let config = |v: &str| {
            let f = files
                .iter()
                .find(|f| f.path == Path::new(v).join("zenoh.json5"))
                .unwrap();
            zenoh::Config::from_json5(&f.contents).unwrap()
        };
        let ugv = config("ugv1");
        assert_eq!(ugv.get_json("mode").unwrap(), "\"peer\"");
        assert!(ugv
            .get_json("listen/endpoints")
            .unwrap()
            .contains("quic/0.0.0.0:7450"));
        assert_eq!(ugv.get_json("access_control/enabled").unwrap(), "true");
        assert_eq!(
            ugv.get_json("access_control/default_permission").unwrap(),
            "\"deny\""
        );
        assert!(agcvg_agent::security::tls_configured(&ugv));
        let uav = config("uav1");
        assert_eq!(uav.get_json("mode").unwrap(), "\"peer\"");
        let to = uav.get_json("connect/endpoints").unwrap();
        assert!(
            to.contains("quic/127.0.0.1:7447") && to.contains("quic/10.0.0.21:7450"),
            "{to}"
        );
        assert_eq!(config("uav2").get_json("mode").unwrap(), "\"client\"");
        // The listener's certificate names the address its teammate checks.
        let cert = &files
            .iter()
            .find(|f| f.path == Path::new("ugv1/cert.pem"))
            .unwrap()
            .contents;
        let der = der_of(cert);
        assert!(
            der.windows(4).any(|w| w == [10, 0, 0, 21]),
            "the address is not in ugv1's certificate"
        );
    }

    /// The DER bytes of a PEM certificate.
    fn der_of(pem: &str) -> Vec<u8> {
        let body: String = pem.lines().filter(|l| !l.starts_with("-----")).collect();
        base64::engine::general_purpose::STANDARD
            .decode(body)
            .unwrap()
    }

    #[test]
    fn a_vehicle_may_only_put_its_own_state() {
        let acl = acl("f1", &[vec!["uav1".into(), "ugv1".into()]]);
        assert_eq!(acl["default_permission"], "deny");
        let rule = acl["rules"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["id"] == "uav1-put")
            .unwrap();
        assert_eq!(rule["key_exprs"], json!(["agcvg/f1/vehicle/uav1/state"]));
        assert_eq!(rule["flows"], json!(["ingress"]));
    }
}
