"""The gap between the mesh and the data's surface where their edges cross (docs/method.md,
"Crossings"), measured apart from the mesher: SciPy's Delaunay of the kept points (centred), every
edge of it at most 3 spacings long against every mesh edge it crosses.

    python benchmarks/crossings.py                    # the shared LiDAR clouds, the mug, `second` 200 k
    python benchmarks/crossings.py --build /tmp/main/src --tag=-before

At a crossing, the data's height is the blend along its edge, the mesh's the blend along its own;
a crossing is over when they differ by more than the precision. Writes
``results/two_sided/CROSSINGS{tag}.md``.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import surface_reference as ref  # noqa: E402
from two_sided import OUT, _check_options, cloud_path, kept_cloud  # noqa: E402

CASES = [
    ("autzen-ground", "autzen-trim/autzen_trim.laz", "--precision 0.5 --classes 2"),
    ("hexbin-ground", "pdal-hexbin-crop/hexbin-crop.las", "--precision 0.25 --classes 2"),
    ("samp11-ground", "isprs-samp11/samp11-utm-ground.pcd", "--precision 0.5 --top-surface"),
    ("second-200k", "sample:second:200000", "--precision 0.05"),
    ("mug", "pcl-mug-stereo/table_scene_mug_stereo_textured.pcd", "--precision 0.005 --up=-z --top-surface"),
]


def edges(tri):
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def grid_of(a, b, x0, y0, h):
    """Each segment's range of grid cells (lo, hi) on a grid of pitch h."""
    lo = np.floor((np.minimum(a, b) - [x0, y0]) / h).astype(int)
    hi = np.floor((np.maximum(a, b) - [x0, y0]) / h).astype(int)
    return lo, hi


def crossings(verts, tri, pts, spacing, precision):
    """(crossings, over the precision, the largest gap) of the data's short Delaunay edges with the
    mesh's edges."""
    from scipy.spatial import Delaunay

    c = 0.5 * (pts[:, :2].min(axis=0) + pts[:, :2].max(axis=0))
    p, v = pts[:, :2] - c, verts[:, :2] - c
    de = edges(Delaunay(p).simplices)
    de = de[np.hypot(*(p[de[:, 0]] - p[de[:, 1]]).T) <= 3 * spacing]
    me = edges(tri)
    h = 3 * spacing
    x0, y0 = v.min(axis=0) - h
    cells = {}
    for k, (lo, hi) in enumerate(zip(*grid_of(v[me[:, 0]], v[me[:, 1]], x0, y0, h), strict=True)):
        for i in range(lo[0], hi[0] + 1):
            for j in range(lo[1], hi[1] + 1):
                cells.setdefault((i, j), []).append(k)
    count, over, worst = 0, 0, 0.0
    for k, (lo, hi) in enumerate(zip(*grid_of(p[de[:, 0]], p[de[:, 1]], x0, y0, h), strict=True)):
        cand = {m for i in range(lo[0], hi[0] + 1) for j in range(lo[1], hi[1] + 1) for m in cells.get((i, j), ())}
        if cand:
            g = gaps(p, pts[:, 2], de[k], v, verts[:, 2], me[sorted(cand)])
            count, over = count + len(g), over + int((g > precision * (1 + 1e-6)).sum())
            worst = max(worst, float(g.max())) if len(g) else worst
    return count, over, worst


def gaps(p, pz, d, v, vz, m):
    """|data - mesh| where the data edge d crosses each mesh edge of m (their insides only)."""
    a, r = p[d[0]], p[d[1]] - p[d[0]]
    u, q = v[m[:, 0]], v[m[:, 1]] - v[m[:, 0]]
    den = r[0] * q[:, 1] - r[1] * q[:, 0]
    ok = np.abs(den) > 1e-15
    t = ((u[:, 0] - a[0]) * q[:, 1] - (u[:, 1] - a[1]) * q[:, 0]) / np.where(ok, den, 1.0)
    s = ((u[:, 0] - a[0]) * r[1] - (u[:, 1] - a[1]) * r[0]) / np.where(ok, den, 1.0)
    hit = ok & (t > 1e-9) & (t < 1 - 1e-9) & (s > 1e-9) & (s < 1 - 1e-9)
    t, s, m = t[hit], s[hit], m[hit]
    data = pz[d[0]] + t * (pz[d[1]] - pz[d[0]])
    mesh = vz[m[:, 0]] + s * (vz[m[:, 1]] - vz[m[:, 0]])
    return np.abs(data - mesh)


def run_case(name, spec, options, folder, env):
    from scanmesh.io.meshes import mesh_with_origin
    from scanmesh.referee.check import weld

    cloud, _ = cloud_path(spec)
    if cloud is None:
        return None
    out, js = os.path.join(folder, "m.stl"), os.path.join(folder, "m.json")
    cmd = [sys.executable, "-m", "scanmesh.cli", "triangulate", cloud, "-o", out, "--json", js, "--quiet"]
    subprocess.run([*cmd, *options.split()], env=env, check=True)
    v, t = weld(mesh_with_origin(out)[0])
    pts, _ = kept_cloud(cloud, " ".join(_check_options(options.split())), os.path.join(folder, "m.removed.npy"))
    precision = json.load(open(js))["precision"]
    n, over, worst = crossings(v, t, pts, ref.bbox_spacing(pts[:, :2]), precision)
    return dict(name=name, triangles=int(len(t)), crossings=n, over=over, worst=worst, precision=precision)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default=None, help="PYTHONPATH of another scanmesh build to triangulate with")
    ap.add_argument("--tag", default="")
    a = ap.parse_args()
    env = dict(os.environ, **({"PYTHONPATH": a.build} if a.build else {}))
    lines = ["| case | triangles | crossings | over the precision | largest gap (precision) |", "|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as folder:
        for name, spec, options in CASES:
            r = run_case(name, spec, options, folder, env)
            if r is not None:
                print(json.dumps(r), file=sys.stderr, flush=True)
                lines.append(
                    f"| {name} | {r['triangles']:,} | {r['crossings']:,} | {r['over']:,} "
                    f"| {r['worst']:.3g} ({r['precision']:g}) |"
                )
    with open(os.path.join(OUT, f"CROSSINGS{a.tag}.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
