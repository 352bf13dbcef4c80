//! A mission under way is not silently replaced: `serve` on a durable store that holds it
//! resumes it with the options it was planned with (a `--reserve` equal to the scenario's own
//! changes nothing), refuses other options naming what changed, and plans it anew only with
//! `--new-mission`. Real `serve` processes on loopback, one store.

mod common;

use common::scenario;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

/// `serve` of field-trial-small on `state` with `extra` flags: reads its standard error until
/// a line contains `until` (then kills it) or it exits; returns what it said and whether it
/// exited by itself with success.
fn serve(state: &Path, extra: &[&str], until: &str) -> (String, Option<bool>) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("serve")
        .arg("--mission")
        .arg(scenario("field-trial-small"))
        .args([
            "--fleet",
            "resume",
            "--insecure",
            "--listen",
            "tcp/127.0.0.1:0",
        ])
        .arg("--state")
        .arg(state)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut said = String::new();
    let mut found = false;
    for line in BufReader::new(c.stderr.take().unwrap()).lines() {
        let line = line.unwrap();
        said.push_str(&line);
        said.push('\n');
        if line.contains(until) {
            found = true;
            break;
        }
    }
    if found {
        let _ = c.kill();
        c.wait().unwrap();
        (said, None)
    } else {
        (said, Some(c.wait().unwrap().success()))
    }
}

#[test]
fn a_mission_under_way_is_resumed_refused_with_other_options_and_replaced_only_when_asked() {
    let state = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("resume-state");
    let _ = std::fs::remove_dir_all(&state);
    let served = "missions served";
    let (out, exit) = serve(&state, &[], served);
    assert_eq!(exit, None, "{out}");
    assert!(out.contains("mission stored"), "{out}");

    // Another reserve: refused, the difference named, the store untouched.
    let (out, exit) = serve(&state, &["--reserve", "5"], served);
    assert_eq!(exit, Some(false), "refused: {out}");
    assert!(out.contains("reserve None -> Some(5.0)"), "{out}");
    assert!(out.contains("--new-mission"), "{out}");

    // `--reserve 0` is the scenario's own (none): the same mission, resumed.
    let (out, exit) = serve(&state, &["--reserve", "0"], served);
    assert_eq!(exit, None, "{out}");
    assert!(
        out.contains("plan read from the durable store"),
        "resumed, not planned again: {out}"
    );

    // Asked for: a new mission replaces the one under way.
    let (out, exit) = serve(&state, &["--reserve", "5", "--new-mission"], served);
    assert_eq!(exit, None, "{out}");
    assert!(out.contains("replaced by a new one"), "{out}");
    assert!(!out.contains("plan read from the durable store"), "{out}");
    // And that one is now the mission under way.
    let (out, _) = serve(&state, &["--reserve", "5"], served);
    assert!(out.contains("plan read from the durable store"), "{out}");
}
