//! The zenoh configurations of a fleet: the ground station's router (mutual TLS, the access
//! control), each vehicle's client, and the team link's peers (the listener behind its own
//! access control, its teammates connected to it as well as to the router).

use super::{acl, b64, Credential, FleetSpec, GROUND_STATION, MAX_MESSAGE};
use serde_json::{json, Value};

/// A vehicle's side of its team's link.
pub(super) struct TeamLink<'a> {
    /// This vehicle listens (the UGV); otherwise it connects to `to`.
    pub(super) listener: bool,
    /// The listener's endpoint.
    pub(super) to: String,
    /// Where the listener listens: every interface, or the loopback address it is reached at
    /// (a team on one machine is not reachable from the network).
    pub(super) listen: String,
    /// The team's vehicles.
    pub(super) team: &'a [String],
}

/// A vehicle of a team with a team link: a zenoh peer connected to the ground station's router
/// over mutual TLS, and either listening for its teammates (with access control: the ground
/// station may do anything, each teammate what the router lets it do) or connected to the
/// listener too.
pub(super) fn peer_config(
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
            "endpoints": [link.listen.clone()],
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

/// A team listener's `HOST` or `HOST:PORT` (`[V6]:PORT` for an IPv6 address with a port): the
/// host and the port (`default_port` without one).
pub(super) fn team_address(addr: &str, default_port: u16) -> Result<(String, u16), String> {
    let bad = || "not a host name or address, nor HOST:PORT".to_string();
    if addr.trim().is_empty() || addr.contains(['/', ' ']) {
        return Err(bad());
    }
    let port = |p: &str| match p.parse::<u16>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err(format!("`{p}` is not a port (1 to 65535)")),
    };
    if let Some(rest) = addr.strip_prefix('[') {
        let (host, after) = rest.split_once(']').ok_or_else(bad)?;
        host.parse::<std::net::Ipv6Addr>().map_err(|_| bad())?;
        return match after {
            "" => Ok((host.into(), default_port)),
            _ => Ok((host.into(), port(after.strip_prefix(':').ok_or_else(bad)?)?)),
        };
    }
    if addr.parse::<std::net::Ipv6Addr>().is_ok() {
        return Ok((addr.into(), default_port));
    }
    match addr.split_once(':') {
        None => Ok((addr.into(), default_port)),
        Some((host, p)) if !host.is_empty() && !p.contains(':') => Ok((host.into(), port(p)?)),
        Some(_) => Err(bad()),
    }
}

/// Where a team's listener at `host` listens: there when it is a loopback address (a team on
/// one machine), on every interface otherwise.
pub(super) fn listen_host(host: &str) -> &str {
    match host.parse::<std::net::IpAddr>() {
        Ok(ip) if ip.is_loopback() => host,
        _ if host == "localhost" => "127.0.0.1",
        Ok(std::net::IpAddr::V6(_)) => "::",
        _ => "0.0.0.0",
    }
}

pub(super) fn bracket(host: &str) -> String {
    match host.parse::<std::net::IpAddr>() {
        Ok(std::net::IpAddr::V6(_)) => format!("[{host}]"),
        _ => host.to_string(),
    }
}

/// The ground station's router: mutual TLS only, access control with `default_permission:
/// deny` and the policies of [`acl`].
pub(super) fn router_config(spec: &FleetSpec, ca: &str, gs: &Credential) -> String {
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
pub(super) fn client_config(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn team_addresses_take_an_optional_port() {
        let ok = |a: &str| team_address(a, 7448).unwrap();
        assert_eq!(ok("10.0.0.21"), ("10.0.0.21".into(), 7448));
        assert_eq!(ok("10.0.0.21:7460"), ("10.0.0.21".into(), 7460));
        assert_eq!(ok("ugv1.local:7460"), ("ugv1.local".into(), 7460));
        assert_eq!(ok("fd00::21"), ("fd00::21".into(), 7448));
        assert_eq!(ok("[fd00::21]"), ("fd00::21".into(), 7448));
        assert_eq!(ok("[fd00::21]:7460"), ("fd00::21".into(), 7460));
        for bad in [
            "",
            "a b",
            "tcp/x",
            "x:0",
            "x:port",
            ":7460",
            "[fd00::21",
            "[x]:1",
            "[::1]7",
        ] {
            assert!(team_address(bad, 7448).is_err(), "{bad}");
        }
        assert_eq!(listen_host("127.0.0.1"), "127.0.0.1");
        assert_eq!(listen_host("localhost"), "127.0.0.1");
        assert_eq!(listen_host("::1"), "::1");
        assert_eq!(listen_host("10.0.0.21"), "0.0.0.0");
        assert_eq!(listen_host("fd00::21"), "::");
        assert_eq!(listen_host("ugv1.local"), "0.0.0.0");
    }
}
