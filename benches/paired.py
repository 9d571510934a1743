#!/usr/bin/env python3
"""Two rows of `swarm-exec bench --json` compared instance by instance, per scenario: the mean
of A's makespan relative to B's on the instances both finished, its standard error, and how
often A was shorter. Rows on the same scenario and bench seed hold the same instances, so the
pairing removes the instances' own spread, which a difference of two means keeps.

  python3 benches/paired.py benches/results/onnx-ort-lf-sampled-search-1000.json benches/results/search-lf-1000.json
"""
import json
import math
import sys
from pathlib import Path


def fail(message):
    print(message, file=sys.stderr)
    sys.exit(2)


def rows(path):
    return {row["scenario"]: row for row in json.loads(Path(path).read_text())}


def main():
    if len(sys.argv) != 3:
        fail(__doc__.strip())
    a, b = rows(sys.argv[1]), rows(sys.argv[2])
    lines = []
    for name in a:
        if name not in b:
            continue
        if "makespans" not in a[name] or "makespans" not in b[name]:
            fail(f"{name}: no per-instance makespans in the bench JSON (written before bench recorded them)")
        pairs = [(x, y) for x, y in zip(a[name]["makespans"], b[name]["makespans"]) if x is not None and y is not None]
        if len(pairs) < 2:
            continue
        d = [100 * (x / y - 1) for x, y in pairs]
        mean = sum(d) / len(d)
        se = math.sqrt(sum((v - mean) ** 2 for v in d) / (len(d) - 1) / len(d))
        shorter = sum(x < y for x, y in pairs)
        lines.append(f"| {name} | {a[name]['method']} | {b[name]['method']} | {len(pairs)} | {mean:+.2f} % | {se:.2f} % | {shorter} |")
    print(f"A = {sys.argv[1]}\nB = {sys.argv[2]}\n")
    print("| scenario | A | B | pairs | A vs B | ± s.e. | A shorter |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(lines))

main()
