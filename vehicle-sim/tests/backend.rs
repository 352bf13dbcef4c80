//! The agent's MAVLink backend (`agcvg_agent::mavlink`) against the simulator, both firmwares:
//! it finds the autopilot and its firmware, waits for the fix, arms, takes off, flies to a
//! point and waits until the vehicle reports it there, lands; a refused command is an error
//! that names the result code and what the autopilot said; the autopilot's own RTL is seen as
//! a mode this side did not ask for; a silent link is seen in the heartbeat's age. Real
//! processes, UDP on loopback.

mod common;

use agcvg_agent::mavlink::{Autopilot, Landed, LinkError, VehicleError};
use agcvg_shared::autopilot::{Behaviour, Firmware};
use agcvg_shared::geodesy::LocalFrame;
use mavlink::dialects::ardupilotmega::{MavCmd, MavResult};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

const SIM: &str = env!("CARGO_BIN_EXE_agcvg-vehicle-sim");
const HOME: (f64, f64) = (47.397742, 8.545594);

/// The simulator, killed when dropped.
struct Sim(Child);

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sim(firmware: &str, kind: &str, extra: &[&str]) -> (Sim, String) {
    let port = common::free_port();
    let child = Command::new(SIM)
        .args(["--firmware", firmware, "--kind", kind, "--fix-after", "1"])
        .args(["--time-scale", "4", "--cruise", "8"])
        .args(["--link", &format!("udpout:127.0.0.1:{port}")])
        .args(extra)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    (Sim(child), format!("udpin:127.0.0.1:{port}"))
}

/// A simulator and the backend connected to it (`expect`: the firmware it must be). A port
/// taken by another process between the check that it is free and the backend's bind (the link
/// cannot open: "Address already in use", seen twice in a day) is tried again with another.
async fn connected(
    firmware: &str,
    kind: &str,
    extra: &[&str],
    expect: Option<Firmware>,
) -> (Sim, Result<Autopilot, VehicleError>) {
    let mut tries = 0;
    loop {
        let (s, link) = sim(firmware, kind, extra);
        match Autopilot::connect(&link, expect, WAIT).await {
            Err(VehicleError::Link(LinkError::Open { .. })) if tries < 4 => tries += 1,
            r => return (s, r),
        }
    }
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap()
}

const WAIT: Duration = Duration::from_secs(20);

async fn fly(firmware: Firmware) {
    let (_sim, ap) = connected(firmware.name(), "copter", &[], Some(firmware)).await;
    let mut ap = ap.unwrap();
    assert_eq!(ap.firmware(), firmware);
    ap.ready(WAIT).await.unwrap();
    if firmware == Firmware::Ardupilot {
        ap.set_mode(Behaviour::Guided).await.unwrap();
    }
    ap.arm().await.unwrap();
    ap.takeoff(10.0, WAIT).await.unwrap();
    let (lat, lon) = LocalFrame::new(HOME.0, HOME.1)
        .unwrap()
        .to_lat_lon(40.0, 80.0);
    ap.go_to(lat, lon, 10.0, 8.0).await.unwrap();
    let p = ap.wait_near(lat, lon, 1.0, WAIT).await.unwrap();
    assert!((p.rel_alt - 10.0).abs() < 0.5, "{p:?}");
    // The battery the autopilot reports drains in flight.
    let b = ap.telemetry().battery;
    assert!(b.is_some_and(|b| b < 1.0 && b > 0.9), "{b:?}");
    assert!(ap.taken_over().is_none(), "{:?}", ap.taken_over());
    ap.land(WAIT).await.unwrap();
    assert_eq!(ap.telemetry().landed, Landed::OnGround);
}

#[test]
fn the_backend_flies_a_px4_copter_to_a_point_and_lands() {
    rt().block_on(fly(Firmware::Px4));
}

#[test]
fn the_backend_flies_an_ardupilot_copter_to_a_point_and_lands() {
    rt().block_on(fly(Firmware::Ardupilot));
}

#[test]
fn a_refused_arming_names_the_result_code_and_what_the_autopilot_said() {
    rt().block_on(async {
        for (fw, code) in [
            (Firmware::Px4, MavResult::MAV_RESULT_TEMPORARILY_REJECTED),
            (Firmware::Ardupilot, MavResult::MAV_RESULT_FAILED),
        ] {
            let (_sim, ap) = connected(fw.name(), "copter", &["--fault", "refuse:arm"], None).await;
            let ap = ap.unwrap();
            ap.ready(WAIT).await.unwrap();
            let e = ap.arm().await.unwrap_err();
            match &e {
                VehicleError::Link(LinkError::Refused {
                    command,
                    result,
                    text,
                }) => {
                    assert_eq!(*command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
                    assert_eq!(*result, code);
                    assert!(
                        text.as_deref().is_some_and(|t| t.contains("rehearsal")),
                        "{e}"
                    );
                }
                other => panic!("{fw:?}: {other}"),
            }
            let said = e.to_string();
            assert!(
                said.contains("refused") && said.contains(&format!("{code:?}")),
                "{said}"
            );
            // The refusal was once: the next arming goes through.
            ap.arm().await.unwrap();
        }
    });
}

#[test]
fn the_wrong_firmware_is_refused_by_name() {
    rt().block_on(async {
        let (_sim, e) = connected("ardupilot", "rover", &[], Some(Firmware::Px4)).await;
        let e = e.err().expect("refused");
        assert!(
            e.to_string().contains("ARDUPILOTMEGA") && e.to_string().contains("px4"),
            "{e}"
        );
    });
}

#[test]
fn the_autopilots_own_rtl_and_a_silent_link_are_seen() {
    rt().block_on(async {
        // At time-scale 4: the link silent 40 s into the run for 12 simulated s (3 wall s),
        // the autopilot's own RTL at 80 s (20 wall s).
        let (_sim, ap) = connected(
            "px4",
            "copter",
            &["--fault", "silent@40:12", "--fault", "rtl@80"],
            None,
        )
        .await;
        let mut ap = ap.unwrap();
        ap.ready(WAIT).await.unwrap();
        ap.arm().await.unwrap();
        ap.takeoff(10.0, WAIT).await.unwrap();
        let began = std::time::Instant::now();
        let mut longest = Duration::ZERO;
        while began.elapsed() < Duration::from_secs(30) && ap.taken_over().is_none() {
            longest = longest.max(ap.silent_for());
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert!(
            longest > Duration::from_secs(2),
            "the silence was not seen: {longest:?}"
        );
        let took = ap.taken_over().expect("RTL seen").expect("a known mode");
        assert_eq!(took.name, "AUTO.RTL");
    });
}
