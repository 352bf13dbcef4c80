//! A secure deployment end to end on loopback, with the files `agcvg-planner fleet init`
//! writes: the planner service as a mutual-TLS router with access control, two agents with
//! their vehicles' configurations, and intruders: a client without a certificate, a client
//! holding uav1's certificate trying to speak for ugv1 or the ground station, and a segment
//! signed with another key. Real processes, real zenoh sessions.

mod common;

use agcvg_shared::{decode, encode, Message, Mode, Phase, Segment, VehicleState};
use common::fleet::{config_of, fleet_init_with, replies};
use common::{
    agent_cmd, agents_complete, check_journals, free_port, kill_mid_mission, runtime, scenario,
    serve_with_log, team_agent, Reaper,
};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const FLEET: &str = "sec";

fn fleet_init(dir: &Path) {
    fleet_init_with(dir, FLEET, &[]);
}

fn forged_state(vehicle: &str) -> VehicleState {
    VehicleState {
        mission: "field-trial-small".into(),
        vehicle: vehicle.into(),
        completed: 7,
        point: None,
        t: 1.0,
        x: 4242.0,
        y: 4242.0,
        mode: Mode::Drive,
        battery: 48.0,
        margin: None,
        phase: Phase::Done,
        delay: 0.0,
        executed: vec![],
        rendezvous: vec![],
        start_ms: None,
        commands: Vec::new(),
    }
}

#[test]
fn a_secure_fleet_runs_its_mission_and_refuses_intruders() {
    let dir = std::env::temp_dir().join(format!("agcvg-secure-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    fleet_init(&dir);
    let gs = dir.join("ground-station");
    let record = dir.join("executed.json");
    let (serve, locator, serve_log) = serve_with_log(
        &scenario("field-trial-small"),
        FLEET,
        "quic/127.0.0.1:0",
        &record,
        &[
            "--config",
            gs.join("zenoh.json5").to_str().unwrap(),
            "--signing-key",
            gs.join("mission-signing.key").to_str().unwrap(),
        ],
    );
    assert!(locator.starts_with("quic/127.0.0.1:"), "{locator}");
    let mut reaper = Reaper(vec![serve]);
    let rt = runtime();
    let operator = rt.block_on(async {
        // 1. No certificate: the TLS handshake fails, no session.
        let mut bare = zenoh::Config::default();
        bare.insert_json5("mode", "\"client\"").unwrap();
        bare.insert_json5("connect/endpoints", &format!("[\"{locator}\"]"))
            .unwrap();
        bare.insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        bare.insert_json5("connect/timeout_ms", "2000").unwrap();
        bare.insert_json5("connect/exit_on_failure", "true")
            .unwrap();
        bare.insert_json5(
            "transport/link/tls/root_ca_certificate",
            &format!("\"{}\"", gs.join("ca.pem").display()),
        )
        .unwrap();
        assert!(
            zenoh::open(bare.clone()).await.is_err(),
            "a client without a certificate connected"
        );
        // ... nor in the clear on the same port.
        let tcp = locator.replace("quic/", "tcp/");
        bare.insert_json5("connect/endpoints", &format!("[\"{tcp}\"]"))
            .unwrap();
        assert!(
            zenoh::open(bare).await.is_err(),
            "a plain TCP client connected to the TLS port"
        );

        // The operator (the ground station's certificate) sees everything.
        let operator = zenoh::open(config_of(&gs.join("operator.json5"), &locator))
            .await
            .unwrap();
        let states = operator
            .declare_subscriber(format!("agcvg/{FLEET}/vehicle/*/state"))
            .await
            .unwrap();
        let missions = operator
            .declare_subscriber(format!("agcvg/{FLEET}/mission/**"))
            .await
            .unwrap();
        // `serve` listens first and plans next (the store answers "not ready" until then):
        // on a busy machine the planning may outlast one query.
        let until = std::time::Instant::now() + Duration::from_secs(30);
        while replies(&operator, &format!("agcvg/{FLEET}/mission/*/plan"))
            .await
            .is_empty()
        {
            assert!(
                std::time::Instant::now() < until,
                "the operator reads the plan"
            );
        }

        // 2. A client holding uav1's certificate.
        let rogue = zenoh::open(config_of(&dir.join("uav1/zenoh.json5"), &locator))
            .await
            .unwrap();
        assert!(
            replies(&rogue, &format!("agcvg/{FLEET}/mission/*/plan"))
                .await
                .is_empty(),
            "uav1 read the whole plan"
        );
        assert!(
            !replies(&rogue, &format!("agcvg/{FLEET}/mission/*/segment/uav1/0"))
                .await
                .is_empty(),
            "uav1 cannot read its own segments"
        );
        // It puts ugv1's state (refused) and its own (let through: the control).
        let st = forged_state("ugv1");
        rogue
            .put(format!("agcvg/{FLEET}/vehicle/ugv1/state"), encode(&st))
            .encoding(VehicleState::encoding())
            .await
            .unwrap();
        let mut own = forged_state("uav1");
        own.mission = "elsewhere".into();
        rogue
            .put(format!("agcvg/{FLEET}/vehicle/uav1/state"), encode(&own))
            .encoding(VehicleState::encoding())
            .await
            .unwrap();
        let got = tokio::time::timeout(Duration::from_secs(3), states.recv_async())
            .await
            .expect("uav1's own state reaches the ground station")
            .unwrap();
        assert_eq!(
            got.key_expr().as_str(),
            format!("agcvg/{FLEET}/vehicle/uav1/state")
        );
        assert!(
            tokio::time::timeout(Duration::from_millis(500), states.recv_async())
                .await
                .is_err(),
            "ugv1's forged state reached the ground station"
        );
        // It puts a segment (refused).
        rogue
            .put(
                format!("agcvg/{FLEET}/mission/field-trial-small/segment/ugv1/0"),
                b"forged".to_vec(),
            )
            .await
            .unwrap();
        assert!(
            tokio::time::timeout(Duration::from_millis(800), missions.recv_async())
                .await
                .is_err(),
            "a segment put with uav1's certificate reached the ground station"
        );
        // It answers for ugv1 and the mission (refused), and for itself (the control).
        let for_ugv = rogue
            .declare_queryable(format!("agcvg/{FLEET}/vehicle/ugv1/rendezvous"))
            .await
            .unwrap();
        let for_mission = rogue
            .declare_queryable(format!("agcvg/{FLEET}/mission/**"))
            .await
            .unwrap();
        let for_self = rogue
            .declare_queryable(format!("agcvg/{FLEET}/vehicle/uav1/rendezvous"))
            .await
            .unwrap();
        let _token = rogue
            .liveliness()
            .declare_token(format!("agcvg/{FLEET}/alive/ugv1"))
            .await
            .unwrap();
        let answer = |q: zenoh::handlers::FifoChannelHandler<zenoh::query::Query>| {
            tokio::spawn(async move {
                while let Ok(q) = q.recv_async().await {
                    let _ = q.reply(q.key_expr().clone(), b"rogue".to_vec()).await;
                }
            })
        };
        let tasks = [
            answer(for_ugv.handler().clone()),
            answer(for_mission.handler().clone()),
            answer(for_self.handler().clone()),
        ];
        tokio::time::sleep(Duration::from_millis(300)).await;
        let said = |v: Vec<(String, Vec<u8>)>| v.iter().filter(|(_, b)| b == b"rogue").count();
        assert_eq!(
            said(replies(&operator, &format!("agcvg/{FLEET}/vehicle/uav1/rendezvous")).await),
            1,
            "the control: uav1 answers on its own rendezvous key"
        );
        assert_eq!(
            said(replies(&operator, &format!("agcvg/{FLEET}/vehicle/ugv1/rendezvous")).await),
            0,
            "uav1 answered ugv1's rendezvous"
        );
        assert_eq!(
            said(replies(&operator, &format!("agcvg/{FLEET}/mission/**")).await),
            0,
            "uav1 answered for the mission store"
        );
        let alive = operator
            .liveliness()
            .get(format!("agcvg/{FLEET}/alive/ugv1"))
            .timeout(Duration::from_millis(800))
            .await
            .unwrap();
        let mut tokens = 0;
        while let Ok(r) = alive.recv_async().await {
            tokens += usize::from(r.result().is_ok());
        }
        assert_eq!(tokens, 0, "uav1 holds ugv1's liveliness token");
        for t in tasks {
            t.abort();
        }
        drop((for_ugv, for_mission, for_self));
        rogue.close().await.unwrap();

        // 3. A segment signed with another key, served beside the real ones under a made-up
        // mission, by a client the ACL lets through (the ground station's own certificate):
        // the agent refuses it and flies the signed mission.
        let real = replies(
            &operator,
            &format!("agcvg/{FLEET}/mission/field-trial-small/segment/uav1/0"),
        )
        .await;
        let mut fake: Segment = decode(&Segment::encoding(), &real[0].1).unwrap();
        fake.mission = "forged".into();
        for p in &mut fake.track {
            p.x += 5000.0;
            p.y += 5000.0;
        }
        let other = agcvg_agent::security::Signer::generate();
        let key = format!("agcvg/{FLEET}/mission/forged/segment/uav1/0");
        let bytes = encode(&fake);
        let sig = other.sign(&key, &bytes);
        let forger = operator
            .declare_queryable(format!("agcvg/{FLEET}/mission/forged/**"))
            .await
            .unwrap();
        let (k2, b2, s2) = (key.clone(), bytes.clone(), sig.clone());
        let forging = tokio::spawn(async move {
            while let Ok(q) = forger.recv_async().await {
                let _ = q
                    .reply(k2.as_str(), b2.clone())
                    .encoding(Segment::encoding())
                    .attachment(s2.clone())
                    .await;
            }
        });
        (operator, forging)
    });

    let log = |v: &str| dir.join(format!("{v}.log"));
    for v in ["uav1", "ugv1"] {
        let child = agent_cmd(&locator, FLEET, v, "virtual")
            .arg("--config")
            .arg(dir.join(v).join("zenoh.json5"))
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(log(v)).unwrap())
            .spawn()
            .unwrap();
        reaper.0.push(child);
    }
    for c in &mut reaper.0[1..] {
        let status = c.wait().unwrap();
        assert!(status.success(), "an agent failed: {status}");
    }
    let status = reaper.0[0].wait().unwrap();
    let serve_log = serve_log.join().unwrap();
    assert!(status.success(), "serve failed: {serve_log}");
    assert!(serve_log.contains("execution valid"), "{serve_log}");
    let uav_log = std::fs::read_to_string(log("uav1")).unwrap();
    assert!(
        uav_log.contains("segment refused") && uav_log.contains("bad signature"),
        "uav1 did not say it refused the forged segment:\n{uav_log}"
    );
    assert!(!uav_log.contains("no mission key"), "{uav_log}");
    // The access control lets each agent watch the tokens its failsafes read (the ground
    // station's and its peer's): with a wildcard subscriber they heard none, took the ground
    // station for out of reach all mission long, and said so.
    for v in ["uav1", "ugv1"] {
        let l = std::fs::read_to_string(log(v)).unwrap();
        assert!(!l.contains("out of reach"), "{v}:\n{l}");
    }
    let exec: agcvg_shared::Plan =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let uav = exec.vehicles.iter().find(|v| v.id == "uav1").unwrap();
    assert!(
        uav.track.iter().all(|p| p.x < 1000.0 && p.y < 1000.0),
        "the UAV flew the forged segment"
    );
    rt.block_on(async {
        let (operator, forging) = operator;
        forging.abort();
        operator.close().await.unwrap();
    });
    let _ = std::fs::remove_dir_all(&dir);
}

/// Plain TCP is refused without `--insecure`, by the agent and by `serve`, saying so; a real
/// clock over a configuration without mutual TLS or without a mission key refuses to start and
/// says what is missing; `serve` refuses to listen in the clear beyond loopback even with a
/// configuration file. `--insecure` lets both go on (the agent then looks for its router).
#[test]
fn real_vehicles_refuse_insecure_links() {
    let dir = std::env::temp_dir().join(format!("agcvg-insecure-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plain = dir.join("plain.json5");
    std::fs::write(&plain, "{ mode: \"client\" }").unwrap();
    let agent = |extra: &[&str]| {
        Command::new(common::agent_bin())
            .args(["--fleet", "f", "--vehicle", "uav1", "--clock", "real"])
            .args(["--connect", "tcp/127.0.0.1:9", "--connect-timeout", "0.5"])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = agent(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("is plain TCP") && err.contains("--insecure"),
        "{err}"
    );
    let o = agent(&["--config", plain.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not secure")
            && err.contains("no mutual TLS and no mission key")
            && err.contains("--insecure"),
        "{err}"
    );
    let o = agent(&["--insecure"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cannot open the zenoh session"), "{err}");
    let serve = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_agcvg-planner"))
            .args(["serve", "--fleet", "f", "--listen", "tcp/0.0.0.0:0"])
            .args(extra)
            .arg("--mission")
            .arg(scenario("field-trial-small"))
            .output()
            .unwrap()
    };
    let o = serve(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("is plain TCP") && err.contains("--insecure"),
        "{err}"
    );
    let o = serve(&["--config", plain.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("without mutual TLS") && err.contains("--insecure"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The team link as `fleet init --team-host ugv1=127.0.0.1` writes it: both agents are peers
/// over mutual TLS, the UGV's agent listens for its UAV (with access control) and the UAV's
/// connects to it and to the ground station. SIGKILL of the ground station for good
/// mid-mission: the team finishes, both agents exit 0, and their journals hold a complete,
/// valid record.
#[test]
fn a_secure_team_finishes_its_mission_without_the_ground_station() {
    let dir = std::env::temp_dir().join(format!("agcvg-secure-team-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let team_port = free_port();
    // A fleet of its own: the journals are per fleet and vehicle, and the other test runs at
    // the same time.
    const TEAM_FLEET: &str = "secteam";
    fleet_init_with(
        &dir,
        TEAM_FLEET,
        &[
            "--team-host",
            "ugv1=127.0.0.1",
            "--team-port",
            &team_port.to_string(),
        ],
    );
    let gs = dir.join("ground-station");
    let (serve, locator, serve_log) = serve_with_log(
        &scenario("field-trial-small"),
        TEAM_FLEET,
        "quic/127.0.0.1:0",
        &dir.join("executed.json"),
        &[
            "--config",
            gs.join("zenoh.json5").to_str().unwrap(),
            "--signing-key",
            gs.join("mission-signing.key").to_str().unwrap(),
            "--state",
            "none",
        ],
    );
    let mut reaper = Reaper(vec![serve]);
    let team = format!("quic/127.0.0.1:{team_port}");
    for v in ["ugv1", "uav1"] {
        reaper.0.push(
            team_agent(&locator, TEAM_FLEET, v, &team, &dir, "scaled:20")
                .arg("--config")
                .arg(dir.join(v).join("zenoh.json5"))
                .spawn()
                .unwrap(),
        );
    }
    kill_mid_mission(&mut reaper.0[0]);
    drop(serve_log);
    agents_complete(&mut reaper.0[1..], &["ugv1", "uav1"], &dir);
    check_journals(TEAM_FLEET, "field-trial-small");
}
