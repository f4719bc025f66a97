"""A closed solid from the top surface: walls straight down from every boundary loop (the outline,
each hole, each island) to a flat base, the base a constrained triangulation of the loops' own
vertices (no vertex off a loop).

Every wall and base vertex is shared with the top; each boundary edge gets exactly two wall
triangles, so every edge of the solid is used by two triangles and the solid faces outward. Where
the top's outline touches itself at a vertex (two loops, or one loop twice, through the same
vertex), the walls there would share one vertical edge four ways; that vertex is split, one copy
per loop visit, each nudged a little way into its own fan, so the solid stays a 2-manifold
(``split_pinches``). The top is what the precision and the referee measure."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.tolerances import BASE_DEPTH_SIZES, PINCH_NUDGE_REL, PINCH_NUDGE_ULPS
from ..errors import ScanmeshError

_F32_MAX = float(np.finfo(np.float32).max)  # every output format stores its coordinates as float32


class Solid(NamedTuple):
    """The closed mesh: the top's triangles first (``top`` of them), then the walls, then the base."""

    vertices: np.ndarray  # (V, 3), the top's vertices first
    triangles: np.ndarray  # (T, 3), outward (counter-clockwise seen from outside)
    top: int  # how many of the triangles are the top surface
    walls: int
    base: int
    base_z: float
    volume: float


def boundary_edges(triangles):
    """The directed edges used by one triangle only (the mesh on their left seen from +Z)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, inv, uses = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return e[uses[inv.ravel()] == 1]


def split_pinches(vertices, triangles, edges):
    """Give each fan of a pinch vertex (one the boundary passes more than once) but the first its
    own copy, nudged into the fan along the middle of its angle (``_nudged``), so no wall edge is
    shared four ways. Returns (vertices, triangles, boundary edges), renumbered alike."""
    starts = np.bincount(edges[:, 0], minlength=len(vertices))
    pinched = np.flatnonzero(starts > 1)
    if len(pinched) == 0:
        return vertices, triangles, edges
    triangles, edges = triangles.copy(), edges.copy()
    edge_of = {(int(a), int(b)): k for k, (a, b) in enumerate(edges)}
    for v in pinched.tolist():
        around = np.unique(triangles[(triangles == v).any(axis=1)])
        longest = float(np.hypot(*(vertices[around, :2] - vertices[v, :2]).T).max())  # v's longest side
        for fan in _fans(triangles, v)[1:]:
            w = len(vertices)
            start = end = None
            for t in fan:
                k = int(np.flatnonzero(triangles[t] == v)[0])
                nxt, prv = int(triangles[t, (k + 1) % 3]), int(triangles[t, (k + 2) % 3])
                if (v, nxt) in edge_of:  # the fan's first side, v -> nxt, is on the boundary
                    e = edge_of.pop((v, nxt))
                    edges[e, 0], edge_of[(w, nxt)], start = w, e, nxt
                if (prv, v) in edge_of:  # its last side, prv -> v
                    e = edge_of.pop((prv, v))
                    edges[e, 1], edge_of[(prv, w)], end = w, e, prv
                triangles[t, k] = w
            vertices = np.vstack([vertices, _nudged(vertices, v, start, end, longest)])
    return vertices, triangles, edges


def _fans(triangles, v):
    """The triangles around v in fans (connected across the sides through v), the lowest-numbered first."""
    around = np.flatnonzero((triangles == v).any(axis=1)).tolist()
    side = {}  # each side v - u to the triangles that have it
    for t in around:
        for u in triangles[t].tolist():
            if u != v:
                side.setdefault(u, []).append(t)
    parent = {t: t for t in around}

    def root(t):
        while parent[t] != t:
            parent[t] = parent[parent[t]]
            t = parent[t]
        return t

    for ts in side.values():
        for t in ts[1:]:
            parent[root(t)] = root(ts[0])
    fans = {}
    for t in around:
        fans.setdefault(root(t), []).append(t)
    return sorted(fans.values(), key=min)


def _nudged(vertices, v, start, end, longest):
    """A copy of v moved into the fan that turns counter-clockwise from the side to ``start`` to the
    side to ``end``, along the middle of that angle, by PINCH_NUDGE_REL of v's ``longest`` side (at
    least PINCH_NUDGE_ULPS float32 steps)."""
    p = vertices[v].copy()
    a0 = np.arctan2(*(vertices[start, 1::-1] - p[1::-1]))
    a1 = np.arctan2(*(vertices[end, 1::-1] - p[1::-1]))
    span = (a1 - a0) % (2 * np.pi)
    if span < 1e-9:  # the fan's two sides run along one line (a slit of the outline): it turns all round
        span = 2 * np.pi
    mid = a0 + 0.5 * span
    ulps = PINCH_NUDGE_ULPS * float(np.spacing(np.float32(np.abs(p[:2]).max() + 1.0)))
    step = max(PINCH_NUDGE_REL * longest, ulps)
    p[:2] = (p[:2] + step * np.array([np.cos(mid), np.sin(mid)])).astype(np.float32)
    return p


def loops(edges):
    """The boundary edges chained into closed loops (lists of vertices, the mesh on the left)."""
    nxt = {int(a): int(b) for a, b in edges}
    out, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        out.append(loop)
    return out


def base_triangles(vertices, triangles, edges):
    """A constrained Delaunay triangulation of the boundary's own vertices and edges (no vertex
    added), the triangles outside the top's footprint left out; counter-clockwise seen from +Z."""
    import triangle

    from ..referee.locate import locate

    used = np.unique(edges)
    index = np.full(len(vertices), -1, np.int64)
    index[used] = np.arange(len(used))
    xy = vertices[used, :2]
    if len(np.unique(xy, axis=0)) < len(xy):  # Triangle would crash on two vertices at one XY
        raise ScanmeshError("--solid: two outline vertices share one XY at different heights; the base cannot be made")
    out = triangle.triangulate(dict(vertices=xy, segments=index[edges]), "pQ")
    if len(out["vertices"]) != len(used):
        raise ScanmeshError("--solid: the outline crosses itself; the base cannot be triangulated on its vertices")
    tri = out["triangles"].astype(np.int64)
    centroid = np.column_stack([xy[tri].mean(axis=1), np.zeros(len(tri))])
    inside = locate(vertices, triangles, centroid, centre=np.zeros(3))[0] >= 0
    tri = used[tri[inside]]
    a, b, c = (vertices[tri[:, k], :2] for k in range(3))
    ccw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) > 0
    tri[~ccw] = tri[~ccw][:, ::-1]
    return tri


def close(vertices, triangles, base_z):
    """The Solid of the top surface (vertices (V, 3), triangles (T, 3) counter-clockwise from +Z)
    over a flat base at ``base_z`` (below every vertex)."""
    vertices = np.asarray(vertices, np.float64)
    triangles = np.asarray(triangles, np.int64)
    if not base_z < vertices[:, 2].min():
        raise ScanmeshError(f"--base-z {base_z:g} must be below the mesh's lowest vertex ({vertices[:, 2].min():g})")
    edges = boundary_edges(triangles)
    if len(edges) == 0:
        raise ScanmeshError("--solid: the mesh has no boundary to build walls from")
    vertices, triangles, edges = split_pinches(vertices, triangles, edges)
    nv = len(vertices)
    below = np.full(nv, -1, np.int64)
    ring = np.unique(edges)
    below[ring] = nv + np.arange(len(ring))
    bottom = vertices[ring].copy()
    bottom[:, 2] = base_z
    a, b = edges[:, 0], edges[:, 1]
    # the mesh is left of a -> b: outward is to its right; (a, a', b') and (a, b', b) face that way
    walls = np.concatenate([np.column_stack([a, below[a], below[b]]), np.column_stack([a, below[b], b])])
    base = base_triangles(vertices, triangles, edges)
    base = below[base][:, ::-1]  # seen from below: clockwise from +Z
    v = np.vstack([vertices, bottom])
    t = np.vstack([triangles, walls, base])
    return Solid(v, t, len(triangles), len(walls), len(base), float(base_z), volume(v, t))


def volume(vertices, triangles):
    """The signed volume a closed, outward mesh encloses (positive when outward)."""
    f = vertices[triangles]
    f = f - vertices.mean(axis=0)  # centred: the sum keeps its digits
    return float(np.einsum("ij,ij->i", f[:, 0], np.cross(f[:, 1], f[:, 2])).sum() / 6.0)


def check_base(base_z=None, thickness=None):
    """Refuse base options that are wrong whatever the mesh (the CLI asks before reading)."""
    if base_z is not None and thickness is not None:
        raise ScanmeshError("give --base-z or --base-thickness, not both")
    if base_z is not None and not np.isfinite(base_z):
        raise ScanmeshError(f"--base-z must be a finite number, got {base_z}")
    if thickness is not None and not (np.isfinite(thickness) and thickness > 0):
        raise ScanmeshError(f"--base-thickness must be a positive number, got {thickness}")


def base_height(vertices, spacing, base_z=None, thickness=None, z0=0.0):
    """The base's z relative to the origin's ``z0`` (float32-exact, as every format stores it):
    ``base_z`` (in the cloud's frame), or the lowest vertex less ``thickness`` (default: a tenth of
    the z range, at least one point spacing)."""
    check_base(base_z, None if base_z is not None else thickness)  # a given base_z wins
    low = np.float32(vertices[:, 2].min())
    if base_z is not None:
        with np.errstate(over="ignore"):  # past float32's range: refused below, in one line
            base = np.float32(base_z - z0)
        if not base < low:
            raise ScanmeshError(f"--base-z {base_z:g} must be below the mesh's lowest vertex ({low + z0:g})")
        if not np.isfinite(base):
            raise ScanmeshError(f"--base-z {base_z:.9g} is past what 32-bit coordinates hold (+-{_F32_MAX:.9g})")
        return _not_too_deep(vertices, float(base), f"--base-z {base_z:g}")
    if thickness is None:
        z = vertices[:, 2]
        thickness = max(0.1 * float(z.max() - z.min()), float(spacing or 0.0))
    if not (np.isfinite(thickness) and thickness > 0):
        raise ScanmeshError(f"--base-thickness must be a positive number, got {thickness:g}")
    with np.errstate(over="ignore"):
        base = np.float32(low - thickness)
    if not np.isfinite(base):
        raise ScanmeshError(
            f"--base-thickness {thickness:.9g} takes the base past what 32-bit coordinates hold (+-{_F32_MAX:.9g})"
        )
    # float32 rounding may take a very thin base up to the lowest vertex: then one float32 step below it
    base = float(min(base, np.nextafter(low, np.float32(-np.inf))))
    return _not_too_deep(vertices, base, f"--base-thickness {thickness:g}")


def _not_too_deep(vertices, base, what):
    """Refuse a base so far below the mesh that its walls are slivers (a wall's width over its height
    below what a referee tells from a line): more than BASE_DEPTH_SIZES times the mesh's size."""
    size = max(float(np.ptp(vertices[:, 0])), float(np.ptp(vertices[:, 1])), float(np.ptp(vertices[:, 2])))
    depth = float(vertices[:, 2].min()) - base
    if size > 0 and depth > BASE_DEPTH_SIZES * size:
        raise ScanmeshError(
            f"{what} puts the base {depth:.3g} below the mesh, more than {BASE_DEPTH_SIZES:g} times its size "
            f"({size:.3g}): the walls would be slivers; give a base nearer the mesh"
        )
    return base


def figures(body, origin):
    """What the JSON and the summary say of a solid (``base_z`` in the cloud's frame)."""
    return dict(
        volume=body.volume,
        base_z=body.base_z + float(origin[2]),
        triangles=int(len(body.triangles)),
        vertices=int(len(body.vertices)),
        top_triangles=body.top,
        wall_triangles=body.walls,
        base_triangles=body.base,
    )
