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

/// The namespaces of one test, deleted on drop (their interfaces go with them).
struct Hosts {
    switch: String,
    gs: String,
    ugv: String,
    uav: String,
}

impl Hosts {
    /// The ground station, the UGV and the UAV on one bridged network, or why not.
    /// `tag` tells apart the hosts of tests that run at once in this process.
    fn new(tag: &str) -> Result<Hosts, String> {
        let n = std::process::id();
        let h = Hosts {
            switch: format!("agcvg-sw-{n}-{tag}"),
            gs: format!("agcvg-gs-{n}-{tag}"),
            ugv: format!("agcvg-ugv-{n}-{tag}"),
            uav: format!("agcvg-uav-{n}-{tag}"),
        };
        // The first namespace refused: this machine does not allow them (the test skips).
        // Anything refused after it is a failure of the test's own (namespaces of the same
        // name, a bridge that cannot be made), never a silent skip; the drop of `h` deletes
        // what was made.
        if let Err(e) = ip(&["netns", "add", &h.switch]) {
            assert!(!e.contains("exists"), "{e}");
            return Err(e);
        }
        let must = |args: &[&str]| {
            if let Err(e) = ip(args) {
                panic!("{e}");
            }
        };
        for ns in [&h.gs, &h.ugv, &h.uav] {
            must(&["netns", "add", ns]);
        }
        must(&["-n", &h.switch, "link", "add", "br0", "type", "bridge"]);
        must(&["-n", &h.switch, "link", "set", "br0", "up"]);
        for (ns, port, addr) in [
            (&h.gs, "p-gs", "192.168.1.10/24"),
            (&h.ugv, "p-ugv", "192.168.1.21/24"),
            (&h.uav, "p-uav", "192.168.1.22/24"),
        ] {
            must(&[
                "link", "add", "eth0", "netns", ns, "type", "veth", "peer", "name", port, "netns",
                &h.switch,
            ]);
            must(&["-n", &h.switch, "link", "set", port, "master", "br0"]);
            must(&["-n", &h.switch, "link", "set", port, "up"]);
            must(&["-n", ns, "addr", "add", addr, "dev", "eth0"]);
            must(&["-n", ns, "link", "set", "eth0", "up"]);
            must(&["-n", ns, "link", "set", "lo", "up"]);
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

/// The hosts of test `tag`, or `None`, said, where this machine does not allow namespaces.
fn hosts_or_skip(tag: &str) -> Option<Hosts> {
    Hosts::new(tag)
        .inspect_err(|why| eprintln!("skipped: this machine does not let the test make network namespaces ({why}); run as root with iproute2"))
        .ok()
}

fn deploy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy")
        .join(name)
}

/// One mission on the three hosts: `serve` in the ground station's namespace, each agent in its
/// vehicle's, with the shipped configurations, on `clock`.
struct Run {
    d: PathBuf,
    record: PathBuf,
    reaper: Reaper,
    log: std::thread::JoinHandle<String>,
}

impl Run {
    fn start(hosts: &Hosts, fleet: &str, clock: &str) -> Run {
        let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(fleet);
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let record = d.join("executed.json");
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
        for (ns, v) in [(&hosts.ugv, "ugv1"), (&hosts.uav, "uav1")] {
            reaper.0.push(
                Hosts::run(ns, common::agent_bin())
                    .arg("--config")
                    .arg(deploy(&format!("{}.json5", &v[..3])))
                    .args(["--fleet", fleet, "--vehicle", v, "--clock", clock])
                    .args(["--patience", "60", "--journal"])
                    .arg(d.join(format!("{v}.journal")))
                    .stdout(Stdio::null())
                    .stderr(std::fs::File::create(d.join(format!("{v}.log"))).unwrap())
                    .spawn()
                    .unwrap(),
            );
        }
        Run {
            d,
            record,
            reaper,
            log,
        }
    }

    /// An agent's log so far.
    fn log_of(&self, v: &str) -> String {
        std::fs::read_to_string(self.d.join(format!("{v}.log"))).unwrap_or_default()
    }

    /// Waits until the UAV is airborne past its take-off, as its journal says.
    fn uav_airborne(&self) {
        self.uav_until(|states| {
            states.last().is_some_and(|s| {
                s.mode.airborne() && s.mode != Mode::Landing && s.mode != Mode::Takeoff
            })
        });
    }

    /// Waits until the UAV flies its second sortie (its lift-off from the UGV reported: the UGV
    /// waits for that report before it drives away from under the UAV).
    fn uav_in_second_sortie(&self) {
        self.uav_until(|states| {
            states.iter().any(|s| {
                s.completed >= 1
                    && s.mode.airborne()
                    && s.mode != Mode::Landing
                    && s.mode != Mode::Takeoff
            })
        });
    }

    /// Waits (150 s at most) until the UAV's journal says `what`.
    fn uav_until(&self, what: impl Fn(&[agcvg_shared::VehicleState]) -> bool) {
        let start = Instant::now();
        loop {
            let states = agcvg_agent::journal::Journal::read(&self.d.join("uav1.journal"))
                .unwrap_or_default();
            if what(&states) {
                return;
            }
            assert!(
                start.elapsed() < Duration::from_secs(150),
                "the UAV never got there: {}",
                self.log_of("uav1")
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for `serve` to end (within `limit`), then for both agents: `serve`'s status and log,
    /// the record and its validation, each agent's status.
    fn finish(
        mut self,
        limit: Duration,
    ) -> (
        std::process::ExitStatus,
        String,
        Plan,
        agcvg_planner::Report,
        Vec<(std::process::ExitStatus, String)>,
    ) {
        let start = Instant::now();
        let st = loop {
            if let Some(st) = self.reaper.0[0].try_wait().unwrap() {
                break st;
            }
            assert!(
                start.elapsed() < limit,
                "serve still running after {limit:?}: {}",
                self.log_of("uav1")
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        let log = self.log.join().unwrap();
        std::fs::write(self.d.join("serve.log"), &log).unwrap();
        let exec: Plan =
            serde_json::from_str(&std::fs::read_to_string(&self.record).unwrap()).unwrap();
        let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
        let report =
            agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
        let mut agents = Vec::new();
        for (k, v) in [(1, "ugv1"), (2, "uav1")] {
            let st = self.reaper.0[k].wait().unwrap();
            let log = std::fs::read_to_string(self.d.join(format!("{v}.log")));
            agents.push((st, log.unwrap_or_default()));
        }
        (st, log, exec, report, agents)
    }
}

#[test]
fn three_hosts_with_the_shipped_configurations_survive_their_links_going_down() {
    let Some(hosts) = hosts_or_skip("links") else {
        return;
    };
    let run = Run::start(&hosts, "multihost", "scaled:20");
    // The UAV airborne (its journal says so): its link down for 1.5 s (30 s of mission time).
    run.uav_airborne();
    Hosts::cut(&hosts.uav, Duration::from_millis(1500));
    std::thread::sleep(Duration::from_secs(1));
    // Then the ground station's.
    Hosts::cut(&hosts.gs, Duration::from_millis(1500));
    let (st, log, exec, report, agents) = run.finish(Duration::from_secs(90));
    assert!(st.success(), "serve: {st}: {log}");
    assert_eq!(exec.method, "executed");
    assert!(report.is_valid(), "{:?}", report.violations);
    for ((st, log), v) in agents.iter().zip(["ugv1", "uav1"]) {
        assert!(st.success(), "{v}: {st}: {log}");
    }
}

/// The UAV's link down for 30 s of wall time (the case), on a clock twice and ten times
/// as fast as the wall's. At scaled:2 from early in its second sortie (not from its landing
/// after the first: a cut in the 2 s before the lift-off got out left the UGV at its lift-off
/// gate, which cannot tell a UAV on its pad whose agent is silent from one that lifted off;
/// docs/runtime.md, "What no runtime can survive"): the loss is seen in that sortie, which it leaves for the rendezvous point (its link-loss failsafe), lands
/// on the UGV there, and the mission completes (`serve` exits 0 with a valid record, both agents
/// exit 0). At scaled:10 from early in the first sortie: the loss is seen (the lease and the
/// link-loss timeout, 10 s of wall time with the shipped configurations) only after the UAV
/// has hovered 100 s at the rendezvous point, asking its UGV; it says so, lands, and the record
/// says its battery ran out meanwhile. Before, at scaled:10 there was no "link lost" line, the
/// UAV hovered until the link came back, and the record was valid (the wait set back out of the
/// mission clock).
#[test]
fn a_uav_cut_off_for_30_s_says_the_link_is_lost_and_lands_on_fast_clocks() {
    let Some(hosts) = hosts_or_skip("cut30") else {
        return;
    };
    for (clock, in_sortie) in [("scaled:2", false), ("scaled:10", true)] {
        let run = Run::start(&hosts, &format!("linkloss{}", &clock[7..]), clock);
        if in_sortie {
            run.uav_airborne();
        } else {
            run.uav_in_second_sortie();
        }
        Hosts::cut(&hosts.uav, Duration::from_secs(30));
        let (st, log, _, report, agents) = run.finish(Duration::from_secs(400));
        let uav = &agents[1].1;
        assert!(
            uav.contains("link lost"),
            "{clock}: no link loss said: {uav}"
        );
        if in_sortie {
            // Seen 10 s of wall time after the cut: 100 s of mission time, over the battery. The
            // UAV lands then, and the record says its battery ran out meanwhile (as it would
            // have): an honest invalid record, never a valid one of a hover that cannot be.
            assert!(uav.contains("link lost at the rendezvous point"), "{uav}");
            assert!(!report.is_valid(), "{clock}: a valid record: {log}");
            assert!(
                report.violations.iter().any(|v| v.contains("battery")),
                "{clock}: {:?}",
                report.violations
            );
            assert!(!st.success(), "{clock}: serve called it valid: {log}");
        } else {
            assert!(st.success(), "{clock}: serve: {st}: {log}");
            assert!(report.is_valid(), "{clock}: {:?}", report.violations);
            for ((st, log), v) in agents.iter().zip(["ugv1", "uav1"]) {
                assert!(st.success(), "{clock}: {v}: {st}: {log}");
            }
        }
        // A vehicle cut off retries its endpoints every 0.5 s: each reason is said at most
        // every 5 s, not every time (30 s of loss, two endpoints: about a dozen lines).
        let refusals = uav.matches("a link could not be opened").count();
        assert!(refusals <= 20, "{clock}: {refusals} lines of refused links");
    }
}
