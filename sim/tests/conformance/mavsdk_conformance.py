#!/usr/bin/env python3
"""Conformance of the swarm-sitl stub with MAVSDK, PX4's reference SDK.

Starts the stub binary with two vehicles and flies both at once, each through its own MAVSDK
instance (its own MAVLink core and UDP connection, as one mavsdk_server per vehicle was with
the gRPC wrapper): discover the system, wait for a healthy position estimate, arm, take off,
wait in the air, start offboard with PositionNedYaw setpoints (set before offboard.start(), as
MAVSDK requires), reach the setpoint (position_velocity_ned), land, and see ON_GROUND and
disarmed.

Written for the `mavsdk` package >= 4 (the native binding; its asyncio API mirrors the old
gRPC-based MAVSDK-Python). Exits non-zero on the first failure; MAVSDK's own warnings and
errors are printed as they happen.

Offboard starts as in MAVSDK's own example: one PositionNedYaw setpoint, then offboard.start()
at once (PX4 accepts OFFBOARD as soon as one setpoint arrived within COM_OF_LOSS_T).

The stub binds ephemeral ports (see stub_process.py) and each MAVSDK instance connects with
`udpout://` to its vehicle's port: no fixed port anywhere.

Usage: mavsdk_conformance.py --stub PATH/TO/swarm-sitl [--speedup 1]
"""

import argparse
import asyncio
import math
import signal
import sys
import time

import stub_process

from mavsdk import LogLevel, log_subscribe
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

VEHICLES = 2
START = time.monotonic()


def log(vehicle, text):
    print(f"[{time.monotonic() - START:6.2f}s] vehicle {vehicle}: {text}", flush=True)


def on_mavsdk_log(level, message, file, line):
    # Keep MAVSDK's warnings and errors visible: they are how it says the stub is wrong.
    if level >= LogLevel.WARN:
        print(f"[mavsdk {level.name}] {message}", flush=True)
    return True


async def first(generator, predicate, timeout_s, what):
    """The first item of an async generator that satisfies predicate, within timeout_s."""

    async def scan():
        async for item in generator:
            if predicate(item):
                return item

    try:
        return await asyncio.wait_for(scan(), timeout_s)
    except asyncio.TimeoutError:
        raise AssertionError(f"timed out after {timeout_s}s waiting for {what}") from None
    finally:
        await generator.aclose()


async def fly(vehicle, address, target_ned, speedup):
    sysid = vehicle + 1
    # Timeouts in wall seconds for a duration in sim seconds.
    def wall(sim_s):
        return sim_s / speedup + 10.0

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    # The stub waits for its client to speak first, so MAVSDK must send heartbeats before it
    # has discovered anyone.
    if hasattr(config, "set_always_send_heartbeats"):
        config.set_always_send_heartbeats(True)
    url = f"udpout://{address[0]}:{address[1]}"
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(url)
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None, f"no autopilot discovered on {url}"
        got = await system.get_system_id()
        assert got == sysid, f"expected system id {sysid}, got {got}"
        log(vehicle, f"discovered system {got} on {url}")

        telemetry = TelemetryAsync(system)
        action = ActionAsync(system)
        offboard = OffboardAsync(system)

        await first(
            telemetry.subscribe_health(),
            lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_local_position_ok,
            wall(10),
            "global/home/local position ok",
        )
        home = await first(telemetry.subscribe_home(), lambda h: True, wall(5), "home position")
        log(vehicle, f"healthy; home {home.latitude_deg:.7f}, {home.longitude_deg:.7f}, {home.absolute_altitude_m:.1f} m")
        mode = await first(telemetry.subscribe_flight_mode(), lambda m: True, wall(5), "flight mode")
        assert mode == FlightMode.HOLD, f"PX4 without RC boots in HOLD, got {mode!r}"

        await action.arm()
        await first(telemetry.subscribe_armed(), lambda a: a, wall(3), "armed")
        log(vehicle, "armed")
        await action.takeoff()
        await first(telemetry.subscribe_in_air(), lambda a: a, wall(5), "in air")
        await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, wall(10), "HOLD after takeoff")
        pos = await first(telemetry.subscribe_position(), lambda p: True, wall(2), "position")
        assert abs(pos.relative_altitude_m - 2.5) < 0.3, f"takeoff altitude {pos.relative_altitude_m}"
        log(vehicle, f"took off to {pos.relative_altitude_m:.2f} m, holding")
        await asyncio.sleep(2.0 / speedup)  # wait in the air
        landed = await first(telemetry.subscribe_landed_state(), lambda s: True, wall(2), "landed state")
        assert landed == LandedState.IN_AIR, f"{landed!r}"

        # MAVSDK's example sequence: one setpoint (MAVSDK then streams it at 20 Hz), and
        # start() right away. Current PX4 accepts that (offboardCheck.cpp), and so must the stub.
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -2.5, 0.0))
        await offboard.start()
        await first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD, wall(3), "OFFBOARD")
        log(vehicle, "offboard started")
        n, e, d = target_ned
        await offboard.set_position_ned(PositionNedYaw(n, e, d, 90.0))
        pv = await first(
            telemetry.subscribe_position_velocity_ned(),
            lambda pv: math.dist((pv.position.north_m, pv.position.east_m, pv.position.down_m), target_ned) < 0.3,
            wall(30),
            f"setpoint {target_ned}",
        )
        log(vehicle, f"reached setpoint: N {pv.position.north_m:.2f} E {pv.position.east_m:.2f} D {pv.position.down_m:.2f}")

        await action.land()
        await first(telemetry.subscribe_landed_state(), lambda s: s == LandedState.LANDING, wall(3), "LANDING")
        await first(telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, wall(30), "ON_GROUND")
        log(vehicle, "landed")
        await first(telemetry.subscribe_armed(), lambda a: not a, wall(5), "auto-disarm")
        log(vehicle, "disarmed after landing")
        # MAVSDK sees an offboard-mode exit when the vehicle lands; stop() is then a no-op.
        return True


async def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stub", required=True, help="path of the swarm-sitl binary")
    parser.add_argument("--speedup", type=float, default=1.0)
    args = parser.parse_args()

    log_subscribe(on_mavsdk_log)
    stub, addresses = stub_process.start(args.stub, VEHICLES, args.speedup)
    try:
        targets = [(8.0, 4.0, -6.0), (-6.0, 7.0, -5.0)]
        results = await asyncio.gather(
            *(fly(i, addresses[i], targets[i], args.speedup) for i in range(VEHICLES)),
            return_exceptions=True,
        )
    finally:
        stub.send_signal(signal.SIGINT)  # graceful: the stub prints its summary
        out, _ = stub.communicate(timeout=10)
        for line in out.splitlines():
            print(f"[stub] {line}", flush=True)
    failed = [(i, r) for i, r in enumerate(results) if r is not True]
    for i, r in failed:
        print(f"FAIL vehicle {i}: {type(r).__name__}: {r}", flush=True)
    print(f"mavsdk conformance: {VEHICLES - len(failed)} passed, {len(failed)} failed", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main()))
