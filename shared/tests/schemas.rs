//! The JSON schemas of the wire messages and of the plan file, checked in under
//! `docs/schemas/`, are the ones the types generate: a change of a message that is not in its schema (or a stale schema file)
//! fails here. `AGCVG_WRITE_SCHEMAS=1 cargo test -p agcvg-shared --test schemas` rewrites them
//! after a deliberate change (bump the message's VERSION too).

use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/schemas")
}

#[test]
fn checked_in_schemas_match_the_types() {
    let dir = dir();
    let write = std::env::var_os("AGCVG_WRITE_SCHEMAS").is_some();
    let mut schemas = agcvg_shared::schemas();
    schemas.push(agcvg_shared::plan_schema());
    if write {
        std::fs::create_dir_all(&dir).unwrap();
    }
    for (name, schema) in &schemas {
        let text = serde_json::to_string_pretty(schema).unwrap() + "\n";
        let path = dir.join(name);
        if write {
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        let stored = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; AGCVG_WRITE_SCHEMAS=1 cargo test -p agcvg-shared --test schemas writes it",
                path.display()
            )
        });
        assert_eq!(
            stored,
            text,
            "{} differs from the type: a message changed without its schema (and version)",
            path.display()
        );
    }
    // No schema of a message that is gone or of an old version (the web API's are in `api/`,
    // the station's).
    let names: Vec<&str> = schemas.iter().map(|(n, _)| n.as_str()).collect();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".json") {
            assert!(names.contains(&name.as_str()), "stale schema {name}");
        }
    }
}

/// Each schema names its message's encoding tag and lists the fields in their postcard order.
#[test]
fn schemas_name_the_encoding_and_the_field_order() {
    use agcvg_shared::{Message, VehicleState};
    let s = agcvg_shared::schema::<VehicleState>();
    assert_eq!(s["x-agcvg-encoding"], VehicleState::encoding());
    let props: Vec<&String> = s["properties"].as_object().unwrap().keys().collect();
    assert_eq!(
        props,
        [
            "mission",
            "vehicle",
            "completed",
            "point",
            "t",
            "x",
            "y",
            "mode",
            "battery",
            "margin",
            "phase",
            "delay",
            "executed",
            "rendezvous",
            "start_ms",
            "commands"
        ]
    );
    let required: Vec<&str> = s["required"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(required.contains(&"battery") && required.contains(&"phase"));
}
