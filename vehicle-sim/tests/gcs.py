"""A ground station written with pymavlink, the reference MAVLink implementation, against
agcvg-vehicle-sim. Usage:

    gcs.py modes            (reads --list-modes lines on stdin)
    gcs.py fly FIRMWARE

`modes` checks that pymavlink names every mode number of the simulator as the simulator does
(its mode tables are pymavlink's, taken from the firmwares). `fly` listens on a free udp port,
prints `listening PORT` for the simulator to be started with --link udpout:127.0.0.1:PORT, then
flies a copter as the firmware's
documentation says a companion computer does: a refused arming before the GPS fix, arming,
take-off, a reposition, landing, the disarm that follows. Exits 1 with the reason on the first
check that fails; prints one line per step.
"""

import json
import sys
import time

from pymavlink import mavutil

mav = mavutil.mavlink


def fail(why):
    print("FAIL: " + why, flush=True)
    sys.exit(1)


def check_modes():
    n = 0
    for line in sys.stdin:
        m = json.loads(line)
        if m["firmware"] == "px4":
            name = mavutil.interpret_px4_mode(0, m["custom_mode"])
            ours = m["name"].split(".")[-1]
        else:
            kind = mav.MAV_TYPE_QUADROTOR if m["kind"] == "copter" else mav.MAV_TYPE_GROUND_ROVER
            name = mavutil.mode_mapping_bynumber(kind).get(m["custom_mode"])
            ours = m["name"]
        if name != ours:
            fail(f"{m}: pymavlink calls custom mode {m['custom_mode']} {name!r}")
        n += 1
    if n < 20:
        fail(f"only {n} modes listed")
    print(f"modes: {n} agree with pymavlink", flush=True)


class Gcs:
    def __init__(self):
        self.m = mavutil.mavlink_connection(
            "udpin:127.0.0.1:0", source_system=255, source_component=190
        )
        self.port = self.m.port.getsockname()[1]
        self.texts = []

    def recv(self, types, timeout, cond=lambda msg: True):
        end = time.time() + timeout
        while time.time() < end:
            msg = self.m.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            t = msg.get_type()
            if t == "BAD_DATA":
                fail(f"undecodable bytes: {msg}")
            if t == "STATUSTEXT":
                self.texts.append(msg.text)
            if t in types and cond(msg):
                return msg
        return None

    def command(self, cmd, params, name):
        """COMMAND_LONG; returns the ack's result."""
        self.m.mav.command_long_send(self.m.target_system, self.m.target_component, cmd, 0, *params)
        ack = self.recv({"COMMAND_ACK"}, 5, lambda a: a.command == cmd)
        if ack is None:
            fail(f"{name}: no COMMAND_ACK")
        return ack.result

    def command_int(self, cmd, frame, params, x, y, z, name):
        self.m.mav.command_int_send(
            self.m.target_system, self.m.target_component, frame, cmd, 0, 0, *params, x, y, z
        )
        ack = self.recv({"COMMAND_ACK"}, 5, lambda a: a.command == cmd)
        if ack is None:
            fail(f"{name}: no COMMAND_ACK")
        return ack.result


def fly(firmware):
    g = Gcs()
    print(f"listening {g.port}", flush=True)
    hb = g.m.wait_heartbeat(timeout=10)
    if hb is None:
        fail("no heartbeat")
    want = mav.MAV_AUTOPILOT_PX4 if firmware == "px4" else mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    if hb.autopilot != want or hb.type != mav.MAV_TYPE_QUADROTOR:
        fail(f"heartbeat says autopilot {hb.autopilot} type {hb.type}")
    print(f"heartbeat: {mavutil.mode_string_v10(hb)}, system {g.m.target_system}", flush=True)
    arm = [1, 0, 0, 0, 0, 0, 0]
    refused = mav.MAV_RESULT_TEMPORARILY_REJECTED if firmware == "px4" else mav.MAV_RESULT_FAILED
    r = g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, arm, "arm before the fix")
    if r != refused:
        fail(f"arming before the fix: result {r}, expected {refused}")
    if not g.recv({"STATUSTEXT"}, 3, lambda t: "3D Fix" in t.text):
        fail(f"no status text says why arming was refused: {g.texts}")
    print(f"arming before the fix refused: result {r}, {g.texts[-1]!r}", flush=True)
    if not g.recv({"GPS_RAW_INT"}, 10, lambda m: m.fix_type >= 3):
        fail("no 3D fix")
    home = g.recv({"GLOBAL_POSITION_INT"}, 3)
    if home is None:
        fail("no position")
    if firmware == "ardupilot":
        r = g.command(mav.MAV_CMD_DO_SET_MODE, [mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 0, 0, 0, 0, 0], "GUIDED")
        if r != mav.MAV_RESULT_ACCEPTED:
            fail(f"GUIDED: result {r}")
    r = g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, arm, "arm")
    if r != mav.MAV_RESULT_ACCEPTED:
        fail(f"arming with a fix: result {r}")
    if not g.recv({"HEARTBEAT"}, 3, lambda h: h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED):
        fail("the heartbeat never said armed")
    # Take-off to 10 m: ArduPilot's param7 is above home, PX4's above mean sea level.
    alt = 10.0 if firmware == "ardupilot" else home.alt / 1000.0 + 10.0
    r = g.command(mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, float("nan"), float("nan"), float("nan"), alt], "take-off")
    if r != mav.MAV_RESULT_ACCEPTED:
        fail(f"take-off: result {r}")
    up = g.recv({"GLOBAL_POSITION_INT"}, 20, lambda p: p.relative_alt > 9800)
    if up is None:
        fail("never reached 10 m")
    # The take-off is over when the autopilot says so (a target during the climb is refused).
    if not g.recv({"EXTENDED_SYS_STATE"}, 10, lambda s: s.landed_state == mav.MAV_LANDED_STATE_IN_AIR):
        fail("the take-off never ended (EXTENDED_SYS_STATE never said in air)")
    print(f"took off: {up.relative_alt / 1000:.1f} m above home", flush=True)
    # 60 m north, as COMMAND_INT in the relative-altitude frame.
    lat = home.lat + int(60 / 111_200 * 1e7)
    r = g.command_int(
        mav.MAV_CMD_DO_REPOSITION, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        [-1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, float("nan")], lat, home.lon, 10.0, "reposition",
    )
    if r != mav.MAV_RESULT_ACCEPTED:
        fail(f"reposition: result {r}")
    there = g.recv({"GLOBAL_POSITION_INT"}, 30, lambda p: abs(p.lat - lat) < 20 and abs(p.vx) < 10)
    if there is None:
        fail("never reached the reposition target")
    print(f"repositioned: {(there.lat - home.lat) / 1e7 * 111_200:.1f} m north", flush=True)
    r = g.command(mav.MAV_CMD_NAV_LAND, [0, 0, 0, float("nan"), 0, 0, 0], "land")
    if r != mav.MAV_RESULT_ACCEPTED:
        fail(f"land: result {r}")
    landed = g.recv({"EXTENDED_SYS_STATE"}, 30, lambda s: s.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)
    if landed is None:
        fail("never landed")
    if not g.recv({"HEARTBEAT"}, 10, lambda h: not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED):
        fail("not disarmed after landing")
    print(f"landed and disarmed; status texts: {g.texts}", flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "modes":
        check_modes()
    elif sys.argv[1] == "fly":
        fly(sys.argv[2])
    else:
        fail(f"unknown command {sys.argv[1]}")
