//! The failsafes under `fleet init`'s access control, and replays of signed segments: real
//! processes (the planner service as a mutual-TLS router, two agents with their vehicles'
//! configurations), real zenoh sessions on loopback.

mod common;

use common::{journal, wait_until};

use agcvg_shared::{decode, encode, Message, Mode, Phase, Plan, Segment, VehicleState};
use common::fleet::{
    config_of, fleet_init_with, replies, secure_agent, secure_agents, secure_serve,
};
use common::{agent_cmd, forget_journals, runtime, Reaper};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A folder of the test's own, emptied.
fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agcvg-secfs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The record `serve` wrote into `dir`, validated against the scenario.
fn valid_record(dir: &Path, name: &str) -> Plan {
    let exec: Plan =
        serde_json::from_str(&std::fs::read_to_string(dir.join("executed.json")).unwrap()).unwrap();
    let world = agcvg_station::load_world(&common::scenario(name), None).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
    assert!(exec.metrics.max_airborne <= world.file.uav.battery + 1e-6);
    exec
}

/// The UGV's agent killed while the UAV is out on a sortie, under the access control `fleet
/// init --lease 1` writes (clients of the router, no team link; scaled:10): the UAV sees its
/// UGV's token go when the lease runs out (it watches exactly the tokens the rules allow it), flies to where the UGV stands and lands
/// there; the UGV's agent, started again, finds the UAV on board and goes on; the mission
/// completes and the record validates. (With a wildcard liveliness subscriber, which the
/// access control answers with nothing, the UAV hovered at the rendezvous and said nothing.)
#[test]
fn under_the_access_control_a_uav_lands_on_its_dead_ugv() {
    const FLEET: &str = "secdown";
    let d = dir("dead-ugv");
    // A killed process sends nothing over UDP: the UAV sees the token go after the lease.
    fleet_init_with(&d, FLEET, &["--lease", "1"]);
    forget_journals(FLEET, &["uav1", "ugv1"]);
    let (serve, locator, serve_log) = secure_serve(&d, FLEET, "field-trial-small", "none", &[]);
    let mut reaper = Reaper(vec![serve]);
    reaper
        .0
        .extend(secure_agents(&d, &locator, FLEET, "scaled:10"));
    // The UAV out on the sortie to rendezvous 0 or later, the UGV driving to it: kill the UGV.
    wait_until(Duration::from_secs(60), "a sortie under way", || {
        let (a, g) = (journal(FLEET, "uav1"), journal(FLEET, "ugv1"));
        match (a.last(), g.last()) {
            (Some(a), Some(g)) => {
                matches!(a.mode, Mode::Cover | Mode::Fly)
                    && g.phase == Phase::Executing
                    && matches!(g.mode, Mode::Drive | Mode::Cover)
                    && g.completed == a.completed
            }
            _ => false,
        }
    });
    reaper.0[2].kill().unwrap();
    reaper.0[2].wait().unwrap();
    let stands = journal(FLEET, "ugv1").last().map(|s| (s.x, s.y)).unwrap();
    let uav_log = || std::fs::read_to_string(d.join("uav1.log")).unwrap_or_default();
    // The UAV, seeing the UGV's token gone, makes where the UGV stands its meeting point
    // (during the sortie, or when it waits at the rendezvous) and lands there.
    let mut landed = None;
    wait_until(
        Duration::from_secs(60),
        "the UAV landed on its dead UGV",
        || {
            landed = journal(FLEET, "uav1")
                .into_iter()
                .find_map(|s| match s.phase {
                    Phase::Diverted { .. } => Some((s.x, s.y)),
                    _ => None,
                });
            landed.is_some()
        },
    );
    let (x, y) = landed.unwrap();
    assert!(
        (x - stands.0).hypot(y - stands.1) < 1.0,
        "the UAV landed at ({x}, {y}), the UGV stands at {stands:?}"
    );
    let said = uav_log();
    assert!(
        said.contains("the UGV's agent is down: flying to where the UGV stands")
            || said.contains("the UGV is late: flying to its new meeting point"),
        "{said}"
    );
    reaper.0[2] = secure_agent(&d, &locator, FLEET, "ugv1", "scaled:10");
    let st = reaper.0[0].wait().unwrap();
    let log = serve_log.join().unwrap();
    assert!(st.success(), "serve: {st}: {log}\nuav1: {}", uav_log());
    assert!(log.contains("execution valid"), "{log}");
    assert!(!uav_log().contains("out of reach"), "{}", uav_log());
    valid_record(&d, "field-trial-small");
    let _ = std::fs::remove_dir_all(&d);
}

/// Segments of an earlier instance of the mission (an earlier `serve`), signed with the
/// fleet's real mission key and put again mid-mission with the ground station's certificate
/// on the real keys, the track moved 3 m, after 600 empty samples on a segment key: each agent
/// refuses them and says why, never stalls, flies the mission it runs, and the record
/// validates and follows the plan served.
#[test]
fn segments_replayed_from_an_earlier_mission_are_refused() {
    const FLEET: &str = "secreplay";
    const NAME: &str = "field-trial-small";
    let d = dir("replay");
    fleet_init_with(&d, FLEET, &[]);
    forget_journals(FLEET, &["uav1", "ugv1"]);
    let (serve, locator, serve_log) = secure_serve(&d, FLEET, NAME, "none", &[]);
    let mut reaper = Reaper(vec![serve]);
    let rt = runtime();
    let gs = d.join("ground-station");
    let signer = agcvg_agent::security::Signer::read(&gs.join("mission-signing.key")).unwrap();
    let operator = rt.block_on(async {
        zenoh::open(config_of(&gs.join("operator.json5"), &locator))
            .await
            .unwrap()
    });
    // What an earlier serve of the same mission would have put: the same keys, revision 0, an
    // instance a minute older, validly signed.
    let old: Vec<(String, Vec<u8>, Vec<u8>)> = rt.block_on(async {
        let all = format!("agcvg/{FLEET}/mission/{NAME}/segment/*/*");
        let start = Instant::now();
        let mut served = replies(&operator, &all).await;
        while served.is_empty() {
            assert!(start.elapsed() < Duration::from_secs(30), "never served");
            served = replies(&operator, &all).await;
        }
        served
            .into_iter()
            .map(|(key, bytes)| {
                let mut s: Segment = decode(&Segment::encoding(), &bytes).unwrap();
                s.epoch -= 60_000;
                for p in &mut s.track {
                    p.x += 3.0;
                }
                let bytes = encode(&s);
                let sig = signer.sign(&key, &bytes);
                (key, bytes, sig)
            })
            .collect()
    });
    assert!(old.len() >= 4, "the mission's segments: {}", old.len());
    reaper
        .0
        .extend(secure_agents(&d, &locator, FLEET, "scaled:10"));
    wait_until(Duration::from_secs(30), "both agents under way", || {
        journal(FLEET, "uav1").len() > 2 && journal(FLEET, "ugv1").len() > 2
    });
    rt.block_on(async {
        // And 600 empty samples on one of uav1's segment keys first: the old inbox, a bounded
        // queue drained only between segments, froze the agent at about 256.
        let junk = format!("agcvg/{FLEET}/mission/{NAME}/segment/uav1/3");
        // (Blocking under congestion: dropped puts would prove nothing.)
        let block = zenoh::qos::CongestionControl::Block;
        for _ in 0..600 {
            operator
                .put(junk.as_str(), Vec::<u8>::new())
                .congestion_control(block)
                .await
                .unwrap();
        }
        for (key, bytes, sig) in &old {
            operator
                .put(key.as_str(), bytes.clone())
                .encoding(Segment::encoding())
                .attachment(sig.clone())
                .congestion_control(block)
                .await
                .unwrap();
        }
    });
    let st = reaper.0[0].wait().unwrap();
    let log = serve_log.join().unwrap();
    assert!(st.success(), "serve: {st}: {log}");
    for v in ["uav1", "ugv1"] {
        let l = std::fs::read_to_string(d.join(format!("{v}.log"))).unwrap();
        assert!(
            l.contains("segment refused") && l.contains("earlier instance of the mission"),
            "{v} did not say it refused the replay:\n{l}"
        );
    }
    let exec = valid_record(&d, NAME);
    let (_, plan) = agcvg_station::plan_mission(
        &common::scenario(NAME),
        None,
        agcvg_planner::Method::Agcvg,
        &agcvg_planner::PlanOptions::default(),
    )
    .unwrap();
    // The replay moved every point 3 m east: the easternmost point flown is the plan's.
    let east = |t: &[agcvg_shared::TrackPoint]| t.iter().map(|q| q.x).fold(f64::MIN, f64::max);
    for (e, p) in exec.vehicles.iter().zip(&plan.vehicles) {
        let (flown, planned) = (east(&e.track), east(&p.track));
        assert!(
            (flown - planned).abs() < 1.0,
            "{} flew the replay: east {flown} against {planned}",
            e.id
        );
    }
    rt.block_on(async { operator.close().await.unwrap() });
    let _ = std::fs::remove_dir_all(&d);
}

/// A flood from one vehicle's certificate: 40,000 states on uav1's own key, every one
/// different and within the mission (what the access control lets through), with a durable
/// store. The service takes in uav1's budget and drops the rest with a few warnings: its
/// store stays under 10 MB and its memory does not grow by more than 32 MB. (`cargo bench -p
/// agcvg-station --bench flood` floods for 60 s and prints the figures.)
#[test]
fn a_flood_from_a_vehicles_certificate_is_bounded() {
    const FLEET: &str = "secflood";
    let d = dir("flood");
    fleet_init_with(&d, FLEET, &[]);
    let state = d.join("state");
    let (mut serve, locator, serve_log) =
        secure_serve(&d, FLEET, "field-trial-small", state.to_str().unwrap(), &[]);
    let pid = serve.id();
    let rt = runtime();
    let (before, after) = rt.block_on(async {
        let uav = zenoh::open(config_of(&d.join("uav1/zenoh.json5"), &locator))
            .await
            .unwrap();
        let own = format!("agcvg/{FLEET}/mission/*/segment/uav1/0");
        let start = Instant::now();
        while replies(&uav, &own).await.is_empty() {
            assert!(start.elapsed() < Duration::from_secs(30), "never served");
        }
        let before = common::rss_kib(pid);
        let key = format!("agcvg/{FLEET}/vehicle/uav1/state");
        for k in 0..40_000u32 {
            let st = common::fleet::flood_state(k.into(), 1e-3);
            uav.put(key.as_str(), encode(&st))
                .encoding(VehicleState::encoding())
                .await
                .unwrap();
        }
        tokio::time::sleep(Duration::from_secs(2)).await;
        let after = common::rss_kib(pid);
        uav.close().await.unwrap();
        (before, after)
    });
    eprintln!("serve: {before} KiB before 40,000 states of uav1, {after} KiB after");
    std::process::Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    let _ = serve.wait();
    let log = serve_log.join().unwrap();
    let store = std::fs::metadata(state.join("agcvg.redb")).unwrap().len();
    eprintln!("store: {store} bytes");
    assert!(log.contains("state budget is spent"), "{log}");
    assert!(
        log.lines().filter(|l| l.contains("budget")).count() <= 40,
        "the log is flooded too"
    );
    assert!(store < 10 << 20, "the store grew to {store} bytes");
    assert!(
        after < before + 32 * 1024,
        "serve grew from {before} KiB to {after} KiB"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// An agent for a vehicle no mission names, with uav1's certificate under the access control:
/// it reads every mission's roster (which the rules let every vehicle read) and says so, exit
/// 1, as it does over plain TCP, instead of waiting for ever.
#[test]
fn under_the_access_control_an_agent_for_an_unknown_vehicle_says_so() {
    const FLEET: &str = "secunknown";
    let d = dir("unknown");
    fleet_init_with(&d, FLEET, &[]);
    let (serve, locator, _log) = secure_serve(&d, FLEET, "field-trial-small", "none", &[]);
    let _reaper = Reaper(vec![serve]);
    let mut c = agent_cmd(&locator, FLEET, "uav9", "virtual")
        .arg("--config")
        .arg(d.join("uav1").join("zenoh.json5"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let st = loop {
        if let Some(st) = c.try_wait().unwrap() {
            break st;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = c.kill();
            panic!("the agent for uav9 still waits after 60 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut c.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(st.code(), Some(1), "{err}");
    assert!(
        err.contains("no mission of this fleet names vehicle `uav9`") && err.contains("uav1, ugv1"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// An agent with another fleet's certificate (a CA the router does not know), and one whose
/// router is not there, each with `fleet init`'s file and `--connect-timeout 2`: both give up
/// within a few seconds (zenoh retries for ever inside one open with these files), exit 1, and
/// say why: the certificate refused; nothing answered (over UDP no refusal comes back).
#[test]
fn a_refused_handshake_and_a_missing_router_are_said_and_timed_out() {
    const FLEET: &str = "sechandshake";
    let d = dir("handshake");
    fleet_init_with(&d, FLEET, &[]);
    let other = d.join("other");
    fleet_init_with(&other, FLEET, &[]);
    let (serve, locator, _log) = secure_serve(&d, FLEET, "field-trial-small", "none", &[]);
    let _reaper = Reaper(vec![serve]);
    let nowhere = format!("quic/127.0.0.1:{}", common::free_port());
    for (to, why) in [
        (locator.as_str(), "invalid peer certificate"),
        // UDP: nothing listening sends no refusal back; the timeout ends the wait.
        (nowhere.as_str(), "no router or peer answered"),
    ] {
        let start = Instant::now();
        let out = agent_cmd(to, FLEET, "uav1", "virtual")
            .arg("--config")
            .arg(other.join("uav1").join("zenoh.json5"))
            .args(["--connect-timeout", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{to}: {err}");
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{to}: took {:?}",
            start.elapsed()
        );
        assert!(
            err.contains("cannot open the zenoh session") && err.contains(why),
            "{to}: {err}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The link-loss action under mutual TLS and the access control (`fleet init --team-host`: both
/// agents peers, the UGV listening for its UAV over TLS): early in a sortie both of the UAV's
/// links (to the ground station and to its UGV, each through a UDP relay of the test's own) are
/// cut for 3 s of wall time (30 s of the scaled:10 mission) with a 0.3 s link-loss timeout:
/// QUIC has no reset, so the links go when the lease (`fleet init --lease 1`) runs out, as
/// over a radio out of range. The UAV says once that its links
/// are lost (not while only one was down: it hears the exact tokens the rules allow), leaves
/// its sortie for the rendezvous point, and the mission completes with a valid record.
#[test]
fn under_the_access_control_the_link_loss_action_acts() {
    use common::proxy::Proxy;
    const FLEET: &str = "seclinkloss";
    let d = dir("link-loss");
    let team_port = common::free_port();
    fleet_init_with(
        &d,
        FLEET,
        &[
            "--team-host",
            "ugv1=127.0.0.1",
            "--team-port",
            &team_port.to_string(),
            "--lease",
            "1",
        ],
    );
    let (serve, locator, serve_log) =
        secure_serve(&d, FLEET, "field-trial-small", "none", &["--reserve", "12"]);
    let mut reaper = Reaper(vec![serve]);
    let team = format!("quic/127.0.0.1:{team_port}");
    let ground = Proxy::new(&locator);
    let team_proxy = Proxy::new(&team);
    forget_journals(FLEET, &["uav1", "ugv1"]);
    reaper.0.push(
        common::team_agent(&locator, FLEET, "ugv1", &team, &d, "scaled:10")
            .arg("--config")
            .arg(d.join("ugv1").join("zenoh.json5"))
            .spawn()
            .unwrap(),
    );
    reaper.0.push(
        agent_cmd(&ground.endpoint, FLEET, "uav1", "scaled:10")
            .args(["--connect", &team_proxy.endpoint])
            .arg("--config")
            .arg(d.join("uav1").join("zenoh.json5"))
            .args(["--link-loss-timeout", "0.3"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d.join("uav1.log")).unwrap())
            .spawn()
            .unwrap(),
    );
    common::into_a_sortie(FLEET, "uav1");
    assert!(
        reaper.0[0].try_wait().unwrap().is_none(),
        "the mission is under way"
    );
    let uav_log = || std::fs::read_to_string(d.join("uav1.log")).unwrap_or_default();
    assert!(
        !uav_log().contains("link lost"),
        "before the cut: {}",
        uav_log()
    );
    std::thread::scope(|s| {
        s.spawn(|| ground.cut_for(Duration::from_secs(3)));
        s.spawn(|| team_proxy.cut_for(Duration::from_secs(3)));
    });
    let st = reaper.0[0].wait().unwrap();
    let log = serve_log.join().unwrap();
    assert!(st.success(), "{st}: {log}\n{}", uav_log());
    assert_eq!(
        uav_log()
            .matches("link lost: neither the peer nor the ground station")
            .count(),
        1,
        "said once: {}",
        uav_log()
    );
    let exec: Plan =
        serde_json::from_str(&std::fs::read_to_string(d.join("executed.json")).unwrap()).unwrap();
    let world =
        agcvg_station::load_world(&common::scenario("field-trial-small"), Some(12.0)).unwrap();
    let report = agcvg_planner::validate(&exec, &world, agcvg_planner::ValidateOptions::default());
    assert!(report.is_valid(), "{:?}", report.violations);
    assert!(exec.metrics.max_airborne <= world.file.uav.battery + 1e-6);
    let _ = std::fs::remove_dir_all(&d);
}
