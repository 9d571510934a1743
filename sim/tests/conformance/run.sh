#!/usr/bin/env bash
# Conformance of the swarm-sitl stub with real clients: MAVSDK (PX4's reference SDK) flies two
# vehicles, pymavlink cross-checks message fields, and pymavlink as a ground station watches a
# dry run and calls one vehicle back (gcs_check.py). Creates/uses a venv, builds the stub (and
# the executor if the test suite has not), runs the scripts; exits non-zero if anything fails.
#
# Environment (all optional):
#   SITL_VENV              venv directory (default: sim/tests/conformance/.venv)
#   CARGO_TARGET_DIR       cargo target directory (default: cargo's)
#   SITL_MAVSDK_SPEEDUPS   speedups for the MAVSDK run (default "1 4": real time, then 4x)
# The stub binds ephemeral ports and the clients speak first (udpout), so this runs beside any
# other flight or test on the machine.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../../.." && pwd)"
venv="${SITL_VENV:-$here/.venv}"

if [[ ! -x "$venv/bin/python" ]]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -c 'import mavsdk, pymavlink' 2>/dev/null || "$venv/bin/pip" install --quiet mavsdk pymavlink

# Release, as the test suite builds it: no second build of the dependencies.
(cd "$repo" && cargo build --quiet --release -p swarm-sitl --bin swarm-sitl)
target_dir="${CARGO_TARGET_DIR:-$(cd "$repo" && cargo metadata --format-version 1 --no-deps | "$venv/bin/python" -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')}"
stub="$target_dir/release/swarm-sitl"

status=0
for k in ${SITL_MAVSDK_SPEEDUPS:-1 4}; do
    echo "== MAVSDK $("$venv/bin/python" -c 'import mavsdk; print(mavsdk.__version__)'), speedup $k"
    "$venv/bin/python" "$here/mavsdk_conformance.py" --stub "$stub" --speedup "$k" || status=1
done
echo "== pymavlink $("$venv/bin/python" -c 'from importlib.metadata import version; print(version("pymavlink"))')"
"$venv/bin/python" "$here/pymavlink_check.py" --stub "$stub" || status=1
executor="$target_dir/release/swarm-exec"
# `cargo test --release` (the README's test command, before this script) builds it.
[[ -x "$executor" ]] || (cd "$repo" && cargo build --quiet --release --bin swarm-exec)
echo "== pymavlink as the ground station of a dry run"
"$venv/bin/python" "$here/gcs_check.py" --executor "$executor" --mission "$repo/mission/site-a.json" --vehicles 10 || status=1

if [[ $status -eq 0 ]]; then echo "conformance: all passed"; else echo "conformance: FAILED"; fi
exit $status
