"""Stage: guard. The two-sided guarantee, measured on the final mesh and held there.

Refinement and the optimiser keep each vertex in its box (stages/surface): within the precision
of the data's surface inside its domain, within the nearest points' z range outside it. Two
things only the final mesh knows: a vertex outside the domain must stay within the z range of the
points of its own triangles (which refinement and collapses changed since its box was made), and
the points the mesher named and removed are no longer part of the data (a box made with them may
be wrong now). Here every vertex is measured against both rules as the referee measures it; one
over is moved into its rule's range, and the triangles that move puts above the precision get
pins at their worst points, as refinement's last resort does, every other height held, until
nothing is over. ``--method paper`` is measured, not held.
"""

from __future__ import annotations

from typing import NamedTuple

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import FLOAT32_HALF_ULP, GUARD_ROUNDS, ON_SIDE_ULPS
from .moves.base import in_tiled_run, on_seam_lines
from .optimise.stars import seam_vertices
from .surface import D_BOTH, D_INSIDE, D_OUTSIDE, snap_into

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs, hypot, sqrt
    from cython.cimports.scanmesh.core.predicates import orient
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from math import fabs, hypot, sqrt
    from math import inf as INFINITY

    from ..core.predicates import orient
    from ..core.views import MeshArrays

_ON_SIDE = cython.declare(cython.double, ON_SIDE_ULPS * FLOAT32_HALF_ULP * 2.0)  # in written coordinates


class VertexSide(NamedTuple):
    """The vertex side of the error over the mesh's vertices (centred heights)."""

    measured: int  # vertices inside the data's domain
    outside: int  # vertices outside it (held to their triangles' points' z range)
    max_error: float  # the largest |z - data| inside the domain
    outside_excess: float  # the farthest a vertex outside lies beyond its points' range
    over: int  # vertices further than the precision on either rule
    clamped: int  # vertices the guard moved into their rule's range
    pins: int  # pins the guard made to hold the points around them


def measure(mesh, vz, surface, precision, shift, near=None, seam=None):
    """(VertexSide without repairs, the vertices to hold, the range each one's rules allow (lo, hi))
    over the vertices of live triangles; precision slack of half a float32 step of the written
    height. ``near``: a mask of vertices held, outside the data, within the precision of their
    nearest point too (a strip's seam vertices: the tiles on both sides remake their triangles, and
    pin that point beside them); ``seam``: a tile's seam vertices, whose triangles lie half in the
    tile beyond (their strip held them outside the data: not counted over here)."""
    live = mesh.live()
    used = np.zeros(mesh.nv, bool)
    used[mesh.tv[live].ravel()] = True
    if near is not None:  # a strip's every seam vertex is its answer, one in a hole it trimmed too
        used |= near
    v = np.flatnonzero(used)
    dlo, dhi, kind, znear = surface.bounds(mesh.vx[v], mesh.vy[v])
    z = vz[v]
    inside = kind != D_OUTSIDE
    d_err = np.where(inside, np.fmax(np.abs(z - dlo), np.abs(z - dhi)), 0.0)
    d_err = np.where(np.isnan(d_err), 0.0, d_err)
    zlo, zhi = np.full(len(v), np.nan), np.full(len(v), np.nan)
    ptr, tris = _incidence(mesh, live)
    zlo[kind != D_INSIDE], zhi[kind != D_INSIDE] = star_ranges(mesh, ptr, tris, v[kind != D_INSIDE], shift)
    pinch_ranges(mesh, ptr, tris, v, kind != D_INSIDE, shift, precision, zlo, zhi)
    r_err = _beyond(z, zlo, zhi)
    if seam is not None:
        r_err = np.where(seam[v], 0.0, r_err)
    if near is not None:  # a strip's seam vertex outside the data: within the precision of its nearest point
        a, b = np.fmax(zlo, znear), np.fmin(zhi, znear)
        tight = near[v] & (kind != D_INSIDE) & np.isfinite(znear) & (a - b <= 2.0 * precision)
        zlo, zhi = np.where(tight, a, zlo), np.where(tight, b, zhi)
    slack = precision + FLOAT32_HALF_ULP * 2 * np.abs(z + shift[2])
    # a vertex of both (a referee may find it inside or outside) is over only when it misses both rules
    over = np.where(kind == D_BOTH, (d_err > slack) & (r_err > slack), (d_err > slack) | (r_err > slack))
    held = (d_err > slack) | (_beyond(z, zlo, zhi) > slack)  # what the guard moves: every rule it can meet
    lo = np.fmax(np.where(inside, dhi - precision, -np.inf), zlo - precision)
    hi = np.fmin(np.where(inside, dlo + precision, np.inf), zhi + precision)
    clash = (lo > hi) & inside  # the two rules leave no room (a vertex of both): the data's surface first
    lo, hi = np.where(clash, dhi - precision, lo), np.where(clash, dlo + precision, hi)
    vs = VertexSide(
        int(inside.sum()),
        int((kind != D_INSIDE).sum()),
        float(d_err[inside].max()) if inside.any() else 0.0,
        float(r_err.max()) if len(r_err) else 0.0,
        int(over.sum()),
        0,
        0,
    )
    return vs, v[held], lo[held], hi[held]


def _beyond(z, zlo, zhi):
    """How far each z lies beyond [zlo, zhi] (0 within, and where the range is unknown)."""
    return np.where(np.isfinite(zlo), np.fmax(np.fmax(zlo - z, z - zhi), 0.0), 0.0)


def _incidence(mesh, live):
    """The live triangles around each vertex as CSR (ptr, triangles)."""
    ptr = np.zeros(mesh.nv + 1, np.int64)
    np.cumsum(np.bincount(mesh.tv[live].ravel(), minlength=mesh.nv), out=ptr[1:])
    order = np.argsort(mesh.tv[live].ravel(), kind="stable")
    return ptr, np.ascontiguousarray(np.repeat(live, 3)[order], np.int64)


def pinch_ranges(mesh, ptr, tris, v, outside, shift, precision, zlo, zhi):
    """zlo, zhi of the pinch vertices of ``v`` outside the data (the outline passes them twice: two
    fans of triangles meet there) narrowed to every fan's own range, where one height can meet them
    all: a solid gives each fan its own copy of the vertex (tools/solid.py), held to its own
    triangles' points."""
    live = mesh.live()
    sides = np.zeros(mesh.nv, np.int64)  # outline sides at each vertex: 2 on a plain outline, 4 at a pinch
    for k in range(3):
        out = mesh.tn[live, k] < 0
        np.add.at(sides, mesh.tv[live[out], k], 1)
        np.add.at(sides, mesh.tv[live[out], (k + 1) % 3], 1)
    for j in np.flatnonzero(outside & (sides[v] > 2)):
        around = tris[ptr[v[j]] : ptr[v[j] + 1]]
        lo, hi = np.full(len(around), np.inf), np.full(len(around), -np.inf)
        _triangle_ranges(mesh.arrays(), ptr, tris, around, float(shift[0]), float(shift[1]), lo, hi)
        a, b = zlo[j], zhi[j]
        for fan in _fans(mesh.tv, around, v[j]):
            if np.isfinite(lo[fan]).any():
                a, b = np.fmax(a, lo[fan].min()), np.fmin(b, hi[fan].max())
        if a - b <= 2.0 * precision:
            zlo[j], zhi[j] = a, b


def _fans(tv, around, v):
    """The positions in ``around`` (the triangles at v) grouped into fans: joined across sides through v."""
    group = np.arange(len(around))
    for _ in range(len(around)):
        for a in range(len(around)):
            for b in range(a + 1, len(around)):
                shared = set(tv[around[a]].tolist()) & set(tv[around[b]].tolist())
                if len(shared) == 2 and group[b] != group[a]:
                    group[group == group[b]] = group[a]
    return [np.flatnonzero(group == g) for g in np.unique(group)]


@cython.ccall
def _triangle_ranges(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    around: cython.longlong[::1],
    xs: cython.double,
    ys: cython.double,
    lo: cython.double[::1],
    hi: cython.double[::1],
) -> cython.void:
    j: cython.Py_ssize_t
    for j in range(around.shape[0]):
        lo[j], hi[j] = _closed_range(M, ptr, tris, around[j], xs, ys, lo[j], hi[j])


def star_ranges(mesh, ptr, tris, verts, shift):
    """The z range of the points in each vertex's live triangles, sides and corners included (a point
    on a side or at a corner counts in every triangle it touches, within ON_SIDE_ULPS float32 steps
    of the coordinates as written at ``shift``); of the triangles around those when its own hold
    none; NaN when they hold none either."""
    lo, hi = np.full(len(verts), np.nan), np.full(len(verts), np.nan)
    memo = np.full((2, mesh.nt), np.nan)  # each triangle's own range, worked out once for every star it is in
    xs, ys = float(shift[0]), float(shift[1])
    # the stars' own triangles' ranges first, on the cores (each one the mesh's alone: any order gives
    # the same); the triangles around a star whose own hold no point are asked for as they come
    n = ptr[verts + 1] - ptr[verts]
    at = np.repeat(ptr[verts] - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
    _fill_ranges(mesh.arrays(), ptr, tris, np.unique(tris[at]), xs, ys, memo)
    _star_ranges(mesh.arrays(), ptr, tris, verts, xs, ys, lo, hi, memo)
    return lo, hi


@cython.ccall
def _fill_ranges(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    which: cython.longlong[::1],
    xs: cython.double,
    ys: cython.double,
    memo: cython.double[:, ::1],
) -> cython.void:
    """memo[:, t] = t's closed range for each triangle t of ``which`` (distinct), on the cores."""
    j: cython.Py_ssize_t
    for j in prange(which.shape[0], nogil=True, schedule="dynamic", chunksize=16):
        memo[0, which[j]], memo[1, which[j]] = _closed_range(M, ptr, tris, which[j], xs, ys, INFINITY, -INFINITY)


@cython.ccall
def _star_ranges(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    verts: cython.longlong[::1],
    xs: cython.double,
    ys: cython.double,
    lo: cython.double[::1],
    hi: cython.double[::1],
    memo: cython.double[:, ::1],
) -> cython.void:
    j: cython.Py_ssize_t
    a: cython.Py_ssize_t
    b: cython.Py_ssize_t
    k: cython.int
    for j in range(verts.shape[0]):
        v = verts[j]
        zlo: cython.double = INFINITY
        zhi: cython.double = -INFINITY
        for a in range(ptr[v], ptr[v + 1]):
            zlo, zhi = _widened(M, ptr, tris, tris[a], xs, ys, zlo, zhi, memo)
        if zlo > zhi:  # its own triangles hold no point: the triangles around them
            for a in range(ptr[v], ptr[v + 1]):
                for k in range(3):
                    w = M.tv[tris[a], k]
                    for b in range(ptr[w], ptr[w + 1]):
                        zlo, zhi = _widened(M, ptr, tris, tris[b], xs, ys, zlo, zhi, memo)
        if zlo <= zhi:
            lo[j], hi[j] = zlo, zhi


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def _widened(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    t: cython.Py_ssize_t,
    xs: cython.double,
    ys: cython.double,
    zlo: cython.double,
    zhi: cython.double,
    memo: cython.double[:, ::1],
) -> tuple[cython.double, cython.double]:
    """zlo, zhi widened by t's closed range (memo[:, t], worked out the first time t is asked for)."""
    if memo[0, t] != memo[0, t]:
        memo[0, t], memo[1, t] = _closed_range(M, ptr, tris, t, xs, ys, INFINITY, -INFINITY)
    return min(zlo, memo[0, t]), max(zhi, memo[1, t])


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _closed_range(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    t: cython.Py_ssize_t,
    xs: cython.double,
    ys: cython.double,
    zlo: cython.double,
    zhi: cython.double,
) -> tuple[cython.double, cython.double]:
    """zlo, zhi widened by the points of t and those of the triangles around its corners that lie
    on its sides or corners (within _ON_SIDE of the largest written coordinate, as the referee's)."""
    a, b, c = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
    reach: cython.double = 0.0
    k: cython.int
    for k in range(3):
        w = M.tv[t, k]
        reach = max(reach, max(fabs(M.vx[w] + xs), fabs(M.vy[w] + ys)))
    reach *= _ON_SIDE
    i: cython.Py_ssize_t
    q: cython.Py_ssize_t
    for i in range(M.ts[t], M.ts[t] + M.tc[t]):
        zlo, zhi = min(zlo, M.pz[i]), max(zhi, M.pz[i])
    box = cython.declare(cython.double[7])  # the grown triangle's box, then each side's reach x length
    _facet_box(M, a, b, c, reach, box)
    for k in range(3):
        w = M.tv[t, k]
        for q in range(ptr[w], ptr[w + 1]):
            u = tris[q]
            if u == t:
                continue
            for i in range(M.ts[u], M.ts[u] + M.tc[u]):
                x, y = M.px[i], M.py[i]
                if x < box[0] or x > box[1] or y < box[2] or y > box[3]:
                    continue
                if _near_facet(M, a, b, c, x, y, box):
                    zlo, zhi = min(zlo, M.pz[i]), max(zhi, M.pz[i])
    return zlo, zhi


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _facet_box(
    M: MeshArrays,
    a: cython.Py_ssize_t,
    b: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    reach: cython.double,
    box: cython.p_double,
) -> cython.void:
    """box = x0, x1, y0, y1 of the triangle (a, b, c) with its sides moved out by ``reach`` (they
    meet reach / sin(angle / 2) beyond each corner: no point outside it is near the triangle), then
    reach times the length of sides ab, bc, ca (worked out once for the many points tested)."""
    ax, ay, bx, by, cx, cy = M.vx[a], M.vy[a], M.vx[b], M.vy[b], M.vx[c], M.vy[c]
    ab: cython.double = hypot(bx - ax, by - ay)
    bc: cython.double = hypot(cx - bx, cy - by)
    ca: cython.double = hypot(ax - cx, ay - cy)
    grow: cython.double = reach * max(
        _corner(bx - ax, by - ay, cx - ax, cy - ay, ab * ca),
        max(_corner(ax - bx, ay - by, cx - bx, cy - by, ab * bc), _corner(ax - cx, ay - cy, bx - cx, by - cy, bc * ca)),
    )
    box[0], box[1] = min(ax, min(bx, cx)) - grow, max(ax, max(bx, cx)) + grow
    box[2], box[3] = min(ay, min(by, cy)) - grow, max(ay, max(by, cy)) + grow
    box[4], box[5], box[6] = reach * ab, reach * bc, reach * ca


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _corner(
    ux: cython.double, uy: cython.double, wx: cython.double, wy: cython.double, lengths: cython.double
) -> cython.double:
    """1 / sin(angle / 2) of the corner between u and w (infinite for a corner of no angle)."""
    cos_a: cython.double = (ux * wx + uy * wy) / lengths if lengths > 0.0 else 1.0
    half: cython.double = 0.5 * (1.0 - cos_a)
    return 1.0 / sqrt(half) if half > 0.0 else INFINITY


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _near_facet(
    M: MeshArrays,
    a: cython.Py_ssize_t,
    b: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    x: cython.double,
    y: cython.double,
    box: cython.p_double,
) -> cython.bint:
    """Whether (x, y) lies in the triangle (a, b, c) or within its reach of it, side by side (box[4:7]:
    reach times each side's length, from _facet_box)."""
    return (
        orient(M.vx[a], M.vy[a], M.vx[b], M.vy[b], x, y) >= -box[4]
        and orient(M.vx[b], M.vy[b], M.vx[c], M.vy[c], x, y) >= -box[5]
        and orient(M.vx[c], M.vy[c], M.vx[a], M.vy[a], x, y) >= -box[6]
    )


def box_outside(mesh, vz, prm):
    """Refinement's end (ours): every vertex the guard would move (outside the data's domain, beyond
    its own triangles' points) given that rule's range as its box, so that refinement's own rounds
    (splits, pins, least squares in the boxes) fit the points around it, as they fit everything
    else, before the optimiser and the guard. Pins are left as they are, and so is a tiled run,
    whose seams only the guard knows. Returns the vertices boxed."""
    if in_tiled_run(prm):
        return np.empty(0, np.int64)
    shift = (prm.xshift, prm.yshift, prm.zshift)
    _, over, lo, hi = measure(mesh, vz, mesh.surface, prm.precision, shift)
    keep = np.isnan(mesh.vpin[over]) & ((vz[over] < lo) | (vz[over] > hi))
    over, lo, hi = over[keep], lo[keep], hi[keep]
    mesh.vlo[over], mesh.vhi[over] = lo, hi
    return over


def hold(mesh, surface, h, prm, repair=None):
    """Measure the vertex side and, given ``repair``, hold it: returns (Heights, VertexSide).
    ``repair(h, moved, anchors)`` pins, for each vertex of ``anchors``, the point nearest it within
    the precision of its height (refine.anchor), re-measures the mesh around both and the vertices
    ``moved`` (pins where the points are over the precision: refine.repair), and returns (the new
    Heights, pins made)."""
    shift = (prm.xshift, prm.yshift, prm.zshift)  # centred -> written coordinates
    strip = prm.seam_lock == 0.0 and in_tiled_run(prm)
    near = (lambda: on_seam_lines(mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], prm)) if strip else (lambda: None)

    def near_mask():
        m = near()
        return np.zeros(mesh.nv, bool) if m is None else m

    vs, over, lo, hi = measure(mesh, h.vz, surface, prm.precision, shift, near(), seam_vertices(mesh, prm))
    clamped, pins = 0, 0
    for _ in range(GUARD_ROUNDS if repair is not None else 0):
        # a tiled part's seam vertices were decided before it, from both sides, and so was a strip's
        # pinned seam vertex (a corner it shares with the strip across): they stay, and the point
        # nearest each within the precision of it is pinned instead (a corner of its triangles)
        seam = (seam_vertices(mesh, prm) | (near_mask() & ~np.isnan(mesh.vpin[: mesh.nv])))[over]
        fixed = over[seam]
        keep = ((h.vz[over] < lo) | (h.vz[over] > hi)) & ~seam  # a clash left at the data's rule stays
        over, lo, hi = over[keep], lo[keep], hi[keep]
        if not len(over) and not len(fixed):
            break
        vz = h.vz.copy()
        vz[over] = snap_into(np.clip(vz[over], lo, hi), lo, hi, shift[2])
        mesh.vlo[over], mesh.vhi[over] = lo, hi
        pinned = over[~np.isnan(mesh.vpin[over])]
        mesh.vpin[pinned] = vz[pinned]  # a pin the guard moved is pinned where it now is
        clamped += len(over)
        h, made = repair(h._replace(vz=vz), over, fixed)
        pins += made
        vs, over, lo, hi = measure(mesh, h.vz, surface, prm.precision, shift, near(), seam_vertices(mesh, prm))
    return h, vs._replace(clamped=clamped, pins=pins)
