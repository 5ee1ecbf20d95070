#!/usr/bin/env python3
"""Live clearance and events of a running weldcell cell, with the stock `eclipse-zenoh`
package from PyPI and nothing of weldcell: the samples are decoded from their documented
little-endian layouts (proto/src/status.rs), CRC-32 checked.

    pip install eclipse-zenoh==1.10.2
    cargo run --release -- run --listen tcp/127.0.0.1:7447 &
    python3 examples/zenoh_monitor.py --connect tcp/127.0.0.1:7447

Prints one line per status (at most every --every seconds) and one per event; exits when the
coordinator announces the end (or after --seconds). `--summary` prints the counts seen as JSON
on the last line, for scripts.
"""

import argparse
import json
import math
import struct
import sys
import threading
import time
import zlib

import zenoh

WIRE_VERSION = 4
STATUS_BYTES, EVENT_BYTES = 536, 72
EVENTS = {1: "violation", 2: "violation_end", 3: "wait_start", 4: "wait_end",
          5: "agent_lost", 6: "agent_joined", 7: "deadlock", 8: "weld_done",
          9: "weld_interrupted", 10: "end", 11: "untrusted", 12: "operator",
          13: "robot_out", 14: "replanned", 15: "replan_failed"}
# An operator event's `other` is its command: 1 pause, 2 resume, 3 stop, 16 + r retire robot r.
OPERATOR = {1: "pause", 2: "resume", 3: "stop"}
# A robot_out event's `other` is why the robot is out (count: the plan version from then on).
OUT_REASONS = {1: "lost", 2: "retired"}
# A replan_failed event's `other` is why (count: the plan version asked for).
REPLAN_FAILURES = {1: "robot_unheard", 2: "planner_not_run", 3: "planner_failed",
                   4: "plan_rejected", 5: "io"}
STATES = ["idle", "moving", "at joint", "waiting", "held", "stopped", "lost", "done"]


def decode_status(b):
    """StatusSample: header, counters, clearances, ACL refusals, up to 8 robots, CRC."""
    if len(b) != STATUS_BYTES:
        raise ValueError(f"status of {len(b)} bytes")
    version, kind, n, flags = struct.unpack_from("<HHHH", b, 0)
    if version != WIRE_VERSION or kind != 3:
        raise ValueError(f"status version {version} kind {kind}")
    (crc,) = struct.unpack_from("<I", b, 528)
    if zlib.crc32(b[:528]) != crc:
        raise ValueError("status CRC mismatch")
    (session, seq, t_ns, wall_ns, violations, waits, events, rejected, corrupt,
     poses) = struct.unpack_from("<10Q", b, 8)
    rr, gg, min_rr, min_gg, d_safe, margin = struct.unpack_from("<6d", b, 88)
    (acl_denied,) = struct.unpack_from("<Q", b, 136)
    robots = []
    for k in range(n):
        off = 144 + 48 * k
        state, lease, waiting_for, _, welds, tasks, _ = struct.unpack_from("<BBBBIII", b, off)
        speed, wp, progress, remaining = struct.unpack_from("<4d", b, off + 16)
        robots.append({"state": STATES[state], "welds": welds, "tasks": tasks,
                       "speed": speed, "workpiece_m": None if math.isnan(wp) else wp})
    return {"t": t_ns * 1e-9, "ended": bool(flags & 1), "violations": violations,
            "waits": waits, "events": events, "robot_clearance_m": rr,
            "gun_clearance_m": gg, "d_safe_m": d_safe, "margin_m": margin,
            "acl_denied": acl_denied, "robots": robots}


def decode_event(b):
    if len(b) != EVENT_BYTES:
        raise ValueError(f"event of {len(b)} bytes")
    version, kind, event, robot, other, _ = struct.unpack_from("<HHBBBB", b, 0)
    if version != WIRE_VERSION or kind != 4:
        raise ValueError(f"event version {version} kind {kind}")
    (crc,) = struct.unpack_from("<I", b, 64)
    if zlib.crc32(b[:64]) != crc:
        raise ValueError("event CRC mismatch")
    session, seq, t_ns, wall_ns = struct.unpack_from("<4Q", b, 8)
    value, limit = struct.unpack_from("<2d", b, 40)
    (count,) = struct.unpack_from("<Q", b, 56)
    e = {"seq": seq, "event": EVENTS.get(event, "?"), "robot": robot,
         "other": None if other == 255 else other, "t": t_ns * 1e-9,
         "value_m": None if math.isnan(value) else value, "count": count}
    if e["event"] == "operator":
        e["command"] = operator_name(other)
    elif e["event"] == "robot_out":
        # robot: the robot; other: why; count: the plan version it leads to.
        e.update(other=None, why=OUT_REASONS.get(other, "other"), version=count)
        e["text"] = f"r{robot + 1} out ({e['why']}), plan v{count}"
    elif e["event"] == "replanned":
        # other: welds moved (at most 254); value: robot out -> plan in force (s); limit: the
        # planner process (s); count: the new plan version.
        e.update(robot=None, other=None, value_m=None, version=count, moved=other,
                 took_s=value, planner_s=limit)
        e["text"] = (f"plan v{count} in force: {other} welds moved, {value:.2} s "
                     f"(planner {limit:.2} s)")
    elif e["event"] == "replan_failed":
        e.update(robot=None, other=None, why=REPLAN_FAILURES.get(other, "other"), version=count)
        e["text"] = f"no plan v{count}: {e['why']}"
    return e


def operator_name(v):
    """An operator command's name from its wire value; a retire names its robot as the status
    lines do (robot index k is r{k + 1}), e.g. `retire r1`."""
    if 16 <= v < 24:
        return f"retire r{v - 16 + 1}"
    return OPERATOR.get(v, "?")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="the coordinator's Zenoh endpoint")
    ap.add_argument("--cell", default="default", help="cell name")
    ap.add_argument("--seconds", type=float, default=120.0, help="give up after this long")
    ap.add_argument("--every", type=float, default=0.5, help="status line period (s)")
    ap.add_argument("--summary", action="store_true", help="print the counts as JSON at the end")
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    ended = threading.Event()
    lock = threading.Lock()
    seen = {"status": 0, "events": 0, "violations": 0, "bad": 0, "last": None, "replans": 0}
    out = {}  # robot index -> why it is out of the cell (from its robot_out event)
    last_print = [0.0]

    def on_status(sample):
        try:
            s = decode_status(bytes(sample.payload.to_bytes()))
        except ValueError as e:
            with lock:
                seen["bad"] += 1
            print(f"rejected: {e}", file=sys.stderr)
            return
        with lock:
            seen["status"] += 1
            seen["last"] = s
        now = time.monotonic()
        if now - last_print[0] >= a.every or s["ended"]:
            last_print[0] = now
            with lock:
                shown = [f"out ({out[k]})" if k in out else r["state"]
                         for k, r in enumerate(s["robots"])]
            states = " ".join(f"r{k + 1}:{st} {r['welds']}/{r['tasks']}"
                              for k, (st, r) in enumerate(zip(shown, s["robots"])))
            print(f"t={s['t']:7.2f} s  clearance {s['robot_clearance_m']:.3f} m "
                  f"(d_safe {s['d_safe_m']:.3f}, margin {s['margin_m']:.3f})  "
                  f"violations {s['violations']} waits {s['waits']}  {states}", flush=True)
        if s["ended"]:
            ended.set()

    def on_event(sample):
        try:
            e = decode_event(bytes(sample.payload.to_bytes()))
        except ValueError as err:
            with lock:
                seen["bad"] += 1
            print(f"rejected: {err}", file=sys.stderr)
            return
        with lock:
            seen["events"] += 1
            seen["violations"] += e["event"] == "violation"
            seen["replans"] += e["event"] == "replanned"
            if e["event"] == "robot_out":
                out[e["robot"]] = e["why"]
        print(f"event #{e['seq']} {e['event']} robot {e['robot']} t={e['t']:.2f} s"
              + (f" {e['command']}" if "command" in e else "")
              + (f" {e['text']}" if "text" in e else "")
              + (f" {e['value_m']:.3f} m" if e["value_m"] is not None else ""), flush=True)
        if e["event"] == "end":
            ended.set()

    with zenoh.open(conf) as session:
        session.declare_subscriber(f"weldcell/{a.cell}/clearance", on_status)
        session.declare_subscriber(f"weldcell/{a.cell}/events", on_event)
        ended.wait(a.seconds)
    with lock:
        last = seen["last"]
        summary = {"status_samples": seen["status"], "events_seen": seen["events"],
                   "violation_events_seen": seen["violations"], "rejected": seen["bad"],
                   "replans_seen": seen["replans"],
                   "robots_out": {f"r{k + 1}": why for k, why in sorted(out.items())},
                   "ended": ended.is_set(),
                   "last_status": last}
    if a.summary:
        print(json.dumps(summary))
    ok = ended.is_set() and summary["status_samples"] > 0 and summary["rejected"] == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
