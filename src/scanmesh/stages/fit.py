"""Stage: fit. Least-squares planes (paper 3.5, eq. 1-2) and vertex heights (unification).

A triangle's points occupy one contiguous range ``[start, start + count)`` of
the point arrays, so every kernel here is a loop over a slice.

Per-triangle statistics (``tstat`` columns, see ``ST_*``) are gathered in the
same pass as the plane sums: the nearest point to each vertex and side
midpoint (section 3.7), the farthest point from each vertex (category 1) and
the z range of the points (quality, 3.9).

Vertex heights are one function per rule: the paper's z_max / z_min / z_avg
of the incident planes (``vertex_heights``) and our least-squares heights
over shared vertices (``lsq_heights``), which need no plane per triangle and
hold pinned vertices at their points' heights.  ``unify`` picks among rules.
"""

from __future__ import annotations

from typing import NamedTuple

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import COLLINEAR_REL, MAX_LEVERAGE
from ..errors import NothingToMesh
from .lsq import lsq_heights

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs, sqrt
    from cython.cimports.scanmesh.core.layout import (
        C_NT,
        C_NV,
        FILTERED,
        FIT_DEGENERATE,
        FIT_EMPTY,
        FIT_OK,
        N_STAT,
        ST_LEVERAGE,
        ST_ZMAX,
        ST_ZMIN,
        Z_LSQ,
        Z_MAX,
        Z_MIN,
    )
    from cython.cimports.scanmesh.core.predicates import facet_plane, snap
    from cython.cimports.scanmesh.core.tolerances import MIN_POINTS_FIT
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from math import fabs, sqrt
    from math import inf as INFINITY

    from ..core.layout import (
        C_NT,
        C_NV,
        FILTERED,
        FIT_DEGENERATE,
        FIT_EMPTY,
        FIT_OK,
        N_STAT,
        ST_LEVERAGE,
        ST_ZMAX,
        ST_ZMIN,
        Z_LSQ,
        Z_MAX,
        Z_MIN,
    )
    from ..core.predicates import facet_plane, snap
    from ..core.tolerances import MIN_POINTS_FIT
    from ..core.views import MeshArrays

_COLLINEAR_REL = cython.declare(cython.double, COLLINEAR_REL)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _plane_from_sums(
    count: cython.Py_ssize_t,
    sx: float,
    sy: float,
    sz: float,
    sxx: float,
    sxy: float,
    syy: float,
    sxz: float,
    syz: float,
    cx: float,
    cy: float,
    zr: float,
) -> tuple[cython.bint, float, float, float, float, float, float, float, float, float]:
    """The least-squares plane from sums about (cx, cy, zr): (ok, A, B, C, mean x, mean y, cxx, cxy, cyy, det)."""
    n: float = cython.cast(cython.double, count)
    mx = sx / n
    my = sy / n
    mz = sz / n
    cxx = sxx - n * mx * mx
    cxy = sxy - n * mx * my
    cyy = syy - n * my * my
    cxz = sxz - n * mx * mz
    cyz = syz - n * my * mz
    det = cxx * cyy - cxy * cxy
    tr = cxx + cyy
    if not (tr > 0.0) or det <= _COLLINEAR_REL * tr * tr:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    a = (cxz * cyy - cyz * cxy) / det
    b = (cyz * cxx - cxz * cxy) / det
    c = (mz + zr) - a * (mx + cx) - b * (my + cy)
    return True, a, b, c, mx + cx, my + cy, cxx, cxy, cyy, det


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def fit_range(
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
    start: cython.Py_ssize_t,
    count: cython.Py_ssize_t,
    x0: float,
    y0: float,
    x1: float,
    y1: float,
    x2: float,
    y2: float,
    plane: cython.double[::1],
    stat: cython.double[::1],
) -> tuple[cython.int, float]:
    """Fit z = A x + B y + C to points [start, start+count) of a triangle.

    Writes (A, B, C) into ``plane`` and the statistics into ``stat``; returns
    (status, independent error).  The sums are taken about the triangle's
    centroid so they stay well conditioned whatever the coordinates.
    """
    k: cython.int
    i: cython.Py_ssize_t
    x: float
    y: float
    z: float
    d: float
    dx: float
    dy: float
    for k in range(N_STAT):
        stat[k] = 0.0
    plane[0] = 0.0
    plane[1] = 0.0
    plane[2] = 0.0
    if count == 0:
        return FIT_EMPTY, 0.0
    cx: float = (x0 + x1 + x2) / 3.0
    cy: float = (y0 + y1 + y2) / 3.0
    zr: float = pz[start]
    m0x: float = 0.5 * (x0 + x1)
    m0y: float = 0.5 * (y0 + y1)
    m1x: float = 0.5 * (x1 + x2)
    m1y: float = 0.5 * (y1 + y2)
    m2x: float = 0.5 * (x2 + x0)
    m2y: float = 0.5 * (y2 + y0)
    ns0: float = INFINITY
    ns1: float = INFINITY
    ns2: float = INFINITY
    nm0: float = INFINITY
    nm1: float = INFINITY
    nm2: float = INFINITY
    fs0: float = 0.0
    fs1: float = 0.0
    fs2: float = 0.0
    zmin: float = INFINITY
    zmax: float = -INFINITY
    sx: float = 0.0
    sy: float = 0.0
    sz: float = 0.0
    sxx: float = 0.0
    sxy: float = 0.0
    syy: float = 0.0
    sxz: float = 0.0
    syz: float = 0.0
    for i in range(start, start + count):
        x = px[i]
        y = py[i]
        z = pz[i]
        d = (x - x0) * (x - x0) + (y - y0) * (y - y0)
        ns0 = min(ns0, d)
        fs0 = max(fs0, d)
        d = (x - x1) * (x - x1) + (y - y1) * (y - y1)
        ns1 = min(ns1, d)
        fs1 = max(fs1, d)
        d = (x - x2) * (x - x2) + (y - y2) * (y - y2)
        ns2 = min(ns2, d)
        fs2 = max(fs2, d)
        nm0 = min(nm0, (x - m0x) * (x - m0x) + (y - m0y) * (y - m0y))
        nm1 = min(nm1, (x - m1x) * (x - m1x) + (y - m1y) * (y - m1y))
        nm2 = min(nm2, (x - m2x) * (x - m2x) + (y - m2y) * (y - m2y))
        zmin = min(zmin, z)
        zmax = max(zmax, z)
        dx = x - cx
        dy = y - cy
        dz = z - zr
        sx += dx
        sy += dy
        sz += dz
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
        sxz += dx * dz
        syz += dy * dz
    stat[0] = sqrt(ns0)
    stat[1] = sqrt(ns1)
    stat[2] = sqrt(ns2)
    stat[3] = sqrt(nm0)
    stat[4] = sqrt(nm1)
    stat[5] = sqrt(nm2)
    stat[6] = sqrt(fs0)
    stat[7] = sqrt(fs1)
    stat[8] = sqrt(fs2)
    stat[ST_ZMIN] = zmin
    stat[ST_ZMAX] = zmax
    if count < MIN_POINTS_FIT:
        return FIT_DEGENERATE, 0.0
    ok, a, b, c, gx, gy, cxx, cxy, cyy, det = _plane_from_sums(count, sx, sy, sz, sxx, sxy, syy, sxz, syz, cx, cy, zr)
    if not ok:
        return FIT_DEGENERATE, 0.0
    plane[0] = a
    plane[1] = b
    plane[2] = c
    # leverage h = 1/n + d^T C^-1 d of each vertex (d from the points' mean):
    # how much a plane fitted to these points amplifies their noise there
    n: float = cython.cast(cython.double, count)
    for k in range(3):
        if k == 0:
            dx, dy = x0 - gx, y0 - gy
        elif k == 1:
            dx, dy = x1 - gx, y1 - gy
        else:
            dx, dy = x2 - gx, y2 - gy
        stat[ST_LEVERAGE + k] = 1.0 / n + (dx * dx * cyy - 2.0 * dx * dy * cxy + dy * dy * cxx) / det
    err: float = 0.0
    for i in range(start, start + count):
        e = fabs(pz[i] - (a * px[i] + b * py[i] + c))
        if e > err:
            err = e
    return FIT_OK, err


@cython.ccall
def vertex_heights(
    M: MeshArrays, rule: cython.int, zshift: float, max_leverage: float, out_z: cython.double[::1]
) -> cython.void:
    """Give every vertex one z from the planes of its unfiltered triangles.

    ``rule`` is Z_MAX, Z_MIN or Z_AVG (paper 3.5).  A plane whose leverage at
    the vertex exceeds ``max_leverage`` (it extrapolates from a few points far
    away) is left out when the vertex has a better one; with dense points no
    plane is left out and this is the paper's rule.  Vertices with no
    unfiltered triangle get 0 (they are not written).  Heights are snapped to float32 so
    the mesh measured here is the mesh written to the STL.
    """
    tv, tplane, tstat, tflag, vx, vy = M.tv, M.tplane, M.tstat, M.tflag, M.vx, M.vy
    nt: cython.Py_ssize_t = M.ctr[C_NT]
    nv: cython.Py_ssize_t = M.ctr[C_NV]
    zmax: cython.double[::1] = np.full(nv, -np.inf)
    zmin: cython.double[::1] = np.full(nv, np.inf)
    zsum: cython.double[::1] = np.zeros(nv)
    cnt: cython.int[::1] = np.zeros(nv, np.int32)
    best_h: cython.double[::1] = np.full(nv, np.inf)
    t: cython.Py_ssize_t
    k: cython.int
    v: cython.Py_ssize_t
    for t in range(nt):
        if tflag[t] & FILTERED:
            continue
        for k in range(3):
            v = tv[t, k]
            best_h[v] = min(best_h[v], tstat[t, ST_LEVERAGE + k])
    for t in range(nt):
        if tflag[t] & FILTERED:
            continue
        a = tplane[t, 0]
        b = tplane[t, 1]
        c = tplane[t, 2]
        for k in range(3):
            v = tv[t, k]
            h = tstat[t, ST_LEVERAGE + k]
            if h > max_leverage and h > best_h[v]:
                continue
            z = a * vx[v] + b * vy[v] + c
            zmax[v] = max(zmax[v], z)
            zmin[v] = min(zmin[v], z)
            zsum[v] += z
            cnt[v] += 1
    for v in range(nv):
        if cnt[v] == 0:
            out_z[v] = 0.0
        elif rule == Z_MAX:
            out_z[v] = snap(zmax[v], zshift)
        elif rule == Z_MIN:
            out_z[v] = snap(zmin[v], zshift)
        else:
            out_z[v] = snap(zsum[v] / cnt[v], zshift)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def triangle_error(M: MeshArrays, vz: cython.double[::1], t: cython.Py_ssize_t) -> float:
    """Mesh (C0) error of triangle t: max |z - mesh(x, y)| over its points."""
    i0, i1, i2 = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
    a, b, c = facet_plane(M.vx[i0], M.vy[i0], vz[i0], M.vx[i1], M.vy[i1], vz[i1], M.vx[i2], M.vy[i2], vz[i2])
    e: float = 0.0
    i: cython.Py_ssize_t
    for i in range(M.ts[t], M.ts[t] + M.tc[t]):
        d = fabs(M.pz[i] - (a * M.px[i] + b * M.py[i] + c))
        if d > e:
            e = d
    return e


@cython.ccall
def c0_errors(
    M: MeshArrays, vz: cython.double[::1], tris: cython.longlong[::1], out_err: cython.double[::1]
) -> cython.void:
    """Mesh (C0) error of each triangle of ``tris``: max |z - mesh(x, y)| over its points."""
    tflag = M.tflag
    j: cython.Py_ssize_t
    t: cython.Py_ssize_t
    for j in prange(tris.shape[0], nogil=True, schedule="static"):
        t = tris[j]
        if tflag[t] & FILTERED:
            out_err[t] = 0.0
        else:
            out_err[t] = triangle_error(M, vz, t)


@cython.ccall
def fit_all(
    nt: cython.Py_ssize_t,
    tv: cython.int[:, ::1],
    ts: cython.longlong[::1],
    tc: cython.longlong[::1],
    vx: cython.double[::1],
    vy: cython.double[::1],
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
    tplane: cython.double[:, ::1],
    terr: cython.double[::1],
    tstat: cython.double[:, ::1],
    tflag: cython.uchar[::1],
    strict: cython.bint,
) -> cython.void:
    """Fit every triangle; with ``strict`` (the paper, 3.4) filter those with too few or collinear points."""
    t: cython.Py_ssize_t
    a: cython.Py_ssize_t
    b: cython.Py_ssize_t
    c: cython.Py_ssize_t
    st: cython.int
    err: float
    for t in prange(nt, nogil=True, schedule="static"):
        a = tv[t, 0]
        b = tv[t, 1]
        c = tv[t, 2]
        st, err = fit_range(px, py, pz, ts[t], tc[t], vx[a], vy[a], vx[b], vy[b], vx[c], vy[c], tplane[t], tstat[t])
        terr[t] = err
        tflag[t] = FILTERED if (strict and st != FIT_OK) else 0


def fit_mesh(mesh, strict):
    """``fit_all`` over a Mesh's first ``mesh.nt`` triangles (planes, errors and stats in place)."""
    m = mesh
    fit_all(m.nt, m.tv, m.ts, m.tc, m.vx, m.vy, m.px, m.py, m.pz, m.tplane, m.terr, m.tstat, m.tflag, strict)


class Heights(NamedTuple):
    """Vertex heights of one unification, and the mesh (C0) error they give."""

    vz: np.ndarray  # (V,) vertex z, centred, float32-exact once shifted
    err_t: np.ndarray  # (T,) max |z - mesh(x, y)| over each triangle's points
    error: float  # the mesh error: the max of err_t over live triangles
    rule: int  # the Z_* rule that won


def unify(mesh, zshift, rules=(Z_LSQ,), max_leverage=MAX_LEVERAGE, guess=None, local=None):
    """Vertex unification (paper 3.5, stages 1 and 3): one height rule for all vertices.

    Each rule of ``rules`` gives a candidate; the one with the lowest mesh
    error wins.  The paper uses ``PAPER_RULES`` (z_max, z_min, z_avg of the
    incident planes); ours is least squares with pinned vertices.  A plane
    whose leverage at a vertex exceeds ``max_leverage`` is left out of that
    vertex's paper candidates when a better one exists (``np.inf`` turns the
    guard off, as the paper has it).  ``guess`` (the previous heights, see
    ``extend_heights``) starts the least-squares solve.

    ``local`` = (previous Heights, free vertex mask, the live triangles
    touching a free vertex): least squares only, the vertices outside the
    mask held, and only those triangles measured again (refine's later rounds, where a round changes a
    few places).
    """
    nt, nv = mesh.nt, mesh.nv
    if local is not None:
        prev, free, touch = local
        vz = lsq_heights(mesh, zshift, tris=touch, held=~free, guess=guess)
        err_t = np.zeros(nt)
        err_t[: len(prev.err_t)] = prev.err_t[:nt]
        c0_errors(mesh.arrays(), vz, touch, err_t)
        return Heights(vz, err_t, float(err_t.max()) if nt else 0.0, Z_LSQ)  # filtered triangles hold 0
    best = None
    every = np.arange(nt)
    for rule in rules:
        if rule == Z_LSQ:
            vz = lsq_heights(mesh, zshift, guess=guess)
        else:
            vz = np.zeros(nv)
            vertex_heights(mesh.arrays(), rule, zshift, max_leverage, vz)
        err_t = np.zeros(nt)
        c0_errors(mesh.arrays(), vz, every, err_t)
        err = float(err_t.max()) if nt else 0.0
        if best is None or err < best.error:
            best = Heights(vz, err_t, err, rule)
    return best


def regular_heights(mesh, fr, meth, nsx, nsy):
    """Planes of the initial triangles (3.4-3.5) and the first vertex heights."""
    fit_mesh(mesh, meth.strict)
    h = unify(mesh, float(fr.shift[2]), meth.rules, meth.max_leverage)
    if len(mesh.live()) == 0:
        raise NothingToMesh(
            f"no triangle of the {nsx}x{nsy} grid holds 3 points off one line: "
            + ("use a coarser --nseg or a denser cloud" if nsx * nsy > 1 else "the cloud is too sparse")
        )
    return h
