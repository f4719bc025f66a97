"""Both sides of the error on whole commands, measured apart from the mesher (the guarantee's table).

    python benchmarks/two_sided.py                 # the issue's cases, the 16 reference cases' clouds
    python benchmarks/two_sided.py --only fuji-2,autzen-ground
    python benchmarks/two_sided.py --list

Each case runs ``scanmesh triangulate`` as a user does, then ``scanmesh check`` on the written
file (the points against the mesh, and the mesh's vertices against the data's surface), and
measures the vertex side again with SciPy and matplotlib alone (``tests/surface_reference.py``:
SciPy's Delaunay of the kept points, or the raster's bilinear interpolant). Islands are
pieces of one or two triangles that touch the rest only at a vertex. Writes
``results/two_sided/REPORT.md`` and ``results.json``; exit 1 when a case is over on either side.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, HERE)

import surface_reference as ref  # noqa: E402
from reference import CASES as REFERENCE_CASES  # noqa: E402
from reference import cloud_path  # noqa: E402

OUT = os.path.join(HERE, "results", "two_sided")
FUJI = "fuji-terrain-rgb/fuji.png"
# (name, cloud, options): the table first, then the reference cases not in it
CASES = [
    ("fuji-30", FUJI, "--precision 30 --pixel-size 30"),
    ("fuji-10", FUJI, "--precision 10 --pixel-size 30"),
    ("fuji-5", FUJI, "--precision 5 --pixel-size 30"),
    ("fuji-2", FUJI, "--precision 2 --pixel-size 30"),
    ("autzen-ground", "autzen-trim/autzen_trim.laz", "--precision 0.5 --classes 2"),
    ("hexbin-ground", "pdal-hexbin-crop/hexbin-crop.las", "--precision 0.25 --classes 2"),
    ("samp11-ground", "isprs-samp11/samp11-utm-ground.pcd", "--precision 0.5 --top-surface"),
    ("second-200k", "sample:second:200000", "--precision 0.05"),
    ("first-1m", "sample:first:1000000", "--precision 0.01"),
    ("pysheds-dem", "pysheds-dem/dem.tif", "--precision 1"),
]
CASES += [c for c in REFERENCE_CASES if c[0] not in {n for n, _, _ in CASES}]


BUILD = {}  # --build: the PYTHONPATH of another scanmesh to run (main's, for the table's "before")


def scanmesh(*args):
    return [sys.executable, "-m", "scanmesh.cli", *map(str, args)]


def _env():
    env = dict(os.environ)
    if BUILD.get("path"):
        env["PYTHONPATH"] = BUILD["path"]
    return env


def kept_cloud(cloud, options, removed):
    """The points the mesh answers to: the cloud read and conditioned as check reads it, less the
    points triangulate named and removed; and the raster grid when the cloud is a raster."""
    from scanmesh.cli import Parser
    from scanmesh.cli.args import add_check, condition_options, load_options
    from scanmesh.io.load import load
    from scanmesh.stages import condition

    parser = Parser(prog="scanmesh")
    add_check(parser.add_subparsers(dest="command", parser_class=Parser))
    args = parser.parse_args(["check", "m.stl", cloud, *options.split()])
    pts, meta = load(cloud, **load_options(args))
    pts, _ = condition.apply(pts, condition_options(args))
    if removed is not None and os.path.exists(removed):
        gone = np.load(removed)
        if len(gone):
            drop = np.isin(pts.view([("", pts.dtype)] * 3).ravel(), gone.view([("", gone.dtype)] * 3).ravel())
            pts = pts[~drop]
    return pts, meta


def raster_grid(pts, meta):
    """(z grid with NaN for nodata, x0, y0, sx, sy) rebuilt from a raster's pixel-centre points."""
    sx, sy = meta["pixel_size"]
    x0, y0 = pts[:, 0].min(), pts[:, 1].min()
    col = np.rint((pts[:, 0] - x0) / sx).astype(int)
    row = np.rint((pts[:, 1] - y0) / sy).astype(int)
    z = np.full((row.max() + 1, col.max() + 1), np.nan)
    z[row.max() - row, col] = pts[:, 2]
    return z, x0, y0, sx, sy


def measure(verts, tri, pts, meta, precision, origin):
    """The vertex side of one mesh: gaps inside the domain, the star rule outside, islands."""
    if "raster_shape" in meta:
        gap = ref.raster_gap(verts, *raster_grid(pts, meta))
    else:
        gap = ref.cloud_gap(verts, pts)
    inside = np.isfinite(gap)
    star = ref.star_range_gap(verts, tri, pts, ~inside, origin)
    zmax = float(np.abs(verts[:, 2]).max())
    islands, pieces = ref.islands(tri)
    g = gap[inside]
    return dict(
        vertices=int(len(verts)),
        measured=int(inside.sum()),
        over=int(ref.over(gap, precision, zmax).sum()),
        worst=float(g.max()) if len(g) else 0.0,
        p99=float(np.percentile(g, 99)) if len(g) else 0.0,
        outside=int((~inside).sum()),
        outside_over=int(ref.over(star, precision, zmax).sum()),
        outside_worst=float(np.nanmax(star)) if np.isfinite(star).any() else 0.0,
        islands=islands,
        pieces=pieces,
    )


def run_case(name, spec, options, folder):
    cloud, _ = cloud_path(spec)
    if cloud is None:
        return None
    out, js, cj = (os.path.join(folder, f) for f in ("m.stl", "m.json", "c.json"))
    t0 = time.perf_counter()
    tri_run = subprocess.run(
        scanmesh("triangulate", cloud, "-o", out, "--json", js, "--quiet", *options.split()), env=_env()
    )
    seconds = time.perf_counter() - t0
    if not os.path.exists(out):
        return dict(name=name, exit=tri_run.returncode, written=False)
    meta = json.load(open(js))
    precision = meta["precision"]
    check_opts = [o for o in options.split() if o not in ("--regular",)]
    check_opts = _check_options(check_opts)
    chk = subprocess.run(scanmesh("check", out, cloud, "--json", cj, "--quiet", *check_opts))
    report = json.load(open(cj))
    from scanmesh.io.meshes import mesh_with_origin
    from scanmesh.referee.check import weld

    facets = mesh_with_origin(out)[0]
    verts, tri = weld(facets)
    pts, cmeta = kept_cloud(cloud, " ".join(check_opts), os.path.splitext(js)[0] + ".removed.npy")
    row = dict(name=name, options=options, exit=tri_run.returncode, check_exit=chk.returncode, seconds=seconds)
    row.update(triangles=meta["triangles"], precision=precision, error=report["max_error"])
    row.update(covered=report["covered_fraction"], check_vertex_error=report.get("max_vertex_error"))
    row.update(seconds_check=report.get("seconds"))
    row.update(check_vertices_over=report.get("vertices_over"))
    row.update(measure(verts, tri, pts, cmeta, precision, meta.get("origin", (0, 0, 0))))
    return row


def _check_options(opts):
    """triangulate's options that check takes too (the reading and the conditioning, the precision)."""
    keep = ("--precision", "--classes", "--returns", "--pixel-size", "--dem-encoding", "--up")
    flags = ("--top-surface", "--remove-outliers", "--dedupe")
    out, i = [], 0
    while i < len(opts):
        o = opts[i]
        name = o.split("=")[0]
        if name in flags:
            out.append(o)
        elif name in keep:
            out += [o] if "=" in o else [o, opts[i + 1]]
            i += 0 if "=" in o else 1
        elif not o.startswith("--") or "=" in o:
            pass
        elif i + 1 < len(opts) and not opts[i + 1].startswith("--"):
            i += 1
        i += 1
    return out


def report_md(rows):
    lines = [
        "| case | triangles | exit / check | error | vertices measured | over | worst | 99th pct "
        "| outside the domain (over) | islands | pieces |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r.get("written", True):
            lines.append(f"| {r['name']} | not written (exit {r['exit']}) | | | | | | | | | |")
            continue
        lines.append(
            f"| {r['name']} | {r['triangles']:,} | {r['exit']} / {r['check_exit']} | {r['error']:.4g} "
            f"| {r['measured']:,} | {r['over']} | {r['worst']:.3g} | {r['p99']:.3g} "
            f"| {r['outside']} ({r['outside_over']}) | {r['islands']} | {r['pieces']} |"
        )
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated case names")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--max-points", type=int, default=2_000_000, help="skip synthetic clouds larger than this")
    ap.add_argument("--build", default=None, help="PYTHONPATH of another scanmesh build to triangulate with")
    ap.add_argument("--tag", default="", help="a suffix for the report's files")
    args = ap.parse_args()
    if args.list:
        print("\n".join(f"{n:20s} {s} {o}" for n, s, o in CASES))
        return 0
    only = set(args.only.split(",")) if args.only else None
    BUILD["path"] = args.build
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name, spec, options in CASES:
            if (only and name not in only) or (
                spec.startswith("sample:") and int(spec.split(":")[2]) > args.max_points
            ):
                continue
            row = run_case(name, spec, options, folder)
            if row is None:
                print(f"{name:18s} skipped: not in ../shared/data")
                continue
            rows.append(row)
            print(report_md([row]).splitlines()[-1], flush=True)
    os.makedirs(OUT, exist_ok=True)
    tag = args.tag or ("" if only is None else "-partial")
    with open(os.path.join(OUT, f"results{tag}.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    with open(os.path.join(OUT, f"REPORT{tag}.md"), "w") as fh:
        fh.write(report_md(rows))
    bad = [r for r in rows if not r.get("written", True) or r["over"] or r["outside_over"] or r["islands"]]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
