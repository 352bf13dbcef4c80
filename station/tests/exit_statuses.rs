//! Exit statuses as docs/runtime.md lists them, a test per row (the binary, real processes):
//! `0` a command that completed, `1` an error (bad input; `serve` stopped before its missions
//! completed; `status` of a fleet nothing answers for), `2` a command line that does not parse
//! or whose value is out of range. `3` (a `--supervised` agent whose standard input closed) is
//! `agent/tests/supervised.rs`'s, `130` (`sim` signalled twice) `station/tests/sim.rs`'s.

mod common;

use common::{planner as bin, scenario};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Command;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `0` and `1`: a plan is made; a scenario that is not there is an error naming it.
#[test]
fn a_command_that_completes_is_0_and_bad_input_is_1() {
    let sc = scenario("field-trial-small");
    let o = bin()
        .args(["plan", sc.to_str().unwrap(), "--method", "greedy"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = bin()
        .args(["plan", "/nonexistent/scenario.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("/nonexistent/scenario.toml"));
    // A command without a way to the fleet, and one to a vehicle nobody runs (no router
    // there): 1, each saying why.
    let o = bin()
        .args(["command", "hold", "--fleet", "f"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("operator.json5"), "{}", stderr(&o));
    let o = bin()
        .args([
            "command",
            "end",
            "--fleet",
            "f",
            "--mission",
            "m",
            "--vehicle",
            "uav1",
        ])
        .args(["--connect", "tcp/127.0.0.1:9", "--timeout", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    // A journal that is not there, and a file that is not a journal (the scenario).
    for (file, why) in [
        ("/nonexistent/uav1.journal", "No such file"),
        (sc.to_str().unwrap(), "not an agcvg journal"),
    ] {
        let o = bin().args(["journal", "dump", file]).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(
            stderr(&o).contains(file) && stderr(&o).contains(why),
            "{}",
            stderr(&o)
        );
    }
}

/// `2`: a value of the wrong kind or out of range is usage, with its reason; a negative
/// reserve says what a reserve is (not clap's `-- -5`, which cannot work for a value); a
/// negative number read as an option gets the form that passes it.
#[test]
fn a_command_line_that_does_not_parse_is_2_with_its_reason() {
    let sc = scenario("field-trial-small");
    let sc = sc.to_str().unwrap();
    for (args, why) in [
        (vec!["plan", sc, "--method", "fastest"], "unknown method"),
        (vec!["sim", sc, "--clock", "scaled:abc"], "scaled:abc"),
        (vec!["plan", sc, "--reserve", "-5"], "0 or more"),
        (vec!["plan", sc, "--reserve=-5"], "0 or more"),
        (vec!["plan", sc, "--reserve", "lots"], "not a number"),
        (vec!["plan", sc, "--no-such-flag"], "--no-such-flag"),
        (
            vec![
                "command",
                "pause",
                "--fleet",
                "f",
                "--connect",
                "tcp/127.0.0.1:9",
            ],
            "unknown order `pause`",
        ),
    ] {
        let o = bin().args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(why), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}");
    }
    let o = bin()
        .args(["validate", sc, "plan.json", "--min-coverage", "-1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--min-coverage=-1"),
        "the form that passes a negative value: {}",
        stderr(&o)
    );
}

/// `1` twice on a live service: `status` of a fleet the router does not carry (before: `NOT
/// SEEN, 0 vehicles` and exit 0), and `serve` stopped by SIGTERM before its mission completed
/// without `--exit-when-done` (before: exit 0). `status` of the fleet it does serve is `0`.
#[test]
fn serve_stopped_before_its_mission_and_status_of_a_wrong_fleet_are_1() {
    let record = Path::new(env!("CARGO_TARGET_TMPDIR")).join("exit-statuses-record.json");
    let mut serve = bin()
        .arg("serve")
        .arg("--mission")
        .arg(scenario("field-trial-small"))
        .args(["--fleet", "exits", "--listen", "tcp/127.0.0.1:0"])
        .args(["--insecure", "--state", "none", "--record"])
        .arg(&record)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let guard = Kill(serve.id());
    let mut lines = BufReader::new(serve.stderr.take().unwrap()).lines();
    let locator = loop {
        let line = lines.next().expect("serve said nothing").unwrap();
        if let Some(rest) = line.strip_prefix("planner service listening on ") {
            break rest
                .split(", ")
                .find(|l| l.starts_with("tcp/127.0.0.1:"))
                .expect("a loopback locator")
                .to_string();
        }
    };
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>());
    let status = |fleet: &str| {
        bin()
            .args(["status", "--connect", &locator, "--fleet", fleet, "--json"])
            .output()
            .unwrap()
    };
    // The service's own fleet: its planner is up (its liveliness may take a moment).
    let end = Instant::now() + Duration::from_secs(30);
    loop {
        let o = status("exits");
        if o.status.success() {
            let st: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            if st["planner_alive"] == true {
                break;
            }
        }
        assert!(
            Instant::now() < end,
            "status never saw the planner: {}",
            stderr(&o)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let o = status("wrongfleet");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("wrongfleet") && stderr(&o).contains("serve --fleet"),
        "{}",
        stderr(&o)
    );
    // No agent ever came: the mission is not complete when the service is stopped.
    common::signal(serve.id(), "-TERM");
    let end = Instant::now() + Duration::from_secs(30);
    let code = loop {
        if let Some(st) = serve.try_wait().unwrap() {
            break st.code();
        }
        assert!(
            Instant::now() < end,
            "serve did not stop within 30 s of SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    std::mem::forget(guard);
    let said = rest.join().unwrap().join("\n");
    assert_eq!(code, Some(1), "{said}");
    assert!(
        said.contains("stopped before every mission completed"),
        "{said}"
    );
}

/// Kills the process if the test ends early.
struct Kill(u32);

impl Drop for Kill {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-KILL", &self.0.to_string()])
            .status();
    }
}
