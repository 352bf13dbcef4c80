//! What each firmware says about itself in MAVLink terms (the mode tables are in
//! `agcvg_shared::autopilot`): its identity in the heartbeat and the result code it answers a
//! command it is not ready for with.

pub use agcvg_shared::autopilot::{Behaviour, Firmware, Kind, Mode, Modes};
use mavlink::dialects::ardupilotmega::{MavAutopilot, MavResult, MavType};

/// The heartbeat's `autopilot`.
pub fn autopilot(fw: Firmware) -> MavAutopilot {
    match fw {
        Firmware::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
        Firmware::Ardupilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    }
}

/// The result of a command refused because the vehicle is not ready for it (arming without
/// a position fix, a take-off while disarmed): PX4's commander answers
/// `TEMPORARILY_REJECTED` ("command temporarily rejected"), ArduPilot `FAILED` (with a
/// `PreArm:` status text for arming).
pub fn not_ready(fw: Firmware) -> MavResult {
    match fw {
        Firmware::Px4 => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        Firmware::Ardupilot => MavResult::MAV_RESULT_FAILED,
    }
}

/// The heartbeat's `type`.
pub fn mavtype(kind: Kind) -> MavType {
    match kind {
        Kind::Copter => MavType::MAV_TYPE_QUADROTOR,
        Kind::Rover => MavType::MAV_TYPE_GROUND_ROVER,
    }
}
