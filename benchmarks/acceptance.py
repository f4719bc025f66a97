"""Issue 2's acceptance run, measured on the written STL by `scanmesh check`.

    python benchmarks/acceptance.py [--points 4e6] [--out DIR]

For each precision: triangulate the `first` surface (Nseg 20x10), check the
STL against the cloud, then search the smallest regular grid (Nseg
proportional to the 89 x 40 aspect, --regular) whose checked error meets the
same precision, and report the triangle ratio.  Then the 1 M point, 0.005 mm
case.  Prints a Markdown table.
"""

import argparse
import os
import tempfile
import time

import numpy as np

import scanmesh
from scanmesh.check import check_mesh
from scanmesh.samples import sample


def checked(result, cloud, precision):
    facets = result.vertices[result.triangles] + np.asarray(result.stats.origin)
    return check_mesh(facets, cloud, precision=precision)


def smallest_regular(cloud, precision, aspect=89.0 / 40.0):
    """Smallest k with Nseg = (round(aspect k), k) whose regular grid meets precision."""
    def ok(k):
        nseg = (max(1, round(aspect * k)), k)
        r = scanmesh.triangulate(cloud, precision=precision, nseg=nseg, regular=True)
        c = checked(r, cloud, precision)
        return c["max_error"] <= precision and c["valid"], r.stats.triangles, nseg

    lo, hi = 1, 8
    while not ok(hi)[0]:
        lo, hi = hi, hi * 2
        if hi > 4096:
            return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid)[0]:
            hi = mid
        else:
            lo = mid
    return ok(hi)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=float, default=4e6)
    ap.add_argument("--small", type=float, default=1e6)
    args = ap.parse_args()
    rows = []
    cloud = sample("first", int(args.points), seed=0)
    scanmesh.triangulate(cloud[:10000], precision=0.05, nseg=(2, 2))  # compile outside the timings
    print(f"| points | precision | triangles | checked max error | covered | valid | seconds | regular grid meeting it | ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for p in (0.05, 0.01, 0.005):
        t = time.perf_counter()
        r = scanmesh.triangulate(cloud, precision=p, nseg=(20, 10))
        sec = time.perf_counter() - t
        c = checked(r, cloud, p)
        reg = smallest_regular(cloud, p)
        ratio = r.stats.triangles / reg[1] if reg else float("nan")
        reg_txt = f"{reg[2][0]}x{reg[2][1]}: {reg[1]}" if reg else "none up to 4096"
        print(f"| {len(cloud):,} | {p} | {c['triangles']:,} | {c['max_error']:.6f} | {100 * c['covered_fraction']:.3f}% "
              f"| {c['valid']} (overlaps {c['overlaps']}, T {c['t_junctions']}, down {c['downward_facets']}) "
              f"| {sec:.2f} | {reg_txt} | {100 * ratio:.1f}% |", flush=True)
    small = sample("first", int(args.small), seed=0)
    t = time.perf_counter()
    r = scanmesh.triangulate(small, precision=0.005, nseg=(20, 10))
    sec = time.perf_counter() - t
    c = checked(r, small, 0.005)
    s = r.stats
    print(f"\n{len(small):,} points at 0.005: {sec:.2f} s, {c['triangles']:,} triangles, checked max error "
          f"{c['max_error']:.6f}, covered {100 * c['covered_fraction']:.3f}%, valid {c['valid']}; "
          f"reported unreachable: {s.unreachable_triangles} triangles ({s.unreachable_points} points), "
          f"max {s.unreachable_max_error:.6f}")


if __name__ == "__main__":
    main()
