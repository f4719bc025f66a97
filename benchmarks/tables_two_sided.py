"""The paper's 36 cases (Tables 3, 7 and 9, at the paper's point counts) on both sides, measured by
the SciPy reference of the tests (``tests/surface_reference.py``) apart from the mesher and from
``scanmesh check``.

    python benchmarks/tables_two_sided.py            # every case (about 15 minutes)
    python benchmarks/tables_two_sided.py --only mask

Each case is meshed in process as ``speed.py --tables`` meshes it; then every covered point against
the mesh (the referee's ``check_mesh``), every vertex against SciPy's Delaunay interpolant of the
points inside the data's domain and against its own facets' points' z range outside it, and the
islands of one or two triangles. Writes ``results/two_sided/TABLES.md``; exit 1 when a case is over.
"""

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, HERE)

import scanmesh  # noqa: E402
from paper import PAPER  # noqa: E402
from run import cloud_for  # noqa: E402
from scanmesh.referee.check import check_mesh, weld  # noqa: E402
from speed import CACHE, TABLE_POINTS  # noqa: E402
from two_sided import measure  # noqa: E402


def one(cloud, p, nseg, params):
    """One case meshed in process; the points over by the referee, the vertex side as two_sided.py
    measures it."""
    r = scanmesh.triangulate(cloud, precision=p, nseg=nseg, **params)
    facets = r.facets()
    verts, tri = weld(facets)
    m = measure(verts, tri, cloud, {}, p, r.stats.origin)
    return dict(m, triangles=len(tri), points_over=int(check_mesh(facets, cloud, p)["points_over_precision"]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(TABLE_POINTS), help="surfaces, comma-separated")
    args = ap.parse_args()
    head = "| surface | precision | Nseg | triangles | points over | vertices over (worst) | outside over |"
    lines = [head + " islands |"]
    lines.append("|---|---|---|---|---|---|---|---|")
    bad = 0
    for name in args.only.split(","):
        _, cloud = cloud_for(name, TABLE_POINTS[name], CACHE)
        spec = PAPER[name]
        for p in spec["precisions"]:
            for case in spec["cases"]:
                m = one(cloud, p, case, spec["params"])
                bad += m["points_over"] + m["over"] + m["outside_over"] + m["islands"]
                row = f"| {name} | {p} | {case[0]}x{case[1]} | {m['triangles']:,} | {m['points_over']} | "
                row += f"{m['over']} ({m['worst']:.4g}) | {m['outside_over']} | {m['islands']} |"
                lines.append(row)
                print(row, flush=True)
    text = "# The paper's 36 cases, both sides, by the SciPy reference\n\n" + "\n".join(lines) + "\n"
    os.makedirs(os.path.join(HERE, "results", "two_sided"), exist_ok=True)
    with open(os.path.join(HERE, "results", "two_sided", "TABLES.md"), "w") as fh:
        fh.write(text)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
