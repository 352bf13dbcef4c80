//! Three hosts: the ground station, the UGV and the UAV each in a network namespace of the
//! test's own (`ip netns`, a veth pair each to a bridge in a fourth namespace; every address is
//! inside those namespaces), with the bench deployment configurations as shipped
//! (`deploy/ground-station.json5`, `deploy/ugv.json5`, `deploy/uav.json5`: the ground station at
//! 192.168.1.10, the UGV at 192.168.1.21 with the team link, the UAV at 192.168.1.22). The
//! UAV's link is taken down for 30 s of mission time while it is airborne, then the ground
//! station's; the mission completes and the record validates. Skips, saying why, where the
//! machine does not allow namespaces (not root, no `ip`).

mod common;

use agcvg_shared::{Mode, Plan};
use common::{scenario, Reaper};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `ip ARGS`, its error output on failure.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// The namespaces of one run, deleted on drop (their interfaces go with them).
struct Hosts {
    switch: String,
    gs: String,
    ugv: String,
    uav: String,
}

impl Hosts {
    /// The ground station, the UGV and the UAV on one bridged network, or why not.
    fn new() -> Result<Hosts, String> {
        let n = std::process::id();
        let h = Hosts {
            switch: format!("agcvg-sw-{n}"),
            gs: format!("agcvg-gs-{n}"),
            ugv: format!("agcvg-ugv-{n}"),
            uav: format!("agcvg-uav-{n}"),
        };
        // Each namespace made is deleted by the drop, whatever fails after it.
        let mut made: Vec<String> = Vec::new();
        for ns in [&h.switch, &h.gs, &h.ugv, &h.uav] {
            ip(&["netns", "add", ns]).inspect_err(|_| {
                for m in &made {
                    let _ = ip(&["netns", "del", m]);
                }
            })?;
            made.push(ns.to_string());
        }
        ip(&["-n", &h.switch, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &h.switch, "link", "set", "br0", "up"])?;
        for (ns, port, addr) in [
            (&h.gs, "p-gs", "192.168.1.10/24"),
            (&h.ugv, "p-ugv", "192.168.1.21/24"),
            (&h.uav, "p-uav", "192.168.1.22/24"),
        ] {
            ip(&[
                "link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port, "netns",
                &h.switch,
            ])?;
            ip(&["-n", &h.switch, "link", "set", port, "master", "br0"])?;
            ip(&["-n", &h.switch, "link", "set", port, "up"])?;
            ip(&["-n", ns, "addr", "add", addr, "dev", "eth0"])?;
            ip(&["-n", ns, "link", "set", "eth0", "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(h)
    }

    /// `program` run inside namespace `ns`.
    fn run(ns: &str, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(program);
        c
    }

    /// Takes `ns`'s link down for `d`, then up again.
    fn cut(ns: &str, d: Duration) {
        ip(&["-n", ns, "link", "set", "eth0", "down"]).unwrap();
        std::thread::sleep(d);
        ip(&["-n", ns, "link", "set", "eth0", "up"]).unwrap();
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in [&self.uav, &self.ugv, &self.gs, &self.switch] {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

fn deploy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy")
        .join(name)
}

#[test]
fn three_hosts_with_the_shipped_configurations_survive_their_links_going_down() {
    let hosts = match Hosts::new() {
        Ok(h) => h,
        Err(why) => {
            eprintln!("skipped: this machine does not let the test make network namespaces ({why}); run as root with iproute2");
            return;
        }
    };
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("multihost");
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let record = d.join("executed.json");
    let fleet = "multihost";
    let mut serve = Hosts::run(&hosts.gs, env!("CARGO_BIN_EXE_agcvg-planner"))
        .arg("serve")
        .arg("--config")
        .arg(deploy("ground-station.json5"))
        .args(["--insecure", "--fleet", fleet, "--exit-when-done"])
        .arg("--mission")
        .arg(scenario("field-trial-small"))
        .arg("--record")
        .arg(&record)
        .args(["--state", "none"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(serve.stderr.take().unwrap()).lines();
    let mut reaper = Reaper(vec![serve]);
    loop {
        let line = lines.next().expect("serve says where it listens").unwrap();
        if line.starts_with("planner service listening on ") {
            assert!(line.contains("192.168.1.10:7447"), "{line}");
            break;
        }
    }
    let log =
        std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<_>>().join("\n"));
    let journal = |v: &str| d.join(format!("{v}.journal"));
    for (ns, v) in [(&hosts.ugv, "ugv1"), (&hosts.uav, "uav1")] {
        reaper.0.push(
            Hosts::run(ns, common::agent_bin())
                .arg("--config")
                .arg(deploy(&format!("{}.json5", &v[..3])))
                .args(["--fleet", fleet, "--vehicle", v, "--clock", "scaled:20"])
                .args(["--patience", "60", "--journal"])
                .arg(journal(v))
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(d.join(format!("{v}.log"))).unwrap())
                .spawn()
                .unwrap(),
        );
    }
    // The UAV airborne (its journal says so): its link down for 1.5 s (30 s of mission time).
    let start = Instant::now();
    loop {
        let states = agcvg_agent::journal::Journal::read(&journal("uav1")).unwrap();
        if states
            .last()
            .is_some_and(|s| s.mode.airborne() && s.mode != Mode::Landing)
        {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the UAV never took off: {}",
            std::fs::read_to_string(d.join("uav1.log")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    Hosts::cut(&hosts.uav, Duration::from_millis(1500));
    std::thread::sleep(Duration::from_secs(1));
    // Then the ground station's.
    Hosts::cut(&hosts.gs, Duration::from_millis(1500));
    let start = Instant::now();
    let st = loop {
        if let Some(st) = reaper.0[0].try_wait().unwrap() {
            break st;
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "serve still running after 90 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let log = log.join().unwrap();
    std::fs::write(d.join("serve.log"), &log).unwrap();
    assert!(st.success(), "serve: {st}: {log}");
    let exec: Plan = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    assert_eq!(exec.method, "executed");
    let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
    for (k, v) in [(1, "ugv1"), (2, "uav1")] {
        let st = reaper.0[k].wait().unwrap();
        assert!(
            st.success(),
            "{v}: {st}: {}",
            std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap_or_default()
        );
    }
}
