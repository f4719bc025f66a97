"""The scale benchmark (issue 13): whole commands from every input format, the referee, tiles.

    python benchmarks/scale.py            # the 13.9 M rows, check of 25 M points, tiled vs untiled on 25 M
    python benchmarks/scale.py --big      # also 200 M points tiled with --memory 4GB (NPY and LAZ)

Every row runs the command as a user does (a fresh process) three times and
takes the median; peak memory is the largest sum of the resident memory of
the command and all its children (the Dask workers of a tiled run), sampled
every 100 ms; the seconds run to the process's exit (a thread waits on it).
Writes ``benchmarks/results/scale/REPORT.md`` and ``results.json``. Clouds
are made once under ``benchmarks/.cache`` (``scanmesh sample first``).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time

import numpy as np
import psutil

HERE = os.path.dirname(os.path.abspath(__file__))
CACHE = os.path.join(HERE, ".cache")
OUT = os.path.join(HERE, "results", "scale")
TARGETS = {"npy": 3.0, "xyz": 4.0, "laz": 4.0, "check_25m": 5.0}  # seconds, issue 13


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def measure(argv):
    """(seconds, peak MB of the process tree, exit code) of one command. A thread waits on the
    process and takes the time it ends, so the seconds are the whole process's to the exit, not
    to the next memory sample (which put 0-0.1 s on every command, a third of a 0.25 s one)."""
    t0 = time.perf_counter()
    proc = psutil.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ended = []
    waiter = threading.Thread(target=lambda: ended.append((proc.wait(), time.perf_counter())), daemon=True)
    waiter.start()
    peak = 0
    while waiter.is_alive():
        total = 0
        try:
            for p in [proc, *proc.children(recursive=True)]:
                total += p.memory_info().rss
        except psutil.Error:
            pass
        peak = max(peak, total)
        waiter.join(0.1)
    seconds = ended[0][1] - t0
    err = proc.stderr.read().decode()
    if proc.returncode not in (0,):
        log(" ".join(map(str, argv)), "->", proc.returncode, err[-500:])
    return seconds, peak / 2**20, proc.returncode


def median_of(argv, runs=3):
    rows = [measure(argv) for _ in range(runs)]
    return dict(
        seconds=statistics.median(r[0] for r in rows),
        seconds_all=[round(r[0], 2) for r in rows],
        peak_mb=statistics.median(r[1] for r in rows),
        exit=[r[2] for r in rows],
    )


def scanmesh(*args):
    return [sys.executable, "-m", "scanmesh.cli", *map(str, args)]


def cloud(n, ext):
    """first with n points, in the format ``ext`` (made from the .npy once)."""
    os.makedirs(CACHE, exist_ok=True)
    npy = os.path.join(CACHE, f"first-{n}.npy")
    if not os.path.exists(npy):
        subprocess.run(scanmesh("sample", "first", "-n", n, "-o", npy), check=True)
    path = os.path.join(CACHE, f"first-{n}.{ext}")
    if ext == "npy" or os.path.exists(path):
        return npy if ext == "npy" else path
    a = np.load(npy, mmap_mode="r")
    if ext == "xyz":
        from scanmesh.tools.samples import write_cloud

        write_cloud(path, np.asarray(a))
    elif ext == "laz":
        import laspy

        hdr = laspy.LasHeader(point_format=3, version="1.2")
        hdr.scales, hdr.offsets = [0.0001] * 3, [0, 0, 0]
        with laspy.open(path, mode="w", header=hdr) as w:
            for i in range(0, len(a), 5_000_000):
                c = np.asarray(a[i : i + 5_000_000])
                p = laspy.ScaleAwarePointRecord.zeros(len(c), header=hdr)
                p.x, p.y, p.z = c[:, 0], c[:, 1], c[:, 2]
                w.write_points(p)
    return path


def warm_up():
    """One untimed command per reader and the referee on a small cloud: after an edit of the sources
    the first command compiles the kernels (about a minute), which would otherwise land in a timed row."""
    log("warm up")
    stl = os.path.join(OUT, "warm.stl")
    for ext in ("npy", "xyz", "laz"):
        path = cloud(250_000, ext)
        subprocess.run(scanmesh("triangulate", path, "-o", stl, "--precision", 0.005, "--quiet"), check=True)
    subprocess.run(scanmesh("check", stl, path, "--precision", 0.005, "--quiet"), check=True)
    os.remove(stl)


def check_row(stl, path, precision):
    js = stl + ".check.json"
    t = measure(scanmesh("check", stl, path, "--precision", precision, "--json", js, "--quiet"))
    with open(js) as fh:
        c = json.load(fh)
    return dict(
        check_seconds=t[0],
        check_peak_mb=t[1],
        passed=c["passed"],
        max_error=c["max_error"],
        t_junctions=c["t_junctions"],
        overlaps=c["overlaps"],
        triangles=c["triangles"],
        covered_fraction=c["covered_fraction"],
    )


def tiled_row(path, stl, precision, memory):
    """A tiled run (once), its stages' seconds from its JSON, and the referee's verdict."""
    js = stl + ".json"
    cmd = scanmesh(
        "triangulate", path, "-o", stl, "--precision", precision, "--tiles", "AUTO", "--memory", memory,
        "--json", js, "--quiet",
    )  # fmt: skip
    r = median_of(cmd, 1)
    with open(js) as fh:
        r["stages"] = {k: round(v, 1) for k, v in json.load(fh)["stage_seconds"].items()}
    r.update(check_row(stl, path, precision))
    return r


def stages(r):
    s = r.get("stages", {})
    return " / ".join(f"{s[k]:.0f}" for k in ("survey", "bucket", "mesh")) if s else "-"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--big", action="store_true", help="also 200 M points tiled (NPY and LAZ), --memory 4GB")
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    res = {}
    warm_up()
    n = 13_936_807  # the paper's first
    for ext in ("npy", "xyz", "laz"):
        path = cloud(n, ext)
        stl = os.path.join(OUT, f"whole-{ext}.stl")
        log("time", ext)
        cmd = scanmesh("triangulate", path, "-o", stl, "--precision", 0.005, "--nseg", "100x50", "--quiet")
        r = median_of(cmd, a.runs)
        r["cloud_mb"] = n * 24 / 2**20
        res[f"time_{ext}"] = r
    # the referee: 25 M points against a mesh of about 100 k facets
    big = cloud(25_000_000, "npy")
    stl = os.path.join(OUT, "untiled-25m.stl")
    log("untiled 25 M")
    res["untiled_25m"] = median_of(scanmesh("triangulate", big, "-o", stl, "--precision", 0.001, "--quiet"), 1)
    res["untiled_25m"].update(check_row(stl, big, 0.001))
    log("check 25 M")
    rows = [check_row(stl, big, 0.001) for _ in range(a.runs)]
    res["time_check_25m"] = dict(
        seconds=statistics.median(r["check_seconds"] for r in rows),
        seconds_all=[round(r["check_seconds"], 2) for r in rows],
        peak_mb=statistics.median(r["check_peak_mb"] for r in rows),
        facets=rows[0]["triangles"],
    )
    log("tiled 25 M")
    stl = os.path.join(OUT, "tiled-25m.stl")
    res["tiled_25m"] = tiled_row(big, stl, 0.001, "2GB")
    if a.big:
        for ext in ("npy", "laz"):
            path = cloud(200_000_000, ext)
            stl = os.path.join(OUT, f"tiled-200m-{ext}.stl")
            log("tiled 200 M", ext)
            res[f"tiled_200m_{ext}"] = tiled_row(path, stl, 0.005, "4GB")
    else:  # the 200 M rows take half an hour: a run without --big keeps the last ones, marked as such
        try:
            with open(os.path.join(OUT, "results.json")) as fh:
                last = json.load(fh)
        except (OSError, ValueError):
            last = {}
        for key in ("tiled_200m_npy", "tiled_200m_laz"):
            if key in last:
                res[key] = dict(last[key], kept_from_an_earlier_run=True)
    with open(os.path.join(OUT, "results.json"), "w") as fh:
        json.dump(res, fh, indent=1, sort_keys=True)
    write_report(res)


def write_report(res):
    lines = [
        "# Scale: whole commands, the referee, tiles",
        "",
        "Made by `python benchmarks/scale.py"
        + (" --big" if "tiled_200m_npy" in res and not res["tiled_200m_npy"].get("kept_from_an_earlier_run") else "")
        + "` on this machine "
        f"({os.cpu_count()} cores). Whole commands in a fresh process, median of 3; peak memory is the largest sum "
        "of the resident memory of the command and its children.",
        "",
        "| row | seconds (median) | runs | peak MB | target |",
        "|---|---|---|---|---|",
    ]
    for ext in ("npy", "xyz", "laz"):
        r = res[f"time_{ext}"]
        lines.append(
            f"| time_{ext} / peakmem_{ext} (first 13.9 M, 0.005, Nseg 100x50) | {r['seconds']:.2f} | "
            f"{r['seconds_all']} | {r['peak_mb']:.0f} ({r['peak_mb'] / r['cloud_mb']:.1f}x the cloud) | "
            f"<= {TARGETS[ext]:g} s, <= 3x |"
        )
    r = res["time_check_25m"]
    lines.append(
        f"| time_check_25m (25 M points, {r['facets']:,} facets) | {r['seconds']:.2f} | {r['seconds_all']} | "
        f"{r['peak_mb']:.0f} | <= 5 s |"
    )
    u, t = res["untiled_25m"], res["tiled_25m"]
    lines += [
        "",
        "| 25 M points, 0.001 | triangles | seconds | survey / bucket / mesh | peak MB | check | max error "
        "| T-junctions | overlaps |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in (("untiled", u), ("tiled AUTO, --memory 2GB", t)):
        lines.append(
            f"| {name} | {r['triangles']:,} | {r['seconds']:.1f} | {stages(r)} | {r['peak_mb']:.0f} | "
            f"{'passed' if r['passed'] else 'FAILED'} | {r['max_error']:.5f} | {r['t_junctions']} | {r['overlaps']} |"
        )
    lines.append(f"\nTiled / untiled triangles: {t['triangles'] / u['triangles']:.3f} (target <= 1.05).")
    if "tiled_200m_npy" in res:
        lines += [
            "",
            "The 200 M rows are from an earlier `--big` run, on its code."
            if res["tiled_200m_npy"].get("kept_from_an_earlier_run")
            else "",
            "",
            "| 200 M points, 0.005, --tiles AUTO --memory 4GB | triangles | seconds | survey / bucket / mesh "
            "| peak MB | check | max error | T-junctions | overlaps |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for ext in ("npy", "laz"):
            r = res[f"tiled_200m_{ext}"]
            lines.append(
                f"| {ext} | {r['triangles']:,} | {r['seconds']:.0f} | {stages(r)} | {r['peak_mb']:.0f} | "
                f"{'passed' if r['passed'] else 'FAILED'} | {r['max_error']:.5f} | {r['t_junctions']} | "
                f"{r['overlaps']} |"
            )
    with open(os.path.join(OUT, "REPORT.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
