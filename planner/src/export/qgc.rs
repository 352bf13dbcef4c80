//! QGroundControl's `.plan` JSON (fileType Plan, mission version 2): SimpleItems with seven
//! params (param1..4, latitude, longitude, altitude), the planned home position and the
//! autopilot (`firmwareType`, a MAV_AUTOPILOT value).

use super::mission::{Item, FRAME_GLOBAL, TAKEOFF};
use super::Firmware;
use agcvg_shared::Plan;
use serde_json::{json, Value};

/// What a `.plan` carries beside its mission.
pub struct Extras {
    /// The inclusion fence's vertices, latitude and longitude (none: no fence).
    pub fence: Vec<(f64, f64)>,
    /// Rally points: latitude, longitude, altitude relative to home.
    pub rally: Vec<(f64, f64, f64)>,
}

/// QGroundControl's altitude modes (`AltitudeMode`, `globalPlanAltitudeMode`): relative to
/// home, and above mean sea level (MAV_FRAME_GLOBAL).
const ALT_RELATIVE: u8 = 1;
const ALT_AMSL: u8 = 2;

/// The mission as a `.plan` file; item 0 (home) becomes `plannedHomePosition`.
pub fn write(plan: &Plan, items: &[Item], firmware: Firmware, extras: &Extras) -> String {
    let home = &items[0];
    let amsl = items[1..].iter().any(|it| it.frame == FRAME_GLOBAL);
    let mode = if amsl { ALT_AMSL } else { ALT_RELATIVE };
    let mission_items: Vec<Value> = items[1..]
        .iter()
        .enumerate()
        .map(|(k, it)| {
            // A yaw of NaN ("keep heading") is written as null, as QGroundControl does.
            let yaw = if it.has_yaw() && (it.command == TAKEOFF || it.params[3] == 0.0) {
                Value::Null
            } else {
                json!(it.params[3])
            };
            json!({
                "type": "SimpleItem",
                "autoContinue": true,
                "command": it.command,
                "doJumpId": k + 1,
                "frame": it.frame,
                "params": [it.params[0], it.params[1], it.params[2], yaw, it.lat, it.lon, it.alt],
                "Altitude": it.alt,
                "AltitudeMode": mode,
                "AMSLAltAboveTerrain": Value::Null,
            })
        })
        .collect();
    let polygons: Vec<Value> = match extras.fence.len() >= 3 {
        true => vec![json!({
            "inclusion": true,
            "polygon": extras.fence.iter().map(|(lat, lon)| json!([lat, lon])).collect::<Vec<_>>(),
            "version": 1,
        })],
        false => vec![],
    };
    let rally: Vec<Value> = extras
        .rally
        .iter()
        .map(|(lat, lon, alt)| json!([lat, lon, alt]))
        .collect();
    let doc = json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "agcvg",
        "geoFence": { "circles": [], "polygons": polygons, "version": 2 },
        "rallyPoints": { "points": rally, "version": 2 },
        "mission": {
            "version": 2,
            "firmwareType": firmware.mav_autopilot(),
            "vehicleType": 2,
            "cruiseSpeed": plan.params.uav.speed,
            "hoverSpeed": plan.params.uav.speed,
            "globalPlanAltitudeMode": mode,
            "plannedHomePosition": [home.lat, home.lon, home.alt],
            "items": mission_items,
        }
    });
    serde_json::to_string_pretty(&doc).expect("JSON of plain values") + "\n"
}
