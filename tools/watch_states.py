#!/usr/bin/env python3
"""Watch a fleet's vehicle states from any machine, with the stock zenoh Python client.

The planner service republishes every vehicle's last state as JSON under
`agcvg/<fleet>/json/vehicle/<vehicle>/state` (schema: docs/schemas/state.v8.json); this script
subscribes to them, checks each against the schema (when the `jsonschema` package is there),
and prints one line per state, or one JSON object per line with --json.

    pip install eclipse-zenoh==1.10.* jsonschema
    python3 tools/watch_states.py --connect tcp/127.0.0.1:7447 --fleet demo

With --until-done it exits 0 once every vehicle named by --vehicles has reported phase Done,
and 1 on a state that fails the schema or after --timeout seconds. --probe also asks one
vehicle's rendezvous queryable and the service's store questions they cannot answer (no
payload; an unknown key), and prints the error replies they give, and asks the rendezvous
queryable its mission time in JSON (docs/schemas/rendezvous-query.v2.json), printing the JSON
reply.
"""

import argparse
import json
import pathlib
import queue
import sys
import time

import zenoh

SCHEMA = pathlib.Path(__file__).resolve().parent.parent / "docs" / "schemas" / "state.v8.json"


def open_session(endpoint):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def validator():
    try:
        import jsonschema
    except ImportError:
        print("note: no jsonschema package, states are not checked", file=sys.stderr)
        return None
    schema = json.loads(SCHEMA.read_text())
    return jsonschema.Draft202012Validator(schema)


def probe(session, fleet, vehicle, mission):
    """The error replies of questions the fleet cannot answer, and the JSON reply of a JSON
    question its rendezvous queryable can (its mission time)."""
    out = []
    key = f"agcvg/{fleet}/vehicle/{vehicle}/rendezvous"
    ask = json.dumps({"mission": mission, "from": "probe", "ask": "Time"})
    for reply in session.get(
        key, payload=ask, encoding=zenoh.Encoding.APPLICATION_JSON, timeout=5.0
    ):
        if reply.ok is not None:
            out.append({"key": key, "encoding": str(reply.ok.encoding),
                        "json": json.loads(reply.ok.payload.to_string())})
        else:
            out.append({"key": key, "json_error": reply.err.payload.to_string()})
    for key in (
        f"agcvg/{fleet}/vehicle/{vehicle}/rendezvous",
        f"agcvg/{fleet}/json/vehicle/no-such-vehicle/state",
    ):
        for reply in session.get(key, timeout=5.0):
            if reply.ok is not None:
                out.append({"key": key, "ok": str(reply.ok.key_expr)})
            else:
                out.append({"key": key, "error": reply.err.payload.to_string()})
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", required=True, help="the planner service's endpoint")
    ap.add_argument("--fleet", required=True)
    ap.add_argument("--vehicles", default="", help="comma-separated ids for --until-done")
    ap.add_argument("--until-done", action="store_true")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--json", action="store_true", help="one JSON object per state")
    ap.add_argument("--probe", action="store_true")
    args = ap.parse_args()

    check = validator()
    session = open_session(args.connect)
    states = queue.Queue()
    key = f"agcvg/{args.fleet}/json/vehicle/*/state"
    sub = session.declare_subscriber(key, lambda s: states.put(s))
    # Say the subscription is up, so a test can start the fleet after it.
    print("subscribed", key, file=sys.stderr, flush=True)
    # A late watcher gets the last state of each vehicle from the service's store.
    for reply in session.get(key, timeout=5.0):
        if reply.ok is not None:
            states.put(reply.ok)

    wanted = {v for v in args.vehicles.split(",") if v}
    done = set()
    deadline = time.monotonic() + args.timeout
    seen = 0
    probed = not args.probe
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            print(f"timeout after {args.timeout} s: done {sorted(done)} of {sorted(wanted)}",
                  file=sys.stderr)
            return 1
        try:
            sample = states.get(timeout=min(left, 1.0))
        except queue.Empty:
            continue
        if str(sample.encoding) != "application/json":
            print(f"{sample.key_expr}: encoding {sample.encoding}, not JSON", file=sys.stderr)
            return 1
        state = json.loads(sample.payload.to_string())
        if check is not None:
            errors = sorted(check.iter_errors(state), key=str)
            if errors:
                print(f"{sample.key_expr}: fails the schema: {errors[0].message}", file=sys.stderr)
                return 1
        seen += 1
        if args.json:
            print(json.dumps({"key": str(sample.key_expr), "state": state}), flush=True)
        else:
            print(f"{state['vehicle']}: t={state['t']:.1f} s ({state['x']:.1f}, {state['y']:.1f}) "
                  f"{state['mode']} {json.dumps(state['phase'])} battery {state['battery']:.1f} s "
                  f"segments {state['completed']}", flush=True)
        if not probed:
            probed = True
            print(json.dumps({"probe": probe(session, args.fleet, state["vehicle"], state["mission"])}), flush=True)
        if state["phase"] == "Done":
            done.add(state["vehicle"])
        if args.until_done and wanted and wanted <= done:
            print(f"every vehicle done after {seen} states", file=sys.stderr)
            sub.undeclare()
            session.close()
            return 0


if __name__ == "__main__":
    sys.exit(main())
