//! The operator's commands on real processes and real zenoh sessions: from the web view's
//! buttons in headless Chromium on a `sim` (hold, resume, abort, end: each acknowledged by both
//! vehicles, shown on the page, acted on, in the journals and the record), and from
//! `agcvg-planner command` under `fleet init`'s access control (the ground station's
//! certificate commands; a vehicle's certificate cannot).

mod common;

use common::{journal, wait_until};

use agcvg_shared::{Mode, Order, Phase, Plan, VehicleState};
use common::fleet::{fleet_init_with, secure_agents, secure_serve};
use common::{forget_journals, planner, scenario, wait_within, Reaper};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::Duration;

/// The record in `path`, judged as the service judges it (an ended mission: what ran, coverage
/// aside) against `name`'s scenario.
fn judged(path: &Path, name: &str) -> Plan {
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let world = agcvg_station::load_world(&scenario(name), None).unwrap();
    let report = agcvg_station::record::judge(&exec, &world);
    assert!(report.is_valid(), "{:?}", report.violations);
    exec
}

/// The record's commands of `order`, by vehicle.
fn accepted(exec: &Plan, order: Order) -> Vec<String> {
    let mut v: Vec<String> = exec
        .commands
        .iter()
        .filter(|c| c.order == order)
        .map(|c| c.vehicle.clone())
        .collect();
    v.sort();
    v
}

/// From the page, on `sim --clock scaled:10 --http --http-stay` of field-trial-small (a secure
/// run: the page's commands go out with the ground station's own session): hold with the UAV
/// in the air (both answer, both cards say held, the UAV's marker stands while mission time
/// goes on), resume (it moves again), abort the next sortie (the UAV's failsafe flies to the
/// rendezvous; the ground station plans the rest), end (the second click sends; the verdict
/// says ended by the operator). The record holds every command each vehicle accepted, is
/// `executed-ended` and validates but for coverage; `sim` exits 0 once told to quit; a
/// screenshot of each state.
#[test]
fn commands_from_the_page_reach_the_vehicles_and_the_record() {
    let browser = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/browser");
    if !common::browser_ready(&browser) {
        return;
    }
    let out = common::dir("commands-web");
    let records = out.join("records");
    let mut sim = planner()
        .arg("sim")
        .arg(scenario("field-trial-small"))
        .args(["--clock", "scaled:10", "--progress", "off"])
        .args(["--http", "127.0.0.1:0", "--http-stay", "--fleet", "cmdweb"])
        .arg("--record-dir")
        .arg(&records)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(sim.stderr.take().unwrap()).lines();
    let url = loop {
        let line = lines.next().expect("sim output").unwrap();
        if let Some(rest) = line.strip_prefix("web view: ") {
            break rest.to_string();
        }
    };
    let log = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>());
    let report = sim.stdout.take().unwrap();
    let report = std::thread::spawn(move || std::io::read_to_string(report).unwrap());
    let mut reaper = Reaper(vec![sim]);
    let (uav, ugv) = ("field-trial-small-uav1", "field-trial-small-ugv1");
    let mut node = std::process::Command::new("node")
        .current_dir(&browser)
        .arg("commands.mjs")
        .arg(&url)
        .arg(&out)
        .args([uav, ugv])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let steps: Vec<serde_json::Value> = BufReader::new(node.stdout.take().unwrap())
        .lines()
        .map_while(Result::ok)
        .map(|l| serde_json::from_str(&l).unwrap())
        .collect();
    assert!(node.wait().unwrap().success(), "{steps:#?}");
    for s in &steps {
        eprintln!("browser: {s}");
    }
    let find = |name: &str| {
        steps
            .iter()
            .find(|s| s["step"] == name)
            .unwrap_or_else(|| panic!("no step {name}: {steps:#?}"))
    };
    let all_accepted = |s: &serde_json::Value, n: usize| {
        let a = s["answers"].as_array().unwrap();
        a.len() == n && a.iter().all(|x| x["ok"] == true)
    };
    let hold = find("hold");
    assert!(hold["airborne_after_s"].is_number(), "{hold}");
    assert!(
        all_accepted(hold, 2),
        "both vehicles accept the hold: {hold}"
    );
    assert!(
        hold["held_after_s"].is_number(),
        "both cards say held: {hold}"
    );
    assert_eq!(hold["stood"], true, "the held UAV stands: {hold}");
    assert!(
        hold["mission_time_went_on_s"].as_f64().unwrap() > 5.0,
        "while mission time goes on (2 s at scaled:10): {hold}"
    );
    assert!(
        hold["uav_alerts"]
            .as_str()
            .unwrap()
            .contains("held by the operator"),
        "{hold}"
    );
    assert!(
        hold["uav_orders"].as_str().unwrap().contains("hold"),
        "{hold}"
    );
    let resume = find("resume");
    assert!(all_accepted(resume, 2), "{resume}");
    assert!(
        resume["moved_after_s"].is_number(),
        "it moves again: {resume}"
    );
    let abort = find("abort");
    let answers = abort["answers"].as_array().unwrap();
    assert!(
        answers
            .iter()
            .any(|a| a["vehicle"] == uav && a["ok"] == true),
        "the UAV accepts the abort: {abort}"
    );
    assert!(abort["failsafe_after_s"].is_number(), "{abort}");
    let end = find("end");
    assert_eq!(end["armed"], true, "the first click arms: {end}");
    assert_eq!(end["sent_on_first_click"], 0, "and sends nothing: {end}");
    assert!(all_accepted(end, 2), "{end}");
    assert!(end["verdict_after_s"].is_number(), "{end}");
    let done = find("done");
    assert_eq!(done["errors"].as_array().unwrap().len(), 0, "{done}");
    for shot in ["held.png", "aborted.png", "ended.png"] {
        assert!(std::fs::metadata(out.join(shot)).unwrap().len() > 10_000);
    }
    // The page stays until told to quit; then sim exits with the simulation's status: the
    // ended mission's record of what ran validates.
    common::signal(reaper.0[0].id(), "-TERM");
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(30), "sim");
    let report = report.join().unwrap();
    let log = log.join().unwrap().join("\n");
    assert!(st.success(), "sim: {st}\n{report}\n{log}");
    assert!(report.contains("ended by the operator"), "{report}");
    let exec = judged(&records.join("field-trial-small.json"), "field-trial-small");
    assert_eq!(exec.method, "executed-ended");
    let both = vec![uav.to_string(), ugv.to_string()];
    assert_eq!(accepted(&exec, Order::Hold), both);
    assert_eq!(accepted(&exec, Order::Resume), both);
    assert_eq!(accepted(&exec, Order::End), both);
    assert!(accepted(&exec, Order::Abort).contains(&uav.to_string()));
    assert!(
        log.contains("failsafe: the operator aborted it")
            && log.contains("planning the rest of the mission again"),
        "the abort left the sortie and the rest was planned again: {log}"
    );
}

/// `agcvg-planner command ORDER` with the configuration `config`, connected to `locator`.
fn command(config: &Path, locator: &str, fleet: &str, order: &str, extra: &[&str]) -> Output {
    planner()
        .args([
            "command",
            order,
            "--fleet",
            fleet,
            "--connect",
            locator,
            "--timeout",
            "3",
        ])
        .arg("--config")
        .arg(config)
        .args(extra)
        .output()
        .unwrap()
}

/// `agcvg-planner command` under `fleet init`'s access control (serve and two agents, mutual
/// TLS, scaled:10): the operator's file holds the team with both acknowledging; a vehicle's
/// own certificate cannot resume it (no vehicle answers it; the UGV stays held); the
/// operator's resume and end do; `serve` records the commands and the ended mission and exits
/// 0.
#[test]
fn the_command_line_commands_only_with_the_operators_certificate() {
    const FLEET: &str = "cmdcli";
    let d = common::dir("commands-cli");
    fleet_init_with(&d, FLEET, &[]);
    forget_journals(FLEET, &["uav1", "ugv1"]);
    let (serve, locator, serve_log) = secure_serve(&d, FLEET, "field-trial-small", "none", &[]);
    let mut reaper = Reaper(vec![serve]);
    reaper
        .0
        .extend(secure_agents(&d, &locator, FLEET, "scaled:10"));
    common::into_a_sortie(FLEET, "uav1");
    let operator = d.join("ground-station").join("operator.json5");
    let hold = command(&operator, &locator, FLEET, "hold", &[]);
    let said = String::from_utf8_lossy(&hold.stdout).into_owned();
    assert!(
        hold.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&hold.stderr)
    );
    assert_eq!(said.matches(": accepted at t = ").count(), 2, "{said}");
    let held = |v: &str| {
        journal(FLEET, v)
            .last()
            .is_some_and(|s| matches!(s.phase, Phase::Held { .. }))
    };
    wait_until(Duration::from_secs(10), "both held", || {
        held("uav1") && held("ugv1")
    });
    // The UAV held in the air hovers.
    let uav_held: Vec<VehicleState> = journal(FLEET, "uav1")
        .into_iter()
        .filter(|s| matches!(s.phase, Phase::Held { .. }))
        .collect();
    assert!(
        uav_held
            .iter()
            .all(|s| s.mode == Mode::Hover || s.mode == Mode::Docked),
        "{uav_held:?}"
    );
    // A vehicle's certificate: the access control lets no command through.
    let rogue = command(
        &d.join("uav1").join("zenoh.json5"),
        &locator,
        FLEET,
        "resume",
        &["--mission", "field-trial-small", "--vehicle", "ugv1"],
    );
    let rogue_said = String::from_utf8_lossy(&rogue.stdout).into_owned();
    assert_eq!(rogue.status.code(), Some(1), "{rogue_said}");
    assert!(rogue_said.contains("ugv1: NO ANSWER"), "{rogue_said}");
    // Nothing reached the UGV: it took the hold alone (it may have left the hold since, for its
    // UAV's failsafe: a 48 s battery hovers out quickly).
    let ugv_log = std::fs::read_to_string(d.join("ugv1.log")).unwrap();
    assert_eq!(
        ugv_log.matches("operator's command accepted").count(),
        1,
        "{ugv_log}"
    );
    assert!(!ugv_log.contains("hold over (resumed)"), "{ugv_log}");
    let resume = command(&operator, &locator, FLEET, "resume", &["--json"]);
    assert!(resume.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&resume.stdout).unwrap();
    assert_eq!(doc["acks"].as_array().unwrap().len(), 2, "{doc}");
    wait_until(Duration::from_secs(10), "both going on", || {
        !held("uav1") && !held("ugv1")
    });
    let end = command(&operator, &locator, FLEET, "end", &[]);
    assert!(
        end.status.success(),
        "{}",
        String::from_utf8_lossy(&end.stdout)
    );
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(60), "serve");
    let log = serve_log.join().unwrap();
    assert!(st.success(), "serve: {st}: {log}");
    assert!(log.contains("mission ended by the operator"), "{log}");
    let exec = judged(&d.join("executed.json"), "field-trial-small");
    assert_eq!(exec.method, "executed-ended");
    // `validate` takes the ended record as the service did, and says so.
    let v = planner()
        .arg("validate")
        .arg(scenario("field-trial-small"))
        .arg(d.join("executed.json"))
        .output()
        .unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
    assert!(String::from_utf8_lossy(&v.stderr).contains("coverage not checked"));
    let both = vec!["uav1".to_string(), "ugv1".to_string()];
    assert_eq!(accepted(&exec, Order::Hold), both);
    assert_eq!(accepted(&exec, Order::Resume), both);
    assert_eq!(accepted(&exec, Order::End), both);
    for v in ["uav1", "ugv1"] {
        let last = journal(FLEET, v).pop().unwrap();
        assert!(matches!(last.phase, Phase::Ended { .. }), "{v}: {last:?}");
    }
    for c in &mut reaper.0[1..] {
        wait_within(c, Duration::from_secs(30), "agent");
    }
}
