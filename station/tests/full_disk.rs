//! The durable store's disk fills up mid-mission: a 1 MiB tmpfs of the test's own, mounted in a
//! mount namespace only the service sees (`unshare -m`), filled to the last byte by `dd` from
//! inside it, then emptied. Real processes, real zenoh sessions on loopback. Needs root (mount
//! namespaces); elsewhere it says it skipped.

mod common;

use agcvg_shared::Plan;
use common::{agent_cmd, dir, forget_journals, scenario, serve_via, wait_within, Reaper};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Whether this machine lets the test make a mount namespace with a tmpfs in it.
fn can_mount() -> bool {
    Command::new("unshare")
        .args(["-m", "--propagation", "private", "sh", "-c"])
        .arg("mount -t tmpfs -o size=64k agcvg-probe /mnt")
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Runs `script` in the mount namespace of process `pid` (the service's).
fn inside(pid: u32, script: &str) -> std::process::Output {
    Command::new("nsenter")
        .args(["-t", &pid.to_string(), "-m", "sh", "-c", script])
        .output()
        .expect("nsenter")
}

/// The store's disk full from about 30 s of mission time for about 60 s (at `scaled:10`, 3 s
/// and 6 s of wall time), three rendezvous in it: `serve`, which exited 1 there and left the
/// agents without their router, stays up and says so, the mission goes on in memory and ends,
/// both agents exit 0, the record is valid, and once the disk has room again the states held
/// in memory are logged.
#[test]
fn a_full_disk_under_the_store_does_not_stop_the_mission() {
    if !can_mount() {
        eprintln!("skipped: this machine does not let the test mount a tmpfs in a mount namespace (run as root with util-linux)");
        return;
    }
    const FLEET: &str = "fulldisk";
    forget_journals(FLEET, &["uav1", "ugv1"]);
    let d = dir(FLEET);
    let state = d.join("state");
    std::fs::create_dir_all(&state).unwrap();
    let state_arg = state.to_str().unwrap().to_string();
    let record = d.join("executed.json");
    let sc = scenario("field-trial-small");
    // The tmpfs over the store's folder, seen by the service alone; it goes when it exits.
    let script = r#"mount -t tmpfs -o size=1m agcvg-full "$0" && exec "$@""#;
    let via = [
        "unshare",
        "-m",
        "--propagation",
        "private",
        "sh",
        "-c",
        script,
        &state_arg,
    ];
    let (s, locator, tail) = serve_via(
        &via,
        &sc,
        FLEET,
        "tcp/127.0.0.1:0",
        &record,
        &["--state", &state_arg],
    );
    let pid = s.id();
    let mut reaper = Reaper(vec![s]);
    for v in ["ugv1", "uav1"] {
        let c = agent_cmd(&locator, FLEET, v, "scaled:10")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join(format!("{v}.log"))).unwrap())
            .spawn()
            .unwrap();
        reaper.0.push(c);
    }
    std::thread::sleep(Duration::from_secs(3));
    let fill = format!("dd if=/dev/zero of={state_arg}/fill bs=4k 2>&1; df -k {state_arg}");
    let filled = inside(pid, &fill);
    let said = String::from_utf8_lossy(&filled.stdout).to_string();
    assert!(
        said.contains("No space left"),
        "the disk did not fill: {said}"
    );
    std::thread::sleep(Duration::from_secs(6));
    let freed = inside(pid, &format!("rm {state_arg}/fill"));
    assert!(freed.status.success(), "{freed:?}");
    let st = wait_within(&mut reaper.0[0], Duration::from_secs(120), "serve");
    let out = tail.join().unwrap();
    assert!(st.success(), "serve: {st}\n{out}");
    for (k, v) in [(1, "ugv1"), (2, "uav1")] {
        let a = wait_within(&mut reaper.0[k], Duration::from_secs(30), v);
        let log = std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap();
        assert!(a.success(), "{v}: {a}\n{log}");
    }
    assert!(
        out.contains("durable store cannot be written"),
        "the full disk was not said: {out}"
    );
    assert!(
        out.contains("durable store written again"),
        "the held states were not logged once the disk had room: {out}"
    );
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed", "{out}");
    let world = agcvg_planner::World::load(&sc).unwrap();
    let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(r.is_valid(), "{:?}\n{out}", r.violations);
    std::fs::write(d.join("serve.log"), &out).unwrap();
}
