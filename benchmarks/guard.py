"""The speed issue's guard (issue 40): a change of method, before and after, on every case.

    python benchmarks/guard.py      # after reference.py, two_sided.py --tag=-after, speed.py --tables

Reads the runs' results as they are on this commit (``results/reference.json``,
``results/two_sided/results-after.json``, the tables of ``results/speed/results.json``) and the
same files saved before the change (``results/guard/*-before.json``), and writes
``results/guard/REPORT.md``: each case's triangles before and after, whether it meets its
precision on both sides after (``scanmesh check`` and the SciPy reference for the clouds and
rasters; the referee in process for the paper's tables), and the guard's two lines: no case more
than 3% above, the total at most before's. Exit 1 when a line fails.
"""

import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RES = os.path.join(HERE, "results")
GUARD = os.path.join(RES, "guard")
MAX_GAIN = 0.03
DESIGNED_OVER = ("first-200k-paper", "first-200k-regular")  # the paper's method and a regular grid


def load(*parts):
    with open(os.path.join(RES, *parts)) as fh:
        return json.load(fh)


def rows():
    """(group, case, before, after, met) for every case."""
    out = []
    before, after = load("guard", "reference-before.json"), load("reference.json")
    for name, a in after.items():
        out.append(("reference", name, before[name]["triangles"], a["triangles"], a["exit"] == 0 or None))
    before = {r["name"]: r for r in load("guard", "two_sided-before.json")}
    for r in load("two_sided", "results-after.json"):
        met = r["check_exit"] == 0 and r["over"] == 0 and r["outside_over"] == 0 and r["islands"] == 0
        out.append(("both sides", r["name"], before[r["name"]]["triangles"], r["triangles"], met))
    before = load("guard", "tables-before.json")
    for b, a in zip(before, load("speed", "results.json")["tables"], strict=True):
        name = f"{a['surface']} {a['precision']} Nseg {a['nseg'][0]}x{a['nseg'][1]}"
        met = a["max_error"] <= a["precision"] and a["vertices_over"] == 0
        out.append(("paper tables", name, b["triangles"], a["triangles"], met))
    return out


def report(out):
    lines = ["# The guard of a change of method (issue 40)", ""]
    lines += ["| group | case | before | after | change | met on both sides |", "|---|---|---|---|---|---|"]
    fails = []
    for group, name, b, a, met in out:
        gain = (a - b) / b if b else 0.0
        designed = name in DESIGNED_OVER
        shown = "yes" if met else ("no (as designed)" if designed else "no")
        lines.append(f"| {group} | {name} | {b:,} | {a:,} | {100 * gain:+.2f}% | {shown} |")
        if gain > MAX_GAIN:
            fails.append(f"{name}: {100 * gain:+.2f}% triangles")
        if not met and not designed:
            fails.append(f"{name}: precision missed")
    for group in dict.fromkeys(g for g, *_ in out):
        b = sum(r[2] for r in out if r[0] == group)
        a = sum(r[3] for r in out if r[0] == group)
        lines.append(f"| {group} | total | {b:,} | {a:,} | {100 * (a - b) / b:+.2f}% | |")
        if a > b:
            fails.append(f"{group}: the total grew")
    lines += ["", "Guard: " + ("held" if not fails else "FAILED: " + "; ".join(fails)), ""]
    return "\n".join(lines), not fails


def main():
    text, held = report(rows())
    with open(os.path.join(GUARD, "REPORT.md"), "w") as fh:
        fh.write(text)
    print(text)
    return 0 if held else 1


if __name__ == "__main__":
    sys.exit(main())
