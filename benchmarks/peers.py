"""Peers to compare scanmesh with, each driven to a given max error on the points.

greedy_insertion: the plain greedy Delaunay insertion (Garland-Heckbert's
"drop" heuristic, what hmm and pydelatin do on rasters) on scattered points:
start from the four corners of the XY bounding box, then, pass after pass,
insert into every Delaunay triangle the point of its own that is farthest
from the interpolating TIN, until every point is within the precision.  Every
vertex is a data point at its own height (the TIN interpolates).  Inserting
one point per triangle per pass (rather than one point per step) is the usual
batch form; it needs a few more vertices than the strictly sequential one.

    python benchmarks/peers.py CLOUD --precision P [--classes 2] [--top-surface] [--up=-z]
"""

import argparse
import sys
import time

import numpy as np
from scipy.spatial import Delaunay


def tin_errors(tri, vz, xy, z):
    """Signed z - TIN(x, y) of every point, and the simplex each point falls in."""
    simplex = tri.find_simplex(xy)
    inside = simplex >= 0
    s = np.where(inside, simplex, 0)
    trans = tri.transform[s]
    bary2 = np.einsum("nij,nj->ni", trans[:, :2], xy - trans[:, 2])
    bary = np.column_stack([bary2, 1.0 - bary2.sum(axis=1)])
    zi = np.einsum("ni,ni->n", bary, vz[tri.simplices[s]])
    err = np.where(inside, z - zi, np.inf)
    return err, simplex


def greedy_insertion(cloud, precision, max_passes=500):
    """(vertices (V, 3), triangles (T, 3)) of a greedy insertion TIN within ``precision`` of every point.

    The corners of the bounding box get the heights of their nearest points;
    every other vertex is a data point.
    """
    xy = cloud[:, :2] - cloud[:, :2].mean(axis=0)
    z = cloud[:, 2]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    nearest = [int(np.argmin(((xy - c) ** 2).sum(axis=1))) for c in corners]
    vxy = corners.copy()
    vz = z[nearest].astype(np.float64)
    used = np.zeros(len(z), bool)  # points that are vertices
    for _ in range(max_passes):
        tri = Delaunay(vxy)
        err, simplex = tin_errors(tri, vz, xy, z)
        bad = (np.abs(err) > precision) & ~used
        if not bad.any():
            break
        # the worst point of each triangle
        idx = np.flatnonzero(bad)
        order = np.lexsort((-np.abs(err[idx]), simplex[idx]))
        idx = idx[order]
        first = np.r_[True, simplex[idx][1:] != simplex[idx][:-1]]
        pick = idx[first]
        vxy = np.vstack([vxy, xy[pick]])
        vz = np.concatenate([vz, z[pick]])
        used[pick] = True
    tri = Delaunay(vxy)
    vertices = np.column_stack([vxy + cloud[:, :2].mean(axis=0), vz])
    return vertices, tri.simplices.astype(np.int64)


def main(argv=None):
    from scanmesh.io.load import load
    from scanmesh.referee.check import check_mesh
    from scanmesh.stages import condition

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cloud")
    ap.add_argument("--precision", type=float, required=True)
    ap.add_argument("--classes", default=None)
    ap.add_argument("--pixel-size", type=float, default=None)
    ap.add_argument("--up", default="+z")
    ap.add_argument("--top-surface", action="store_true")
    ap.add_argument("--dedupe", action="store_true")
    a = ap.parse_args(argv)
    classes = [int(c) for c in a.classes.split(",")] if a.classes else None
    pts, _ = load(a.cloud, classes=classes, pixel_size=a.pixel_size)
    pts, _ = condition.drop_nonfinite(condition.to_up(pts, a.up))
    if a.dedupe:
        pts, _ = condition.collapse_duplicates(pts)
    if a.top_surface:
        pts, _ = condition.top_surface(pts)
        pts, _ = condition.drop_same_xy(pts, a.precision)
    t = time.perf_counter()
    v, tri = greedy_insertion(pts, a.precision)
    sec = time.perf_counter() - t
    c = check_mesh(v[tri], pts, precision=a.precision)
    print(
        f"greedy insertion: {c['triangles']} triangles, max error {c['max_error']:.6g}, covered "
        f"{100 * c['covered_fraction']:.3f}%, valid {c['valid']}, {sec:.1f} s"
    )
    return 0 if c["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
