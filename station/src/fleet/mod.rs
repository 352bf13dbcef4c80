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
use std::path::{Path, PathBuf};

mod acl;
mod configs;

pub use acl::acl;
use configs::{
    bracket, client_config, listen_host, peer_config, router_config, team_address, TeamLink,
};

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
    // Each team's listener and the address and port its teammates reach it at.
    let mut listener_of: Vec<Option<(&str, String, u16)>> = vec![None; spec.teams.len()];
    for (v, addr) in &spec.team_hosts {
        let Some(t) = spec.teams.iter().position(|team| team.contains(v)) else {
            return Err(FleetError::Spec(format!(
                "--team-host {v}={addr}: `{v}` is not one of the vehicles"
            )));
        };
        let (host, port) = team_address(addr, spec.team_port)
            .map_err(|why| FleetError::Spec(format!("--team-host {v}={addr}: {why}")))?;
        if let Some((w, _, _)) = &listener_of[t] {
            return Err(FleetError::Spec(format!(
                "--team-host: `{w}` and `{v}` are of the same team; one vehicle of a team listens"
            )));
        }
        listener_of[t] = Some((v.as_str(), host, port));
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
        let listens = listener_of[t].as_ref().filter(|(w, _, _)| w == v);
        let c = match listens {
            Some((_, host, _)) => issue(v, std::slice::from_ref(host), true)?,
            None => issue(v, &[], false)?,
        };
        let link = listener_of[t].as_ref().map(|(w, host, port)| TeamLink {
            listener: w == v,
            to: format!("quic/{}:{port}", bracket(host)),
            listen: format!("quic/{}:{port}", bracket(listen_host(host))),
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

fn file(path: &str, contents: &str, secret: bool) -> FleetFile {
    FleetFile {
        path: PathBuf::from(path),
        contents: contents.to_string(),
        secret,
    }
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
}
