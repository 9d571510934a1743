"""Starts the swarm-sitl binary on ephemeral ports and reads the addresses it bound.

Shared by the conformance scripts: the stub is started with `--listen-base-port 0` (PX4's
per-vehicle layout, each vehicle on an ephemeral port of its own, silent until a client speaks)
and prints `vehicle I network N sysid S: listening HOST:PORT sending to ...` per vehicle, then a ready
line. Clients connect with `udpout://HOST:PORT`, so nothing here binds a fixed port and the
checks run beside any other flight on the machine.
"""

import subprocess


def start(stub, vehicles, speedup, extra=()):
    """The stub process and the (host, port) each vehicle listens on, in vehicle order."""
    proc = subprocess.Popen(
        [stub, "--vehicles", str(vehicles), "--speedup", str(speedup), "--listen-base-port", "0", *extra],
        stdout=subprocess.PIPE,
        text=True,
    )
    addresses = []
    for _ in range(vehicles + 1):
        line = proc.stdout.readline().rstrip()
        print(f"[stub] {line}", flush=True)
        if " listening " in line:
            host, port = line.split(" listening ")[1].split(" ")[0].rsplit(":", 1)
            addresses.append((host, int(port)))
    if len(addresses) != vehicles:
        proc.kill()
        raise RuntimeError(f"the stub printed {len(addresses)} vehicle addresses, expected {vehicles}")
    return proc, addresses
