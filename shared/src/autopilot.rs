//! What each autopilot firmware calls its flight modes over MAVLink: the `custom_mode` numbers
//! and names of PX4 and ArduPilot, for copters and rovers, and what the vehicle does in each.
//! From the firmwares' documentation (ArduPilot's mode tables for Copter and Rover; PX4's
//! `px4_custom_mode.h`), and checked against pymavlink's tables
//! (`vehicle-sim/tests/pymavlink.rs`). Used by the agent's MAVLink backend and by the vehicle
//! simulator.

use std::str::FromStr;

/// An autopilot firmware.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Firmware {
    /// PX4 (heartbeat autopilot `MAV_AUTOPILOT_PX4`).
    Px4,
    /// ArduPilot (heartbeat autopilot `MAV_AUTOPILOT_ARDUPILOTMEGA`).
    Ardupilot,
}

/// The kind of vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A multirotor (heartbeat type `MAV_TYPE_QUADROTOR`).
    Copter,
    /// A ground vehicle (heartbeat type `MAV_TYPE_GROUND_ROVER`).
    Rover,
}

/// What the vehicle does in a mode, which each firmware names and numbers its own way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Behaviour {
    /// A pilot's mode (ArduPilot STABILIZE or MANUAL, PX4 Manual/Position): nothing external
    /// guides the vehicle (the simulator holds it where it is).
    Manual,
    /// Hold where it is (ArduPilot Copter LOITER, Rover HOLD; PX4 Hold, `AUTO.LOITER`). PX4
    /// flies to a `DO_REPOSITION` target in this mode and holds there.
    Hold,
    /// External guidance (ArduPilot GUIDED; PX4 Offboard).
    Guided,
    /// Climbing to the take-off altitude (PX4 `AUTO.TAKEOFF`; ArduPilot takes off in GUIDED).
    Takeoff,
    /// Descending to land where it is (ArduPilot LAND, PX4 `AUTO.LAND`).
    Land,
    /// Return to launch (ArduPilot RTL, PX4 `AUTO.RTL`).
    Rtl,
}

impl FromStr for Firmware {
    type Err = String;

    fn from_str(s: &str) -> Result<Firmware, String> {
        match s {
            "px4" => Ok(Firmware::Px4),
            "ardupilot" => Ok(Firmware::Ardupilot),
            _ => Err(format!("unknown firmware {s:?}: px4 or ardupilot")),
        }
    }
}

impl FromStr for Kind {
    type Err = String;

    fn from_str(s: &str) -> Result<Kind, String> {
        match s {
            "copter" => Ok(Kind::Copter),
            "rover" => Ok(Kind::Rover),
            _ => Err(format!("unknown vehicle kind {s:?}: copter or rover")),
        }
    }
}

impl Firmware {
    /// Its name on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Firmware::Px4 => "px4",
            Firmware::Ardupilot => "ardupilot",
        }
    }
}

impl Kind {
    /// Its name on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Copter => "copter",
            Kind::Rover => "rover",
        }
    }
}

/// PX4's `custom_mode`: main mode in bits 16-23, sub mode in bits 24-31.
const fn px4(main: u32, sub: u32) -> u32 {
    (main << 16) | (sub << 24)
}
const PX4_MANUAL: u32 = px4(1, 0);
const PX4_POSCTL: u32 = px4(3, 0);
const PX4_TAKEOFF: u32 = px4(4, 2);
const PX4_LOITER: u32 = px4(4, 3);
const PX4_MISSION: u32 = px4(4, 4);
const PX4_RTL: u32 = px4(4, 5);
const PX4_LAND: u32 = px4(4, 6);
const PX4_OFFBOARD: u32 = px4(6, 0);

/// A firmware's modes for one kind of vehicle: (custom mode, name, behaviour).
fn table(fw: Firmware, kind: Kind) -> &'static [(u32, &'static str, Behaviour)] {
    use Behaviour::*;
    match (fw, kind) {
        (Firmware::Ardupilot, Kind::Copter) => &[
            (0, "STABILIZE", Manual),
            (2, "ALT_HOLD", Manual),
            (4, "GUIDED", Guided),
            (5, "LOITER", Hold),
            (6, "RTL", Rtl),
            (9, "LAND", Land),
            (17, "BRAKE", Hold),
        ],
        (Firmware::Ardupilot, Kind::Rover) => &[
            (0, "MANUAL", Manual),
            (4, "HOLD", Hold),
            (5, "LOITER", Hold),
            (11, "RTL", Rtl),
            (15, "GUIDED", Guided),
        ],
        (Firmware::Px4, Kind::Copter) => &[
            (PX4_MANUAL, "MANUAL", Manual),
            (PX4_POSCTL, "POSCTL", Manual),
            (PX4_TAKEOFF, "AUTO.TAKEOFF", Takeoff),
            (PX4_LOITER, "AUTO.LOITER", Hold),
            (PX4_MISSION, "AUTO.MISSION", Hold),
            (PX4_RTL, "AUTO.RTL", Rtl),
            (PX4_LAND, "AUTO.LAND", Land),
            (PX4_OFFBOARD, "OFFBOARD", Guided),
        ],
        (Firmware::Px4, Kind::Rover) => &[
            (PX4_MANUAL, "MANUAL", Manual),
            (PX4_LOITER, "AUTO.LOITER", Hold),
            (PX4_MISSION, "AUTO.MISSION", Hold),
            (PX4_RTL, "AUTO.RTL", Rtl),
            (PX4_OFFBOARD, "OFFBOARD", Guided),
        ],
    }
}

/// One mode of a firmware.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mode {
    /// Its `custom_mode`.
    pub custom: u32,
    /// Its name as the firmware's ground stations show it.
    pub name: &'static str,
    /// What the vehicle does in it.
    pub behaviour: Behaviour,
}

/// The modes of one firmware on one kind of vehicle.
#[derive(Clone, Copy, Debug)]
pub struct Modes {
    fw: Firmware,
    kind: Kind,
}

impl Modes {
    /// For `fw` on `kind`.
    pub fn new(fw: Firmware, kind: Kind) -> Modes {
        Modes { fw, kind }
    }

    /// The mode numbered `custom`, if the firmware has it on this kind of vehicle.
    pub fn by_number(&self, custom: u32) -> Option<Mode> {
        table(self.fw, self.kind)
            .iter()
            .find(|m| m.0 == custom)
            .map(|&(custom, name, behaviour)| Mode {
                custom,
                name,
                behaviour,
            })
    }

    /// Every mode, in the firmware's order.
    pub fn all(&self) -> Vec<Mode> {
        table(self.fw, self.kind)
            .iter()
            .filter_map(|m| self.by_number(m.0))
            .collect()
    }

    /// The first mode that behaves as `b` (the one the firmware itself switches to: PX4's
    /// `AUTO.LOITER` for Hold, ArduPilot Copter's LOITER).
    pub fn first(&self, b: Behaviour) -> Option<Mode> {
        table(self.fw, self.kind)
            .iter()
            .find(|m| m.2 == b)
            .and_then(|m| self.by_number(m.0))
    }

    /// The mode the vehicle boots in: ArduPilot Copter STABILIZE, Rover MANUAL; PX4 Hold
    /// (`AUTO.LOITER`, what a PX4 vehicle with a position fix and no RC falls to).
    pub fn boot(&self) -> Mode {
        match self.fw {
            Firmware::Ardupilot => self.first(Behaviour::Manual),
            Firmware::Px4 => self.first(Behaviour::Hold),
        }
        .expect("every table has it")
    }

    /// The `custom_mode` a `MAV_CMD_DO_SET_MODE` asks for: ArduPilot's param2 is the mode
    /// number; PX4's param2 is the main mode and param3 the sub mode.
    pub fn from_set_mode_command(&self, param2: f32, param3: f32) -> u32 {
        match self.fw {
            Firmware::Ardupilot => param2 as u32,
            Firmware::Px4 => px4(param2 as u32, param3 as u32),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_modes_are_numbered_as_px4_custom_mode_h_packs_them() {
        let m = Modes::new(Firmware::Px4, Kind::Copter);
        // AUTO (4) / LOITER (3): 4 << 16 | 3 << 24.
        assert_eq!(m.first(Behaviour::Hold).unwrap().custom, 0x0304_0000);
        assert_eq!(m.by_number(px4(4, 6)).unwrap().name, "AUTO.LAND");
        assert_eq!(m.from_set_mode_command(4.0, 2.0), PX4_TAKEOFF);
        assert_eq!(m.boot().name, "AUTO.LOITER");
    }

    #[test]
    fn ardupilot_modes_differ_between_copter_and_rover() {
        let c = Modes::new(Firmware::Ardupilot, Kind::Copter);
        let r = Modes::new(Firmware::Ardupilot, Kind::Rover);
        assert_eq!(c.first(Behaviour::Guided).unwrap().custom, 4);
        assert_eq!(r.first(Behaviour::Guided).unwrap().custom, 15);
        assert_eq!(r.by_number(4).unwrap().name, "HOLD");
        assert!(r.first(Behaviour::Land).is_none(), "a rover does not land");
        assert_eq!(c.from_set_mode_command(9.0, 0.0), 9);
    }
}
