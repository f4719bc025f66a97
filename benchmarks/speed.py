"""The speed benchmark (issue 25): whole commands against pydelatin on DEMs, and a fresh install.

    python benchmarks/speed.py            # Fuji at 30, 10, 5 and 2 m; `first` as a 4096-pixel GeoTIFF at 0.01
    python benchmarks/speed.py --fresh    # also: a clone in a fresh venv, `pip install .` timed, then the
                                          # README's example (first and second run) and a first `check`
    python benchmarks/speed.py --scale    # also: `first` 13.9 M from .npy against the load-and-bucket floor,
                                          # and from .xyz and .laz against the .npy run
    python benchmarks/speed.py --tables   # also: every case of the paper's Tables 3, 7 and 9 at its size
                                          # (13.9 M, 18.7 M, 25.6 M points), in process as run.py times them
    python benchmarks/speed.py --busy     # also: with one core held by another program, ours as it runs
                                          # against ours on one thread (the README's example, Fuji at 5 m)

The package's sources are compiled to bytecode first, as ``pip install .`` does for a user's install.
Each pair runs alternated (ours, the peer, ours, the peer, ...), three of each, and takes the medians of
the whole process's wall time and peak memory (the peer: ``python benchmarks/speed.py delatin``, a
script that reads the raster, decodes it, runs ``Delatin(max_error=P)`` and writes a binary STL). Every
mesh of ours is measured by ``scanmesh check`` against its raster. Writes
``benchmarks/results/speed/REPORT.md`` and ``results.json``; needs ``pip install ".[bench]"``.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.join(ROOT, "..", "shared", "data")
CACHE = os.path.join(HERE, ".cache")
OUT = os.path.join(HERE, "results", "speed")
FUJI = os.path.join(DATA, "fuji-terrain-rgb", "fuji.png")
SCANMESH = [sys.executable, "-m", "scanmesh.cli"]

sys.path.insert(0, HERE)
from scale import cloud, measure  # noqa: E402  (seconds, peak MB of the process tree, exit code)


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def delatin(raster, max_error, pixel, out):
    """The peer as a user writes it: read, decode, Delatin, a binary STL of float32 facets."""
    from pydelatin import Delatin

    if raster.endswith(".png"):
        from PIL import Image

        rgb = np.asarray(Image.open(raster).convert("RGB"), dtype=np.float64)
        h = (rgb[..., 0] * 65536 + rgb[..., 1] * 256 + rgb[..., 2]) / 10.0 - 10000.0
    else:
        import tifffile

        h = tifffile.imread(raster).astype(np.float64)
    tin = Delatin(h.astype(np.float32), max_error=max_error)
    v = tin.vertices.astype(np.float64)
    v[:, :2] *= pixel
    f = v[tin.triangles]
    n = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"], rec["v"] = n, f
    with open(out, "wb") as fh:
        fh.write(b"\0" * 80 + np.uint32(len(f)).tobytes() + rec.tobytes())


def floor(path):
    """The load-and-bucket floor: a process that imports scanmesh, reads the cloud and buckets it
    into the cells (the survey), nothing more."""
    from scanmesh.io.load import load
    from scanmesh.methods import METHODS
    from scanmesh.options import Options
    from scanmesh.survey import survey

    pts, _ = load(path)
    survey(pts, Options(precision=0.005, nseg=(100, 50)), METHODS["ours"])


def first_geotiff(width=4096):
    """The `first` surface (scaled as ``scanmesh sample`` scales it: 89 x 40 x 13 mm) at the pixel
    centres of a ``width``-pixel float32 GeoTIFF."""
    from scanmesh.tools.samples import SAMPLES

    spec = SAMPLES["first"]
    sx, sy, sz = spec["size"]
    pixel = sx / width
    path = os.path.join(CACHE, f"first-{width}.tif")
    if os.path.exists(path):
        return path, pixel
    import tifffile

    rows = int(round(sy / pixel))
    gx, gy = np.meshgrid(np.linspace(0, sx, 801), np.linspace(0, sy, 801))
    g = spec["fn"](gx, gy)
    jj, ii = np.mgrid[0:rows, 0:width]
    z = (spec["fn"]((ii + 0.5) * pixel, (rows - 0.5 - jj) * pixel) - g.min()) * (sz / (g.max() - g.min()))
    os.makedirs(CACHE, exist_ok=True)
    tifffile.imwrite(path, z.astype(np.float32), extratags=[(33550, "d", 3, (pixel, pixel, 0.0), False)])
    return path, pixel


def triangles(stl):
    with open(stl, "rb") as fh:
        fh.seek(80)
        return int(np.frombuffer(fh.read(4), "<u4")[0])


def pair(name, ours, peer, runs=3):
    """Ours and the peer alternated, ``runs`` of each: the medians, and the pair-by-pair ratio."""
    a, b = [], []
    for _ in range(runs):
        a.append(measure(ours))
        b.append(measure(peer))
    med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
    ratios = [x[0] / y[0] for x, y in zip(a, b, strict=True)]
    ratio = statistics.median(ratios)
    row = dict(name=name, ours_s=med(a, 0), peer_s=med(b, 0), ratio=ratio, ours_mb=med(a, 1), peer_mb=med(b, 1))
    row["exit"] = [r[2] for r in a]
    # every run, so a reader sees the spread the medians hide (this machine's speed drifts by a fifth)
    row.update(ours_runs=[r[0] for r in a], peer_runs=[r[0] for r in b], ratios=ratios)
    log(f"{name}: {row['ours_s']:.2f} s against {row['peer_s']:.2f} s, ratio {ratio:.2f}")
    return row


def checked(raster, stl, precision, pixel):
    """``scanmesh check`` of our mesh against the raster's points: (max error, precision met)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "c.json")
        cmd = [*SCANMESH, "check", stl, raster, "--precision", str(precision), "--json", out, "--quiet"]
        if raster.endswith(".png"):
            cmd += ["--pixel-size", str(pixel)]
        subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(out) as fh:
            c = json.load(fh)
    return c["max_error"], bool(c["passed"])


def dem_rows(tmp):
    rows = []
    cases = [(FUJI, 30.0, p) for p in (30, 10, 5, 2)] if os.path.exists(FUJI) else []
    if not cases:
        log(f"{FUJI} absent: the Fuji rows are skipped")
    tif, pixel = first_geotiff()
    cases.append((tif, pixel, 0.01))
    for raster, px, precision in cases:
        stem = os.path.basename(raster).split(".")[0]
        name = f"{stem} {'%g m' % px if raster == FUJI else '4096 px'} at {precision:g}"
        ours_stl, peer_stl = os.path.join(tmp, "ours.stl"), os.path.join(tmp, "peer.stl")
        ours = [*SCANMESH, "triangulate", raster, "-o", ours_stl, "--precision", str(precision), "--quiet"]
        if raster == FUJI:
            ours += ["--pixel-size", str(px)]
        peer = [sys.executable, __file__, "delatin", raster, str(precision), str(px), peer_stl]
        row = pair(name, ours, peer)
        row.update(ours_triangles=triangles(ours_stl), peer_triangles=triangles(peer_stl))
        row["max_error"], row["met"] = checked(raster, ours_stl, precision, px)
        if raster == tif:
            row["cloud_mb"] = os.path.getsize(raster) / 4 * 24 / 2**20  # the float64 (x, y, z) cloud
        rows.append(row)
    return rows


def scale_rows(tmp):
    """`first` 13.9 M points at 0.005, Nseg 100x50: from .npy against the floor, and from .xyz and
    .laz against the .npy run (each pair alternated, three of each)."""
    n = 13_936_807
    stl = os.path.join(tmp, "s.stl")

    def run(ext):
        cmd = [*SCANMESH, "triangulate", cloud(n, ext), "-o", stl, "--precision", "0.005", "--nseg", "100x50"]
        return cmd + ["--quiet"]

    rows = [
        pair(
            "first 13.9 M .npy / its load-and-bucket floor",
            run("npy"),
            [sys.executable, __file__, "floor", cloud(n, "npy")],
        )
    ]
    for ext in ("xyz", "laz"):
        rows.append(pair(f"first 13.9 M .{ext} / .npy", run(ext), run("npy")))
    return rows


TABLE_POINTS = {"first": 13_936_807, "second": 18_743_100, "mask": 25_618_568}


def tables(name):
    """One surface's cases of the paper's table in this process, timed and checked as run.py times
    and checks them (its clouds, its ``measure``): a JSON line per case."""
    from paper import PAPER
    from run import cloud_for, measure

    _, cloud = cloud_for(name, TABLE_POINTS[name], CACHE)
    spec = PAPER[name]
    for p in spec["precisions"]:
        for case in spec["cases"]:
            m = measure(cloud, p, nseg=case, **spec["params"])
            row = dict(surface=name, precision=p, nseg=list(case), seconds=m["seconds"], triangles=m["triangles"])
            row.update(max_error=m["error"], max_vertex_error=m["vertex_error"], vertices_over=m["vertices_over"])
            print(json.dumps(row), flush=True)


def table_rows():
    """Every case of Tables 3, 7 and 9, one process per surface (each on a cold start)."""
    rows = []
    for name in TABLE_POINTS:
        out = subprocess.run([sys.executable, __file__, "tables", name], capture_output=True, text=True, check=True)
        rows += [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
        log(f"{name}: slowest case {max(r['seconds'] for r in rows if r['surface'] == name):.2f} s")
    return rows


def fresh_rows(tmp):
    """A clone of HEAD in a fresh venv (no pip cache): the install, then the README's example twice
    and a first ``check``, each a whole process."""
    clone, venv, work = (os.path.join(tmp, d) for d in ("clone", "venv", "work"))
    subprocess.run(["git", "clone", "-q", ROOT, clone], check=True)
    subprocess.run([sys.executable, "-m", "venv", venv], check=True)
    os.makedirs(work)
    bin_ = os.path.join(venv, "bin")
    t0 = time.perf_counter()
    subprocess.run([os.path.join(bin_, "pip"), "install", "-q", "--no-cache-dir", clone], check=True)
    rows = dict(install_s=time.perf_counter() - t0)
    example = os.path.join(clone, "examples", "first-100k.xyz")
    cmd = [os.path.join(bin_, "scanmesh"), "triangulate", example, "-o", "first.stl", "--precision", "0.1"]
    cmd += ["--json", "first.json"]
    for key in ("first_run_s", "second_run_s"):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=work, check=True, stdout=subprocess.DEVNULL)
        rows[key] = time.perf_counter() - t0
    t0 = time.perf_counter()
    check = [os.path.join(bin_, "scanmesh"), "check", "first.stl", example, "--precision", "0.1", "--quiet"]
    subprocess.run(check, cwd=work, check=True, stdout=subprocess.DEVNULL)
    rows["check_first_s"] = time.perf_counter() - t0
    runs = []
    for _ in range(3):  # the second run again, three times: its median
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=work, check=True, stdout=subprocess.DEVNULL)
        runs.append(time.perf_counter() - t0)
    rows["later_runs_median_s"] = statistics.median(runs)
    log(f"fresh: {rows}")
    return rows


def busy_rows(tmp):
    """With one core held by a busy loop throughout: each command as it runs (its threads on the
    cores left free) against the same on one thread (``OMP_NUM_THREADS=1``), alternated."""
    stl = os.path.join(tmp, "b.stl")
    example = os.path.join(ROOT, "examples", "first-100k.xyz")
    cases = [("README example", [example, "--precision", "0.1"])]
    if os.path.exists(FUJI):
        cases.append(("fuji 30 m at 5", [FUJI, "--precision", "5", "--pixel-size", "30"]))
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        rows = []
        for name, args in cases:
            cmd = [*SCANMESH, "triangulate", *args, "-o", stl, "--quiet"]
            rows.append(
                pair(f"{name}, one core busy: as it runs / on one thread", cmd, ["env", "OMP_NUM_THREADS=1", *cmd])
            )
    finally:
        hog.kill()
        hog.wait()
    return rows


def _spread(r, digits):
    """The pairs' ratios as a range after the median (rows from before they were kept: the median alone)."""
    if "ratios" not in r:
        return ""
    return f" ({min(r['ratios']):.{digits}f}-{max(r['ratios']):.{digits}f})"


def report(res):
    flags = "".join(f" --{k}" for k in ("scale", "tables", "busy", "fresh") if k in res)
    lines = ["# Speed (issue 25)", "", f"`python benchmarks/speed.py{flags}`,"]
    lines += [f"{res['when']}, {res['machine']}.", ""]
    head = "| raster, precision | ours (s) | pydelatin (s) | ratio (pairs) | ours / peer triangles | ours max error |"
    lines += [head, "|---|---|---|---|---|---|"]
    for r in res["dem"]:
        met = "met" if r["met"] else "NOT met"
        mem = (
            f"; memory {r['ours_mb']:.0f} MB = {r['ours_mb'] / r['cloud_mb']:.2f}x the cloud" if "cloud_mb" in r else ""
        )
        lines.append(
            f"| {r['name']} | {r['ours_s']:.2f} | {r['peer_s']:.2f} | {r['ratio']:.1f}x{_spread(r, 1)} | "
            f"{r['ours_triangles']:,} / {r['peer_triangles']:,} | {r['max_error']:.4g} ({met}){mem} |"
        )
    for key, title, first, second in (
        ("scale", "pair", "first", "second"),
        ("busy", "one core busy", "as it runs", "one thread"),
    ):
        if key in res:
            lines += [
                "",
                f"| {title} (whole commands, alternated, medians of 3) | {first} (s) | {second} (s) | ratio (pairs) |",
            ]
            lines += ["|---|---|---|---|"]
            for r in res[key]:
                cells = f"{r['ours_s']:.2f} | {r['peer_s']:.2f} | {r['ratio']:.2f}x{_spread(r, 2)}"
                lines.append(f"| {r['name']} | {cells} |")
    if "tables" in res:
        rows = res["tables"]
        slow = max(rows, key=lambda r: r["seconds"])
        over = [r for r in rows if r["seconds"] > 10.0]
        missed = [r for r in rows if r["max_error"] > r["precision"] or r.get("vertices_over", 0)]
        lines += [
            "",
            f"The paper's Tables 3, 7 and 9 ({len(rows)} cases at the paper's point counts, in process, "
            f"each checked): slowest {slow['seconds']:.2f} s ({slow['surface']}, Nseg "
            f"{slow['nseg'][0]}x{slow['nseg'][1]}, precision {slow['precision']:g}); "
            f"{len(over)} over 10 s; precision missed in {len(missed)} (both sides: every covered point "
            f"and every vertex, the largest vertex error {max(r['max_vertex_error'] for r in rows):.4g}).",
            "",
            "| surface | precision | " + " | ".join(f"case {k + 1}" for k in range(4)) + " |",
            "|---|---|---|---|---|---|",
        ]
        for name in TABLE_POINTS:
            for p in sorted({r["precision"] for r in rows if r["surface"] == name}, reverse=True):
                cells = [
                    f"{r['seconds']:.2f} s, {r['triangles']:,} (Nseg {r['nseg'][0]}x{r['nseg'][1]})"
                    for r in rows
                    if r["surface"] == name and r["precision"] == p
                ]
                lines.append(f"| {name} | {p:g} | " + " | ".join(cells) + " |")
    if "fresh" in res:
        f = res["fresh"]
        lines += [
            "",
            "Fresh clone, fresh venv, no pip cache: `pip install .` "
            f"{f['install_s']:.0f} s; the README's example: first run {f['first_run_s']:.2f} s, second "
            f"{f['second_run_s']:.2f} s (later runs, median of 3: {f['later_runs_median_s']:.2f} s); "
            f"a first `scanmesh check` {f['check_first_s']:.2f} s.",
        ]
    return "\n".join(lines) + "\n"


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "delatin":
        raster, err, pixel, out = sys.argv[2:6]
        return delatin(raster, float(err), float(pixel), out)
    if len(sys.argv) > 1 and sys.argv[1] == "floor":
        return floor(sys.argv[2])
    if len(sys.argv) > 1 and sys.argv[1] == "tables":
        return tables(sys.argv[2])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fresh", action="store_true", help="also time a fresh install and the README's example")
    ap.add_argument("--scale", action="store_true", help="also `first` 13.9 M: .npy against its floor, .xyz and .laz")
    ap.add_argument("--tables", action="store_true", help="also every case of the paper's Tables 3, 7 and 9")
    ap.add_argument("--busy", action="store_true", help="also with one core busy: as it runs against one thread")
    ap.add_argument("--only-extra", action="store_true", help="skip the DEM rows (keep the last ones)")
    args = ap.parse_args()
    import compileall
    import importlib.util
    import platform

    # the package's bytecode made first, as `pip install .` makes it for a user's install: a checkout
    # under PYTHONDONTWRITEBYTECODE otherwise compiles every module on every command (about 35 ms)
    for where in importlib.util.find_spec("scanmesh").submodule_search_locations:
        compileall.compile_dir(where, quiet=1)

    res = dict(
        when=time.strftime("%Y-%m-%d %H:%M"), machine=f"{os.cpu_count()} cores, Python {platform.python_version()}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        if args.only_extra and os.path.exists(os.path.join(OUT, "results.json")):
            with open(os.path.join(OUT, "results.json")) as fh:
                last = json.load(fh)
            res.update({k: v for k, v in last.items() if k in ("dem", "fresh", "scale", "tables", "busy")})
        else:
            res["dem"] = dem_rows(tmp)
        if args.scale:
            res["scale"] = scale_rows(tmp)
        if args.tables:
            res["tables"] = table_rows()
        if args.busy:
            res["busy"] = busy_rows(tmp)
        if args.fresh:
            res["fresh"] = fresh_rows(tmp)
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, "results.json"), "w") as fh:
        json.dump(res, fh, indent=1)
    with open(os.path.join(OUT, "REPORT.md"), "w") as fh:
        fh.write(report(res))
    print(report(res))


if __name__ == "__main__":
    main()
