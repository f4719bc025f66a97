"""`scanmesh check`: an independent referee of any mesh against its cloud.

Nothing here uses the triangulation code: only the readers are shared.
The predicates (point in facet, orientation) are the referee's own copies,
on purpose: a bug in the mesher's ``trim.locate`` or ``moves`` must not be
able to hide itself.  The mesh is read from its file (``read_mesh``: STL
binary/ASCII, PLY, OBJ), its vertices welded by exact coordinates, and then
measured:

- counts: facets, unique vertices, boundary and non-manifold edges;
- accuracy: every point whose XY falls in a facet is located over a bucket
  grid (compiled, parallel) and its vertical distance to the facet's plane
  taken: max, RMS, the worst point, covered fraction, points over precision;
- validity: XY overlaps between facets, T-junctions, degenerate facets,
  facets facing down, stored normals that disagree with the vertex order;
- overreach: the share of mesh area over XY regions with no points;
- holes: the interior boundary loops (clockwise seen from +Z, as a hole in a
  counter-clockwise mesh runs), each with its area and width (4 area /
  perimeter: the diameter of a round hole).
"""

from __future__ import annotations

import os

import numpy as np

from ..core.tolerances import MESH_COORD_MAX, MIN_COVERED_FRACTION, NORMAL_DOT_MIN, OVERLAP_REL, TJUNCTION_REL
from ..errors import InputError, ScanmeshError
from ..io.load import read_cloud
from ..io.meshes import open_mesh, unit_factor
from .coverage import boundary_loops, bucket_points, error_summary, overreach
from .locate import facet_index, locate
from .surface import vertex_side
from .validity import count_overlaps, count_tjunctions
from .weld import weld


def facet_faults(v, tri, normals):
    """Edges and their uses, degenerate and downward facets, stored normals that disagree, XY areas."""
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    edges, uses = np.unique(e, axis=0, return_counts=True)
    repeated = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    f = v[tri]
    cross = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    area_xy = 0.5 * cross[:, 2]
    longest = np.max(np.linalg.norm(f - np.roll(f, 1, axis=1), axis=2), axis=1)
    degenerate = repeated | (np.abs(area_xy) <= 1e-12 * np.maximum(longest, 1e-300) ** 2)
    down = (~degenerate) & (area_xy < 0)
    normals_bad = 0
    if normals is not None:
        nlen = np.linalg.norm(normals, axis=1)
        unit = cross / np.maximum(np.linalg.norm(cross, axis=1), 1e-300)[:, None]
        has = (nlen > 0) & ~degenerate
        dots = np.einsum("ij,ij->i", normals[has] / nlen[has][:, None], unit[has])
        normals_bad = int((dots < NORMAL_DOT_MIN).sum())
    return dict(
        edges=edges,
        uses=uses,
        degenerate=int(degenerate.sum()),
        down=int(down.sum()),
        normals_bad=normals_bad,
        area_xy=float(np.abs(area_xy).sum()),
        area_3d=float(0.5 * np.linalg.norm(cross, axis=1).sum()),
    )


def check_mesh(
    facets: np.ndarray,
    cloud: np.ndarray,
    precision: float | None = None,
    normals: np.ndarray | None = None,
    min_covered: float = MIN_COVERED_FRACTION,
    raster: tuple | None = None,
    origin: tuple = (0.0, 0.0, 0.0),
    pinches: bool = False,
) -> dict:
    """Measure facets (T, 3, 3) against a cloud (N, 3); return a dict of figures.

    The mesh passes when it is valid (no overlap, T-junction, non-manifold,
    degenerate, downward or non-finite facet, no stored normal against its
    vertex order), covers at least ``min_covered`` of the points, and (with
    ``precision``) holds every covered point within it and every vertex within
    it of the data's own surface (referee/surface.py; ``raster``: the pixel size
    when the cloud is a raster's pixel centres, whose surface is bilinear; ``origin``: what the
    file's float32 coordinates were written relative to).
    """
    facets, cloud, normals, finite = _finite_inputs(facets, cloud, normals)
    # centred on the mesh: a stray point at 1e30 must not take the mesh's own precision away
    flat = facets.reshape(-1, 3)
    centre = 0.5 * (flat.min(axis=0) + flat.max(axis=0))
    verts, tri = weld(facets)
    v = verts - centre
    vx, vy = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
    faults = facet_faults(v, tri, normals)
    fi = facet_index(vx, vy, tri)
    owner, err = locate(v, tri, cloud, centre, fi)
    covered, worst, max_abs, sum_sq, over = error_summary(owner, err, np.inf if precision is None else precision)
    overlaps = _overlaps(vx, vy, tri, fi)
    vstart, vitems = bucket_points(vx, vy, fi.x0, fi.y0, fi.w, fi.nx, fi.ny)
    tj = int(count_tjunctions(vx, vy, faults["edges"], vstart, vitems, fi.x0, fi.y0, fi.w, fi.nx, fi.ny, TJUNCTION_REL))
    uses = faults["uses"]
    holes = sorted(boundary_loops(v, tri), key=lambda h: h[1])
    max_error = float(max_abs) if covered else 0.0
    valid = overlaps == 0 and tj == 0 and _faultless(faults, uses) and bool(finite.all())
    covered_fraction = covered / len(cloud)
    side = vertex_side(v, tri, cloud, centre, precision, raster, origin, pinches)
    return dict(
        **_counts(tri, verts, faults, uses),
        overlaps=overlaps,
        t_junctions=tj,
        points=int(len(cloud)),
        points_covered=covered,
        covered_fraction=covered_fraction,
        min_covered=min_covered,
        nonfinite_facets=int((~finite).sum()),
        max_error=max_error,
        rms_error=float(np.sqrt(sum_sq / covered)) if covered else 0.0,
        worst_point=[float(c) for c in cloud[worst]] if covered else None,
        worst_point_signed_error=float(err[worst]) if covered else 0.0,
        precision=precision,
        points_over_precision=int(over) if precision is not None else None,
        mesh_area=faults["area_xy"],
        mesh_area_3d=faults["area_3d"],
        overreach_fraction=overreach(v, tri, cloud, centre),
        holes=len(holes),
        hole_narrowest=holes[0][1] if holes else None,
        hole_sizes=[dict(area=a, width=w) for a, w, _ in holes[:20]],
        **side,
        valid=bool(valid),
        passed=bool(
            valid
            and covered_fraction >= min_covered
            and (precision is None or (max_error <= precision and side["vertices_over"] == 0))
        ),
    )


def _counts(tri, verts, faults, uses):
    """Facets, vertices and edges, and the faults of single facets."""
    return dict(
        triangles=int(len(tri)),
        vertices=int(len(verts)),
        edges=int(len(faults["edges"])),
        boundary_edges=int((uses == 1).sum()),
        non_manifold_edges=int((uses > 2).sum()),
        degenerate_facets=faults["degenerate"],
        downward_facets=faults["down"],
        normals_disagree=faults["normals_bad"],
    )


def _finite_inputs(facets, cloud, normals):
    """The facets and points with finite coordinates (a facet with NaN makes the mesh invalid: it is
    measured without them), the normals that go with them, and which facets were finite."""
    facets = np.asarray(facets, dtype=np.float64)
    cloud = np.asarray(cloud, dtype=np.float64)
    if facets.ndim != 3 or facets.shape[1:] != (3, 3) or len(facets) == 0:
        raise InputError("the mesh has no facets")
    finite = np.isfinite(facets).all(axis=(1, 2))
    if not finite.all():
        facets = facets[finite]
        normals = None if normals is None else normals[finite]
        if len(facets) == 0:
            raise InputError("the mesh has no facet with finite coordinates")
    reach = float(np.abs(facets).max())
    if reach > MESH_COORD_MAX:  # past any frame on Earth: its squares and cells would overflow
        raise InputError(f"the mesh reaches {reach:.3g}, past the {MESH_COORD_MAX:g} a coordinate may be: no frame")
    with np.errstate(invalid="ignore", over="ignore"):
        if not np.isfinite(cloud.sum()):
            cloud = cloud[np.isfinite(cloud).all(axis=1)]
    if len(cloud) == 0:
        raise InputError("the cloud has no finite points")
    return facets, cloud, normals, finite


def _overlaps(vx, vy, tri, fi):
    """Pairs of facets that overlap in XY: k copies of one facet (its corners in any order) make
    k (k - 1) / 2 without a test, and the copies are tested once (N stacked facets would otherwise
    be N^2 pairs in each of the ~N buckets each one spans)."""
    key = np.sort(tri, axis=1)
    order = np.lexsort(key.T[::-1])
    new = np.r_[True, (key[order][1:] != key[order][:-1]).any(axis=1)]
    if new.all():
        return int(count_overlaps(vx, vy, tri, fi.start, fi.items, fi.x0, fi.y0, fi.w, fi.nx, fi.ny, OVERLAP_REL))
    copies = np.diff(np.r_[np.flatnonzero(new), len(tri)])
    once = np.ascontiguousarray(tri[np.sort(order[new])])
    fo = facet_index(vx, vy, once)
    found = int(count_overlaps(vx, vy, once, fo.start, fo.items, fo.x0, fo.y0, fo.w, fo.nx, fo.ny, OVERLAP_REL))
    return found + int((copies * (copies - 1) // 2).sum())


def _faultless(faults, uses):
    """No non-manifold edge, degenerate or downward facet, or stored normal against its vertex order."""
    return (
        int((uses > 2).sum()) == 0 and faults["degenerate"] == 0 and faults["down"] == 0 and faults["normals_bad"] == 0
    )


def read_excluded(path):
    """The (K, 3) points of an exclude file (the .removed.npy triangulate writes beside its JSON)."""
    try:
        pts = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not an exclude file (an .npy of x, y, z rows): {exc}") from None
    if pts.ndim != 2 or pts.shape[1] != 3 or not np.issubdtype(pts.dtype, np.floating):
        raise InputError(f"{path}: an exclude file holds (K, 3) float rows, this one {pts.dtype} {pts.shape}")
    return pts.astype(np.float64)


def exclude_points(cloud, removed):
    """The cloud without the points at ``removed`` (the same points to a few float64 steps: the
    mesher held them centred); (cloud, (points excluded, removed rows that matched no point))."""
    if len(removed) == 0:
        return cloud, (0, 0)
    from scipy.spatial import cKDTree

    reach = 8 * float(np.spacing(max(np.abs(cloud).max(), np.abs(removed).max(), 1.0)))
    near = cKDTree(removed).query(cloud, distance_upper_bound=reach)[1] < len(removed)
    matched = len(np.unique(cKDTree(removed).query(cloud[near])[1])) if near.any() else 0
    return cloud[~near], (int(near.sum()), int(len(removed) - matched))


def check_files(
    mesh_path: str | os.PathLike,
    cloud: str | os.PathLike | np.ndarray,
    precision: float | None = None,
    origin: tuple[float, float, float] | None = None,
    up: str = "+z",
    load_options: dict | None = None,
    min_covered: float = MIN_COVERED_FRACTION,
    solid: bool = False,
    raster: tuple | None = None,
    cloud_unit: str | None = None,
) -> dict:
    """Read a mesh and measure it against a cloud (a path, or an (N, 3) array already conditioned).

    A scanmesh file that was written relative to a local origin says so in its
    header; that origin is added back (``origin`` overrides it). ``solid``: the
    mesh must be a closed, manifold, outward solid, and only its top (the facets
    facing up) is measured against the cloud.
    """
    if precision is not None and not (precision > 0):
        raise ScanmeshError(f"precision must be > 0, got {precision}")
    m = open_mesh(mesh_path, origin)
    facets, normals, origin = m.facets, m.normals, m.origin
    k = unit_factor(m.unit, cloud_unit)  # a mesh in another unit than the cloud's: in the cloud's
    frame = m.frame
    if k != 1.0:
        facets, origin, frame = facets * k, tuple(o * k for o in origin), tuple(o * k for o in frame)
    body = None
    if solid:
        from .solid import solid_figures

        body = solid_figures(facets)
        top = body.pop("top")
        if not top.any():
            raise InputError(f"{mesh_path}: the solid has no facet facing up to measure")
        body.update(top_facets=int(top.sum()), side_and_base_facets=int((~top).sum()))
        facets, normals = facets[top], None if normals is None else normals[top]
    if isinstance(cloud, (str, os.PathLike)):
        from ..io.axes import to_up

        cloud_name = os.path.abspath(cloud)
        cloud = to_up(read_cloud(cloud, **(load_options or {})), up)
    else:
        cloud_name = None
    report = check_mesh(
        facets + np.asarray(origin, dtype=np.float64),
        cloud,
        precision,
        normals=normals,
        min_covered=min_covered,
        raster=raster,
        origin=frame,
        pinches=solid,
    )
    if body is not None:
        report["solid"] = body
        sound = body["closed"] and body["manifold"] and body["outward"] and body["degenerate_facets_3d"] == 0
        report["passed"] = bool(report["passed"] and sound)
    report["mesh"] = os.path.abspath(mesh_path)
    report["cloud"] = cloud_name
    report["origin"] = list(origin)
    report.update(mesh_unit=m.unit, unit_factor=k)
    return report
