//! `agcvg-vehicle-sim`: a simulated autopilot that speaks MAVLink as PX4 or ArduPilot do, for
//! a copter or a rover, so that agcvg's MAVLink backend (and any ground station) can be
//! rehearsed where no autopilot firmware or SITL can be installed.

mod autopilot;
mod faults;
mod firmware;
mod physics;

use anyhow::{bail, Context, Result};
use autopilot::{Autopilot, Config};
use clap::Parser;
use faults::Fault;
use firmware::{Firmware, Kind};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavConnection, MavHeader};
use physics::Params;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A simulated autopilot on a MAVLink link.
///
/// It plays PX4 or ArduPilot on a copter or a rover, as their documentation describes them:
/// heartbeats with the firmware's autopilot and vehicle type and its mode numbers, a
/// COMMAND_ACK for every command (refusals with the firmware's result code and a STATUSTEXT:
/// arming before a GPS fix, a take-off while disarmed), GLOBAL_POSITION_INT at --rate Hz,
/// SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE and GPS_RAW_INT at 1 Hz. The body moves
/// with a speed and an acceleration limit, seeded gusts push it and seeded GPS noise blurs
/// what it reports; the battery drains in flight and charges on the ground. Guidance: arm
/// (MAV_CMD_COMPONENT_ARM_DISARM), MAV_CMD_NAV_TAKEOFF, MAV_CMD_DO_REPOSITION (both firmwares;
/// COMMAND_INT only for ArduPilot), SET_POSITION_TARGET_GLOBAL_INT (ArduPilot GUIDED, PX4
/// OFFBOARD), MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH,
/// MAV_CMD_DO_SET_MODE and SET_MODE. See docs/vehicles.md.
#[derive(Parser, Debug)]
#[command(name = "agcvg-vehicle-sim", version)]
struct Args {
    /// copter or rover.
    #[arg(long, default_value = "copter")]
    kind: Kind,
    /// The firmware to play: px4 or ardupilot.
    #[arg(long, default_value = "px4")]
    firmware: Firmware,
    /// The MAVLink link, as rust-mavlink and pymavlink name them: udpout:HOST:PORT (send to a
    /// ground station or agent listening there, as SITL does), udpin:HOST:PORT (listen; answer
    /// whoever spoke last), tcpin:HOST:PORT, tcpout:HOST:PORT, or serial:DEVICE:BAUD (a serial
    /// line, as a flight controller's TELEM port).
    #[arg(long, default_value = "udpout:127.0.0.1:14540")]
    link: String,
    /// A copter that rides on a UGV's pad: the MAVLink link where the UGV's autopilot (another
    /// simulator, with --mirror) sends its position, e.g. udpin:127.0.0.1:14600. On the ground
    /// within 3 m of it, the copter goes where the UGV goes.
    #[arg(long, value_name = "LINK")]
    carrier: Option<String>,
    /// Also send the position (GLOBAL_POSITION_INT) to this link, e.g. udpout:127.0.0.1:14600
    /// (a copter simulator's --carrier).
    #[arg(long, value_name = "LINK")]
    mirror: Option<String>,
    /// Home: LAT,LON,ALT (degrees, degrees, metres above mean sea level).
    #[arg(long, default_value = "47.397742,8.545594,488.0", value_parser = parse_home)]
    home: (f64, f64, f64),
    /// MAVLink system id.
    #[arg(long, default_value_t = 1)]
    system_id: u8,
    /// Simulated seconds per wall second (the agent's scaled clock runs as fast).
    #[arg(long, default_value_t = 1.0)]
    time_scale: f64,
    /// GLOBAL_POSITION_INT per wall second.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// Top speed, m/s.
    #[arg(long, default_value_t = 12.0)]
    max_speed: f64,
    /// Cruise speed until MAV_CMD_DO_CHANGE_SPEED changes it, m/s.
    #[arg(long, default_value_t = 5.0)]
    cruise: f64,
    /// Acceleration limit, m/s².
    #[arg(long, default_value_t = 3.0)]
    accel: f64,
    /// A rover's waypoint radius, m (ArduPilot Rover's WP_RADIUS: 2 m by default on the
    /// firmware, as its parameter lists give it): a target is reached this far from it, and the rover stops there, short of
    /// it. 0 (the default here) stops on the target itself.
    #[arg(long, default_value_t = 0.0)]
    wp_radius: f64,
    /// Seconds of flight a full battery holds.
    #[arg(long, default_value_t = 1200.0)]
    battery: f64,
    /// The battery failsafe's level, percent: below it a flying copter lands by itself (PX4's
    /// `BAT_EMERGEN_THR` default).
    #[arg(long, value_name = "PCT", default_value_t = 5.0)]
    battery_critical: f64,
    /// Seconds the pad takes to charge an empty battery (0: full at once).
    #[arg(long, default_value_t = 0.0)]
    recharge: f64,
    /// Mean wind: SPEED,TOWARD (m/s, degrees clockwise from north).
    #[arg(long, default_value = "0,0", value_parser = parse_pair)]
    wind: (f64, f64),
    /// Gusts' standard deviation, m/s.
    #[arg(long, default_value_t = 0.0)]
    gust: f64,
    /// GPS horizontal error's standard deviation, m.
    #[arg(long, default_value_t = 0.0)]
    gps_noise: f64,
    /// Seconds after boot until the GPS has a 3D fix.
    #[arg(long, default_value_t = 2.0)]
    fix_after: f64,
    /// Seed of the wind and the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A rehearsal fault (repeatable): silent@T:S, refuse:arm|takeoff|mode|reposition[:N],
    /// drain@T:FACTOR, gust@T:S:SPEED:TOWARD, rtl@T, land@T, pilot@T:S (T: seconds since boot).
    #[arg(long = "fault", value_name = "FAULT")]
    faults: Vec<Fault>,
    /// Stop after this many wall seconds (default: run until killed).
    #[arg(long)]
    duration: Option<f64>,
    /// Exit when the standard input closes: the process that started this one (`agcvg-planner
    /// sim`) ends it so however it ends itself.
    #[arg(long)]
    supervised: bool,
    /// Print every mode of every firmware and kind (one JSON object a line: firmware, kind,
    /// custom_mode, name) and exit.
    #[arg(long)]
    list_modes: bool,
}

/// `--list-modes`.
fn list_modes() {
    for fw in [Firmware::Px4, Firmware::Ardupilot] {
        for kind in [Kind::Copter, Kind::Rover] {
            for m in firmware::Modes::new(fw, kind).all() {
                println!(
                    "{}",
                    serde_json::json!({
                        "firmware": fw.name(),
                        "kind": kind.name(),
                        "custom_mode": m.custom,
                        "name": m.name,
                    })
                );
            }
        }
    }
}

fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<&str> = s.split(',').collect();
    let n = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{x:?} is not a number"))
    };
    match v[..] {
        [a, b] => Ok((n(a)?, n(b)?)),
        _ => Err(format!("expected two numbers A,B, got {s:?}")),
    }
}

fn parse_home(s: &str) -> Result<(f64, f64, f64), String> {
    let v: Vec<&str> = s.split(',').collect();
    let [lat, lon, alt] = v[..] else {
        return Err(format!("expected LAT,LON,ALT, got {s:?}"));
    };
    let n = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{x:?} is not a number"))
    };
    let (lat, lon, alt) = (n(lat)?, n(lon)?, n(alt)?);
    if lat.abs() > 90.0 || lon.abs() > 180.0 {
        return Err(format!("home {lat},{lon} is off the globe"));
    }
    Ok((lat, lon, alt))
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.list_modes {
        list_modes();
        return Ok(());
    }
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr())
        && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty());
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    if args.supervised {
        std::thread::spawn(|| {
            let mut sink = Vec::new();
            let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut sink);
            tracing::info!("standard input closed: stopping (--supervised)");
            std::process::exit(0);
        });
    }
    if !(args.time_scale.is_finite() && args.time_scale > 0.0) {
        bail!(
            "--time-scale must be a positive number, got {}",
            args.time_scale
        );
    }
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100.0) {
        bail!("--rate must be within (0, 100] Hz, got {}", args.rate);
    }
    if !(args.wp_radius.is_finite() && args.wp_radius >= 0.0) {
        bail!(
            "--wp-radius must be 0 or more metres, got {}",
            args.wp_radius
        );
    }
    for (name, v) in [
        ("--max-speed", args.max_speed),
        ("--cruise", args.cruise),
        ("--accel", args.accel),
        ("--battery", args.battery),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} must be a positive number, got {v}");
        }
    }
    let conn = mavlink::connect::<MavMessage>(&args.link)
        .with_context(|| format!("--link {}: could not open it", args.link))?;
    let conn = Arc::new(conn);
    let open = |flag: &str, link: &Option<String>| -> Result<Option<Arc<Conn>>> {
        link.as_ref()
            .map(|l| {
                mavlink::connect::<MavMessage>(l)
                    .with_context(|| format!("{flag} {l}: could not open it"))
                    .map(Arc::new)
            })
            .transpose()
    };
    let links = Links {
        conn,
        carrier: open("--carrier", &args.carrier)?,
        mirror: open("--mirror", &args.mirror)?,
    };
    let cfg = Config {
        firmware: args.firmware,
        kind: args.kind,
        home: args.home,
        params: Params {
            max_speed: args.max_speed,
            accel: args.accel,
            battery_s: args.battery,
            recharge_s: args.recharge.max(0.0),
            wind: args.wind,
            gust: args.gust.max(0.0),
            gps_noise: args.gps_noise.max(0.0),
            seed: args.seed,
            wp_radius: args.wp_radius,
            ..Params::default()
        },
        fix_after: args.fix_after.max(0.0),
        cruise: args.cruise.min(args.max_speed),
        faults: args.faults.clone(),
        // The firmware's 10 s, counted in wall seconds: a compressed clock does not shorten
        // the link's latency that the agent's arming waits through.
        disarm_delay: 10.0 * args.time_scale,
        battery_critical: (args.battery_critical / 100.0).clamp(0.0, 1.0),
    };
    tracing::info!(
        firmware = ?args.firmware,
        kind = ?args.kind,
        link = %args.link,
        home = ?args.home,
        "simulated autopilot up"
    );
    run(&args, links, Autopilot::new(cfg))
}

type Conn = mavlink::Connection<MavMessage>;

/// The simulator's links: its own, its carrier's position stream, the mirror of its position.
struct Links {
    conn: Arc<Conn>,
    carrier: Option<Arc<Conn>>,
    mirror: Option<Arc<Conn>>,
}

/// Where the carrier last said it is (latitude, longitude), kept by a thread of its own.
fn follow(carrier: Arc<Conn>) -> Arc<std::sync::Mutex<Option<(f64, f64)>>> {
    let at = Arc::new(std::sync::Mutex::new(None));
    let keep = at.clone();
    std::thread::spawn(move || loop {
        match carrier.recv() {
            Ok((_, MavMessage::GLOBAL_POSITION_INT(p))) => {
                *keep.lock().unwrap_or_else(|e| e.into_inner()) =
                    Some((p.lat as f64 * 1e-7, p.lon as f64 * 1e-7));
            }
            Ok(_) => {}
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    });
    at
}

/// The loop: messages in (a thread of their own), physics every 20 ms of wall time, the
/// position at `--rate`, the heartbeat and the slow telemetry every wall second.
fn run(args: &Args, links: Links, mut ap: Autopilot) -> Result<()> {
    let conn = links.conn;
    let carrier = links.carrier.map(follow);
    let (tx, rx) = std::sync::mpsc::channel::<MavMessage>();
    let reader = conn.clone();
    std::thread::spawn(move || loop {
        match reader.recv() {
            Ok((_, msg)) => {
                if tx.send(msg).is_err() {
                    return;
                }
            }
            Err(mavlink::error::MessageReadError::Io(e))
                if e.kind() == std::io::ErrorKind::UnexpectedEof =>
            {
                tracing::warn!("the link closed");
                return;
            }
            Err(e) => {
                tracing::debug!(error = %e, "unreadable frame skipped");
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    });
    let header = MavHeader {
        system_id: args.system_id as u32,
        component_id: 1,
        sequence: 0,
    };
    let send = |m: &MavMessage| {
        if let Err(e) = conn.send(&header, m) {
            tracing::debug!(error = %e, "send failed (nobody listening yet?)");
        }
    };
    let tick = Duration::from_millis(20);
    let fast = Duration::from_secs_f64(1.0 / args.rate);
    let started = Instant::now();
    let (mut last_fast, mut last_slow) = (started, started - Duration::from_secs(1));
    let mut last_step = started;
    let mut last_landed = started;
    let mut was_silent = false;
    loop {
        let now = Instant::now();
        if args
            .duration
            .is_some_and(|d| now.duration_since(started).as_secs_f64() >= d)
        {
            return Ok(());
        }
        while let Ok(msg) = rx.try_recv() {
            for out in ap.handle(&msg) {
                send(&out);
            }
        }
        if let Some(c) = carrier.as_ref() {
            if let Some((lat, lon)) = *c.lock().unwrap_or_else(|e| e.into_inner()) {
                ap.carried_to(lat, lon);
            }
        }
        let dt = now.duration_since(last_step).as_secs_f64() * args.time_scale;
        last_step = now;
        ap.step(dt);
        let silent = ap.silent();
        if silent != was_silent {
            tracing::warn!(silent, t = ap.now(), "link");
            was_silent = silent;
        }
        if !silent {
            for t in ap.take_texts() {
                send(&t);
            }
            if now.duration_since(last_fast) >= fast {
                let dt = now.duration_since(last_fast).as_secs_f64() * args.time_scale;
                last_fast = now;
                let p = ap.position(dt);
                send(&p);
                if let Some(m) = links.mirror.as_ref() {
                    let _ = m.send(&header, &p);
                }
            }
            if let Some(every) = ap.landed_every() {
                if now.duration_since(last_landed) >= every {
                    last_landed = now;
                    send(&ap.landed_state());
                }
            }
            if now.duration_since(last_slow) >= Duration::from_secs(1) {
                last_slow = now;
                send(&ap.heartbeat());
                for m in ap.status() {
                    send(&m);
                }
            }
        } else {
            let _ = ap.take_texts();
        }
        std::thread::sleep(tick.saturating_sub(now.elapsed()));
    }
}
