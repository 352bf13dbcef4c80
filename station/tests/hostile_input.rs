//! The command line against hostile files: a FIFO where a mask should be, files too large to
//! be what they claim, outputs that are symbolic links, plans that are not plausibly plans,
//! a plan with a great many violations, an empty comparison. Each is refused (exit non-zero,
//! a message naming the file and what is wrong) before any work, never hangs, never panics,
//! and nothing already there is overwritten.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
}

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

/// A folder of the test's own, emptied, with a copy of the shipped scenario `name`.
fn copy_of(name: &str, tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agcvg-hostile-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    for f in std::fs::read_dir(shipped(name)).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, d.join(f.file_name().unwrap())).unwrap();
    }
    d
}

/// Runs `cmd` with no standard input; fails the test if it is still running after 60 s (a
/// hang), and returns its output.
fn run(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("the command hangs: {cmd:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Asserts a refusal: non-zero exit, no panic, stderr containing every one of `says`.
fn refused(out: &Output, says: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "accepted: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for s in says {
        assert!(err.contains(s), "no `{s}` in: {err}");
    }
}

fn plan_cmd(scenario: &Path) -> Command {
    let mut c = bin();
    c.arg("plan").arg(scenario);
    c
}

/// A FIFO in the scenario's folder where its mask should be: refused at once, naming the field
/// (reading it would wait for a writer for ever).
#[test]
fn a_fifo_as_a_mask_is_refused_without_hanging() {
    let d = copy_of("field-trial-small", "fifo");
    std::fs::remove_file(d.join("uav.png")).unwrap();
    let made = Command::new("mkfifo")
        .arg(d.join("uav.png"))
        .status()
        .unwrap();
    assert!(made.success());
    refused(
        &run(plan_cmd(&d.join("scenario.toml"))),
        &["uav.region", "not a regular file"],
    );
    std::fs::remove_dir_all(&d).ok();
}

/// A world file and a scenario file over 16 MiB: refused by their size, before they are read.
#[test]
fn oversized_text_inputs_are_refused() {
    let d = copy_of("satellite", "big");
    let big = vec![b'#'; (16 << 20) + 1];
    std::fs::write(d.join("img.wf"), &big).unwrap();
    refused(
        &run(plan_cmd(&d.join("scenario.toml"))),
        &["img.wf", "larger than 16 MiB"],
    );
    std::fs::write(d.join("huge.toml"), &big).unwrap();
    refused(
        &run(plan_cmd(&d.join("huge.toml"))),
        &["huge.toml", "larger than 16 MiB"],
    );
    std::fs::remove_dir_all(&d).ok();
}

/// Every output that is a symbolic link is refused before any planning, and what it points at
/// is kept: `plan --out`, `plan --svg`, `render --svg`, `export --out` (a file and a folder).
#[test]
fn outputs_through_symbolic_links_are_refused_before_the_work() {
    let d = copy_of("field-trial-small", "links");
    let sc = d.join("scenario.toml");
    let target = d.join("precious.txt");
    std::fs::write(&target, "keep me").unwrap();
    let link = |name: &str| {
        let l = d.join(name);
        std::os::unix::fs::symlink(&target, &l).unwrap();
        l
    };
    let plan = d.join("plan.json");
    let ok = run({
        let mut c = plan_cmd(&sc);
        c.arg("--out").arg(&plan);
        c
    });
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let mut c = plan_cmd(&sc);
    c.arg("--out").arg(link("out.json"));
    refused(&run(c), &["--out", "symbolic link"]);
    let mut c = plan_cmd(&sc);
    c.arg("--out")
        .arg(d.join("p2.json"))
        .arg("--svg")
        .arg(link("plan.svg"));
    refused(&run(c), &["--svg", "symbolic link"]);
    assert!(
        !d.join("p2.json").exists(),
        "planned although an output is refused"
    );
    let mut c = bin();
    c.arg("render")
        .arg(&sc)
        .arg(&plan)
        .arg("--svg")
        .arg(link("r.svg"));
    refused(&run(c), &["--svg", "symbolic link"]);
    for out in [link("m.geojson"), link("sorties")] {
        let mut c = bin();
        c.args(["export", "--format", "geojson"])
            .arg(&plan)
            .arg("--out")
            .arg(&out)
            .args(["--origin", "45.0,-73.0"]);
        refused(&run(c), &["--out", "symbolic link"]);
    }
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
    std::fs::remove_dir_all(&d).ok();
}

/// Plans that are not plausibly plans are refused by `validate`, `export` and `render` with
/// the reason: a version from the future, a coordinate of 300 digits, a second UAV, a
/// rendezvous index of 2^64 - 1, a vehicle id that is a path.
#[test]
fn implausible_plans_are_refused_by_validate_export_and_render() {
    let d = copy_of("field-trial-small", "implausible");
    let sc = d.join("scenario.toml");
    let plan = planned(&sc);
    let big = format!("1{}", "0".repeat(300));
    let cases: Vec<(&str, serde_json::Value, &str)> = vec![
        (
            "version",
            json_with(&plan, |p| p["version"] = 99.into()),
            "version",
        ),
        (
            "huge x",
            json_with(&plan, |p| {
                p["vehicles"][0]["track"][1]["x"] = serde_json::from_str(&big).unwrap()
            }),
            "not a finite number",
        ),
        (
            "second uav",
            json_with(&plan, |p| {
                let mut twin = p["vehicles"][0].clone();
                twin["id"] = "uav2".into();
                p["vehicles"].as_array_mut().unwrap().push(twin);
            }),
            "a plan has one UAV and one UGV",
        ),
        (
            "index",
            json_with(&plan, |p| {
                p["rendezvous"][0]["index"] = u64::MAX.into();
            }),
            "indexed 0, 1, 2",
        ),
        (
            "path id",
            json_with(&plan, |p| p["vehicles"][0]["id"] = "../../etc/x".into()),
            "vehicle 0",
        ),
    ];
    for (name, bad, why) in cases {
        let f = d.join(format!("{}.json", name.replace(' ', "-")));
        std::fs::write(&f, serde_json::to_string(&bad).unwrap()).unwrap();
        let mut v = bin();
        v.arg("validate").arg(&sc).arg(&f);
        refused(&run(v), &["not a plausible plan", why]);
        let mut e = bin();
        e.args(["export", "--format", "csv"]).arg(&f);
        refused(&run(e), &["not a plausible plan", why]);
        let mut r = bin();
        r.arg("render")
            .arg(&sc)
            .arg(&f)
            .arg("--svg")
            .arg(d.join("x.svg"));
        refused(&run(r), &["not a plausible plan", why]);
        assert!(!d.join("x.svg").exists(), "{name}: rendered");
    }
    std::fs::remove_dir_all(&d).ok();
}

/// `plan` with every UAV point moved off the map: `validate` prints at most
/// `--max-violations` of them, then how many more there are, and exits non-zero.
#[test]
fn validate_stops_after_max_violations() {
    let d = copy_of("field-trial-small", "many");
    let sc = d.join("scenario.toml");
    let plan = planned(&sc);
    let bad = json_with(&plan, |p| {
        for v in p["vehicles"].as_array_mut().unwrap() {
            for (k, q) in v["track"].as_array_mut().unwrap().iter_mut().enumerate() {
                q["x"] = (1000.0 + k as f64 * 37.0).into();
            }
        }
    });
    let f = d.join("bad.json");
    std::fs::write(&f, serde_json::to_string(&bad).unwrap()).unwrap();
    let mut v = bin();
    v.arg("validate")
        .arg(&sc)
        .arg(&f)
        .args(["--max-violations", "3"]);
    let out = run(v);
    assert!(!out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.matches("violation: ").count(), 3, "{text}");
    assert!(
        text.contains("more violations (--max-violations)"),
        "{text}"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// `compare -` with nothing on standard input: the scenario did not load, so the comparison
/// failed (exit non-zero), though it prints the table that says why.
#[test]
fn compare_of_an_empty_stdin_fails() {
    let mut c = bin();
    c.args(["compare", "-"]);
    refused(&run(c), &["did not load"]);
}

/// The plan of `scenario` (`plan --out` beside it, read back as JSON).
fn planned(scenario: &Path) -> serde_json::Value {
    let file = scenario.with_file_name("plan.json");
    let mut c = plan_cmd(scenario);
    c.arg("--out").arg(&file);
    let out = run(c);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap()
}

/// `plan` edited by `f`.
fn json_with(
    plan: &serde_json::Value,
    f: impl FnOnce(&mut serde_json::Value),
) -> serde_json::Value {
    let mut p = plan.clone();
    f(&mut p);
    p
}
