//! The web API's JSON schemas, generated from the views the API serialises and checked in
//! under `docs/schemas/api/` (`station/tests/api_schemas.rs` fails when they differ).

use super::{ApiError, ApiEvent, CommandSent, MissionView, VehicleView};
use schemars::JsonSchema;

/// One answer's schema, with its `$id` and what it answers.
fn one<T: JsonSchema>(name: &str, answers: &str) -> (String, serde_json::Value) {
    let mut v = schemars::schema_for!(T).to_value();
    if let Some(o) = v.as_object_mut() {
        o.insert("$id".into(), format!("api/{name}").into());
        o.insert("description".into(), answers.into());
    }
    (format!("api/{name}"), v)
}

/// Every API answer's schema, with its file name under `docs/schemas/` (docs/web.md).
pub fn api_schemas() -> Vec<(String, serde_json::Value)> {
    vec![
        one::<Vec<MissionView>>("missions.json", "GET /api/missions: every mission"),
        one::<Vec<VehicleView>>("vehicles.json", "GET /api/vehicles: every vehicle"),
        one::<VehicleView>("vehicle.json", "GET /api/vehicles/<id>: one vehicle"),
        one::<ApiEvent>(
            "event.json",
            "The data of one event of GET /api/events (server-sent events; the event's name is its `type`)",
        ),
        one::<CommandSent>(
            "command.json",
            "POST /api/missions/<id>/command ({\"order\": \"hold\" | \"resume\" | \"abort\" | \"end\", \"vehicles\": [...]}): the command sent and each vehicle's answer",
        ),
        one::<ApiError>(
            "error.json",
            "Any error answer: an unknown id or page (404), a command the page may not send (403) or that does not parse (400, 415, 422)",
        ),
    ]
}
