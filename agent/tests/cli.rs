//! The agent binary refuses bad flags with a message, and explains itself.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agcvg-agent"))
}

/// `--help` names the clocks an operator can choose.
#[test]
fn help_explains_the_clocks() {
    let o = bin().arg("--help").output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("virtual") && text.contains("scaled:K"),
        "{text}"
    );
}

/// A clock that does not parse is refused before anything starts.
#[test]
fn bad_clock_is_refused() {
    let o = bin()
        .args(["--fleet", "f", "--vehicle", "uav1", "--clock", "fast"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("virtual, real or scaled:K"));
}

/// An id that cannot be a key chunk is refused with its reason, without a panic.
#[test]
fn bad_vehicle_id_is_refused() {
    let o = bin()
        .args([
            "--fleet",
            "f",
            "--vehicle",
            "uav/1",
            "--clock",
            "virtual",
            "--mode",
            "peer",
            "--listen",
            "tcp/127.0.0.1:0",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("uav/1") && err.contains("'/'") && !err.contains("panicked"),
        "{err}"
    );
}
