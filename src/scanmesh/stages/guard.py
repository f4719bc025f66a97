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

from ..core.tolerances import FLOAT32_HALF_ULP, GUARD_ROUNDS
from .optimise.stars import seam_vertices
from .surface import D_BOTH, D_INSIDE, D_OUTSIDE, snap_into

if cython.compiled:
    from cython.cimports.libc.math import INFINITY
    from cython.cimports.scanmesh.core.predicates import orient
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from math import inf as INFINITY

    from ..core.predicates import orient
    from ..core.views import MeshArrays

_ON_SIDE = cython.declare(cython.double, 1e-9)  # barycentric slack: a point this close to a side is on it



class VertexSide(NamedTuple):
    """The vertex side of the error over the mesh's vertices (centred heights)."""

    measured: int  # vertices inside the data's domain
    outside: int  # vertices outside it (held to their triangles' points' z range)
    max_error: float  # the largest |z - data| inside the domain
    outside_excess: float  # the farthest a vertex outside lies beyond its points' range
    over: int  # vertices further than the precision on either rule
    clamped: int  # vertices the guard moved into their rule's range
    pins: int  # pins the guard made to hold the points around them


def measure(mesh, vz, surface, precision, zshift):
    """(VertexSide without repairs, the over mask, the range each vertex's rules allow (lo, hi)) over
    the vertices of live triangles; precision slack of half a float32 step of the written height."""
    live = mesh.live()
    used = np.zeros(mesh.nv, bool)
    used[mesh.tv[live].ravel()] = True
    v = np.flatnonzero(used)
    dlo, dhi, kind = surface.bounds(mesh.vx[v], mesh.vy[v])
    z = vz[v]
    inside = kind != D_OUTSIDE
    d_err = np.where(inside, np.fmax(np.abs(z - dlo), np.abs(z - dhi)), 0.0)
    d_err = np.where(np.isnan(d_err), 0.0, d_err)
    ptr, tris = _incidence(mesh, live)
    zlo, zhi = np.full(len(v), np.nan), np.full(len(v), np.nan)
    outside = np.ascontiguousarray(v[kind != D_INSIDE], np.int64)
    slo, shi = star_ranges(mesh, ptr, tris, outside)
    zlo[kind != D_INSIDE], zhi[kind != D_INSIDE] = slo, shi
    r_err = np.where(np.isfinite(zlo), np.fmax(np.fmax(zlo - z, z - zhi), 0.0), 0.0)
    slack = precision + FLOAT32_HALF_ULP * 2 * np.abs(z + zshift)
    # a vertex of both (a referee may find it inside or outside) is over only when it misses both rules
    over = np.where(kind == D_BOTH, (d_err > slack) & (r_err > slack), (d_err > slack) | (r_err > slack))
    held = (d_err > slack) | (r_err > slack)  # what the guard moves: every rule it can meet
    lo = np.fmax(np.where(inside, dhi - precision, -np.inf), zlo - precision)
    hi = np.fmin(np.where(inside, dlo + precision, np.inf), zhi + precision)
    clash = lo > hi  # the two rules leave no room (a vertex of both): the data's surface first
    lo = np.where(clash, dhi - precision, lo)
    hi = np.where(clash, dlo + precision, hi)
    vs = VertexSide(
        int(inside.sum()),
        int((kind == D_OUTSIDE).sum() + (kind == D_BOTH).sum()),
        float(d_err[inside].max()) if inside.any() else 0.0,
        float(r_err.max()) if len(r_err) else 0.0,
        int(over.sum()),
        0,
        0,
    )
    return vs, v[held], lo[held], hi[held]


def _incidence(mesh, live):
    """The live triangles around each vertex as CSR (ptr, triangles)."""
    ptr = np.zeros(mesh.nv + 1, np.int64)
    np.cumsum(np.bincount(mesh.tv[live].ravel(), minlength=mesh.nv), out=ptr[1:])
    order = np.argsort(mesh.tv[live].ravel(), kind="stable")
    return ptr, np.ascontiguousarray(np.repeat(live, 3)[order], np.int64)


def star_ranges(mesh, ptr, tris, verts):
    """The z range of the points in each vertex's live triangles, sides and corners included (a point
    on a side or at a corner counts in every triangle it touches); of the triangles around those
    when its own hold none; NaN when they hold none either."""
    lo, hi = np.full(len(verts), np.nan), np.full(len(verts), np.nan)
    _star_ranges(mesh.arrays(), ptr, tris, verts, lo, hi)
    return lo, hi


@cython.ccall
def _star_ranges(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    verts: cython.longlong[::1],
    lo: cython.double[::1],
    hi: cython.double[::1],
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
            zlo, zhi = _closed_range(M, ptr, tris, tris[a], zlo, zhi)
        if zlo > zhi:  # its own triangles hold no point: the triangles around them
            for a in range(ptr[v], ptr[v + 1]):
                for k in range(3):
                    w = M.tv[tris[a], k]
                    for b in range(ptr[w], ptr[w + 1]):
                        zlo, zhi = _closed_range(M, ptr, tris, tris[b], zlo, zhi)
        if zlo <= zhi:
            lo[j], hi[j] = zlo, zhi


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _closed_range(
    M: MeshArrays,
    ptr: cython.longlong[::1],
    tris: cython.longlong[::1],
    t: cython.Py_ssize_t,
    zlo: cython.double,
    zhi: cython.double,
) -> tuple[cython.double, cython.double]:
    """zlo, zhi widened by the points of t and those of the triangles around its corners that lie
    on its sides or corners (barycentric slack _ON_SIDE, as the referee's)."""
    a, b, c = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
    den = orient(M.vx[a], M.vy[a], M.vx[b], M.vy[b], M.vx[c], M.vy[c])
    i: cython.Py_ssize_t
    q: cython.Py_ssize_t
    k: cython.int
    for i in range(M.ts[t], M.ts[t] + M.tc[t]):
        zlo, zhi = min(zlo, M.pz[i]), max(zhi, M.pz[i])
    for k in range(3):
        w = M.tv[t, k]
        for q in range(ptr[w], ptr[w + 1]):
            u = tris[q]
            if u == t:
                continue
            for i in range(M.ts[u], M.ts[u] + M.tc[u]):
                x, y = M.px[i], M.py[i]
                if (
                    orient(M.vx[b], M.vy[b], M.vx[c], M.vy[c], x, y) >= -_ON_SIDE * den
                    and orient(M.vx[c], M.vy[c], M.vx[a], M.vy[a], x, y) >= -_ON_SIDE * den
                    and orient(M.vx[a], M.vy[a], M.vx[b], M.vy[b], x, y) >= -_ON_SIDE * den
                ):
                    zlo, zhi = min(zlo, M.pz[i]), max(zhi, M.pz[i])
    return zlo, zhi


def hold(mesh, surface, h, prm, zshift, repair=None):
    """Measure the vertex side and, given ``repair``, hold it: returns (Heights, VertexSide).
    ``repair(h, moved)`` re-measures a mesh whose vertices ``moved`` (pins where the points around
    them are over the precision: refine.repair) and returns (the new Heights, pins made)."""
    vs, over, lo, hi = measure(mesh, h.vz, surface, prm.precision, zshift)
    clamped, pins = 0, 0
    for _ in range(GUARD_ROUNDS if repair is not None else 0):
        seam = seam_vertices(mesh, prm)  # a tiled part's seams were decided before it, from both sides
        keep = ((h.vz[over] < lo) | (h.vz[over] > hi)) & ~seam[over]  # a clash left at the data's rule stays
        over, lo, hi = over[keep], lo[keep], hi[keep]
        if not len(over):
            break
        vz = h.vz.copy()
        vz[over] = snap_into(np.clip(vz[over], lo, hi), lo, hi, zshift)
        mesh.vlo[over], mesh.vhi[over] = lo, hi
        clamped += len(over)
        h, made = repair(h._replace(vz=vz), over)
        pins += made
        vs, over, lo, hi = measure(mesh, h.vz, surface, prm.precision, zshift)
    return h, vs._replace(clamped=clamped, pins=pins)
