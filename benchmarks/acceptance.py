"""Issue 2's acceptance run, measured on the written STL by `scanmesh check`.

    python benchmarks/acceptance.py [--points 4e6] [--out DIR]

For each precision: triangulate the `first` surface (Nseg 20x10), check the
STL against the cloud, then search the smallest regular grid (Nseg
proportional to the 89 x 40 aspect, --regular) whose checked error meets the
same precision, and report the triangle ratio.  Then the 1 M point, 0.005 mm
case.  Prints a Markdown table.
"""

import argparse
import time

import numpy as np

import scanmesh
from run import smallest_regular  # the same search the benchmark tables use
from scanmesh.referee.check import check_mesh
from scanmesh.tools.samples import sample


def checked(result, cloud, precision):
    return check_mesh(result.facets(), cloud, precision=precision)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=float, default=4e6)
    ap.add_argument("--small", type=float, default=1e6)
    args = ap.parse_args()
    cloud = sample("first", int(args.points), seed=0)
    scanmesh.triangulate(cloud[:10000], precision=0.05, nseg=(2, 2))  # compile outside the timings
    print(
        "| points | precision | triangles | checked max error | covered | valid | seconds "
        "| regular grid meeting it | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for p in (0.05, 0.01, 0.005):
        t = time.perf_counter()
        r = scanmesh.triangulate(cloud, precision=p, nseg=(20, 10))
        sec = time.perf_counter() - t
        c = checked(r, cloud, p)
        reg = smallest_regular(cloud, p, np.ptp(cloud, axis=0), {})
        ratio = r.stats.triangles / reg["triangles"] if reg else float("nan")
        reg_txt = f"{reg['nseg'][0]}x{reg['nseg'][1]}: {reg['triangles']}" if reg else "none up to 2048"
        print(
            f"| {len(cloud):,} | {p} | {c['triangles']:,} | {c['max_error']:.6f} | {100 * c['covered_fraction']:.3f}% "
            f"| {c['valid']} (overlaps {c['overlaps']}, T {c['t_junctions']}, down {c['downward_facets']}) "
            f"| {sec:.2f} | {reg_txt} | {100 * ratio:.1f}% |",
            flush=True,
        )
    small = sample("first", int(args.small), seed=0)
    t = time.perf_counter()
    r = scanmesh.triangulate(small, precision=0.005, nseg=(20, 10))
    sec = time.perf_counter() - t
    c = checked(r, small, 0.005)
    s = r.stats
    print(
        f"\n{len(small):,} points at 0.005: {sec:.2f} s, {c['triangles']:,} triangles, checked max error "
        f"{c['max_error']:.6f}, covered {100 * c['covered_fraction']:.3f}%, valid {c['valid']}; "
        f"reported unreachable: {s.unreachable_triangles} triangles ({s.unreachable_points} points), "
        f"max {s.unreachable_max_error:.6f}"
    )


if __name__ == "__main__":
    main()
