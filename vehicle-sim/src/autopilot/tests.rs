use super::*;

const HOME: (f64, f64, f64) = (47.397742, 8.545594, 488.0);

fn autopilot(firmware: Firmware, kind: Kind, faults: Vec<Fault>) -> Autopilot {
    Autopilot::new(Config {
        firmware,
        kind,
        home: HOME,
        params: Params::default(),
        fix_after: 2.0,
        cruise: 5.0,
        faults,
        disarm_delay: 10.0,
        battery_critical: 0.05,
    })
}

fn long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn reposition(lat: f64, lon: f64, rel_alt: f32, flags: f32) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param1: -1.0,
        param2: flags,
        param4: f32::NAN,
        x: (lat * 1e7) as i32,
        y: (lon * 1e7) as i32,
        z: rel_alt,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ..COMMAND_INT_DATA::DEFAULT
    })
}

/// The result of the ack among `out`.
fn result(out: &[MavMessage]) -> MavResult {
    out.iter()
        .find_map(|m| match m {
            MavMessage::COMMAND_ACK(a) => Some(a.result),
            _ => None,
        })
        .expect("a COMMAND_ACK")
}

fn run(ap: &mut Autopilot, seconds: f64) {
    for _ in 0..(seconds / 0.02).round() as usize {
        ap.step(0.02);
    }
}

fn texts(ap: &mut Autopilot) -> Vec<String> {
    ap.take_texts()
        .into_iter()
        .filter_map(|m| match m {
            MavMessage::STATUSTEXT(t) => t.text.to_str().ok().map(str::to_string),
            _ => None,
        })
        .collect()
}

const ARM: MavCmd = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;

#[test]
fn arming_before_a_fix_is_refused_with_each_firmwares_code() {
    for (fw, code, text) in [
        (
            Firmware::Px4,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            "Arming denied: Need 3D Fix",
        ),
        (
            Firmware::Ardupilot,
            MavResult::MAV_RESULT_FAILED,
            "PreArm: Need 3D Fix",
        ),
    ] {
        let mut ap = autopilot(fw, Kind::Copter, vec![]);
        let _ = texts(&mut ap);
        let out = ap.handle(&long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(result(&out), code);
        assert!(texts(&mut ap).iter().any(|t| t == text));
        assert!(!ap.armed());
        run(&mut ap, 2.5);
        let out = ap.handle(&long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_eq!(result(&out), MavResult::MAV_RESULT_ACCEPTED);
        assert!(ap.armed());
    }
}

#[test]
fn a_copter_armed_on_the_ground_without_a_take_off_disarms_itself() {
    for fw in [Firmware::Px4, Firmware::Ardupilot] {
        let mut ap = autopilot(fw, Kind::Copter, vec![]);
        run(&mut ap, 2.5);
        let arm = long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(result(&ap.handle(&arm)), MavResult::MAV_RESULT_ACCEPTED);
        run(&mut ap, 9.5);
        assert!(ap.armed(), "{fw:?}: disarmed before its 10 s");
        run(&mut ap, 1.0);
        assert!(!ap.armed(), "{fw:?}: still armed 10.5 s on the ground");
        assert!(texts(&mut ap)
            .iter()
            .any(|t| t == "Disarmed (no take-off after arming)"));
        // Armed again and taken off in time, it stays armed past the delay.
        assert_eq!(result(&ap.handle(&arm)), MavResult::MAV_RESULT_ACCEPTED);
        if fw == Firmware::Ardupilot {
            let guided = ap.modes.first(Behaviour::Guided).unwrap();
            ap.set_mode(guided, "test");
        }
        let alt = match fw {
            Firmware::Px4 => 498.0,
            Firmware::Ardupilot => 10.0,
        };
        let takeoff = long(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt],
        );
        run(&mut ap, 5.0);
        assert_eq!(result(&ap.handle(&takeoff)), MavResult::MAV_RESULT_ACCEPTED);
        run(&mut ap, 12.0);
        assert!(ap.armed() && !ap.body().landed, "{fw:?}");
    }
}

#[test]
fn a_px4_copter_takes_off_to_an_amsl_altitude_repositions_and_lands() {
    let mut ap = autopilot(Firmware::Px4, Kind::Copter, vec![]);
    run(&mut ap, 2.5);
    // A take-off while disarmed is refused.
    let takeoff = long(
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, 498.0],
    );
    assert_eq!(
        result(&ap.handle(&takeoff)),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    assert_eq!(
        result(&ap.handle(&long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(result(&ap.handle(&takeoff)), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(ap.mode().name, "AUTO.TAKEOFF");
    run(&mut ap, 6.0);
    // 498 m AMSL over a 488 m home: 10 m up, then Hold.
    assert!((ap.body().z - 10.0).abs() < 0.1, "{}", ap.body().z);
    assert_eq!(ap.mode().name, "AUTO.LOITER");
    // 100 m north.
    let (lat, lon) = LocalFrame::new(HOME.0, HOME.1)
        .unwrap()
        .to_lat_lon(0.0, 100.0);
    assert_eq!(
        result(&ap.handle(&reposition(lat, lon, 10.0, 0.0))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    run(&mut ap, 30.0);
    assert!(
        (ap.body().y - 100.0).abs() < 0.1 && ap.body().x.abs() < 0.1,
        "{:?}",
        (ap.body().x, ap.body().y)
    );
    let land = long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]);
    assert_eq!(result(&ap.handle(&land)), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(ap.mode().name, "AUTO.LAND");
    run(&mut ap, 11.0);
    assert!(ap.body().landed);
    // PX4 disarms 2 s after touching down.
    assert!(ap.armed());
    run(&mut ap, 2.1);
    assert!(!ap.armed());
}

#[test]
fn ardupilot_takes_off_in_guided_only_and_repositions_only_by_command_int() {
    let mut ap = autopilot(Firmware::Ardupilot, Kind::Copter, vec![]);
    run(&mut ap, 2.5);
    assert_eq!(
        result(&ap.handle(&long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let takeoff = long(
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0],
    );
    assert_eq!(ap.mode().name, "STABILIZE");
    assert_eq!(result(&ap.handle(&takeoff)), MavResult::MAV_RESULT_FAILED);
    let guided = long(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    assert_eq!(result(&ap.handle(&guided)), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(ap.mode().name, "GUIDED");
    assert_eq!(result(&ap.handle(&takeoff)), MavResult::MAV_RESULT_ACCEPTED);
    run(&mut ap, 5.0);
    // Relative to home.
    assert!((ap.body().z - 10.0).abs() < 0.1);
    let as_long = long(
        MavCmd::MAV_CMD_DO_REPOSITION,
        [-1.0, 0.0, 0.0, f32::NAN, 47.4, 8.5456, 498.0],
    );
    assert_eq!(
        result(&ap.handle(&as_long)),
        MavResult::MAV_RESULT_COMMAND_INT_ONLY
    );
    let (lat, lon) = LocalFrame::new(HOME.0, HOME.1)
        .unwrap()
        .to_lat_lon(50.0, 0.0);
    assert_eq!(
        result(&ap.handle(&reposition(lat, lon, 10.0, 0.0))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    run(&mut ap, 20.0);
    assert!((ap.body().x - 50.0).abs() < 0.1);
    // LAND: ArduPilot disarms as the landing ends.
    let land = long(
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    assert_eq!(result(&ap.handle(&land)), MavResult::MAV_RESULT_ACCEPTED);
    run(&mut ap, 11.0);
    assert!(ap.body().landed && !ap.armed());
}

#[test]
fn a_rover_refuses_a_take_off_and_drives_to_a_reposition() {
    let mut ap = autopilot(Firmware::Ardupilot, Kind::Rover, vec![]);
    run(&mut ap, 2.5);
    assert_eq!(
        result(&ap.handle(&long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let takeoff = long(
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0],
    );
    assert_eq!(
        result(&ap.handle(&takeoff)),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    let (lat, lon) = LocalFrame::new(HOME.0, HOME.1)
        .unwrap()
        .to_lat_lon(-30.0, 40.0);
    // Not in GUIDED: denied, unless the flags ask for the mode change.
    assert_eq!(
        result(&ap.handle(&reposition(lat, lon, 0.0, 0.0))),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        result(&ap.handle(&reposition(lat, lon, 0.0, 1.0))),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(ap.mode().name, "GUIDED");
    run(&mut ap, 30.0);
    assert!((ap.body().x + 30.0).abs() < 0.1 && (ap.body().y - 40.0).abs() < 0.1);
    assert_eq!(ap.body().z, 0.0);
}

#[test]
fn rehearsal_faults_refuse_silence_and_take_over() {
    let mut ap = autopilot(
        Firmware::Px4,
        Kind::Copter,
        vec![
            Fault::Refuse {
                what: Refusable::Arm,
                times: 1,
            },
            Fault::Silent {
                at: 5.0,
                seconds: 2.0,
            },
            Fault::Rtl { at: 20.0 },
        ],
    );
    run(&mut ap, 2.5);
    let arm = long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        result(&ap.handle(&arm)),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    assert_eq!(result(&ap.handle(&arm)), MavResult::MAV_RESULT_ACCEPTED);
    let takeoff = long(
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, 508.0],
    );
    assert_eq!(result(&ap.handle(&takeoff)), MavResult::MAV_RESULT_ACCEPTED);
    run(&mut ap, 3.0);
    assert!(ap.silent());
    assert!(ap.handle(&arm).is_empty(), "a silent link hears nothing");
    run(&mut ap, 2.1);
    assert!(!ap.silent());
    run(&mut ap, 13.0);
    assert_eq!(ap.mode().name, "AUTO.RTL");
    assert!(texts(&mut ap).iter().any(|t| t.contains("Failsafe: RTL")));
    run(&mut ap, 30.0);
    assert!(ap.body().landed);
}

#[test]
fn the_heartbeat_says_who_it_is_and_what_it_does() {
    let mut ap = autopilot(Firmware::Ardupilot, Kind::Rover, vec![]);
    let MavMessage::HEARTBEAT(h) = ap.heartbeat() else {
        panic!()
    };
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(h.mavtype, MavType::MAV_TYPE_GROUND_ROVER);
    assert_eq!(h.custom_mode, 0);
    assert!(!h
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    run(&mut ap, 2.5);
    let _ = ap.handle(&long(ARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    let MavMessage::HEARTBEAT(h) = ap.heartbeat() else {
        panic!()
    };
    assert!(h
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    let MavMessage::GLOBAL_POSITION_INT(p) = ap.position(0.1) else {
        panic!()
    };
    assert_eq!((p.lat, p.lon, p.alt), (473_977_420, 85_455_940, 488_000));
}
