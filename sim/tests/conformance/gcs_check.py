"""The stub's ground-station link with pymavlink as the ground station.

A dry run (`swarm-exec --dry-run --gcs 127.0.0.1:PORT`, PORT an ephemeral port this script
listens on) must stream every vehicle to the ground station, as PX4 SITL streams to 14550: a
HEARTBEAT and a GLOBAL_POSITION_INT from every system id. Once the vehicles fly the mission, the
ground station sends RTL to one vehicle (COMMAND_LONG, as QGroundControl does); the vehicle must
acknowledge it on the ground station's link and return, and the executor must take it out of
the mission cleanly: nothing for it after it left, reported as landed early (not lost), every
task still done by a full coalition of the others, every vehicle down, every pair of vehicles
(the returning one too) at least 2 m apart throughout, exit 0.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pymavlink import mavutil

mav = mavutil.mavlink
results = []
RTL_SYSID = 3  # vehicle index 2


def check(what, ok, detail=None):
    results.append(bool(ok))
    print(f"{'PASS' if ok else 'FAIL'}: {what}" + ("" if ok or detail is None else f" ({detail})"), flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--executor", required=True, help="the swarm-exec binary")
    parser.add_argument("--mission", required=True)
    parser.add_argument("--vehicles", type=int, required=True)
    args = parser.parse_args()

    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190)
    port = gcs.port.getsockname()[1]
    report_path = tempfile.mkstemp(suffix=".json")[1]
    executor = subprocess.Popen(
        [args.executor, "--mission", args.mission, "--dry-run", "--speedup", "5", "--policy", "greedy",
         "--gcs", f"127.0.0.1:{port}", "--report", report_path],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    output = []
    drain = threading.Thread(target=lambda: output.extend(executor.stdout), daemon=True)
    drain.start()

    heartbeats, positions = set(), set()
    rtl_sent = ack = None
    offboard_since = None
    deadline = time.monotonic() + 300
    while executor.poll() is None and time.monotonic() < deadline:
        m = gcs.recv_match(blocking=True, timeout=0.5)
        if m is None:
            continue
        sysid = m.get_srcSystem()
        kind = m.get_type()
        if kind == "HEARTBEAT":
            heartbeats.add(sysid)
            mode = mavutil.interpret_px4_mode(m.base_mode, m.custom_mode)
            if sysid == RTL_SYSID and mode == "OFFBOARD" and offboard_since is None:
                offboard_since = time.monotonic()
        elif kind == "GLOBAL_POSITION_INT":
            positions.add(sysid)
        elif kind == "COMMAND_ACK" and sysid == RTL_SYSID and m.command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ack = m
        # A few seconds (wall, at 5x) into the mission, the ground station calls the vehicle back.
        if rtl_sent is None and offboard_since is not None and time.monotonic() - offboard_since > 8:
            gcs.mav.command_long_send(RTL_SYSID, 1, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0)
            rtl_sent = time.monotonic()
    if executor.poll() is None:
        executor.kill()
    executor.wait()
    drain.join(timeout=5)
    for line in output[-6:]:
        print(f"[executor] {line.rstrip()}", flush=True)

    every = set(range(1, args.vehicles + 1))
    check("the ground station heard a HEARTBEAT from every vehicle", heartbeats >= every, sorted(every - heartbeats))
    check("... and a GLOBAL_POSITION_INT from every vehicle", positions >= every, sorted(every - positions))
    check(f"RTL sent to sysid {RTL_SYSID} while it flew the mission", rtl_sent is not None)
    check("RTL acknowledged (accepted) on the ground station's link", ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack)
    check("the executor exited 0", executor.returncode == 0, executor.returncode)
    try:
        report = json.load(open(report_path))
    except (OSError, ValueError) as e:
        check("the report was written", False, e)
        return finish()
    vehicle = RTL_SYSID - 1
    check("the vehicle is reported landed early, not lost", report["landed_early"] == [vehicle] and report["lost_vehicles"] == [], (report["landed_early"], report["lost_vehicles"]))
    check("every vehicle landed", report["vehicles_landed"] == args.vehicles, report["vehicles_landed"])
    separation = report["min_separation_m"]
    check("every pair stayed at least 2 m apart", separation is not None and separation >= 2.0,
          (separation, report.get("closest_approach")))
    out = [e["t"] for e in report["timeline"] if e["event"].startswith("lost") and e["vehicle"] == vehicle]
    after = [e for e in report["timeline"] if out and e["vehicle"] == vehicle and e["t"] > out[0]]
    check("it left the mission once, and nothing of it comes after", len(out) == 1 and not after, (out, after))
    tasks = report["tasks"]
    check("every task was done", all(t["finish"] is not None for t in tasks), [t["id"] for t in tasks if t["finish"] is None])
    late = [t["id"] for t in tasks if out and vehicle in t["members"] and t["start"] > out[0]]
    check("no task started after it left counts it as a member", not late, late)
    return finish()


def finish():
    failed = results.count(False)
    print(f"gcs check: {len(results) - failed} passed, {failed} failed", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
