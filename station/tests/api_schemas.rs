//! The web API's JSON schemas, checked in under `docs/schemas/api/`, are the ones its views
//! generate: a change of a view that is not in its schema (or a stale schema file) fails here.
//! `AGCVG_WRITE_SCHEMAS=1 cargo test -p agcvg-station --test api_schemas` rewrites them after
//! a deliberate change (and docs/web.md says what changed). What the running API answers is
//! validated against them in `web.rs`.

use std::path::PathBuf;

#[test]
fn checked_in_api_schemas_match_the_views() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/schemas");
    let write = std::env::var_os("AGCVG_WRITE_SCHEMAS").is_some();
    let schemas = agcvg_station::web::api_schemas();
    for (name, schema) in &schemas {
        let text = serde_json::to_string_pretty(schema).unwrap() + "\n";
        let path = dir.join(name);
        if write {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        let stored = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; AGCVG_WRITE_SCHEMAS=1 cargo test -p agcvg-station --test api_schemas writes it",
                path.display()
            )
        });
        assert_eq!(
            stored,
            text,
            "{} differs from the view: an API answer changed without its schema",
            path.display()
        );
    }
    let names: Vec<&str> = schemas.iter().map(|(n, _)| n.as_str()).collect();
    for entry in std::fs::read_dir(dir.join("api")).unwrap() {
        let name = format!("api/{}", entry.unwrap().file_name().to_string_lossy());
        assert!(names.contains(&name.as_str()), "stale schema {name}");
    }
}
