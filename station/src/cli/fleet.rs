//! `fleet init`: a fleet's credentials and zenoh configurations.

use agcvg_station::fleet::{fleet_files, write_fleet, FleetSpec};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// A fleet's security: certificates, the mission signing key, and zenoh configurations with
/// mutual TLS and access control (docs/security.md).
#[derive(clap::Args)]
pub struct FleetArgs {
    #[command(subcommand)]
    command: FleetCommand,
}

#[derive(clap::Subcommand)]
enum FleetCommand {
    Init(InitArgs),
}

/// Make a fleet's CA, a certificate and key for the ground station and each vehicle (common
/// name: the vehicle id), the mission signing key, and the zenoh configurations: the ground
/// station's router (mutual TLS, access control with default deny and one policy per vehicle)
/// and one client file per vehicle with its credentials inline, ready to copy onto it.
///
/// Writes DIR/ca/ (the CA: keep ca.key off the vehicles), DIR/ground-station/ (zenoh.json5,
/// operator.json5 for status and dashboards, mission-signing.key) and DIR/<vehicle>/
/// (zenoh.json5, with the fleet's public mission key in its metadata).
#[derive(clap::Args)]
struct InitArgs {
    /// Fleet id.
    #[arg(long)]
    fleet: String,
    /// The vehicles of one team, comma-separated (a UAV and the UGV it lands on); repeat the
    /// flag for more teams. Vehicles of a team may query each other's rendezvous.
    #[arg(long, required = true, value_name = "ID,ID")]
    vehicles: Vec<Team>,
    /// Where to write the files.
    #[arg(long)]
    out: PathBuf,
    /// A name or address the vehicles reach the ground station at (repeatable; the first is
    /// written in the vehicles' configurations). Its certificate names all of them.
    #[arg(long = "host", default_values_t = ["127.0.0.1".to_string(), "localhost".to_string()])]
    hosts: Vec<String>,
    /// The ground station's port.
    #[arg(long, default_value_t = 7447)]
    port: u16,
    /// How long the certificates are valid, days.
    #[arg(long, default_value_t = 365)]
    days: u32,
    /// The team link (docs/runtime.md): VEHICLE (a UGV) listens for the other vehicles of its
    /// team at ADDRESS (its address on the team's network; its certificate names it), on
    /// --team-port or the port ADDRESS ends with (`HOST:PORT`, `[IPV6]:PORT`: several teams on
    /// one machine), and they connect to it as well as to the ground station, so a team
    /// finishes its mission if the ground station is lost. Repeat for each team. Without it a
    /// team's vehicles are clients of the ground station's router alone, and negotiate nothing
    /// while the ground station is lost (said at the end).
    #[arg(long = "team-host", value_name = "VEHICLE=ADDRESS")]
    team_hosts: Vec<TeamHost>,
    /// The port a team link listens on.
    #[arg(long, default_value_t = 7448)]
    team_port: u16,
    /// How long a silent link stays open, seconds (keep-alives go at a quarter of it). Over
    /// quic/ (UDP) nothing says that a vehicle has died or gone out of range: its peers and
    /// the ground station see it gone after this long, and the failsafes act then. Shorter
    /// sees a loss sooner; longer rides out a radio's drop-outs.
    #[arg(long, default_value_t = 5.0, value_parser = |s: &str| super::lease_seconds(s, 60.0))]
    lease: f64,
    /// Replace the files of a fleet already in DIR (and with them its CA).
    #[arg(long)]
    force: bool,
}

impl FleetArgs {
    pub fn run(self) -> Result<()> {
        match self.command {
            FleetCommand::Init(a) => a.run(),
        }
    }
}

impl InitArgs {
    fn run(self) -> Result<()> {
        let teams = self.vehicles.iter().map(|t| t.0.clone()).collect();
        let spec = FleetSpec {
            fleet: self.fleet.clone(),
            teams,
            hosts: self.hosts.clone(),
            port: self.port,
            days: self.days,
            team_hosts: self.team_hosts.iter().map(|t| t.0.clone()).collect(),
            team_port: self.team_port,
            lease_ms: (self.lease * 1000.0).round() as u64,
        };
        let files = fleet_files(&spec).context("fleet init")?;
        write_fleet(&self.out, &files, self.force)?;
        eprintln!(
            "fleet `{}`: {} files in {} ({} teams: {}); ground station at quic/{}:{}",
            self.fleet,
            files.len(),
            self.out.display(),
            spec.teams.len(),
            spec.teams
                .iter()
                .map(|t| t.join("+"))
                .collect::<Vec<_>>()
                .join(", "),
            spec.hosts[0],
            spec.port
        );
        let alone: Vec<String> = spec
            .teams
            .iter()
            .filter(|t| !spec.team_hosts.iter().any(|(v, _)| t.contains(v)))
            .map(|t| t.join("+"))
            .collect();
        if !alone.is_empty() {
            eprintln!(
                "warning: no team link for {} (--team-host UGV=ADDRESS): those vehicles reach each other through the ground station only, and negotiate nothing more while it is lost",
                alone.join(", ")
            );
        }
        Ok(())
    }
}

/// One team on the command line: vehicle ids separated by commas.
#[derive(Clone, Debug, PartialEq)]
struct Team(Vec<String>);

impl std::str::FromStr for Team {
    type Err = String;

    fn from_str(s: &str) -> Result<Team, String> {
        let ids: Vec<String> = s.split(',').map(|v| v.trim().to_string()).collect();
        if ids.iter().any(String::is_empty) {
            return Err(format!("`{s}`: an empty vehicle id (write uav1,ugv1)"));
        }
        Ok(Team(ids))
    }
}

/// One team link on the command line: `VEHICLE=ADDRESS`.
#[derive(Clone, Debug, PartialEq)]
struct TeamHost((String, String));

impl std::str::FromStr for TeamHost {
    type Err = String;

    fn from_str(s: &str) -> Result<TeamHost, String> {
        match s.split_once('=') {
            Some((v, a)) if !v.trim().is_empty() && !a.trim().is_empty() => {
                Ok(TeamHost((v.trim().to_string(), a.trim().to_string())))
            }
            _ => Err(format!(
                "`{s}`: write VEHICLE=ADDRESS or VEHICLE=HOST:PORT, e.g. ugv1=192.168.1.21"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_team_is_ids_separated_by_commas() {
        let t: super::Team = "uav1, ugv1".parse().unwrap();
        assert_eq!(t.0, vec!["uav1".to_string(), "ugv1".into()]);
        assert!("uav1,,ugv1".parse::<super::Team>().is_err());
    }
}
