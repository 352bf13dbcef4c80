"""A tap on a MAVLink link, decoding with pymavlink (the reference implementation) every
message one side sends. Usage: tap.py AGENT_PORT

It listens on a free udp port (printed first as `listening PORT`) for the autopilot (the
simulator, started with --link udpout:127.0.0.1:PORT), forwards what it hears to the agent
listening on udp AGENT_PORT, and forwards the agent's answers back to the autopilot. Every
message from the agent is parsed by pymavlink's own MAVLink 2 parser (checksum and CRC extra
checked) and printed as one JSON line: `msg` (its name), `src` (source system and component)
and `fields`; a frame pymavlink cannot parse is printed with `msg` "BAD_DATA". Runs until its stdin closes.
"""

import json
import math
import select
import socket
import sys

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def fields(msg):
    out = {}
    for name in msg.get_fieldnames():
        v = getattr(msg, name)
        if isinstance(v, float) and not math.isfinite(v):
            v = str(v)
        elif isinstance(v, bytes):
            v = v.decode("utf-8", "replace")
        out[name] = v
    return out


def main():
    agent = ("127.0.0.1", int(sys.argv[1]))
    from_autopilot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    from_autopilot.bind(("127.0.0.1", 0))
    to_agent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    to_agent.bind(("127.0.0.1", 0))
    print(f"listening {from_autopilot.getsockname()[1]}", flush=True)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    autopilot = None
    while True:
        ready, _, _ = select.select([from_autopilot, to_agent, sys.stdin], [], [], 1.0)
        if sys.stdin in ready and not sys.stdin.readline():
            return
        if from_autopilot in ready:
            data, autopilot = from_autopilot.recvfrom(4096)
            to_agent.sendto(data, agent)
        if to_agent in ready:
            data, _ = to_agent.recvfrom(4096)
            if autopilot is not None:
                from_autopilot.sendto(data, autopilot)
            for msg in parser.parse_buffer(data) or []:
                line = {"msg": msg.get_type(), "src": [msg.get_srcSystem(), msg.get_srcComponent()]}
                if msg.get_type() != "BAD_DATA":
                    line["fields"] = fields(msg)
                print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
