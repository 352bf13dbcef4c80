//! QGroundControl's `.plan` JSON (fileType Plan, mission version 2): SimpleItems with seven
//! params (param1..4, latitude, longitude, altitude), the planned home position and the
//! autopilot (`firmwareType`, a MAV_AUTOPILOT value).

use super::mission::{Item, TAKEOFF};
use super::Firmware;
use agcvg_shared::Plan;
use serde_json::{json, Value};

/// The mission as a `.plan` file; item 0 (home) becomes `plannedHomePosition`.
pub fn write(plan: &Plan, items: &[Item], firmware: Firmware) -> String {
    let home = &items[0];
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
                "AltitudeMode": 1,
                "AMSLAltAboveTerrain": Value::Null,
            })
        })
        .collect();
    let doc = json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "agcvg",
        "geoFence": { "circles": [], "polygons": [], "version": 2 },
        "rallyPoints": { "points": [], "version": 2 },
        "mission": {
            "version": 2,
            "firmwareType": firmware.mav_autopilot(),
            "vehicleType": 2,
            "cruiseSpeed": plan.params.uav.speed,
            "hoverSpeed": plan.params.uav.speed,
            "plannedHomePosition": [home.lat, home.lon, home.alt],
            "items": mission_items,
        }
    });
    serde_json::to_string_pretty(&doc).expect("JSON of plain values") + "\n"
}
