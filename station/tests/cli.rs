//! The binary end to end: a plan is written and validates; bad input exits non-zero with a
//! message that names the problem, never a panic.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
}

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
        .join("scenario.toml")
}

/// `plan` writes a plan, an SVG and a summary; `validate` accepts the plan it wrote.
#[test]
fn plan_then_validate_round_trips() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli");
    std::fs::create_dir_all(&out).unwrap();
    let (plan, svg) = (out.join("plan.json"), out.join("plan.svg"));
    let o = bin()
        .args([
            "plan",
            scenario("field-trial-small").to_str().unwrap(),
            "--method",
            "greedy",
            "--out",
        ])
        .arg(&plan)
        .arg("--svg")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = String::from_utf8_lossy(&o.stderr);
    assert!(
        summary.contains("rendezvous") && summary.contains("overhead"),
        "{summary}"
    );
    let text = std::fs::read_to_string(&plan).unwrap();
    assert!(text.contains("\"format\": \"agcvg-plan\"") && text.contains("\"method\": \"greedy\""));
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    let o = bin()
        .args(["validate", scenario("field-trial-small").to_str().unwrap()])
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
}

/// `compare --json` gives every method and the lower bound for each scenario.
#[test]
fn compare_json_lists_every_method() {
    let o = bin()
        .args([
            "compare",
            "--json",
            scenario("overlapping-fields").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let results = v[0]["results"].as_array().unwrap();
    let names: Vec<&str> = results
        .iter()
        .map(|r| r["method"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["agcvg", "greedy", "agcvg+"]);
    assert!(results.iter().all(|r| r["valid"] == true));
    assert!(
        v[0]["lower_bound"]["overhead"].as_f64().unwrap()
            <= results[2]["overhead"].as_f64().unwrap()
    );
}

/// Bad input: exit code 1, the file named, no panic.
#[test]
fn bad_scenario_exits_non_zero_without_panic() {
    let o = bin()
        .args(["plan", "/nonexistent/scenario.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("/nonexistent/scenario.toml") && !err.contains("panicked"),
        "{err}"
    );
    let o = bin()
        .args([
            "plan",
            scenario("orchard").to_str().unwrap(),
            "--method",
            "fastest",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown method"));
}

/// A plan file that is not JSON is refused by `validate` with its name.
#[test]
fn validate_refuses_a_broken_plan_file() {
    let p = Path::new(env!("CARGO_TARGET_TMPDIR")).join("broken-plan.json");
    std::fs::write(&p, "{ nope").unwrap();
    let o = bin()
        .args(["validate", scenario("orchard").to_str().unwrap()])
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("broken-plan.json") && !err.contains("panicked"),
        "{err}"
    );
}

/// Southern and western coordinates and negative headings are values, not flags; a latitude,
/// longitude or heading out of range is refused (exit 1) with the reason.
#[test]
fn export_takes_negative_coordinates_and_refuses_impossible_ones() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-origin");
    std::fs::create_dir_all(&out).unwrap();
    let plan = out.join("plan.json");
    let o = bin()
        .args([
            "plan",
            scenario("field-trial-small").to_str().unwrap(),
            "--out",
        ])
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success());
    let export = |origin: &str, heading: &str| {
        bin()
            .arg("export")
            .arg(&plan)
            .args(["--vehicle", "uav1", "--format", "wpl", "--origin", origin])
            .args(["--heading", heading])
            .output()
            .unwrap()
    };
    let o = export("-33.86,151.21", "-90");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let wpl = String::from_utf8_lossy(&o.stdout);
    assert!(
        wpl.lines()
            .nth(1)
            .unwrap()
            .contains("-33.86000000\t151.21000000"),
        "{wpl}"
    );
    for (origin, heading, why) in [
        ("95,10", "0", "latitude 95"),
        ("10,-181", "0", "longitude -181"),
        ("10,10", "400", "heading 400"),
    ] {
        let o = export(origin, heading);
        assert_eq!(o.status.code(), Some(1), "{origin} {heading}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(why), "{why}");
    }
}

/// `validate --json` gives the verdict, the violations and the recomputed metrics; a broken plan
/// is still exit 1.
#[test]
fn validate_speaks_json() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-validate-json");
    std::fs::create_dir_all(&out).unwrap();
    let plan = out.join("plan.json");
    let sc = scenario("field-trial-small");
    let o = bin()
        .args(["plan", sc.to_str().unwrap(), "--out"])
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success());
    let o = bin()
        .args(["validate", sc.to_str().unwrap()])
        .arg(&plan)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["valid"], true);
    assert!(v["metrics"]["makespan"].as_f64().unwrap() > 0.0);
    // The same plan against another scenario breaks it.
    let o = bin()
        .args(["validate", scenario("orchard").to_str().unwrap()])
        .arg(&plan)
        .arg("--json")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["valid"], false);
    assert!(!v["violations"].as_array().unwrap().is_empty());
}
