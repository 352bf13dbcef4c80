//! The simulator against pymavlink, the reference MAVLink implementation: its mode numbers
//! decode to the names pymavlink gives them, and a ground station written with pymavlink flies
//! a copter on it as PX4's and ArduPilot's documentation describe (a refused arming before
//! the GPS fix, with the firmware's result code and a status text; arming, take-off,
//! reposition, landing, the disarm after it). Real processes, UDP on loopback. Skipped where
//! python3 has no pymavlink, unless `AGCVG_REQUIRE_PYTHON_TOOLS` is set (CI).

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};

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
