//! README's quick start as a newcomer types it, with no security flag anywhere: `serve` makes
//! the fleet's credentials on first use and runs over mutual TLS with the access control and
//! signed segments; the agents find their vehicles' credentials on the same machine. Real
//! processes, real zenoh sessions on loopback, a state folder of the test's own.

mod common;

use common::{
    agent_bin, agents_complete, check_journals_at, free_port, kill_mid_mission, runtime, scenario,
    Reaper,
};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// `serve` of field-trial-small for fleet `demo` as the quick start gives it (on a free port:
/// tests run side by side; the fleet's files name it, so the agents need no `--connect`), the
/// state folder `home`; returns it, its locator and its log.
fn serve(home: &Path, record: &Path) -> (Child, String, std::thread::JoinHandle<String>) {
    let port = match std::fs::read_to_string(home.join("port")) {
        Ok(p) => p.trim().to_string(),
        Err(_) => {
            // The same port in every round: the fleet made in the first is reused in the next.
            let p = free_port().to_string();
            std::fs::write(home.join("port"), &p).unwrap();
            p
        }
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
        .args(["serve", "--fleet", "demo", "--listen"])
        .arg(format!("quic/127.0.0.1:{port}"))
        .arg("--mission")
        .arg(scenario("field-trial-small"))
        .arg("--record")
        .arg(record)
        .args(["--exit-when-done", "--state", "none"])
        .env("XDG_STATE_HOME", home)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut said = String::new();
    let locator = loop {
        let line = lines.next().expect("serve's output").unwrap();
        said += &line;
        said.push('\n');
        if let Some(rest) = line.strip_prefix("planner service listening on ") {
            break rest.split(", ").next().unwrap().to_string();
        }
    };
    let log = std::thread::spawn(move || {
        said + &lines.map_while(Result::ok).collect::<Vec<_>>().join("\n")
    });
    (child, locator, log)
}

/// An agent as the quick start starts it, on `clock`.
fn agent(home: &Path, vehicle: &str, clock: &str, log: &Path) -> Child {
    Command::new(agent_bin())
        .args(["--fleet", "demo", "--vehicle", vehicle, "--clock", clock])
        .arg("--journal")
        .arg(home.join(format!("{vehicle}.journal")))
        .env("XDG_STATE_HOME", home)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap()
}

/// The quick start without flags: the service listens on `quic/` only and makes the fleet once
/// (a second `serve` reuses it); a client without a certificate gets no session; the agents
/// run over mutual TLS with signed segments, and the record validates.
#[test]
fn the_quick_start_runs_over_mutual_tls_with_signed_segments() {
    let home = std::env::temp_dir().join(format!("agcvg-quickstart-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&home);
    std::fs::create_dir_all(&home).unwrap();
    let record = home.join("executed.json");
    for round in ["made now", "reused"] {
        let (s, locator, log) = serve(&home, &record);
        assert!(locator.starts_with("quic/127.0.0.1:"), "{locator}");
        let mut reaper = Reaper(vec![s]);
        if round == "made now" {
            // A client without the fleet's certificate, in the clear or over TLS: no session.
            runtime().block_on(async {
                for ep in [locator.replace("quic/", "tcp/"), locator.clone()] {
                    let mut c = zenoh::Config::default();
                    c.insert_json5("mode", "\"client\"").unwrap();
                    c.insert_json5("connect/endpoints", &format!("[\"{ep}\"]"))
                        .unwrap();
                    c.insert_json5("scouting/multicast/enabled", "false")
                        .unwrap();
                    c.insert_json5("connect/timeout_ms", "2000").unwrap();
                    c.insert_json5("connect/exit_on_failure", "true").unwrap();
                    assert!(zenoh::open(c).await.is_err(), "{ep}: an anonymous session");
                }
            });
        }
        let logs: Vec<PathBuf> = ["uav1", "ugv1"]
            .iter()
            .map(|v| home.join(format!("{v}-{}.log", round.replace(' ', "-"))))
            .collect();
        for (v, l) in ["uav1", "ugv1"].iter().zip(&logs) {
            reaper.0.push(agent(&home, v, "virtual", l));
        }
        for c in &mut reaper.0[1..] {
            assert!(c.wait().unwrap().success());
        }
        let st = reaper.0[0].wait().unwrap();
        let log = log.join().unwrap();
        assert!(st.success(), "{log}");
        assert!(
            log.contains("secure by default") && log.contains(round),
            "{round}: {log}"
        );
        assert!(!log.contains("served unsigned"), "{log}");
        assert!(log.contains("execution valid"), "{log}");
        for l in &logs {
            let said = std::fs::read_to_string(l).unwrap();
            assert!(said.contains("over mutual TLS"), "{said}");
            assert!(!said.contains("no mission key"), "{said}");
        }
        let exec: agcvg_shared::Plan =
            serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
        let world = agcvg_planner::World::load(scenario("field-trial-small")).unwrap();
        let r = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
        assert!(r.is_valid(), "{:?}", r.violations);
    }
    // The second run started the mission from its beginning on the same journals: the first
    // run's execution is kept beside them, whole (to its `Done`), not overwritten.
    for v in ["uav1", "ugv1"] {
        let prefix = format!("{v}.journal.");
        let kept: Vec<PathBuf> = std::fs::read_dir(&home)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                name.starts_with(&prefix) && name.ends_with(".prev")
            })
            .collect();
        assert_eq!(kept.len(), 1, "{v}: {kept:?}");
        let first = agcvg_agent::journal::Journal::read(&kept[0]).unwrap();
        assert_eq!(
            first.last().map(|s| s.phase),
            Some(agcvg_shared::Phase::Done),
            "{v}: {first:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&home);
}

/// The quick start's topology outlives the ground station: `serve` killed mid-mission on a
/// scaled clock, the team goes on over its team link (the UGV's agent listening on loopback,
/// the UAV's connected to it and to the router) and both agents finish the mission, exit 0,
/// with valid journals.
#[test]
fn the_quick_start_team_finishes_its_mission_without_the_ground_station() {
    let home = std::env::temp_dir().join(format!("agcvg-quickstart-gs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&home);
    std::fs::create_dir_all(&home).unwrap();
    let (s, _, log) = serve(&home, &home.join("executed.json"));
    let mut reaper = Reaper(vec![s]);
    for v in ["ugv1", "uav1"] {
        reaper
            .0
            .push(agent(&home, v, "scaled:20", &home.join(format!("{v}.log"))));
    }
    kill_mid_mission(&mut reaper.0[0]);
    drop(log);
    agents_complete(&mut reaper.0[1..], &["ugv1", "uav1"], &home);
    let uav = std::fs::read_to_string(home.join("uav1.log")).unwrap();
    assert!(uav.contains("over mutual TLS"), "{uav}");
    check_journals_at("field-trial-small", |v| home.join(format!("{v}.journal")));
    let _ = std::fs::remove_dir_all(&home);
}

/// An agent started before its fleet's credentials exist waits for them and says so; with
/// `--connect-timeout` it gives up, naming the file and what makes it.
#[test]
fn an_agent_without_credentials_says_what_makes_them() {
    let home = std::env::temp_dir().join(format!("agcvg-nocreds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&home);
    let out = Command::new(agent_bin())
        .args([
            "--fleet",
            "nowhere",
            "--vehicle",
            "uav1",
            "--clock",
            "virtual",
        ])
        .args(["--connect-timeout", "1"])
        .env("XDG_STATE_HOME", &home)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no credentials for this vehicle")
            && err.contains("nowhere/fleet/uav1/zenoh.json5")
            && err.contains("agcvg-planner serve")
            && err.contains("--insecure"),
        "{err}"
    );
}
