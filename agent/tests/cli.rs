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
    assert_eq!(o.status.code(), Some(2), "usage (docs/runtime.md)");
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

/// A `--supervised` agent whose standard input closes (its supervisor stopped it) exits 3, as
/// docs/runtime.md lists it: here while it waits for a planner service that never comes.
#[test]
fn a_supervised_agent_whose_input_closes_exits_3() {
    use std::io::Read;
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let journal = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("supervised.journal");
    let _ = std::fs::remove_file(&journal);
    let mut agent = bin()
        .args(["--fleet", "f", "--vehicle", "uav1", "--clock", "virtual"])
        .args([
            "--insecure",
            "--mode",
            "peer",
            "--listen",
            "tcp/127.0.0.1:0",
        ])
        .arg("--journal")
        .arg(&journal)
        .arg("--supervised")
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Up and waiting first (it says so), then its input closes.
    std::thread::sleep(Duration::from_millis(500));
    drop(agent.stdin.take());
    let end = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(st) = agent.try_wait().unwrap() {
            break st;
        }
        if Instant::now() > end {
            let _ = agent.kill();
            panic!("the agent ran on 30 s after its input closed");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    agent
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(status.code(), Some(3), "{err}");
    assert!(err.contains("standard input closed"), "{err}");
}
