//! A PX4 or ArduPilot autopilot over MAVLink: the link ([`link`]), what it reports
//! ([`telemetry`]) and the guidance a companion computer gives it, as each firmware documents
//! it: the mode for external guidance (ArduPilot GUIDED; PX4 Hold, which flies to a
//! `MAV_CMD_DO_REPOSITION` target and holds there), arming, take-off (param7 above home on
//! ArduPilot, above mean sea level on PX4), each point by `MAV_CMD_DO_CHANGE_SPEED` and
//! `MAV_CMD_DO_REPOSITION` as a `COMMAND_INT`, landing, disarming; and the autopilot taking over
//! (a mode this side did not ask for: its own failsafe, a pilot). [`MavlinkVehicle`] is the
//! executor's vehicle on it. Checked against `agcvg-vehicle-sim` (`vehicle-sim/tests/`,
//! docs/vehicles.md).

pub mod link;
pub mod telemetry;
mod vehicle;

use agcvg_shared::autopilot::{Behaviour, Firmware, Kind, Mode, Modes};
pub use link::{Link, LinkError};
use mavlink::dialects::ardupilotmega::*;
use std::time::{Duration, Instant};
pub use telemetry::{Event, Heartbeat, Landed, Position, Telemetry};
pub use vehicle::{Guidance, MavlinkVehicle, SILENT};

/// Why guiding the vehicle failed.
#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    /// The link or a command failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// Nothing answered on the link.
    #[error("no autopilot heartbeat on {link} within {waited:?}")]
    NoHeartbeat {
        /// The link.
        link: String,
        /// How long it waited.
        waited: Duration,
    },
    /// The autopilot is not the one the command line names.
    #[error("the autopilot on the link is {found}, not {expected} (--autopilot)")]
    WrongAutopilot {
        /// Asked for.
        expected: String,
        /// Heard.
        found: String,
    },
    /// Something the vehicle should have done within a time did not happen.
    #[error("{what}: not within {waited:?}")]
    Timeout {
        /// What was waited for.
        what: String,
        /// How long.
        waited: Duration,
    },
    /// The firmware has no mode for what was asked.
    #[error("{firmware:?} has no {behaviour:?} mode on a {kind:?}")]
    NoMode {
        /// The firmware.
        firmware: Firmware,
        /// The vehicle.
        kind: Kind,
        /// What was asked.
        behaviour: Behaviour,
    },
}

/// A guided autopilot.
pub struct Autopilot {
    link: Link,
    /// The link as given (for errors).
    name: String,
    firmware: Firmware,
    kind: Kind,
    modes: Modes,
    /// The modes this side asked for or expects next (PX4 goes from take-off to Hold itself).
    expected: Vec<u32>,
    /// When the autopilot last accepted a command that changes its mode.
    asked_at: Option<Instant>,
}

/// How long home takes to come after it is asked for, and a disarming to show in the heartbeat.
const SHOWS: Duration = Duration::from_secs(5);

impl Autopilot {
    /// Opens `link` and waits up to `wait` for an autopilot's heartbeat; `expect` refuses any
    /// other firmware.
    pub async fn connect(
        link: &str,
        expect: Option<Firmware>,
        wait: Duration,
    ) -> Result<Autopilot, VehicleError> {
        let l = Link::open(link)?;
        let began = Instant::now();
        let hb = loop {
            if let Some(h) = l.telemetry().heartbeat {
                break h;
            }
            if began.elapsed() >= wait {
                return Err(VehicleError::NoHeartbeat {
                    link: link.into(),
                    waited: wait,
                });
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        let firmware = match hb.autopilot {
            MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Firmware::Px4),
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Firmware::Ardupilot),
            _ => None,
        };
        let found = format!("{:?}", hb.autopilot);
        let firmware = match firmware {
            Some(f) if expect.is_none_or(|e| e == f) => f,
            _ => {
                return Err(VehicleError::WrongAutopilot {
                    expected: expect.map_or("px4 or ardupilot", Firmware::name).into(),
                    found,
                })
            }
        };
        let kind = match hb.mavtype {
            MavType::MAV_TYPE_GROUND_ROVER | MavType::MAV_TYPE_SURFACE_BOAT => Kind::Rover,
            _ => Kind::Copter,
        };
        let modes = Modes::new(firmware, kind);
        tracing::info!(
            link,
            firmware = firmware.name(),
            kind = kind.name(),
            system = hb.system,
            mode = modes.by_number(hb.custom_mode).map_or("?", |m| m.name),
            "autopilot found"
        );
        Ok(Autopilot {
            link: l,
            name: link.into(),
            firmware,
            kind,
            modes,
            expected: vec![hb.custom_mode],
            asked_at: None,
        })
    }

    /// A command that changes the mode was accepted now.
    fn asked(&mut self) {
        self.asked_at = Some(Instant::now());
    }

    /// The firmware.
    pub fn firmware(&self) -> Firmware {
        self.firmware
    }

    /// The kind of vehicle.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// What it last reported.
    pub fn telemetry(&self) -> Telemetry {
        self.link.telemetry()
    }

    /// Its current mode, if the firmware's table has it.
    pub fn mode(&self) -> Option<Mode> {
        self.telemetry()
            .heartbeat
            .and_then(|h| self.modes.by_number(h.custom_mode))
    }

    /// How long since its last heartbeat.
    pub fn silent_for(&self) -> Duration {
        self.telemetry()
            .heartbeat
            .map_or(Duration::MAX, |h| h.at.elapsed())
    }

    /// A mode this side did not ask for (the autopilot's own failsafe, a pilot's switch): the
    /// mode, or its number when the firmware's table lacks it. A heartbeat that came before the
    /// last mode this side asked for was accepted says nothing (it shows the mode before).
    pub fn taken_over(&self) -> Option<Result<Mode, u32>> {
        let h = self.telemetry().heartbeat?;
        if self.expected.contains(&h.custom_mode) || self.asked_at.is_some_and(|a| h.at <= a) {
            return None;
        }
        Some(self.modes.by_number(h.custom_mode).ok_or(h.custom_mode))
    }

    /// Waits up to `wait` until `cond` holds of the telemetry.
    pub async fn wait_until(
        &self,
        what: &str,
        wait: Duration,
        cond: impl Fn(&Telemetry) -> bool,
    ) -> Result<Telemetry, VehicleError> {
        let began = Instant::now();
        loop {
            let t = self.telemetry();
            if cond(&t) {
                return Ok(t);
            }
            if began.elapsed() >= wait {
                return Err(VehicleError::Timeout {
                    what: format!("{what} ({})", self.name),
                    waited: wait,
                });
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Waits for a 3D fix, a position and home (asked for with `MAV_CMD_REQUEST_MESSAGE`).
    pub async fn ready(&self, wait: Duration) -> Result<Telemetry, VehicleError> {
        self.wait_until("a 3D GPS fix and a position", wait, |t| {
            t.fix && t.position.is_some()
        })
        .await?;
        let _ = self
            .link
            .command_long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            )
            .await;
        // The landed state ten times a second (its default is about 1 Hz): a take-off and a
        // landing are seen over when they are. Best effort: an autopilot may keep its rate.
        let _ = self
            .link
            .command_long(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [245.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            )
            .await;
        self.wait_until("home", SHOWS, |t| t.home.is_some()).await
    }

    /// The modes the next command puts the autopilot in (those of `behaviours` the firmware's
    /// table has; none: what was expected stays): a heartbeat in one of them is not a
    /// take-over.
    fn expect(&mut self, behaviours: &[Behaviour]) {
        let modes: Vec<u32> = behaviours
            .iter()
            .filter_map(|b| self.modes.first(*b))
            .map(|m| m.custom)
            .collect();
        if !modes.is_empty() {
            self.expected = modes;
        }
    }

    /// Switches to the firmware's mode for `b` (`MAV_CMD_DO_SET_MODE`) and waits until the
    /// heartbeat shows it.
    pub async fn set_mode(&mut self, b: Behaviour) -> Result<Mode, VehicleError> {
        let m = self.modes.first(b).ok_or(VehicleError::NoMode {
            firmware: self.firmware,
            kind: self.kind,
            behaviour: b,
        })?;
        let custom = 1.0; // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        let p = match self.firmware {
            Firmware::Ardupilot => [custom, m.custom as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
            Firmware::Px4 => [
                custom,
                ((m.custom >> 16) & 0xff) as f32,
                ((m.custom >> 24) & 0xff) as f32,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        };
        self.expect(&[b]);
        self.link
            .command_long(MavCmd::MAV_CMD_DO_SET_MODE, p)
            .await?;
        self.asked();
        // Accepted means changed (both firmwares answer after the change): the heartbeat that
        // shows it comes up to a second later, and is not waited for.
        Ok(m)
    }

    /// Arms (accepted means armed: the heartbeat that shows it comes up to a second later).
    pub async fn arm(&self) -> Result<(), VehicleError> {
        self.arm_disarm(true).await
    }

    /// `MAV_CMD_COMPONENT_ARM_DISARM`: arm, or disarm on the ground (accepted means done).
    async fn arm_disarm(&self, arm: bool) -> Result<(), VehicleError> {
        let p1 = if arm { 1.0 } else { 0.0 };
        self.link
            .command_long(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            )
            .await?;
        Ok(())
    }

    /// Takes off to `height` m above home and waits until it is there (within 0.3 m) and the
    /// autopilot reports the take-off over (`EXTENDED_SYS_STATE` in air, where it sends one).
    pub async fn takeoff(&mut self, height: f64, wait: Duration) -> Result<(), VehicleError> {
        self.start_takeoff(height).await?;
        self.takeoff_done(height, wait).await
    }

    /// Commands the take-off to `height` m above home (`MAV_CMD_NAV_TAKEOFF`, after ArduPilot's
    /// GUIDED), without waiting for the climb ([`Autopilot::takeoff_done`]).
    pub async fn start_takeoff(&mut self, height: f64) -> Result<(), VehicleError> {
        let p7 = match self.firmware {
            Firmware::Ardupilot => {
                self.set_mode(Behaviour::Guided).await?;
                height
            }
            Firmware::Px4 => {
                let home = self.telemetry().home.map_or(0.0, |h| h.2);
                // PX4 goes from take-off to Hold by itself.
                self.expect(&[Behaviour::Takeoff, Behaviour::Hold]);
                home + height
            }
        };
        self.link
            .command_long(
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, p7 as f32],
            )
            .await?;
        self.asked();
        Ok(())
    }

    /// Waits up to `wait` until the take-off to `height` m is over: the autopilot says so (its
    /// landed state no longer "taking off": a target sent during the climb may be refused) and
    /// the height is there (within 0.3 m).
    pub async fn takeoff_done(&self, height: f64, wait: Duration) -> Result<(), VehicleError> {
        self.wait_until(&format!("take-off to {height} m"), wait, |t| {
            t.position.is_some_and(|p| (p.rel_alt - height).abs() < 0.3)
                && matches!(t.landed, Landed::InAir | Landed::Unknown)
        })
        .await
        .map(|_| ())
    }

    /// Heads for (`lat`, `lon`) at `height` m above home (a ground vehicle: 0) at `speed` m/s:
    /// `MAV_CMD_DO_CHANGE_SPEED`, then `MAV_CMD_DO_REPOSITION` as a `COMMAND_INT` in the
    /// relative-altitude frame, asking for the guided mode where the firmware needs it (PX4).
    /// Returns
    /// at once; [`Autopilot::wait_near`] waits for the arrival.
    pub async fn go_to(
        &mut self,
        lat: f64,
        lon: f64,
        height: f64,
        speed: f64,
    ) -> Result<(), VehicleError> {
        self.link
            .command_long(
                MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                [1.0, speed as f32, -1.0, 0.0, 0.0, 0.0, 0.0],
            )
            .await?;
        // MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: PX4 refuses a reposition without it (its
        // commander answers UNSUPPORTED) and switches to Hold with it. ArduPilot takes one
        // without it only in GUIDED, where the agent put it before arming, and refuses it in
        // any other mode: a pilot's or its own failsafe's mode is never switched back by a
        // reposition sent before the heartbeat that shows it (once a second). Before, both were
        // sent the flag, and a reposition 20 ms after a pilot's switch took the copter back
        // from the pilot.
        let change_mode = match self.firmware {
            Firmware::Ardupilot => 0.0,
            Firmware::Px4 => {
                self.expect(&[Behaviour::Hold]);
                1.0
            }
        };
        self.link
            .command_int(
                MavCmd::MAV_CMD_DO_REPOSITION,
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                [speed as f32, change_mode, 0.0, f32::NAN],
                (
                    (lat * 1e7).round() as i32,
                    (lon * 1e7).round() as i32,
                    height as f32,
                ),
            )
            .await?;
        if change_mode > 0.0 {
            self.asked();
        }
        Ok(())
    }

    /// Waits until the vehicle reports itself within `radius` m of (`lat`, `lon`).
    pub async fn wait_near(
        &self,
        lat: f64,
        lon: f64,
        radius: f64,
        wait: Duration,
    ) -> Result<Position, VehicleError> {
        let frame = agcvg_shared::geodesy::LocalFrame {
            lat0: lat,
            lon0: lon,
        };
        let t = self
            .wait_until(
                &format!("within {radius} m of {lat:.7},{lon:.7}"),
                wait,
                |t| {
                    t.position.is_some_and(|p| {
                        let (x, y) = frame.to_local(p.lat, p.lon);
                        x.hypot(y) <= radius
                    })
                },
            )
            .await?;
        Ok(t.position.expect("checked"))
    }

    /// Lands where it is (`MAV_CMD_NAV_LAND`) and waits until it is on the ground and
    /// disarmed (both firmwares disarm after a landing).
    pub async fn land(&mut self, wait: Duration) -> Result<(), VehicleError> {
        self.start_landing().await?;
        self.wait_until("landed and disarmed", wait, |t| {
            t.landed == Landed::OnGround && t.heartbeat.is_some_and(|h| !h.armed)
        })
        .await
        .map(|_| ())
    }

    /// Commands the landing where it is (`MAV_CMD_NAV_LAND`), without waiting for it.
    pub async fn start_landing(&mut self) -> Result<(), VehicleError> {
        self.expect(&[Behaviour::Land]);
        self.link
            .command_long(
                MavCmd::MAV_CMD_NAV_LAND,
                [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0],
            )
            .await?;
        self.asked();
        Ok(())
    }

    /// Disarms on the ground without waiting for the heartbeat that shows it (accepted means
    /// disarmed, as for [`Autopilot::arm`]).
    pub async fn disarm_on_ground(&self) -> Result<(), VehicleError> {
        self.arm_disarm(false).await
    }

    /// Disarms (on the ground).
    pub async fn disarm(&self) -> Result<(), VehicleError> {
        self.arm_disarm(false).await?;
        self.wait_until("disarmed", SHOWS, |t| t.heartbeat.is_some_and(|h| !h.armed))
            .await
            .map(|_| ())
    }
}
