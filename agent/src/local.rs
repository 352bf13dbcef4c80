//! The fleet on this machine. Without `--config` and without `--insecure`, `agcvg-planner
//! serve` makes a fleet's credentials on first use (a CA, a certificate per vehicle, the
//! mission signing key and the zenoh configurations, as `fleet init` writes them) under
//! [`fleet_dir`], and reuses them after; an agent started for that fleet on the same machine
//! finds its vehicle's configuration there ([`vehicle_config`]). So the quick start runs over
//! mutual TLS, with the access control and signed segments, without anyone making certificates.

use std::path::PathBuf;

/// This program's state folder: `$XDG_STATE_HOME/agcvg`, else `~/.local/state/agcvg`, else
/// `./agcvg`.
pub fn state_root() -> PathBuf {
    std::env::var_os("XDG_STATE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state")))
        .unwrap_or_else(|| PathBuf::from("."))
        .join("agcvg")
}

/// Where the fleet `fleet` of this machine keeps its credentials (`fleet init`'s layout).
pub fn fleet_dir(fleet: &str) -> PathBuf {
    state_root().join(fleet).join("fleet")
}

/// The zenoh configuration of `vehicle` in this machine's fleet `fleet`.
pub fn vehicle_config(fleet: &str, vehicle: &str) -> PathBuf {
    fleet_dir(fleet).join(vehicle).join("zenoh.json5")
}

/// The first endpoint of `endpoints` that is plain TCP, if any: a secure default refuses it
/// (the user asked for plain TCP without `--insecure`).
pub fn plain_endpoint(endpoints: &[String]) -> Option<&str> {
    endpoints
        .iter()
        .map(String::as_str)
        .find(|e| e.starts_with("tcp/"))
}
