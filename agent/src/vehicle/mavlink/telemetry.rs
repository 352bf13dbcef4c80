//! What the autopilot last said about itself, kept from its messages: the heartbeat (autopilot,
//! vehicle type, mode, armed), the position (`GLOBAL_POSITION_INT`), the battery
//! (`BATTERY_STATUS`, else `SYS_STATUS`), the landed state (`EXTENDED_SYS_STATE`), the GPS fix
//! (`GPS_RAW_INT`) and home (`HOME_POSITION`).

use mavlink::dialects::ardupilotmega::*;
use std::time::Instant;

/// The autopilot's heartbeat, as last heard.
#[derive(Clone, Copy, Debug)]
pub struct Heartbeat {
    /// When it came.
    pub at: Instant,
    /// Its system id.
    pub system: u8,
    /// Its component id.
    pub component: u8,
    /// The firmware's family.
    pub autopilot: MavAutopilot,
    /// The vehicle type.
    pub mavtype: MavType,
    /// The mode, as the firmware numbers it.
    pub custom_mode: u32,
    /// Armed.
    pub armed: bool,
}

/// The vehicle's position, as last reported.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Position {
    /// When it came.
    pub at: Instant,
    /// Latitude, degrees.
    pub lat: f64,
    /// Longitude, degrees.
    pub lon: f64,
    /// Altitude above mean sea level, m.
    pub alt: f64,
    /// Height above home, m.
    pub rel_alt: f64,
    /// Ground speed, m/s.
    pub speed: f64,
}

/// Whether the vehicle is on the ground (`EXTENDED_SYS_STATE`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Landed {
    /// Not reported (a rover, or an autopilot that does not send it).
    Unknown,
    /// On the ground.
    OnGround,
    /// Taking off.
    TakingOff,
    /// In the air.
    InAir,
    /// Landing.
    Landing,
}

/// Everything the autopilot last said.
#[derive(Clone, Debug)]
pub struct Telemetry {
    /// The last heartbeat.
    pub heartbeat: Option<Heartbeat>,
    /// The last position.
    pub position: Option<Position>,
    /// Battery left, 0 to 1, if reported.
    pub battery: Option<f64>,
    /// When the battery was last reported.
    pub battery_at: Option<Instant>,
    /// Landed state.
    pub landed: Landed,
    /// A 3D fix or better.
    pub fix: bool,
    /// Home: latitude, longitude (degrees), altitude above mean sea level (m).
    pub home: Option<(f64, f64, f64)>,
}

impl Default for Telemetry {
    fn default() -> Self {
        Telemetry {
            heartbeat: None,
            position: None,
            battery: None,
            battery_at: None,
            landed: Landed::Unknown,
            fix: false,
            home: None,
        }
    }
}

/// Something the autopilot said that someone waits for or must hear about.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A command's answer.
    Ack(MavCmd, MavResult),
    /// A status text, with its severity.
    Text(MavSeverity, String),
    /// The mode changed (from, to), as the heartbeat says.
    Mode(u32, u32),
}

/// Whether a heartbeat comes from a vehicle's autopilot (not a ground station, a camera or
/// another companion computer).
fn is_autopilot(h: &HEARTBEAT_DATA) -> bool {
    h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
        && !matches!(
            h.mavtype,
            MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
        )
}

impl Telemetry {
    /// Takes in one message from system `header.system_id`; returns what it says that is an
    /// event. Messages of other systems than the autopilot's (once one is heard) are ignored.
    pub fn update(&mut self, header: &mavlink::MavHeader, msg: &MavMessage) -> Option<Event> {
        let now = Instant::now();
        if let Some(h) = &self.heartbeat {
            if header.system_id != h.system as u32 {
                return None;
            }
        }
        match msg {
            MavMessage::HEARTBEAT(h) if is_autopilot(h) => {
                let before = self.heartbeat.map(|b| b.custom_mode);
                self.heartbeat = Some(Heartbeat {
                    at: now,
                    system: header.system_id as u8,
                    component: header.component_id,
                    autopilot: h.autopilot,
                    mavtype: h.mavtype,
                    custom_mode: h.custom_mode,
                    armed: h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                });
                match before {
                    Some(b) if b != h.custom_mode => Some(Event::Mode(b, h.custom_mode)),
                    _ => None,
                }
            }
            _ if self.heartbeat.is_none() => None,
            MavMessage::GLOBAL_POSITION_INT(p) => {
                self.position = Some(Position {
                    at: now,
                    lat: p.lat as f64 * 1e-7,
                    lon: p.lon as f64 * 1e-7,
                    alt: p.alt as f64 / 1000.0,
                    rel_alt: p.relative_alt as f64 / 1000.0,
                    speed: (p.vx as f64).hypot(p.vy as f64) / 100.0,
                });
                None
            }
            MavMessage::BATTERY_STATUS(b) if b.battery_remaining >= 0 => {
                self.battery = Some(b.battery_remaining as f64 / 100.0);
                self.battery_at = Some(now);
                None
            }
            MavMessage::SYS_STATUS(s) => {
                if s.battery_remaining >= 0 && self.battery.is_none() {
                    self.battery = Some(s.battery_remaining as f64 / 100.0);
                    self.battery_at = Some(now);
                }
                None
            }
            MavMessage::EXTENDED_SYS_STATE(e) => {
                self.landed = match e.landed_state {
                    MavLandedState::MAV_LANDED_STATE_ON_GROUND => Landed::OnGround,
                    MavLandedState::MAV_LANDED_STATE_IN_AIR => Landed::InAir,
                    MavLandedState::MAV_LANDED_STATE_TAKEOFF => Landed::TakingOff,
                    MavLandedState::MAV_LANDED_STATE_LANDING => Landed::Landing,
                    _ => Landed::Unknown,
                };
                None
            }
            MavMessage::GPS_RAW_INT(g) => {
                self.fix = (g.fix_type as u8) >= (GpsFixType::GPS_FIX_TYPE_3D_FIX as u8);
                None
            }
            MavMessage::HOME_POSITION(h) => {
                self.home = Some((
                    h.latitude as f64 * 1e-7,
                    h.longitude as f64 * 1e-7,
                    h.altitude as f64 / 1000.0,
                ));
                None
            }
            MavMessage::COMMAND_ACK(a) => Some(Event::Ack(a.command, a.result)),
            MavMessage::STATUSTEXT(t) => Some(Event::Text(
                t.severity,
                t.text.to_str().unwrap_or("(not UTF-8)").to_string(),
            )),
            _ => None,
        }
    }
}
