//! pymavlink, the reference MAVLink implementation, on both sides of the link. The
//! simulator: its mode numbers decode to the names pymavlink gives them, and a ground station
//! written with pymavlink flies a copter on it as PX4's and ArduPilot's documentation describe
//! (a refused arming before the GPS fix, with the firmware's result code and a status text;
//! arming, take-off, reposition, landing, the disarm after it). The agent's MAVLink backend:
//! every message it sends, tapped and decoded by pymavlink, parses, and its commands come in
//! the order and with the parameters each firmware documents for guiding a copter. Real
//! processes, UDP on loopback. Skipped where python3 has no pymavlink, unless
//! `AGCVG_REQUIRE_PYTHON_TOOLS` is set (CI).

mod common;

use agcvg_agent::mavlink::Autopilot;
use agcvg_shared::autopilot::{Behaviour, Firmware};
use agcvg_shared::geodesy::LocalFrame;
use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const SIM: &str = env!("CARGO_BIN_EXE_agcvg-vehicle-sim");

fn gcs() -> String {
    format!("{}/tests/gcs.py", env!("CARGO_MANIFEST_DIR"))
}

/// Whether python3 imports pymavlink (its absence fails the test where CI says it must not).
fn has_pymavlink() -> bool {
    let has = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has {
        assert!(
            std::env::var_os("AGCVG_REQUIRE_PYTHON_TOOLS").is_none(),
            "python3 cannot import pymavlink, and AGCVG_REQUIRE_PYTHON_TOOLS says it must"
        );
        eprintln!("python3 cannot import pymavlink: skipped");
    }
    has
}

/// Kills its process when dropped.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn every_mode_number_decodes_to_its_name_in_pymavlink() {
    if !has_pymavlink() {
        return;
    }
    let modes = Command::new(SIM).arg("--list-modes").output().unwrap();
    assert!(modes.status.success());
    let mut py = Command::new("python3")
        .args([gcs().as_str(), "modes"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    py.stdin.take().unwrap().write_all(&modes.stdout).unwrap();
    let out = py.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("agree with pymavlink"), "{text}");
}

fn fly(firmware: &str) {
    if !has_pymavlink() {
        return;
    }
    let mut py = Command::new("python3")
        .args([gcs().as_str(), "fly", firmware])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(py.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let port = first
        .strip_prefix("listening ")
        .unwrap_or_else(|| panic!("gcs.py said {first:?}"));
    let _sim = Killed(
        Command::new(SIM)
            .args([
                "--firmware",
                firmware,
                "--kind",
                "copter",
                "--fix-after",
                "2",
            ])
            .args([
                "--time-scale",
                "2",
                "--link",
                &format!("udpout:127.0.0.1:{port}"),
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let said: Vec<String> = lines.map_while(Result::ok).collect();
    let status = py.wait().unwrap();
    let said = said.join("\n");
    assert!(status.success(), "{firmware}:\n{said}");
    for step in ["refused", "took off", "repositioned", "landed and disarmed"] {
        assert!(said.contains(step), "{firmware}: no {step:?} in\n{said}");
    }
}

#[test]
fn a_pymavlink_ground_station_flies_the_px4_copter() {
    fly("px4");
}

#[test]
fn a_pymavlink_ground_station_flies_the_ardupilot_copter() {
    fly("ardupilot");
}

/// Every message the agent's backend sends while it flies a copter of `firmware` to a point
/// and lands, as pymavlink decoded them.
fn agent_messages(firmware: Firmware) -> Vec<Value> {
    let agent_port = common::free_port();
    let mut tap = Command::new("python3")
        .args([
            &format!("{}/tests/tap.py", env!("CARGO_MANIFEST_DIR")),
            &agent_port.to_string(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(tap.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let port = first
        .strip_prefix("listening ")
        .unwrap_or_else(|| panic!("tap.py said {first:?}"))
        .to_string();
    let reader = std::thread::spawn(move || {
        lines
            .map_while(Result::ok)
            .map(|l| serde_json::from_str::<Value>(&l).unwrap())
            .collect::<Vec<_>>()
    });
    let _sim = Killed(
        Command::new(SIM)
            .args(["--firmware", firmware.name(), "--fix-after", "1"])
            .args([
                "--time-scale",
                "4",
                "--link",
                &format!("udpout:127.0.0.1:{port}"),
            ])
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let wait = Duration::from_secs(20);
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap()
        .block_on(async {
            let link = format!("udpin:127.0.0.1:{agent_port}");
            let mut ap = Autopilot::connect(&link, Some(firmware), wait)
                .await
                .unwrap();
            ap.ready(wait).await.unwrap();
            if firmware == Firmware::Ardupilot {
                ap.set_mode(Behaviour::Guided).await.unwrap();
            }
            ap.arm().await.unwrap();
            ap.takeoff(10.0, wait).await.unwrap();
            let (lat, lon) = LocalFrame::new(47.397742, 8.545594)
                .unwrap()
                .to_lat_lon(30.0, 0.0);
            ap.go_to(lat, lon, 10.0, 6.0).await.unwrap();
            ap.wait_near(lat, lon, 1.0, wait).await.unwrap();
            ap.land(wait).await.unwrap();
        });
    drop(tap.stdin.take());
    let _ = tap.wait();
    reader.join().unwrap()
}

/// The commands among `msgs`, a retry of the same command counted once: (name, the message).
fn commands(msgs: &[Value]) -> Vec<(String, Value)> {
    let name = |id: &Value| match id.as_u64().unwrap() {
        21 => "NAV_LAND",
        22 => "NAV_TAKEOFF",
        176 => "DO_SET_MODE",
        178 => "DO_CHANGE_SPEED",
        192 => "DO_REPOSITION",
        400 => "COMPONENT_ARM_DISARM",
        511 => "SET_MESSAGE_INTERVAL",
        512 => "REQUEST_MESSAGE",
        _ => "other",
    };
    let mut out: Vec<(String, Value)> = Vec::new();
    for m in msgs {
        if !matches!(m["msg"].as_str(), Some("COMMAND_LONG" | "COMMAND_INT")) {
            continue;
        }
        let n = format!(
            "{}:{}",
            m["msg"].as_str().unwrap(),
            name(&m["fields"]["command"])
        );
        let m = &m["fields"];
        let retry = out.last().is_some_and(|(last, prev)| {
            *last == n && prev["param1"] == m["param1"] && prev["param2"] == m["param2"]
        });
        if !retry {
            out.push((n, m.clone()));
        }
    }
    out
}

/// What every message of the backend must be, whatever the firmware.
fn every_message_parses_and_comes_from_a_companion_computer(msgs: &[Value]) {
    let heartbeats = msgs.iter().filter(|m| m["msg"] == "HEARTBEAT").count();
    assert!(heartbeats >= 2, "{heartbeats} heartbeats in {msgs:?}");
    for m in msgs {
        assert_ne!(m["msg"], "BAD_DATA", "pymavlink could not parse {m}");
        assert_eq!(m["src"], serde_json::json!([245, 191]), "{m}");
        let f = &m["fields"];
        if m["msg"] == "HEARTBEAT" {
            // MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID.
            assert_eq!(
                (f["type"].as_u64(), f["autopilot"].as_u64()),
                (Some(18), Some(8)),
                "{m}"
            );
        }
        if m["msg"].as_str().is_some_and(|t| t.starts_with("COMMAND_")) {
            assert_eq!(
                (f["target_system"].as_u64(), f["target_component"].as_u64()),
                (Some(1), Some(1)),
                "{m}"
            );
        }
    }
}

/// The commands the backend sends flying a copter of `firmware` (see [`agent_messages`]),
/// once every message is checked and their names are `expected`; `None` where pymavlink is
/// not installed.
fn commanded(firmware: Firmware, expected: &[&str]) -> Option<Vec<(String, Value)>> {
    if !has_pymavlink() {
        return None;
    }
    let msgs = agent_messages(firmware);
    every_message_parses_and_comes_from_a_companion_computer(&msgs);
    let cmds = commands(&msgs);
    let names: Vec<&str> = cmds.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, expected, "{firmware:?}: {cmds:?}");
    Some(cmds)
}

/// `MAV_CMD_SET_MESSAGE_INTERVAL`: `EXTENDED_SYS_STATE` (245) every 100 000 µs.
fn interval_of_the_landed_state(m: &Value) {
    assert_eq!(
        (m["param1"].as_f64(), m["param2"].as_f64()),
        (Some(245.0), Some(100_000.0)),
        "{m}"
    );
}

#[test]
fn the_backends_px4_commands_are_what_px4_documents() {
    let Some(cmds) = commanded(
        Firmware::Px4,
        &[
            "COMMAND_LONG:REQUEST_MESSAGE",
            "COMMAND_LONG:SET_MESSAGE_INTERVAL",
            "COMMAND_LONG:COMPONENT_ARM_DISARM",
            "COMMAND_LONG:NAV_TAKEOFF",
            "COMMAND_LONG:DO_CHANGE_SPEED",
            "COMMAND_INT:DO_REPOSITION",
            "COMMAND_LONG:NAV_LAND",
        ],
    ) else {
        return;
    };
    // HOME_POSITION (242) asked for; EXTENDED_SYS_STATE (245) every 100 000 µs; arm is
    // param1 1.
    assert_eq!(cmds[0].1["param1"], 242.0);
    interval_of_the_landed_state(&cmds[1].1);
    assert_eq!(cmds[2].1["param1"], 1.0);
    // PX4's take-off altitude is above mean sea level: home (488 m) + 10 m.
    assert_eq!(cmds[3].1["param7"], 498.0);
    // Ground speed (param1 1), 6 m/s.
    assert_eq!(
        (cmds[4].1["param1"].as_f64(), cmds[4].1["param2"].as_f64()),
        (Some(1.0), Some(6.0))
    );
    // The reposition: relative-altitude frame (3), 10 m, the ground speed in param1, and
    // MAV_DO_REPOSITION_FLAGS_CHANGE_MODE in param2 (PX4's commander refuses one without it).
    let r = &cmds[5].1;
    assert_eq!(
        (
            r["frame"].as_u64(),
            r["z"].as_f64(),
            r["param1"].as_f64(),
            r["param2"].as_f64()
        ),
        (Some(3), Some(10.0), Some(6.0), Some(1.0)),
        "{r}"
    );
}

#[test]
fn the_backends_ardupilot_commands_are_what_ardupilot_documents() {
    // ArduPilot Copter: GUIDED (mode 4), arm, take-off in GUIDED (param7 above home).
    let Some(cmds) = commanded(
        Firmware::Ardupilot,
        &[
            "COMMAND_LONG:REQUEST_MESSAGE",
            "COMMAND_LONG:SET_MESSAGE_INTERVAL",
            "COMMAND_LONG:DO_SET_MODE",
            "COMMAND_LONG:COMPONENT_ARM_DISARM",
            "COMMAND_LONG:DO_SET_MODE",
            "COMMAND_LONG:NAV_TAKEOFF",
            "COMMAND_LONG:DO_CHANGE_SPEED",
            "COMMAND_INT:DO_REPOSITION",
            "COMMAND_LONG:NAV_LAND",
        ],
    ) else {
        return;
    };
    interval_of_the_landed_state(&cmds[1].1);
    for k in [2, 4] {
        let m = &cmds[k].1;
        assert_eq!(
            (m["param1"].as_f64(), m["param2"].as_f64()),
            (Some(1.0), Some(4.0)),
            "{m}"
        );
    }
    assert_eq!(cmds[5].1["param7"], 10.0);
    let r = &cmds[7].1;
    // No MAV_DO_REPOSITION_FLAGS_CHANGE_MODE in param2: ArduPilot takes it in GUIDED only, and
    // refuses it in a pilot's or its own failsafe's mode instead of switching back.
    assert_eq!(
        (r["frame"].as_u64(), r["z"].as_f64(), r["param2"].as_f64()),
        (Some(3), Some(10.0), Some(0.0)),
        "{r}"
    );
}
