"""What the two-sided guarantee costs: triangles before and after against the best peer.

    python benchmarks/cost.py                  # every case of two_sided.py's before and after tables
    python benchmarks/cost.py --only fuji-2

Reads ``results/two_sided/results-before.json`` (main, one-sided) and ``results-after.json``
(two_sided.py on this build), and runs the peer on the same data: pydelatin on a raster's own
pixels (``Delatin(max_error=P)``, whose vertices are pixels, so both sides hold), and
``peers.greedy_insertion`` on a cloud as ``check`` reads it (its vertices are data points at their
own heights), each checked by ``check_mesh``. Clouds over ``--max-points`` are left out (the
greedy peer's scipy passes). Writes ``results/two_sided/COST.md`` and ``cost.json``.
"""

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from peers import greedy_insertion  # noqa: E402
from two_sided import CASES, OUT, _check_options, cloud_path, kept_cloud, raster_grid  # noqa: E402


def pydelatin_peer(pts, meta, precision):
    from pydelatin import Delatin

    z, x0, y0, sx, sy = raster_grid(pts, meta)
    tin = Delatin(np.nan_to_num(z, nan=np.nanmin(z)).astype(np.float32), max_error=precision)
    v = tin.vertices.astype(np.float64)
    xyz = np.column_stack([x0 + v[:, 0] * sx, y0 + v[:, 1] * sy, v[:, 2]])  # its y runs up from y0
    return "pydelatin", xyz, tin.triangles.astype(np.int64)


def greedy_peer(pts, precision):
    v, tri = greedy_insertion(pts, precision)
    return "greedy insertion", v, tri


def peer_row(name, spec, options, max_points):
    from scanmesh.referee.check import check_mesh

    cloud, _ = cloud_path(spec)
    if cloud is None:
        return None
    opts = " ".join(_check_options(options.split()))
    pts, meta = kept_cloud(cloud, opts, None)
    precision = float(options.split("--precision")[1].split()[0]) if "--precision" in options else None
    if precision is None or (len(pts) > max_points and "raster_shape" not in meta):
        return None
    if "raster_shape" in meta:
        peer, v, tri = pydelatin_peer(pts, meta, precision)
    else:
        peer, v, tri = greedy_peer(pts, precision)
    xyz = v[tri]
    up = np.cross(xyz[:, 1] - xyz[:, 0], xyz[:, 2] - xyz[:, 0])[:, 2] < 0
    xyz[up] = xyz[up][:, ::-1]
    c = check_mesh(xyz, pts, precision=precision)
    return dict(name=name, peer=peer, peer_triangles=int(len(tri)), peer_error=c["max_error"])


def table(rows):
    lines = [
        "| case | before (main) | after | change | peer | peer's triangles | after / peer |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        change = 100.0 * (r["after"] / r["before"] - 1.0)
        peer = (
            f"{r['peer']} | {r['peer_triangles']:,} | {r['after'] / r['peer_triangles']:.2f}"
            if r.get("peer")
            else "not run | | "
        )
        lines.append(f"| {r['name']} | {r['before']:,} | {r['after']:,} | {change:+.1f}% | {peer} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None)
    ap.add_argument("--max-points", type=int, default=1_100_000)
    a = ap.parse_args()
    before = {r["name"]: r for r in json.load(open(os.path.join(OUT, "results-before.json")))}
    after = {r["name"]: r for r in json.load(open(os.path.join(OUT, "results-after.json")))}
    only = set(a.only.split(",")) if a.only else None
    rows = []
    for name, spec, options in CASES:
        if (only and name not in only) or name not in after or name not in before:
            continue
        if "--method paper" in options or "--regular" in options or name == "pysheds-dem":
            continue  # pysheds' DEM is now meshed in metres, not degrees: no before to compare
        row = dict(name=name, before=before[name]["triangles"], after=after[name]["triangles"])
        row.update(peer_row(name, spec, options, a.max_points) or {})
        print(json.dumps(row), file=sys.stderr, flush=True)
        rows.append(row)
    with open(os.path.join(OUT, "cost.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    with open(os.path.join(OUT, "COST.md"), "w") as fh:
        fh.write(table(rows))
    print(table(rows))
    worst = max((r["after"] / r["peer_triangles"] for r in rows if r.get("peer")), default=0.0)
    return 0 if worst <= 0.75 else 1


if __name__ == "__main__":
    sys.exit(main())
