"""What the light mesh saves in CAM: OpenCAMLib finishing time over our mesh, the regular grid and a peer.

    python benchmarks/toolpath.py [--points 1e6] [--precisions 0.05,0.01,0.005] [--stepover 0.5] [--out DIR]

For each precision, on the `first` surface (89 x 40 mm): our mesh (Nseg
20x10), the smallest regular grid the referee finds within the same
precision, and the greedy-insertion peer driven to it; each gets the same
ball-end finishing pass (3 mm ball, parallel-x, adaptive drop-cutter at 0.1
mm sampling), timed.  The path on each mesh is compared with the path on the
fine regular grid along the same lines (fixed 0.2 mm sampling), where the
cutter stands wholly over the mesh: the deviation a machinist gets from the
lighter mesh.  Writes DIR/toolpath.json and a Markdown table on stdout.
"""

import argparse
import json
import os
import time

import numpy as np

import scanmesh
from scanmesh.referee.check import check_mesh, weld
from scanmesh.referee.locate import locate
from scanmesh.tools import gcode
from scanmesh.tools import toolpath as tp
from scanmesh.tools.samples import sample

HERE = os.path.dirname(os.path.abspath(__file__))

from peers import greedy_insertion
from run import smallest_regular


def supported(vertices, triangles, xy, radius):
    """Cutter positions whose whole footprint lies over the mesh."""
    ok = np.ones(len(xy), bool)
    for r in (0.0, 0.5 * radius, radius):
        for a in np.linspace(0, 2 * np.pi, 16 if r else 1, endpoint=False):
            q = np.column_stack([xy[:, 0] + r * np.cos(a), xy[:, 1] + r * np.sin(a), np.zeros(len(xy))])
            ok &= locate(vertices, triangles, q)[0] >= 0
    return ok


def finishing_row(label, facets, opts, reference, lines):
    """Time the finishing pass over the facets; compare with the reference surface along ``lines``."""
    t = time.perf_counter()
    surface = tp.Surface(facets, opts.tool)
    passes = tp.finishing(surface, opts)
    seconds = time.perf_counter() - t
    prog = gcode.gcode(tp.machinable(surface, passes, 0.0), opts, float(surface.hi[2]) + 6.0, label)
    verts, tri = weld(facets)
    worst = 0.0
    for p0, p1 in lines:
        a = surface.drop_line(p0, p1, 0.2, adaptive=False)
        b = reference.drop_line(p0, p1, 0.2, adaptive=False)
        ok = supported(verts, tri, a[:, :2], 0.5 * opts.tool.diameter)
        if ok.any():
            worst = max(worst, float(np.abs(a[ok, 2] - b[ok, 2]).max()))
    return dict(
        mesh=label,
        triangles=int(len(facets)),
        cutter_locations=prog.cutter_locations,
        ocl_seconds=seconds,
        path_length=prog.cut_length + prog.plunge_length + prog.rapid_length,
        machining_minutes=prog.minutes,
        deviation_from_reference=worst,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=1e6)
    ap.add_argument("--precisions", default="0.05,0.01,0.005")
    ap.add_argument("--stepover", type=float, default=0.5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "toolpath"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    cloud = sample("first", int(args.points), seed=0)
    extent = np.ptp(cloud, axis=0)
    opts = tp.Options(tool=tp.parse_tool("ball:3"), stepover=args.stepover, sampling=0.1, roughing=False)
    fine = scanmesh.triangulate(cloud, precision=0.05, nseg=(400, 180), regular=True)
    fine_error = check_mesh(fine.facets(), cloud)["max_error"]
    reference = tp.Surface(fine.facets(), opts.tool)
    lines = [((0.0, y), (89.0, y)) for y in np.linspace(2.0, 38.0, 7)]
    rows = []
    for p in (float(v) for v in args.precisions.split(",")):
        ours = scanmesh.triangulate(cloud, precision=p, nseg=(20, 10))
        assert check_mesh(ours.facets(), cloud)["max_error"] <= p
        reg = smallest_regular(cloud, p, extent, {})
        regular = scanmesh.triangulate(cloud, precision=p, nseg=tuple(reg["nseg"]), regular=True)
        gv, gt = greedy_insertion(cloud, p)
        meshes = [("scanmesh", ours.facets()), (f"regular {reg['nseg'][0]}x{reg['nseg'][1]}", regular.facets())]
        meshes.append(("greedy insertion", gv[gt]))
        for label, facets in meshes:
            row = dict(precision=p, **finishing_row(label, facets, opts, reference, lines))
            rows.append(row)
            print(json.dumps(row), flush=True)
    result = dict(
        points=len(cloud),
        reference_triangles=len(fine.triangles),
        reference_error=fine_error,
        stepover=args.stepover,
        sampling=0.1,
        tool="ball:3",
        rows=rows,
    )
    with open(os.path.join(args.out, "toolpath.json"), "w") as fh:
        json.dump(result, fh, indent=1)
    print(f"\nReference: fine regular grid of {len(fine.triangles):,} triangles, max error {fine_error:.4f} mm.\n")
    print(
        "| precision | mesh | triangles | cutter locations | OpenCAMLib s | path length mm | machining min "
        "| deviation from reference mm |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['precision']} | {r['mesh']} | {r['triangles']:,} | {r['cutter_locations']:,} | "
            f"{r['ocl_seconds']:.1f} | {r['path_length']:,.0f} | {r['machining_minutes']:.1f} | "
            f"{r['deviation_from_reference']:.4f} |"
        )


if __name__ == "__main__":
    main()
