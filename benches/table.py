#!/usr/bin/env python3
"""The results table of docs/results.md (markdown) from `swarm-exec bench --json` outputs, beside the
paper's Table II rows (crates/bench/src/paper-table2.json): python3 benches/table.py FILE.json ..."""
import json
import sys
from pathlib import Path

paper = json.loads((Path(__file__).resolve().parent.parent / "crates/bench/src/paper-table2.json").read_text())
ours = {}
for path in sys.argv[1:]:
    for row in json.loads(Path(path).read_text()):
        ours.setdefault(row["scenario"], []).append(row)


def ms(seconds):
    return f"{seconds * 1e3:.1f} ms" if seconds < 10 else f"{seconds:.1f} s"


print("| scenario | method | success | makespan | AWT | time / instance | ms / decision | vs paper's best |")
print("|---|---|---|---|---|---|---|---|")
for scenario in paper["scenarios"]:
    name = scenario["name"]
    if name not in ours:
        continue
    for method, r in sorted(scenario["results"].items()):
        makespan = f"{r['makespan']:.3f} ± {r['std']:.3f}" if r.get("makespan") is not None else "–"
        print(f"| {name} | paper {method} | {r['success'] * 100:.0f} % | {makespan} | | {r['time_s']}s | | |")
    for r in ours[name]:
        vs = "" if r["vs_paper_best"] is None else f"{r['vs_paper_best'] * 100:+.1f} %"
        print(f"| {name} | **{r['method']}** | {r['success'] * 100:.0f} % | {r['makespan']:.3f} ± {r['std']:.3f} "
              f"| {r['awt']:.3f} ± {r['awt_std']:.3f} | {ms(r['time_s_median'])} | {r['decision_ms_median']:.3f} | {vs} |")
