#!/usr/bin/env python3
"""Field-level cross-check of the swarm-sitl stub with pymavlink (an independent decoder).

Starts the stub with two vehicles and checks, per the MAVLink common dialect and PX4:
MAVLink 2 framing, HEARTBEAT type/autopilot/base_mode and the PX4 custom_mode encoding,
GLOBAL_POSITION_INT / HOME_POSITION / LOCAL_POSITION_NED scaling against positions computed
here independently, EXTENDED_SYS_STATE, SYS_STATUS, AUTOPILOT_VERSION, COMMAND_ACK results,
the parameter protocol, and an offboard flight driven by SET_POSITION_TARGET_GLOBAL_INT.

The stub binds ephemeral ports (see stub_process.py); pymavlink connects with `udpout:` and
speaks first.

Usage: pymavlink_check.py --stub PATH/TO/swarm-sitl [--speedup 2]
"""

import argparse
import math
import os
import signal
import struct
import sys
import time

import stub_process

os.environ["MAVLINK20"] = "1"  # pymavlink speaks MAVLink 1 unless told otherwise
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink
ORIGIN = (47.397742, 8.545594, 488.0)
SPACING = 3.0  # stub default: two vehicles spawn at east -1.5 m and +1.5 m of the depot
EARTH_RADIUS = 6371000.0

results = []


def check(name, ok, detail=""):
    results.append(ok)
    print(f"{'ok  ' if ok else 'FAIL'} {name}{'' if ok else ': ' + str(detail)}", flush=True)
    return ok


def offset_deg(north_m, east_m):
    """Lat/lon of a small ENU offset from ORIGIN (flat-earth; cm-accurate over tens of metres)."""
    lat0 = math.radians(ORIGIN[0])
    return (
        ORIGIN[0] + math.degrees(north_m / EARTH_RADIUS),
        ORIGIN[1] + math.degrees(east_m / (EARTH_RADIUS * math.cos(lat0))),
    )


def recv(conn, mtype, timeout, cond=lambda m: True):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=mtype, blocking=True, timeout=max(0.0, deadline - time.monotonic()))
        if m is not None and m.get_srcSystem() == conn.target_system and cond(m):
            return m
    return None


def command(conn, cmd, *params, timeout=3.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, 1, cmd, 0, *p)
    ack = recv(conn, "COMMAND_ACK", timeout, lambda m: m.command == cmd)
    if ack is not None and (ack.target_system, ack.target_component) != (245, 190):
        check(f"sysid {conn.target_system}: COMMAND_ACK addressed to the sender", False, ack)
    return None if ack is None else ack.result


def ground_checks(conn, sysid, east_m, speedup):
    hb = recv(conn, "HEARTBEAT", 5)
    if not check(f"sysid {sysid}: heartbeat received", hb is not None):
        return
    check(f"sysid {sysid}: MAVLink 2 frame", hb.get_msgbuf()[0] == 0xFD, hb.get_msgbuf()[:1])
    check(f"sysid {sysid}: component MAV_COMP_ID_AUTOPILOT1", hb.get_srcComponent() == mav.MAV_COMP_ID_AUTOPILOT1)
    check(f"sysid {sysid}: type QUADROTOR", hb.type == mav.MAV_TYPE_QUADROTOR, hb.type)
    check(f"sysid {sysid}: autopilot PX4", hb.autopilot == mav.MAV_AUTOPILOT_PX4, hb.autopilot)
    check(f"sysid {sysid}: CUSTOM_MODE_ENABLED, not armed", hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, hb.base_mode)
    check(f"sysid {sysid}: custom_mode main 4 (AUTO) sub 3 (LOITER)", (hb.custom_mode >> 16) & 0xFF == 4 and hb.custom_mode >> 24 == 3, hex(hb.custom_mode))
    check(f"sysid {sysid}: pymavlink decodes the PX4 mode as LOITER", mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "LOITER")
    check(f"sysid {sysid}: system_status STANDBY", hb.system_status == mav.MAV_STATE_STANDBY, hb.system_status)

    lat, lon = offset_deg(0.0, east_m)
    gp = recv(conn, "GLOBAL_POSITION_INT", 3)
    if check(f"sysid {sysid}: GLOBAL_POSITION_INT received", gp is not None):
        check(f"sysid {sysid}: lat degE7 at the spawn point", abs(gp.lat - lat * 1e7) <= 2, (gp.lat, lat * 1e7))
        check(f"sysid {sysid}: lon degE7 at the spawn point", abs(gp.lon - lon * 1e7) <= 2, (gp.lon, lon * 1e7))
        check(f"sysid {sysid}: alt mm AMSL, relative_alt mm", gp.alt == 488000 and gp.relative_alt == 0, (gp.alt, gp.relative_alt))
        check(f"sysid {sysid}: velocities cm/s zero on the ground", (gp.vx, gp.vy, gp.vz) == (0, 0, 0))
    lp = recv(conn, "LOCAL_POSITION_NED", 3)
    check(f"sysid {sysid}: LOCAL_POSITION_NED origin is the spawn point", lp is not None and abs(lp.x) + abs(lp.y) + abs(lp.z) < 1e-6, lp)
    es = recv(conn, "EXTENDED_SYS_STATE", 3)
    check(f"sysid {sysid}: EXTENDED_SYS_STATE ON_GROUND, MC", es is not None and es.landed_state == mav.MAV_LANDED_STATE_ON_GROUND and es.vtol_state == mav.MAV_VTOL_STATE_MC, es)
    ss = recv(conn, "SYS_STATUS", 3 / speedup + 2)
    check(f"sysid {sysid}: SYS_STATUS full battery, GPS healthy", ss is not None and ss.battery_remaining == 100 and ss.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS and ss.voltage_battery > 16000, ss)

    check(f"sysid {sysid}: REQUEST_MESSAGE HOME_POSITION accepted", command(conn, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == mav.MAV_RESULT_ACCEPTED)
    home = recv(conn, "HOME_POSITION", 3)
    check(f"sysid {sysid}: HOME_POSITION at the spawn point", home is not None and abs(home.latitude - lat * 1e7) <= 2 and abs(home.longitude - lon * 1e7) <= 2 and home.altitude == 488000, home)
    check(f"sysid {sysid}: REQUEST_MESSAGE AUTOPILOT_VERSION accepted", command(conn, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == mav.MAV_RESULT_ACCEPTED)
    av = recv(conn, "AUTOPILOT_VERSION", 3)
    check(f"sysid {sysid}: AUTOPILOT_VERSION says MAVLink 2", av is not None and av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2, av)
    check(f"sysid {sysid}: unknown command UNSUPPORTED", command(conn, mav.MAV_CMD_DO_SET_SERVO, 1, 1500) == mav.MAV_RESULT_UNSUPPORTED)

    conn.mav.param_request_read_send(sysid, 1, b"SIM_SPEEDUP", -1)
    pv = recv(conn, "PARAM_VALUE", 3)
    check(f"sysid {sysid}: PARAM_VALUE SIM_SPEEDUP = the stub's speedup", pv is not None and pv.param_id == "SIM_SPEEDUP" and abs(pv.param_value - speedup) < 1e-6, pv)
    conn.mav.param_request_read_send(sysid, 1, b"MIS_TAKEOFF_ALT", -1)
    pv = recv(conn, "PARAM_VALUE", 3)
    check(f"sysid {sysid}: PARAM_VALUE MIS_TAKEOFF_ALT = 2.5", pv is not None and pv.param_id == "MIS_TAKEOFF_ALT" and abs(pv.param_value - 2.5) < 1e-6, pv)
    conn.mav.param_set_send(sysid, 1, b"MIS_TAKEOFF_ALT", 4.0, mav.MAV_PARAM_TYPE_REAL32)
    pv = recv(conn, "PARAM_VALUE", 3)
    check(f"sysid {sysid}: PARAM_SET answered with the new value", pv is not None and abs(pv.param_value - 4.0) < 1e-6, pv)
    # PX4 takes a write only in the parameter's own type (mavlink_parameters.cpp, PARAM_SET).
    conn.mav.param_set_send(sysid, 1, b"MIS_TAKEOFF_ALT", struct.unpack("<f", struct.pack("<i", 7))[0], mav.MAV_PARAM_TYPE_INT32)
    st = recv(conn, "STATUSTEXT", 3)
    check(f"sysid {sysid}: PARAM_SET of a REAL32 typed INT32 refused by STATUSTEXT", st is not None and "param types mismatch" in st.text, st)
    conn.mav.param_request_read_send(sysid, 1, b"MIS_TAKEOFF_ALT", -1)
    pv = recv(conn, "PARAM_VALUE", 3)
    check(f"sysid {sysid}: ... and nothing set", pv is not None and abs(pv.param_value - 4.0) < 1e-6, pv)
    # An INT32 travels as its bytes (mavlink_parameters.cpp): NAV_DLL_ACT 0 is PX4's Disabled.
    conn.mav.param_request_read_send(sysid, 1, b"NAV_DLL_ACT", -1)
    pv = recv(conn, "PARAM_VALUE", 3, lambda m: m.param_id == "NAV_DLL_ACT")
    int_value = pv and struct.unpack("<i", struct.pack("<f", pv.param_value))[0]
    check(f"sysid {sysid}: PARAM_VALUE NAV_DLL_ACT INT32 0", pv is not None and pv.param_type == mav.MAV_PARAM_TYPE_INT32 and int_value == 0, pv)

    check(f"sysid {sysid}: arm accepted", command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED)
    hb = recv(conn, "HEARTBEAT", 3, lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    check(f"sysid {sysid}: heartbeat armed, ACTIVE", hb is not None and hb.system_status == mav.MAV_STATE_ACTIVE, hb)
    result = command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    check(f"sysid {sysid}: OFFBOARD without setpoints TEMPORARILY_REJECTED", result == mav.MAV_RESULT_TEMPORARILY_REJECTED, result)
    check(f"sysid {sysid}: disarm accepted", command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mav.MAV_RESULT_ACCEPTED)
    hb = recv(conn, "HEARTBEAT", 3, lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    check(f"sysid {sysid}: heartbeat disarmed", hb is not None)


def global_setpoint_flight(conn, sysid, east_m, speedup):
    check(f"sysid {sysid}: arm accepted", command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED)
    # param7 is AMSL: 5 m above the 488 m home.
    result = command(conn, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 493.0)
    check(f"sysid {sysid}: takeoff accepted", result == mav.MAV_RESULT_ACCEPTED, result)
    hb = recv(conn, "HEARTBEAT", 10 / speedup + 3, lambda m: mavutil.interpret_px4_mode(m.base_mode, m.custom_mode) == "LOITER" and m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    gp = recv(conn, "GLOBAL_POSITION_INT", 2)
    check(f"sysid {sysid}: takeoff to 5 m then LOITER", hb is not None and gp is not None and abs(gp.relative_alt - 5000) < 150, gp)

    lat, lon = offset_deg(12.0, east_m + 4.0)
    mask = 0x0DF8  # position only (velocity, acceleration, yaw rate ignored; yaw used)

    def send_setpoint():
        conn.mav.set_position_target_global_int_send(
            0, sysid, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, int(round(lat * 1e7)), int(round(lon * 1e7)), 8.0, 0, 0, 0, 0, 0, 0, 0, 0
        )

    # PX4's rule: one setpoint within COM_OF_LOSS_T is enough to switch; then keep streaming.
    period = 0.1 / speedup
    send_setpoint()
    result = command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    check(f"sysid {sysid}: OFFBOARD after one setpoint accepted", result == mav.MAV_RESULT_ACCEPTED, result)
    reached = None
    deadline = time.monotonic() + 20 / speedup + 3
    while time.monotonic() < deadline and reached is None:
        send_setpoint()
        gp = recv(conn, "GLOBAL_POSITION_INT", period)
        if gp is not None:
            dn = (gp.lat / 1e7 - lat) * math.radians(1) * EARTH_RADIUS
            de = (gp.lon / 1e7 - lon) * math.radians(1) * EARTH_RADIUS * math.cos(math.radians(ORIGIN[0]))
            du = gp.relative_alt / 1000 - 8.0
            if math.sqrt(dn * dn + de * de + du * du) < 0.2:
                reached = gp
    check(f"sysid {sysid}: reached the GLOBAL_INT setpoint (within 0.2 m by independent maths)", reached is not None)
    lp = recv(conn, "LOCAL_POSITION_NED", 2)
    check(f"sysid {sysid}: LOCAL_POSITION_NED agrees (12 N, 4 E, -8 D)", lp is not None and abs(lp.x - 12) < 0.3 and abs(lp.y - 4) < 0.3 and abs(lp.z + 8) < 0.3, lp)
    check(f"sysid {sysid}: land accepted", command(conn, mav.MAV_CMD_NAV_LAND) == mav.MAV_RESULT_ACCEPTED)
    es = recv(conn, "EXTENDED_SYS_STATE", 20 / speedup + 3, lambda m: m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)
    check(f"sysid {sysid}: landed", es is not None)
    hb = recv(conn, "HEARTBEAT", 4 / speedup + 2, lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    check(f"sysid {sysid}: disarmed after landing (COM_DISARM_LAND)", hb is not None)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stub", required=True)
    parser.add_argument("--speedup", type=float, default=2.0)
    args = parser.parse_args()

    stub, addresses = stub_process.start(args.stub, 2, args.speedup)
    try:
        conns = []
        for i, (host, port) in enumerate(addresses):
            c = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=245, source_component=190)
            # The stub replies to whoever speaks first.
            c.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
            c.target_system = i + 1
            conns.append(c)
        east = [-SPACING / 2, SPACING / 2]
        ground_checks(conns[0], 1, east[0], args.speedup)
        ground_checks(conns[1], 2, east[1], args.speedup)
        global_setpoint_flight(conns[1], 2, east[1], args.speedup)
    finally:
        stub.send_signal(signal.SIGINT)
        out, _ = stub.communicate(timeout=10)
        for line in out.splitlines():
            print(f"[stub] {line}", flush=True)
    failed = results.count(False)
    print(f"pymavlink check: {len(results) - failed} passed, {failed} failed", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
