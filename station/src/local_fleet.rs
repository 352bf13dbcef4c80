//! The fleet on this machine (`agcvg_agent::local`): what `serve` makes on first use when it is
//! given neither `--config` nor `--insecure`, so the quick start runs over mutual TLS with the
//! access control and signed segments, and nobody has to make certificates. The files are
//! `fleet init`'s, for the missions' teams, naming the ground station `127.0.0.1` and
//! `localhost`, under `~/.local/state/agcvg/<fleet>/fleet/`; `auto.json` beside them records
//! the teams and the port they were made for. A fleet made here is made again when the teams or
//! the port change (a new CA: agents read their files when they start); one made by `fleet
//! init` into that folder (no `auto.json`) is used as it is.
//!
//! Every team gets its team link (docs/runtime.md): its UGV's agent listens on `127.0.0.1`, on
//! the ground station's port plus one plus the team's index (a free port when the ground
//! station's is 0), and its UAV's connects to it as well as to the router, so a team finishes
//! its mission when the ground station is lost.

use crate::fleet::{fleet_files, write_fleet, FleetError, FleetSpec};
use std::path::PathBuf;

/// What [`ensure`] found or made.
#[derive(Debug)]
pub struct LocalFleet {
    /// The fleet's folder.
    pub dir: PathBuf,
    /// Whether its files were made now (else reused).
    pub made: bool,
}

impl LocalFleet {
    /// The ground station's router configuration.
    pub fn router_config(&self) -> PathBuf {
        self.dir.join("ground-station").join("zenoh.json5")
    }

    /// The mission signing key.
    pub fn signing_key(&self) -> PathBuf {
        self.dir.join("ground-station").join("mission-signing.key")
    }
}

/// The fleet `fleet` on this machine for `teams`, its ground station on `port`: reused when
/// it was made for the same teams and port (or by `fleet init`), made otherwise.
pub fn ensure(fleet: &str, teams: &[Vec<String>], port: u16) -> Result<LocalFleet, FleetError> {
    // The id names a folder: one key chunk, never a path.
    agcvg_shared::keys::check_id(fleet)?;
    let dir = agcvg_agent::local::fleet_dir(fleet);
    let marker = dir.join("auto.json");
    // `team_link`: a fleet made here before team links were is made again.
    let wanted = serde_json::json!({ "teams": teams, "port": port, "team_link": true });
    let gs = dir.join("ground-station").join("zenoh.json5");
    if gs.is_file() {
        let made_here = std::fs::read_to_string(&marker)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        match made_here {
            None if !marker.exists() => {
                return Ok(LocalFleet { dir, made: false });
            }
            Some(v) if v == wanted => return Ok(LocalFleet { dir, made: false }),
            _ => {
                tracing::warn!(dir = %dir.display(), "the fleet on this machine was made for other vehicles or another port: making it again (a new CA)")
            }
        }
    }
    let spec = FleetSpec {
        fleet: fleet.into(),
        teams: teams.to_vec(),
        hosts: vec!["127.0.0.1".into(), "localhost".into()],
        port,
        days: 365,
        team_hosts: team_links(teams, port)?,
        team_port: 7448,
        lease_ms: crate::fleet::DEFAULT_LEASE_MS,
    };
    let files = fleet_files(&spec)?;
    write_fleet(&dir, &files, true)?;
    let io = |source| FleetError::Io {
        path: marker.clone(),
        source,
    };
    crate::files::write_atomic(&marker, wanted.to_string().as_bytes()).map_err(io)?;
    Ok(LocalFleet { dir, made: true })
}

/// Each team's UGV (the second of its vehicles) listening for its UAV on loopback: on `port + 1
/// + t` for team `t`, or a port the system has free when that one is taken now or does not fit
/// (or `port` is 0: the ground station's own is only known once it listens).
fn team_links(teams: &[Vec<String>], port: u16) -> Result<Vec<(String, String)>, FleetError> {
    let mut links = Vec::new();
    for (t, team) in teams.iter().enumerate() {
        let Some(ugv) = team.get(1) else { continue };
        let fixed = (port != 0)
            .then(|| u16::try_from(t + 1).ok().and_then(|d| port.checked_add(d)))
            .flatten()
            .filter(|p| std::net::UdpSocket::bind(("127.0.0.1", *p)).is_ok());
        let p = match fixed {
            Some(p) => p,
            None => free_udp_port().map_err(|source| FleetError::Io {
                path: "127.0.0.1:0 (a free UDP port for a team link)".into(),
                source,
            })?,
        };
        links.push((ugv.clone(), format!("127.0.0.1:{p}")));
    }
    Ok(links)
}

/// A UDP port on loopback nobody uses now (the team link is QUIC, over UDP).
fn free_udp_port() -> std::io::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Made on first use, reused for the same teams and port, made again for others; a fleet
    /// `fleet init` wrote there is used as it is.
    #[test]
    fn made_once_reused_and_remade_when_the_teams_change() {
        let home = std::env::temp_dir().join(format!("agcvg-localfleet-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&home);
        // No other test of this crate reads XDG_STATE_HOME.
        std::env::set_var("XDG_STATE_HOME", &home);
        let team = vec![vec!["uav1".to_string(), "ugv1".to_string()]];
        let first = ensure("f", &team, 7447).unwrap();
        assert!(first.made && first.router_config().is_file() && first.signing_key().is_file());
        // The team link: the UGV listens on loopback, the UAV connects to it and to the router.
        let config =
            |v: &str| zenoh::Config::from_file(first.dir.join(v).join("zenoh.json5")).unwrap();
        let listen: Vec<String> =
            serde_json::from_str(&config("ugv1").get_json("listen/endpoints").unwrap()).unwrap();
        assert_eq!(listen.len(), 1);
        assert!(listen[0].starts_with("quic/127.0.0.1:"), "{listen:?}");
        let to = config("uav1").get_json("connect/endpoints").unwrap();
        assert!(
            to.contains("quic/127.0.0.1:7447") && to.contains(&listen[0]),
            "{to}"
        );
        let ca = std::fs::read(first.dir.join("ca/ca.pem")).unwrap();
        assert!(!ensure("f", &team, 7447).unwrap().made);
        assert_eq!(std::fs::read(first.dir.join("ca/ca.pem")).unwrap(), ca);
        let other = vec![vec!["uav2".to_string(), "ugv2".to_string()]];
        assert!(ensure("f", &other, 7447).unwrap().made);
        assert!(first.dir.join("uav2/zenoh.json5").is_file());
        std::fs::remove_file(first.dir.join("auto.json")).unwrap();
        assert!(
            !ensure("f", &team, 9999).unwrap().made,
            "fleet init's files are kept"
        );
        std::fs::remove_dir_all(&home).ok();
    }
}
