//! The autopilot's side of MAVLink: a state machine that takes the companion computer's
//! messages (commands, mode changes, position targets) and answers them as the firmware
//! documents (a `COMMAND_ACK` for every command, refusals with the firmware's result code and a
//! status text), flies the [`Body`] in its modes, and says what it does (heartbeat, position,
//! battery, landed state). No I/O here: `main.rs` moves its messages.

use crate::faults::{Fault, Refusable};
use crate::firmware::{Behaviour, Firmware, Kind, Mode, Modes};
use crate::physics::{Body, Goal, Params};
use agcvg_shared::geodesy::LocalFrame;
use mavlink::dialects::ardupilotmega::*;

mod rehearsal;
mod telemetry;

/// A copter on the ground this close to its carrier (m) stands on the carrier's pad.
pub const CARRIED_WITHIN: f64 = 3.0;

/// `MAV_CMD_COMPONENT_ARM_DISARM`'s param2 that forces a disarm in flight.
const FORCE: f32 = 21196.0;

/// How the simulated autopilot is set up.
#[derive(Clone, Debug)]
pub struct Config {
    /// The firmware it plays.
    pub firmware: Firmware,
    /// Copter or rover.
    pub kind: Kind,
    /// Home: latitude, longitude (degrees) and altitude above mean sea level (m).
    pub home: (f64, f64, f64),
    /// The body's motion, wind, noise and battery.
    pub params: Params,
    /// Seconds after boot until the GPS has a 3D fix (arming is refused before).
    pub fix_after: f64,
    /// Cruise speed until a command changes it, m/s.
    pub cruise: f64,
    /// Rehearsal faults.
    pub faults: Vec<Fault>,
    /// Below this fraction of its battery a flying copter lands by itself (its battery
    /// failsafe: PX4 `BAT_EMERGEN_THR`, 5% by default; ArduPilot `BATT_CRT_*` with
    /// `BATT_FS_CRT_ACT`).
    pub battery_critical: f64,
    /// Seconds a copter armed on the ground waits for a take-off before it disarms by itself
    /// (PX4 `COM_DISARM_PRFLT`, ArduPilot `DISARM_DELAY`: 10 s of the firmware's clock).
    pub disarm_delay: f64,
}

/// The simulated autopilot.
pub struct Autopilot {
    cfg: Config,
    modes: Modes,
    mode: Mode,
    armed: bool,
    body: Body,
    frame: LocalFrame,
    /// Seconds since boot.
    t: f64,
    /// Where guidance sends it: metres east, north of home, height above home.
    target: Option<(f64, f64, f64)>,
    cruise: f64,
    /// Height a take-off climbs to.
    takeoff_to: Option<f64>,
    /// When it touched down last (PX4 disarms 2 s after, `COM_DISARM_LAND`).
    touched_at: Option<f64>,
    /// When it was armed on the ground and no take-off has been commanded since.
    armed_idle_since: Option<f64>,
    /// When a pilot who took over (`pilot@T:S`) hands the vehicle back.
    handback_at: Option<f64>,
    fired: Vec<bool>,
    /// Refusals left per command kind.
    refusals: Vec<(Refusable, u32)>,
    silent_until: f64,
    texts: Vec<(MavSeverity, String)>,
    low_said: bool,
    /// `EXTENDED_SYS_STATE`'s interval (wall clock) asked for with
    /// `MAV_CMD_SET_MESSAGE_INTERVAL`; none: with the 1 Hz status.
    landed_every: Option<std::time::Duration>,
}

impl Autopilot {
    /// Boots the autopilot at home, disarmed, on the ground, in the firmware's boot mode.
    pub fn new(cfg: Config) -> Autopilot {
        let modes = Modes::new(cfg.firmware, cfg.kind);
        let refusals = cfg
            .faults
            .iter()
            .filter_map(|f| match f {
                Fault::Refuse { what, times } => Some((*what, *times)),
                _ => None,
            })
            .collect();
        let frame = LocalFrame::new(cfg.home.0, cfg.home.1).unwrap_or(LocalFrame {
            lat0: 0.0,
            lon0: 0.0,
        });
        Autopilot {
            modes,
            mode: modes.boot(),
            armed: false,
            body: Body::new(cfg.params.clone()),
            frame,
            t: 0.0,
            target: None,
            cruise: cfg.cruise,
            takeoff_to: None,
            touched_at: None,
            armed_idle_since: None,
            handback_at: None,
            fired: vec![false; cfg.faults.len()],
            refusals,
            silent_until: 0.0,
            texts: vec![(
                MavSeverity::MAV_SEVERITY_INFO,
                "agcvg-vehicle-sim ready".into(),
            )],
            low_said: false,
            landed_every: None,
            cfg,
        }
    }

    /// Seconds since boot.
    pub fn now(&self) -> f64 {
        self.t
    }

    /// How often `EXTENDED_SYS_STATE` goes out, when asked for faster than the status.
    pub fn landed_every(&self) -> Option<std::time::Duration> {
        self.landed_every
    }

    /// Whether the link is silent now (a rehearsal's heartbeat loss): nothing goes out and
    /// nothing is heard.
    pub fn silent(&self) -> bool {
        self.t < self.silent_until
    }

    /// The current mode.
    #[cfg(test)]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether armed.
    #[cfg(test)]
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The body.
    #[cfg(test)]
    pub fn body(&self) -> &Body {
        &self.body
    }

    fn has_fix(&self) -> bool {
        self.t >= self.cfg.fix_after
    }

    fn copter(&self) -> bool {
        self.cfg.kind == Kind::Copter
    }

    fn say(&mut self, severity: MavSeverity, text: impl Into<String>) {
        let text = text.into();
        tracing::info!(t = self.t, "{text}");
        self.texts.push((severity, text));
    }

    fn set_mode(&mut self, m: Mode, why: &str) {
        if m != self.mode {
            tracing::info!(t = self.t, from = self.mode.name, to = m.name, why, "mode");
            self.mode = m;
        }
        // A new guidance mode starts without a target (a reposition sets its own after).
        match m.behaviour {
            Behaviour::Hold | Behaviour::Manual | Behaviour::Guided => self.target = None,
            Behaviour::Land | Behaviour::Rtl | Behaviour::Takeoff => {}
        }
    }

    fn refuse_now(&mut self, what: Refusable) -> bool {
        if let Some(r) = self.refusals.iter_mut().find(|r| r.0 == what && r.1 > 0) {
            r.1 -= 1;
            return true;
        }
        false
    }

    /// A copter standing on its carrier's pad (on the ground, within [`CARRIED_WITHIN`] m of
    /// where the carrier reports itself at `lat`, `lon`) goes where the carrier goes: the UGV
    /// drives it between rendezvous.
    pub fn carried_to(&mut self, lat: f64, lon: f64) {
        if !self.copter() || !self.body.landed {
            return;
        }
        let (x, y) = self.frame.to_local(lat, lon);
        if (x - self.body.x).hypot(y - self.body.y) <= CARRIED_WITHIN {
            self.body.x = x;
            self.body.y = y;
            self.body.v = (0.0, 0.0, 0.0);
        }
    }

    /// Takes one message from the companion computer; returns what goes back at once.
    pub fn handle(&mut self, msg: &MavMessage) -> Vec<MavMessage> {
        if self.silent() {
            return Vec::new();
        }
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                let p = [
                    c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                ];
                let at = Position::Degrees(c.param5 as f64, c.param6 as f64, c.param7 as f64);
                let (result, extra) = self.command(c.command, p, at, false);
                let mut out = vec![ack(c.command, result)];
                out.extend(extra);
                out
            }
            MavMessage::COMMAND_INT(c) => {
                let p = [c.param1, c.param2, c.param3, c.param4, 0.0, 0.0, c.z];
                let at = Position::Int(c.x, c.y, c.z as f64, c.frame);
                let (result, extra) = self.command(c.command, p, at, true);
                let mut out = vec![ack(c.command, result)];
                out.extend(extra);
                out
            }
            // Deprecated since 2015, and still what ground stations send (pymavlink's
            // `set_mode` for ArduPilot, QGroundControl for PX4).
            #[allow(deprecated)]
            MavMessage::SET_MODE(m) => {
                let r = self.change_mode(m.custom_mode);
                vec![ack(MavCmd::MAV_CMD_DO_SET_MODE, r)]
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(s) => {
                let guided = self.mode.behaviour == Behaviour::Guided;
                let flying = !self.copter() || !self.body.landed;
                if guided && flying && self.armed {
                    let (x, y) = self
                        .frame
                        .to_local(s.lat_int as f64 * 1e-7, s.lon_int as f64 * 1e-7);
                    let z = self.height(s.alt as f64, s.coordinate_frame);
                    self.target = Some((x, y, z));
                }
                Vec::new()
            }
            _ => Vec::new(),
        }
    }

    /// Height above home of an altitude given in `frame`.
    #[allow(deprecated)]
    fn height(&self, alt: f64, frame: MavFrame) -> f64 {
        match frame {
            MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => alt - self.cfg.home.2,
            _ => alt,
        }
    }

    fn change_mode(&mut self, custom: u32) -> MavResult {
        if self.refuse_now(Refusable::Mode) {
            self.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Mode change refused (rehearsal)",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        let Some(m) = self.modes.by_number(custom) else {
            self.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Unknown mode {custom}"),
            );
            return MavResult::MAV_RESULT_DENIED;
        };
        if m.behaviour == Behaviour::Takeoff && !self.armed {
            return crate::firmware::not_ready(self.cfg.firmware);
        }
        if m.behaviour == Behaviour::Takeoff {
            self.takeoff_to = Some(2.5);
        }
        self.set_mode(m, "commanded");
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// One command; its result and any message that answers it besides the ack.
    fn command(
        &mut self,
        cmd: MavCmd,
        p: [f32; 7],
        at: Position,
        int: bool,
    ) -> (MavResult, Vec<MavMessage>) {
        use MavCmd::*;
        let fw = self.cfg.firmware;
        let r = match cmd {
            MAV_CMD_COMPONENT_ARM_DISARM if p[0] >= 0.5 => self.arm(),
            MAV_CMD_COMPONENT_ARM_DISARM => {
                if self.copter() && !self.body.landed && p[1] != FORCE {
                    self.say(MavSeverity::MAV_SEVERITY_WARNING, "Disarm refused: flying");
                    crate::firmware::not_ready(fw)
                } else {
                    self.disarm("commanded");
                    MavResult::MAV_RESULT_ACCEPTED
                }
            }
            MAV_CMD_NAV_TAKEOFF => self.takeoff(p[6]),
            MAV_CMD_NAV_LAND if self.copter() => match self.modes.first(Behaviour::Land) {
                Some(m) => {
                    self.set_mode(m, "land command");
                    MavResult::MAV_RESULT_ACCEPTED
                }
                None => MavResult::MAV_RESULT_UNSUPPORTED,
            },
            MAV_CMD_NAV_RETURN_TO_LAUNCH => match self.modes.first(Behaviour::Rtl) {
                Some(m) => {
                    self.set_mode(m, "rtl command");
                    MavResult::MAV_RESULT_ACCEPTED
                }
                None => MavResult::MAV_RESULT_UNSUPPORTED,
            },
            MAV_CMD_DO_SET_MODE => self.change_mode(self.modes.from_set_mode_command(p[1], p[2])),
            MAV_CMD_DO_CHANGE_SPEED => {
                if p[1] > 0.0 {
                    self.cruise = (p[1] as f64).min(self.body.params().max_speed);
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MAV_CMD_DO_REPOSITION => self.reposition(p, at, int),
            MAV_CMD_SET_MESSAGE_INTERVAL => {
                // EXTENDED_SYS_STATE (245) at the rate asked for (param2 µs; 0 or less: the
                // default 1 Hz); other messages keep their rates.
                if p[0] as u32 == 245 {
                    self.landed_every = (p[1] > 0.0)
                        .then(|| std::time::Duration::from_secs_f64(p[1] as f64 * 1e-6));
                }
                MavResult::MAV_RESULT_ACCEPTED
            }
            MAV_CMD_REQUEST_MESSAGE if p[0] as u32 == 242 => {
                return (MavResult::MAV_RESULT_ACCEPTED, vec![self.home_position()]);
            }
            MAV_CMD_REQUEST_MESSAGE => MavResult::MAV_RESULT_ACCEPTED,
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        (r, Vec::new())
    }

    fn arm(&mut self) -> MavResult {
        let fw = self.cfg.firmware;
        if self.armed {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        let refusal = if !self.has_fix() {
            Some("Need 3D Fix")
        } else if matches!(self.mode.behaviour, Behaviour::Land | Behaviour::Rtl) {
            Some("Mode not armable")
        } else if self.refuse_now(Refusable::Arm) {
            Some("Check failed (rehearsal)")
        } else {
            None
        };
        if let Some(why) = refusal {
            let text = match fw {
                Firmware::Ardupilot => format!("PreArm: {why}"),
                Firmware::Px4 => format!("Arming denied: {why}"),
            };
            self.say(MavSeverity::MAV_SEVERITY_CRITICAL, text);
            return crate::firmware::not_ready(fw);
        }
        self.armed = true;
        self.touched_at = None;
        self.armed_idle_since = Some(self.t);
        self.say(MavSeverity::MAV_SEVERITY_INFO, "Armed");
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn disarm(&mut self, why: &str) {
        if self.armed {
            self.armed = false;
            self.target = None;
            self.takeoff_to = None;
            self.say(MavSeverity::MAV_SEVERITY_INFO, format!("Disarmed ({why})"));
        }
    }

    /// `MAV_CMD_NAV_TAKEOFF`: ArduPilot takes param7 as metres above home and takes off in
    /// GUIDED only; PX4 takes param7 as altitude above mean sea level (NaN: its default
    /// 2.5 m above home) and switches to `AUTO.TAKEOFF`, then Hold at the top.
    fn takeoff(&mut self, alt: f32) -> MavResult {
        let fw = self.cfg.firmware;
        if !self.copter() {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        if !self.armed || !self.body.landed {
            self.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                if self.armed {
                    "Takeoff refused: already flying"
                } else {
                    "Takeoff refused: not armed"
                },
            );
            return crate::firmware::not_ready(fw);
        }
        if self.refuse_now(Refusable::Takeoff) {
            self.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Takeoff refused (rehearsal)",
            );
            return crate::firmware::not_ready(fw);
        }
        let height = match fw {
            Firmware::Ardupilot => {
                if self.mode.behaviour != Behaviour::Guided {
                    self.say(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Takeoff refused: not in GUIDED",
                    );
                    return MavResult::MAV_RESULT_FAILED;
                }
                alt as f64
            }
            Firmware::Px4 => {
                let h = if alt.is_nan() {
                    2.5
                } else {
                    alt as f64 - self.cfg.home.2
                };
                if let Some(m) = self.modes.first(Behaviour::Takeoff) {
                    self.set_mode(m, "takeoff command");
                }
                h
            }
        };
        if height <= 0.5 {
            return MavResult::MAV_RESULT_DENIED;
        }
        self.takeoff_to = Some(height);
        self.target = None;
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// `MAV_CMD_DO_REPOSITION`: fly to a point and hold there. PX4 switches to Hold
    /// (`AUTO.LOITER`) and takes param1 as the ground speed; ArduPilot needs GUIDED, or param2's
    /// bit 0 (`MAV_DO_REPOSITION_FLAGS_CHANGE_MODE`) to switch to it, and takes it only as a
    /// `COMMAND_INT`.
    fn reposition(&mut self, p: [f32; 7], at: Position, int: bool) -> MavResult {
        let fw = self.cfg.firmware;
        if fw == Firmware::Ardupilot && !int {
            return MavResult::MAV_RESULT_COMMAND_INT_ONLY;
        }
        if self.refuse_now(Refusable::Reposition) {
            self.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                "Reposition refused (rehearsal)",
            );
            return MavResult::MAV_RESULT_DENIED;
        }
        if !self.armed || (self.copter() && (self.body.landed || self.takeoff_to.is_some())) {
            return crate::firmware::not_ready(fw);
        }
        let (lat, lon, alt, frame) = match at {
            Position::Degrees(lat, lon, alt) => (lat, lon, alt, MavFrame::MAV_FRAME_GLOBAL),
            Position::Int(x, y, z, frame) => (x as f64 * 1e-7, y as f64 * 1e-7, z, frame),
        };
        if !(lat.is_finite() && lon.is_finite()) || lat.abs() > 90.0 || lon.abs() > 180.0 {
            return MavResult::MAV_RESULT_DENIED;
        }
        match fw {
            Firmware::Ardupilot => {
                if self.mode.behaviour != Behaviour::Guided {
                    if (p[1] as u32) & 1 == 0 {
                        return MavResult::MAV_RESULT_DENIED;
                    }
                    let Some(g) = self.modes.first(Behaviour::Guided) else {
                        return MavResult::MAV_RESULT_UNSUPPORTED;
                    };
                    self.set_mode(g, "reposition");
                }
            }
            Firmware::Px4 => {
                if p[0] > 0.0 {
                    self.cruise = (p[0] as f64).min(self.body.params().max_speed);
                }
                if let Some(h) = self.modes.first(Behaviour::Hold) {
                    self.set_mode(h, "reposition");
                }
            }
        }
        let (x, y) = self.frame.to_local(lat, lon);
        let z = if alt.is_finite() && self.copter() {
            self.height(alt, frame)
        } else {
            self.body.z
        };
        self.target = Some((x, y, z));
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Moves time on by `dt` s: faults due, the mode's behaviour, the body.
    pub fn step(&mut self, dt: f64) {
        self.t += dt;
        self.faults_due();
        let copter = self.copter();
        let home_rtl = 15.0_f64;
        let goal = match self.mode.behaviour {
            _ if !self.armed => Goal::Stay,
            Behaviour::Takeoff | Behaviour::Guided if self.takeoff_to.is_some() => {
                Goal::Height(self.takeoff_to.unwrap_or(0.0))
            }
            Behaviour::Guided | Behaviour::Hold => match self.target {
                Some((x, y, z)) => Goal::To {
                    x,
                    y,
                    z,
                    speed: self.cruise,
                },
                None => Goal::Stay,
            },
            Behaviour::Takeoff | Behaviour::Manual => Goal::Stay,
            Behaviour::Land => Goal::Down,
            Behaviour::Rtl => {
                let far = self.body.x.hypot(self.body.y) > 1.0;
                if !copter {
                    Goal::To {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        speed: self.cruise,
                    }
                } else if far && self.body.z < home_rtl - 0.1 {
                    Goal::Height(home_rtl)
                } else if far {
                    Goal::To {
                        x: 0.0,
                        y: 0.0,
                        z: self.body.z,
                        speed: self.cruise,
                    }
                } else {
                    Goal::Down
                }
            }
        };
        // A pad's charger charges a landed pack whether or not the motors are armed.
        let charging = copter && self.body.landed;
        let touched = self.body.step(self.t, dt, goal, copter, charging);
        if let Some(h) = self.takeoff_to {
            if (self.body.z - h).abs() < 0.05 {
                self.takeoff_to = None;
                self.say(MavSeverity::MAV_SEVERITY_INFO, "Takeoff complete");
                if self.mode.behaviour == Behaviour::Takeoff {
                    if let Some(m) = self.modes.first(Behaviour::Hold) {
                        self.set_mode(m, "takeoff done");
                    }
                }
            }
        }
        if touched {
            self.say(MavSeverity::MAV_SEVERITY_INFO, "Landed");
            self.touched_at = Some(self.t);
            // ArduPilot disarms as a landing in LAND (or RTL) ends; PX4 2 s after it.
            if self.cfg.firmware == Firmware::Ardupilot {
                self.disarm("landed");
            }
        }
        if let Some(at) = self.armed_idle_since {
            if !self.armed || self.takeoff_to.is_some() || !self.body.landed {
                self.armed_idle_since = None;
            } else if copter && self.t - at >= self.cfg.disarm_delay {
                self.armed_idle_since = None;
                self.disarm("no take-off after arming");
            }
        }
        if let (Firmware::Px4, Some(at)) = (self.cfg.firmware, self.touched_at) {
            if self.armed && self.body.landed && self.t - at >= 2.0 {
                self.disarm("landed");
            }
        }
        self.battery_failsafe();
    }

    fn battery_failsafe(&mut self) {
        let b = self.body.battery;
        if !self.copter() || self.body.landed {
            self.low_said = false;
            return;
        }
        if b <= 0.0 {
            self.say(
                MavSeverity::MAV_SEVERITY_EMERGENCY,
                "Battery empty: motors stopped",
            );
            self.body.z = 0.0;
            self.body.landed = true;
            self.disarm("battery empty");
            return;
        }
        if b < 0.15 && !self.low_said {
            self.low_said = true;
            self.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Battery low: {:.0}%", b * 100.0),
            );
        }
        if b < self.cfg.battery_critical && self.mode.behaviour != Behaviour::Land {
            if let Some(m) = self.modes.first(Behaviour::Land) {
                self.say(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Battery critical: landing",
                );
                self.set_mode(m, "battery failsafe");
            }
        }
    }
}

/// Where a command points.
#[derive(Clone, Copy, Debug)]
enum Position {
    /// `COMMAND_LONG`: latitude, longitude degrees, altitude m above mean sea level.
    Degrees(f64, f64, f64),
    /// `COMMAND_INT`: latitude, longitude in 1e-7 degrees, altitude m in `frame`.
    Int(i32, i32, f64, MavFrame),
}

fn ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        ..COMMAND_ACK_DATA::DEFAULT
    })
}

#[cfg(test)]
#[path = "autopilot/tests.rs"]
mod tests;
