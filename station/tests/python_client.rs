//! Data any tool can read: the stock zenoh Python client (`eclipse-zenoh` from PyPI, the 1.10
//! line) watches a real fleet (`serve` and two `agcvg-agent` processes on loopback) through
//! `tools/watch_states.py`: every vehicle's state arrives as JSON under the documented key, each
//! passes the checked-in schema (`docs/schemas/state.v8.json`, with the `jsonschema` package),
//! both vehicles reach Done, and questions the fleet cannot answer get error replies.
//! Skipped where python3 has no zenoh module, unless `AGCVG_REQUIRE_PYTHON_TOOLS` is set (CI).

mod common;

use common::{agent_cmd, python_has, serve, Reaper};
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

#[test]
fn python_zenoh_client_reads_json_states_that_match_the_schema() {
    if !python_has(&["zenoh", "jsonschema"]) {
        return;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("python-client");
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("executed.json");
    let scenario = root.join("scenarios/field-trial-small/scenario.toml");
    let fleet = "pyclient";
    let (serve, locator) = serve(&scenario, fleet, "tcp/127.0.0.1:0", &record, &[]);
    let mut reaper = Reaper(vec![serve]);
    let mut watcher = Command::new("python3")
        .arg(root.join("tools/watch_states.py"))
        .args(["--connect", &locator, "--fleet", fleet])
        .args([
            "--vehicles",
            "uav1,ugv1",
            "--until-done",
            "--json",
            "--probe",
        ])
        .args(["--timeout", "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    // Start the fleet once the Python client has subscribed.
    let mut err = BufReader::new(watcher.stderr.take().unwrap()).lines();
    loop {
        let line = err
            .next()
            .expect("the Python client ended before subscribing")
            .unwrap();
        if line.starts_with("subscribed") {
            break;
        }
        eprintln!("python: {line}");
    }
    let err_rest = std::thread::spawn(move || err.map_while(Result::ok).collect::<Vec<_>>());
    // A scaled clock, so the agents are still up when the client probes them.
    for v in ["uav1", "ugv1"] {
        let child = agent_cmd(&locator, fleet, v, "scaled:40")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        reaper.0.push(child);
    }
    let out = watcher.wait_with_output().unwrap();
    let err_lines = err_rest.join().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the Python client failed:\n{}\n{stdout}",
        err_lines.join("\n")
    );
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let states: Vec<&serde_json::Value> = lines.iter().filter(|l| l["state"].is_object()).collect();
    for v in ["uav1", "ugv1"] {
        let mine: Vec<_> = states
            .iter()
            .filter(|l| l["state"]["vehicle"] == v)
            .collect();
        assert!(mine.len() > 2, "{v}: {} states", mine.len());
        assert!(mine
            .iter()
            .all(|l| l["key"] == format!("agcvg/{fleet}/json/vehicle/{v}/state")));
        assert!(
            mine.iter().any(|l| l["state"]["phase"] == "Done"),
            "{v} done"
        );
    }
    // The UAV's battery goes down and up: the JSON carries live numbers.
    let battery: Vec<f64> = states
        .iter()
        .filter(|l| l["state"]["vehicle"] == "uav1")
        .map(|l| l["state"]["battery"].as_f64().unwrap())
        .collect();
    assert!(battery.iter().any(|b| *b < battery[0]), "{battery:?}");
    // The probes: error replies, each saying why.
    let probe = lines
        .iter()
        .find_map(|l| l.get("probe"))
        .expect("the client probed")
        .as_array()
        .unwrap();
    // A question in JSON gets its answer in JSON (the reply's schema checked below).
    let asked = probe
        .iter()
        .find(|p| p.get("json").is_some() || p.get("json_error").is_some())
        .expect("a JSON rendezvous query");
    assert_eq!(asked["encoding"], "application/json", "{asked}");
    let reply = asked["json"].clone();
    assert!(
        reply["now"].as_f64().is_some() && reply["ask"] == "Time",
        "{reply}"
    );
    let rendezvous = probe
        .iter()
        .find(|p| p["key"].as_str().unwrap().ends_with("/rendezvous") && p.get("error").is_some())
        .expect("a reply from the rendezvous queryable");
    assert!(
        rendezvous["error"].as_str().is_some_and(|e| !e.is_empty()),
        "{rendezvous}"
    );
    let store = probe
        .iter()
        .find(|p| p["key"].as_str().unwrap().contains("no-such-vehicle"))
        .expect("a reply from the service's store");
    assert!(
        store["error"]
            .as_str()
            .is_some_and(|e| e.contains("nothing stored")),
        "{store}"
    );
    // The record the service wrote is a plan file: it passes the plan file's schema, and so
    // does the plan of the same scenario.
    let st = common::wait_within(
        &mut reaper.0[0],
        std::time::Duration::from_secs(60),
        "serve",
    );
    assert!(st.success(), "serve: {st}");
    drop(reaper);
    let exec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec["method"], "executed");
    let world = agcvg_planner::World::load(&scenario).unwrap();
    let plan = agcvg_planner::plan(&world, agcvg_planner::Method::Agcvg).unwrap();
    let errors = common::jsonschema_errors(&[
        ("plan.v1.json", exec),
        ("plan.v1.json", serde_json::to_value(&plan).unwrap()),
        ("rendezvous-reply.v3.json", reply),
    ])
    .expect("python3 has jsonschema (checked above)");
    assert!(errors.is_empty(), "{errors:#?}");
}
