"""The stage profile (issue 40): where each case's whole command spends its time, stage by stage.

    python benchmarks/stages.py                 # every case, three runs each
    python benchmarks/stages.py --tag=-before   # the report as REPORT-before.md (and results-before.json)

Each case runs ``scanmesh triangulate ... --json`` as a user does (a fresh process) three times; the
JSON's ``stage_seconds`` (read, condition, cells, grid, fit: the first heights, subdivide:
refinement's rounds with their local heights, optimise, guard, quality, write) are taken as the
medians per stage, and the whole process's wall time as the median of the three. Microseconds per
output triangle: the stage's median over the mesh's triangles. Writes
``benchmarks/results/stages/REPORT{tag}.md`` and ``results{tag}.json``.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data")
OUT = os.path.join(HERE, "results", "stages")
FUJI = "fuji-terrain-rgb/fuji.png"
sys.path.insert(0, HERE)
from reference import cloud_path, scanmesh  # noqa: E402

CASES = [  # (name, cloud: a file of ../shared/data or sample:NAME:N, options)
    ("fuji 30", FUJI, "--precision 30 --pixel-size 30"),
    ("fuji 10", FUJI, "--precision 10 --pixel-size 30"),
    ("fuji 5", FUJI, "--precision 5 --pixel-size 30"),
    ("fuji 2", FUJI, "--precision 2 --pixel-size 30"),
    ("first 13.9 M .npy, 0.005, Nseg 100x50", "sample:first:13936807", "--precision 0.005 --nseg 100x50"),
    ("second 200 k, 0.05", "sample:second:200000", "--precision 0.05"),
    ("mask 1 M, 0.05", "sample:mask:1000000", "--precision 0.05"),
]
STAGES = ("read", "condition", "cells", "grid", "fit", "subdivide", "optimise", "guard", "quality", "write")


def run_case(cloud, options, folder, runs):
    """(median whole seconds, median seconds per stage, triangles) of ``runs`` fresh commands."""
    whole, per = [], {s: [] for s in STAGES}
    js = os.path.join(folder, "m.json")
    for _ in range(runs):
        t0 = time.perf_counter()
        argv = scanmesh("triangulate", cloud, "-o", os.path.join(folder, "m.stl"), "--json", js, "--quiet")
        subprocess.run([*argv, *options.split()], check=True)
        whole.append(time.perf_counter() - t0)
        with open(js) as fh:
            meta = json.load(fh)
        for s in STAGES:
            per[s].append(meta["stage_seconds"].get(s, 0.0))
    return statistics.median(whole), {s: statistics.median(v) for s, v in per.items()}, meta["triangles"]


def report(rows, when):
    head = "| case | triangles | whole s | " + " | ".join(STAGES) + " | whole us/triangle |"
    lines = [
        f"# Stage profile ({when})",
        "",
        "Medians of 3 fresh commands; each stage cell is seconds, then microseconds per output triangle.",
        "",
        head,
        "|" + "---|" * (len(STAGES) + 4),
    ]
    for r in rows:
        n = r["triangles"]
        cells = [f"{r['stages'][s]:.2f} ({1e6 * r['stages'][s] / n:.1f})" for s in STAGES]
        whole = f"{1e6 * r['seconds'] / n:.1f}"
        lines.append(f"| {r['case']} | {n:,} | {r['seconds']:.2f} | " + " | ".join(cells) + f" | {whole} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tag", default="", help="suffix of the report's and results' names")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, spec, options in CASES:
            cloud, _ = cloud_path(spec)
            if cloud is None:
                print(f"{name}: its data is absent, skipped", file=sys.stderr)
                continue
            seconds, stages, n = run_case(cloud, options, tmp, args.runs)
            rows.append(dict(case=name, seconds=seconds, stages=stages, triangles=n))
            print(f"{name}: {seconds:.2f} s, {n:,} triangles", file=sys.stderr, flush=True)
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, f"results{args.tag}.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    text = report(rows, time.strftime("%Y-%m-%d %H:%M"))
    with open(os.path.join(OUT, f"REPORT{args.tag}.md"), "w") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
