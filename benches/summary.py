#!/usr/bin/env python3
"""The README's results table: per scenario, the paper's best row (lowest mean makespan among
rows with 100 % success) beside ours, read from benches/results/table.md (written by
benches/learned.sh). Usage: benches/summary.py [TABLE.md]"""
import sys

ROWS = [
    ("greedy (lf)", "greedy"),
    ("search 1000ms (lf)", "search 1 s"),
    ("onnx (lf)", "learned, greedy decoding"),
    ("onnx/ort s100000+search 1000ms (lf)", "learned, sampling + search 1 s"),
]


def mean(cell):
    return float(cell.split("±")[0])


path = sys.argv[1] if len(sys.argv) > 1 else "benches/results/table.md"
table = {}
order = []
for line in open(path, encoding="utf-8"):
    cells = [c.strip() for c in line.strip().strip("|").split("|")]
    if len(cells) != 8 or cells[0] in ("scenario", "---") or cells[0].startswith("-"):
        continue
    scenario, method, success, makespan = cells[0], cells[1].strip("*"), cells[2], cells[3]
    if scenario not in table:
        order.append(scenario)
        table[scenario] = {}
    table[scenario][method] = (success, makespan)

print("| scenario | paper's best | " + " | ".join(name for _, name in ROWS) + " |")
print("|---|---|" + "---|" * len(ROWS))
for scenario in order:
    rows = table[scenario]
    papers = [(mean(m), name[len("paper "):]) for name, (s, m) in rows.items()
              if name.startswith("paper ") and s == "100 %" and m != "–"]
    best, best_name = min(papers)
    cells = [f"{best:.2f} ({best_name})"]
    for key, _ in ROWS:
        success, makespan = rows[key]
        ours = mean(makespan)
        cells.append(f"{ours:.2f} ({100 * (ours - best) / best:+.1f} %)" + ("" if success == "100 %" else f", {success}"))
    print(f"| {scenario} | " + " | ".join(cells) + " |")
