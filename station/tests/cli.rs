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
    // Progress on stderr as each scenario ends (the JSON alone on stdout).
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("compare: 1/1 ") && err.contains("overlapping-fields"),
        "{err}"
    );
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

/// Bad input: exit code 1, the file named, no panic; a value the command line cannot take is
/// exit code 2.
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
    // A value the command line cannot take is usage: exit 2 (docs/runtime.md).
    assert_eq!(o.status.code(), Some(2));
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
/// longitude or heading out of range is refused (exit 2, usage) with the reason.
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
    let export_as = |format: &str, origin: &str, heading: Option<&str>| {
        bin()
            .arg("export")
            .arg(&plan)
            .args(["--vehicle", "uav1", "--format", format, "--origin", origin])
            .args(heading.map(|h| ["--heading", h]).into_iter().flatten())
            .output()
            .unwrap()
    };
    let export = |origin: &str, heading: &str| export_as("goals", origin, Some(heading));
    let o = export_as("wpl", "-33.86,151.21", None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let wpl = String::from_utf8_lossy(&o.stdout);
    // Home is the first take-off, on the 6 m x 10 m plot around the launch point given.
    let home: Vec<f64> = wpl
        .lines()
        .nth(1)
        .unwrap()
        .split('\t')
        .map(|f| f.parse().unwrap())
        .collect();
    let d = agcvg_shared::haversine(home[8], home[9], -33.86, 151.21);
    assert!(d < 12.0, "{d} m from the origin: {wpl}");
    for (origin, heading, why) in [
        ("95,10", "0", "latitude 95"),
        ("10,-181", "0", "longitude -181"),
        ("10,10", "400", "heading 400"),
    ] {
        let o = export(origin, heading);
        assert_eq!(o.status.code(), Some(2), "{origin} {heading}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(why), "{why}");
    }
    // A negative heading is a value, and turns the goals' frames; a heading means nothing in
    // latitude/longitude (before, 0, 90, -90 and 180 gave the same waypoints): refused.
    let goals = |h: &str| {
        let o = bin()
            .arg("export")
            .arg(&plan)
            .args(["--vehicle", "ugv1", "--format", "goals", "--heading", h])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{h}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let (turned, north) = (goals("-90"), goals("0"));
    assert_ne!(turned, north, "the heading turns the UGV's goals");
    assert!(
        !turned.contains("-0.000") && !north.contains("-0.000"),
        "{turned}"
    );
    for format in ["wpl", "qgc-plan", "geojson", "csv"] {
        let o = export_as(format, "-33.86,151.21", Some("90"));
        assert_eq!(o.status.code(), Some(1), "{format}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--heading 90") && err.contains("only `--format goals`"),
            "{format}: {err}"
        );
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
    assert_eq!(v["scenario_mismatch"], serde_json::Value::Null);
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
    // The reason first: the plan names another scenario.
    let said = v["scenario_mismatch"].as_str().unwrap_or_default();
    assert!(
        said.contains("`field-trial-small`") && said.contains("`orchard`"),
        "{v}"
    );
    let o = bin()
        .args(["validate", scenario("orchard").to_str().unwrap()])
        .arg(&plan)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let first = String::from_utf8_lossy(&o.stdout);
    assert!(
        first
            .lines()
            .next()
            .is_some_and(|l| l.contains("names scenario `field-trial-small`")),
        "{first}"
    );
}

/// Runs the binary with `input` on stdin.
fn with_stdin(mut cmd: Command, input: &[u8]) -> std::process::Output {
    use std::io::Write;
    use std::process::Stdio;
    let mut child = cmd
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input).unwrap();
    child.wait_with_output().unwrap()
}

/// `-` is stdin where a file is read and stdout where one is written: a scenario piped into
/// `plan` (its relative paths from the working directory), the plan piped into `validate` and
/// `export`; two uses of one stream are refused, naming both.
#[test]
fn dash_is_stdin_and_stdout() {
    let path = scenario("field-trial-small");
    let dir = path.parent().unwrap();
    let toml = std::fs::read(&path).unwrap();
    let mut cmd = bin();
    cmd.current_dir(dir).args(["plan", "-", "--out", "-"]);
    let o = with_stdin(cmd, &toml);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plan: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(plan["format"], "agcvg-plan");
    let mut cmd = bin();
    cmd.arg("validate").arg(&path).arg("-");
    let v = with_stdin(cmd, &o.stdout);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
    assert!(String::from_utf8_lossy(&v.stdout).starts_with("valid"));
    let mut cmd = bin();
    cmd.args([
        "export",
        "-",
        "--vehicle",
        "ugv1",
        "--format",
        "goals",
        "--out",
        "-",
    ]);
    let e = with_stdin(cmd, &o.stdout);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    assert!(String::from_utf8_lossy(&e.stdout).starts_with("id, x, y, type"));
    assert!(
        !Path::new("-").exists() && !dir.join("-").exists(),
        "no file named `-`"
    );
    // Two outputs on stdout, two inputs on stdin.
    let o = bin()
        .arg("plan")
        .arg(&path)
        .args(["--svg", "-"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--out") && err.contains("--svg"), "{err}");
    let o = bin().args(["validate", "-", "-"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("stdin"));
}

/// `--json` on the commands that print a result: `plan` (the summary, the plan to --out) and
/// `ablation` (rows and means).
#[test]
fn plan_and_ablation_speak_json() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-json");
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("plan.json");
    let o = bin()
        .arg("plan")
        .arg(scenario("field-trial-small"))
        .arg("--json")
        .arg("--out")
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    assert_eq!(v["method"], "agcvg");
    assert_eq!(v["metrics"]["makespan"], written["metrics"]["makespan"]);
    assert_eq!(v["out"], plan.to_str().unwrap());
    let o = bin()
        .arg("plan")
        .arg(scenario("field-trial-small"))
        .arg("--json")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "plan and summary both on stdout");
    let o = bin()
        .args(["ablation", "--json"])
        .arg(scenario("field-trial-small"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert!(rows.iter().any(|r| r["construction"] == "agcvg"));
    assert!(rows.iter().all(|r| r["overhead"].is_number()));
    assert!(!v["means"].as_array().unwrap().is_empty());
}

/// A land-style mission of several sorties needs a directory (or --sortie K); --sortie picks
/// one, and a sortie that does not exist is named with the range there is.
#[test]
fn land_style_missions_are_one_file_per_sortie() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-sorties");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("campus.json");
    let o = bin()
        .arg("plan")
        .arg(scenario("campus"))
        .arg("--out")
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let export = |extra: &[&str]| {
        bin()
            .arg("export")
            .arg(&plan)
            .args([
                "--vehicle",
                "uav1",
                "--format",
                "wpl",
                "--origin",
                "45.5,-73.6",
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = export(&[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--out DIR"));
    let o = export(&["--sortie", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.starts_with("QGC WPL 110\n0\t1\t0\t16"));
    assert_eq!(text.matches("\t22\t").count(), 1, "one take-off");
    let o = export(&["--sortie", "999"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("sorties 1 to"));
    let out = dir.join("missions");
    let o = export(&["--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let n = std::fs::read_dir(&out).unwrap().count();
    assert!(n > 1);
    assert!(out.join("uav1-sortie-01.waypoints").exists());
    assert!(out.join(format!("uav1-sortie-{n:02}.waypoints")).exists());
    // Into the same folder again, after an earlier export of more sorties (their files stand
    // there, with a file of the operator's): the stale ones go, and the command says which.
    for k in n + 1..=n + 3 {
        std::fs::write(
            out.join(format!("uav1-sortie-{k:02}.waypoints")),
            "QGC WPL 110\n",
        )
        .unwrap();
    }
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("uav1-sortie-99.plan"), "{}").unwrap();
    let o = export(&["--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("removed 3 sortie files of an earlier export")
            && err.contains(&format!(
                "uav1-sortie-{:02}.waypoints to uav1-sortie-{:02}.waypoints",
                n + 1,
                n + 3
            )),
        "{err}"
    );
    for k in n + 1..=n + 3 {
        assert!(!out.join(format!("uav1-sortie-{k:02}.waypoints")).exists());
    }
    assert!(out.join(format!("uav1-sortie-{n:02}.waypoints")).exists());
    assert!(out.join("notes.txt").exists() && out.join("uav1-sortie-99.plan").exists());
    // One sortie into a folder that is not there: said so, not "Is a directory".
    let o = export(&[
        "--sortie",
        "1",
        "--out",
        dir.join("nowhere/").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("names a folder") && !err.contains("Is a directory"),
        "{err}"
    );
    let o = export(&[
        "--sortie",
        "1",
        "--out",
        dir.join("nowhere/one.waypoints").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("does not exist") && err.contains("nowhere"),
        "{err}"
    );
}

/// A plan made with `--reserve` validates against its scenario (the reserve changes the plan,
/// not the vehicle); a plan whose vehicle differs is refused with the field named.
#[test]
fn validate_accepts_a_reserve_and_names_a_changed_parameter() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-reserve");
    std::fs::create_dir_all(&out).unwrap();
    let plan = out.join("plan.json");
    let sc = scenario("field-trial-small");
    let o = bin()
        .args(["plan", sc.to_str().unwrap(), "--reserve", "12", "--out"])
        .arg(&plan)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let validate = |p: &Path| {
        bin()
            .args(["validate", sc.to_str().unwrap()])
            .arg(p)
            .output()
            .unwrap()
    };
    let o = validate(&plan);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let speed = v["params"]["uav"]["speed"].as_f64().unwrap();
    v["params"]["uav"]["speed"] = serde_json::json!(speed * 2.0);
    let changed = out.join("changed.json");
    std::fs::write(&changed, v.to_string()).unwrap();
    let o = validate(&changed);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success(), "{said}");
    assert!(
        said.contains("params differ") && said.contains("uav.speed: plan"),
        "{said}"
    );
}
