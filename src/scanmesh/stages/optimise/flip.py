"""Data-dependent edge flips: the diagonal of two live triangles is swapped when the other one
gives their points a lower max error (long triangles grow along ridges and valleys)."""

import cython
import numpy as np
from cython.parallel import prange

from ...core.tolerances import COARSEN_MAX_POINTS, FLIP_SWEEPS
from .stars import TUNING

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs
    from cython.cimports.scanmesh.core.layout import (
        C_NT,
        C_PEND,
        FILTERED,
        MARK_ALL,
        MARK_COARSEN,
        MARK_FLIP,
        MARK_FLIP_NEXT,
        MARK_HEIGHT,
    )
    from cython.cimports.scanmesh.core.predicates import facet_plane, fine
    from cython.cimports.scanmesh.core.tolerances import CORE_POINTS
    from cython.cimports.scanmesh.core.views import MeshArrays
    from cython.cimports.scanmesh.stages.fit import triangle_error
    from cython.cimports.scanmesh.stages.moves.flip import flip_side
    from cython.cimports.scanmesh.stages.optimise.stars import Tuning, worst_first
else:
    from math import fabs
    from math import inf as INFINITY

    from ...core.layout import C_NT, C_PEND, FILTERED, MARK_ALL, MARK_COARSEN, MARK_FLIP, MARK_FLIP_NEXT, MARK_HEIGHT
    from ...core.predicates import facet_plane, fine
    from ...core.tolerances import CORE_POINTS
    from ...core.views import MeshArrays
    from ..fit import triangle_error
    from ..moves.flip import flip_side
    from .stars import Tuning, worst_first

_MAX_POINTS = cython.declare(cython.Py_ssize_t, COARSEN_MAX_POINTS)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _pair_error(
    M: MeshArrays,
    vz: cython.double[::1],
    a: cython.Py_ssize_t,
    b: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    d: cython.Py_ssize_t,
    i0: cython.Py_ssize_t,
    n0: cython.Py_ssize_t,
    i1: cython.Py_ssize_t,
    n1: cython.Py_ssize_t,
    limit: cython.double,
) -> cython.double:
    """Max |z - mesh| over the points [i0, i0+n0) and [i1, i1+n1) on (c, a, d) and (d, b, c): the
    quad split along c-d, a point on c-d counted to the first. inf as soon as it passes ``limit``."""
    p00, p01, p02 = facet_plane(M.vx[c], M.vy[c], vz[c], M.vx[a], M.vy[a], vz[a], M.vx[d], M.vy[d], vz[d])
    p10, p11, p12 = facet_plane(M.vx[d], M.vy[d], vz[d], M.vx[b], M.vy[b], vz[b], M.vx[c], M.vy[c], vz[c])
    worst: cython.double = 0.0
    i: cython.Py_ssize_t
    r: cython.int
    dx: cython.double = M.vx[d]
    dy: cython.double = M.vy[d]
    ex: cython.double = M.vx[c] - dx  # orient(d, c, point), its sums written out: another module's
    ey: cython.double = M.vy[c] - dy  # function is a call per point, never inlined
    for r in range(4):  # the worst points of each (at the front of its range) first
        s, n = (i0, n0) if r % 2 == 0 else (i1, n1)
        lo, hi = (s, s + min(n, CORE_POINTS)) if r < 2 else (s + min(n, CORE_POINTS), s + n)
        for i in range(lo, hi):
            if ex * (M.py[i] - dy) - ey * (M.px[i] - dx) >= 0.0:
                e = fabs(M.pz[i] - (p00 * M.px[i] + p01 * M.py[i] + p02))
            else:
                e = fabs(M.pz[i] - (p10 * M.px[i] + p11 * M.py[i] + p12))
            if e > worst:
                worst = e
                if worst > limit:
                    return INFINITY
    return worst


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def flip_pass(
    M: MeshArrays,
    vz: cython.double[::1],
    err_t: cython.double[::1],  # each triangle's error, < 0 when unknown
    area_floor: cython.double,
    tune: Tuning,
    marks: cython.uchar[::1],
    start: cython.Py_ssize_t,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t]:
    """One sweep of data-dependent flips over the sides with a marked corner (each side once), from
    triangle ``start`` on: the diagonal of two live triangles is swapped when the other one gives
    their points a max error lower by ``tune.flip_gain`` (heights held) and both new triangles are
    fine. A flip lowers the larger of the two errors, so sweeps cannot cycle. Returns (flips, where
    it stopped): short of the end when the point arrays need room (the caller makes room and goes
    on from there, so the sweep is the same whenever the room runs out)."""
    px, vx, vy, tv, tn, ts, tc, tflag, ctr = M.px, M.vx, M.vy, M.tv, M.tn, M.ts, M.tc, M.tflag, M.ctr
    nt: cython.Py_ssize_t = ctr[C_NT]
    made: cython.Py_ssize_t = 0
    t: cython.Py_ssize_t
    k: cython.int
    m: cython.int
    for t in range(start, nt):
        if tflag[t] & FILTERED:
            continue
        for k in range(3):
            s = tn[t, k]
            if s < t or (tflag[s] & FILTERED):  # s < t: seen from s (and -1: the outline)
                continue
            a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
            m = 0
            while tv[s, m] != b:
                m += 1
            d = tv[s, (m + 2) % 3]
            if not ((marks[a] | marks[b] | marks[c] | marks[d]) & MARK_FLIP):
                continue
            if tc[t] + tc[s] > _MAX_POINTS:
                continue  # the same bound on the work of one move as coarsening has
            if err_t[t] < 0.0:  # measured when first needed (most sides are not looked at)
                err_t[t] = triangle_error(M, vz, t)
            if err_t[s] < 0.0:
                err_t[s] = triangle_error(M, vz, s)
            old = max(err_t[t], err_t[s])
            if old <= 0.0:
                continue
            # the new pair must be counter-clockwise and fine (so the quad is convex)
            if not (
                fine(vx[c], vy[c], vx[a], vy[a], vx[d], vy[d], area_floor)
                and fine(vx[d], vy[d], vx[b], vy[b], vx[c], vy[c], area_floor)
            ):
                continue
            limit = old * (1.0 - tune.flip_gain)
            if _pair_error(M, vz, a, b, c, d, ts[t], tc[t], ts[s], tc[s], limit) > limit:
                continue
            if ctr[C_PEND] + tc[t] + tc[s] > px.shape[0]:
                return made, t
            flip_side(M, t, k, s, d)
            err_t[t] = worst_first(M, vz, t)  # the largest, or -1: measured when next needed
            err_t[s] = worst_first(M, vz, s)
            marks[a] |= MARK_COARSEN | MARK_HEIGHT | MARK_FLIP_NEXT
            marks[b] |= MARK_COARSEN | MARK_HEIGHT | MARK_FLIP_NEXT
            marks[c] |= MARK_COARSEN | MARK_HEIGHT | MARK_FLIP_NEXT
            marks[d] |= MARK_COARSEN | MARK_HEIGHT | MARK_FLIP_NEXT
            made += 1
            break  # t is another triangle now: its sides are looked at next sweep
    return made, nt


@cython.ccall
def measure_marked(
    M: MeshArrays, vz: cython.double[::1], err_t: cython.double[::1], marks: cython.uchar[::1]
) -> cython.void:
    """err_t of each live triangle with a corner marked for flips, where still unknown, on the cores:
    the numbers the sweep would measure one by one as it reaches them."""
    tv, tflag = M.tv, M.tflag
    nt: cython.Py_ssize_t = M.ctr[C_NT]
    t: cython.Py_ssize_t
    for t in prange(nt, nogil=True, schedule="static"):
        if err_t[t] < 0.0 and not (tflag[t] & FILTERED):
            if (marks[tv[t, 0]] | marks[tv[t, 1]] | marks[tv[t, 2]]) & MARK_FLIP:
                err_t[t] = triangle_error(M, vz, t)


def flip(mesh, vz, prm, marks=None, tune=TUNING):
    """Sweeps of ``flip_pass`` until one flips nothing (at most FLIP_SWEEPS); returns the flips."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8) if marks is None else marks
    err_t = np.full(mesh.nt, -1.0)  # unknown yet
    total = 0
    for _ in range(FLIP_SWEEPS):
        measure_marked(mesh.arrays(), vz, err_t, marks)
        made, stop = 0, 0
        while True:
            m, stop = flip_pass(mesh.arrays(), vz, err_t, prm.area_floor, tune, marks, stop)
            made += m
            if stop >= mesh.nt:
                break
            mesh.ensure_points(COARSEN_MAX_POINTS)  # compacts in place while the room allows
        # what this sweep flipped is looked at by the next one
        marks[:] = (marks & (MARK_ALL ^ MARK_FLIP)) | ((marks & MARK_FLIP_NEXT) >> 2)
        total += made
        if made == 0:
            break
    return total
