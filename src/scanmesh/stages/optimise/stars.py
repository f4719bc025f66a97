"""The walks and marks the optimise passes share: a vertex's star, each triangle's worst points
first, the incidence of vertices and triangles, the passes' tunables."""

import cython
import numpy as np
from cython.parallel import prange

from ...core.tolerances import FLIP_GAIN_REL, HEIGHT_GAIN_REL, MINIMAX_STEPS, MINIMAX_TOL_REL
from ..fit import c0_errors
from ..moves.base import on_seam_lines

if cython.compiled:
    from cython.cimports.libc.math import fabs
    from cython.cimports.scanmesh.core.layout import C_NT, FILTERED
    from cython.cimports.scanmesh.core.predicates import facet_plane
    from cython.cimports.scanmesh.core.tolerances import CORE_POINTS, WORST_CANDIDATES
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from math import fabs

    from ...core.layout import C_NT, FILTERED
    from ...core.predicates import facet_plane
    from ...core.tolerances import CORE_POINTS, WORST_CANDIDATES
    from ...core.views import MeshArrays


@cython.cclass
class Tuning:
    """The passes' tunables, passed to the kernels as an argument so a caller (a benchmark, a test)
    can vary them: flip_gain, height_gain, minimax_tol, minimax_steps."""

    def __init__(self, flip_gain, height_gain, minimax_tol, minimax_steps):
        self.flip_gain, self.height_gain = flip_gain, height_gain
        self.minimax_tol, self.minimax_steps = minimax_tol, minimax_steps


TUNING = Tuning(FLIP_GAIN_REL, HEIGHT_GAIN_REL, MINIMAX_TOL_REL, MINIMAX_STEPS)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def walk_ccw(
    M: MeshArrays, t0: cython.Py_ssize_t, v: cython.Py_ssize_t, out_t: cython.longlong[::1]
) -> tuple[cython.Py_ssize_t, cython.int]:
    """The triangles around v counter-clockwise from t0 into out_t, until the walk closes at t0 or
    reaches the outline; (count, 0 closed / 1 at the outline / -1 at a filtered triangle or past
    the size of out_t)."""
    n: cython.Py_ssize_t = 0
    t: cython.Py_ssize_t = t0
    k: cython.int
    while True:
        if n >= out_t.shape[0] or (M.tflag[t] & FILTERED):
            return n, -1
        out_t[n] = t
        n += 1
        k = 0
        while M.tv[t, k] != v:
            k += 1
        t = M.tn[t, (k + 2) % 3]  # across the side w -> v: the next triangle counter-clockwise
        if t < 0:
            return n, 1
        if t == t0:
            return n, 0


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def closed_star(
    M: MeshArrays, t0: cython.Py_ssize_t, v: cython.Py_ssize_t, out_t: cython.longlong[::1]
) -> cython.Py_ssize_t:
    """Triangles around v counter-clockwise from t0 into out_t; their count, or -1 when v is
    on the outline (or next to a filtered triangle) or its star is larger than out_t."""
    n, end = walk_ccw(M, t0, v, out_t)
    return n if end == 0 else -1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def open_star(
    M: MeshArrays, t0: cython.Py_ssize_t, v: cython.Py_ssize_t, out_t: cython.longlong[::1]
) -> cython.Py_ssize_t:
    """The triangles around an outline vertex v, counter-clockwise from the one whose side v -> w is
    on the outline to the one whose side w' -> v is; their count, or -1 when v is not on the outline,
    touches a filtered triangle, or its star is larger than out_t."""
    t: cython.Py_ssize_t = t0
    steps: cython.Py_ssize_t = 0
    k: cython.int
    while True:  # clockwise, across the side v -> next, to the outline
        k = 0
        while M.tv[t, k] != v:
            k += 1
        s = M.tn[t, k]
        if s < 0:
            break
        if M.tflag[s] & FILTERED or s == t0 or steps >= out_t.shape[0]:
            return -1
        t = s
        steps += 1
    n, end = walk_ccw(M, t, v, out_t)
    return n if end == 1 else -1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def star_total(M: MeshArrays, star: cython.longlong[::1], ns: cython.Py_ssize_t) -> cython.Py_ssize_t:
    """How many points the ``ns`` triangles of ``star`` hold: what a collapse of its vertex moves."""
    total: cython.Py_ssize_t = 0
    q: cython.Py_ssize_t
    for q in range(ns):
        total += M.tc[star[q]]
    return total


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def star_neighbours(
    tv: cython.int[:, ::1],
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    out: cython.longlong[::1],
) -> cython.Py_ssize_t:
    """The vertex after v in each triangle of v's (closed) star: v's neighbours, once each."""
    q: cython.Py_ssize_t
    k: cython.int
    for q in range(ns):
        t = star[q]
        k = 0
        while tv[t, k] != v:
            k += 1
        out[q] = tv[t, (k + 1) % 3]
    return ns


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def mark_corners(
    M: MeshArrays, tris: cython.longlong[::1], n: cython.Py_ssize_t, marks: cython.uchar[::1], bits: cython.uchar
) -> cython.void:
    j: cython.Py_ssize_t
    k: cython.int
    for j in range(n):
        t = tris[j]
        if not (M.tflag[t] & FILTERED):
            for k in range(3):
                marks[M.tv[t, k]] |= bits


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def worst_first(M: MeshArrays, vz: cython.double[::1], t: cython.Py_ssize_t) -> cython.double:
    """Put t's CORE_POINTS largest |z - mesh| points at the front of its range (ties may add more), in
    place: the passes test those first, and the heights are solved on them. Returns the largest,
    t's mesh error (fit.triangle_error's number: the same plane and sums), or -1 when t holds no
    more than CORE_POINTS points (all of them lead: nothing is measured)."""
    s: cython.Py_ssize_t = M.ts[t]
    n: cython.Py_ssize_t = M.tc[t]
    if n <= CORE_POINTS:
        return -1.0
    a, b, c = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
    p0, p1, p2 = facet_plane(M.vx[a], M.vy[a], vz[a], M.vx[b], M.vy[b], vz[b], M.vx[c], M.vy[c], vz[c])
    i: cython.Py_ssize_t
    k: cython.int
    j: cython.Py_ssize_t
    top = cython.declare(cython.double[CORE_POINTS])  # the CORE_POINTS largest so far, smallest at top[0]
    # every point whose error reached top[0] as it was scanned (the final top[0] is no lower, so the
    # points that lead are among them): the swaps below visit only these, in the same order
    cand = cython.declare(cython.longlong[WORST_CANDIDATES])
    cerr = cython.declare(cython.double[WORST_CANDIDATES])
    nc: cython.Py_ssize_t = 0
    for k in range(CORE_POINTS):
        top[k] = -1.0
    for i in range(s, s + n):
        e = fabs(M.pz[i] - (p0 * M.px[i] + p1 * M.py[i] + p2))
        if e >= top[0]:
            if nc < WORST_CANDIDATES:
                cand[nc] = i
                cerr[nc] = e
            nc += 1
            if e > top[0]:
                k = 0
                while k + 1 < CORE_POINTS and top[k + 1] < e:
                    top[k] = top[k + 1]
                    k += 1
                top[k] = e
    lo: cython.Py_ssize_t = s
    # the few with |r| >= top[0] swap forward, the rest stay put: a swap moves only places already
    # passed, so each place holds its own point when it is reached
    if nc <= WORST_CANDIDATES:
        for j in range(nc):
            if cerr[j] >= top[0]:
                i = cand[j]
                M.px[lo], M.px[i] = M.px[i], M.px[lo]
                M.py[lo], M.py[i] = M.py[i], M.py[lo]
                M.pz[lo], M.pz[i] = M.pz[i], M.pz[lo]
                lo += 1
        return top[CORE_POINTS - 1]
    for i in range(s, s + n):  # too many candidates to keep (errors rising along the range): scan again
        if fabs(M.pz[i] - (p0 * M.px[i] + p1 * M.py[i] + p2)) >= top[0]:
            M.px[lo], M.px[i] = M.px[i], M.px[lo]
            M.py[lo], M.py[i] = M.py[i], M.py[lo]
            M.pz[lo], M.pz[i] = M.pz[i], M.pz[lo]
            lo += 1
    return top[CORE_POINTS - 1]


@cython.ccall
def worst_first_all(M: MeshArrays, vz: cython.double[::1]) -> cython.void:
    """worst_first on every live triangle, on the cores (each reorders only its own range)."""
    tflag = M.tflag
    nt: cython.Py_ssize_t = M.ctr[C_NT]
    t: cython.Py_ssize_t
    for t in prange(nt, nogil=True, schedule="static"):
        if not (tflag[t] & FILTERED):
            worst_first(M, vz, t)


def star_points(mesh, live):
    """How many points the live triangles around each vertex hold."""
    return np.bincount(mesh.tv[live].ravel(), weights=np.repeat(mesh.tc[live], 3), minlength=mesh.nv)


def incidence(mesh):
    """The live triangles around each vertex as CSR (ptr, triangles), in triangle order."""
    live = mesh.live()
    ptr = np.zeros(mesh.nv + 1, np.int64)
    np.cumsum(np.bincount(mesh.tv[live].ravel(), minlength=mesh.nv), out=ptr[1:])
    tris = np.empty(3 * len(live), np.int64)
    _by_corner(live, mesh.tv, ptr[:-1].copy(), tris)
    return ptr, tris


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _by_corner(
    live: cython.longlong[::1], tv: cython.int[:, ::1], fill: cython.longlong[::1], out: cython.longlong[::1]
) -> cython.void:
    """Each live triangle written at each of its corners' next place (``fill``: where each vertex's
    run starts): a counting sort of the corners, in the order a stable argsort of them gives."""
    j: cython.Py_ssize_t
    k: cython.int
    for j in range(live.shape[0]):
        for k in range(3):
            c = tv[live[j], k]
            out[fill[c]] = live[j]
            fill[c] += 1


def seam_vertices(mesh, prm):
    """The vertices on a tile's seams (prm.seam_*, tiles/): held where they are, at their height,
    so the tiles on both sides of a seam keep the same vertices there."""
    if not prm.seam_lock > 0.0:
        return np.zeros(mesh.nv, bool)
    return on_seam_lines(mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], prm)


def errors(mesh, vz):
    """The mesh (C0) error of every triangle (0 for filtered ones)."""
    m = mesh
    err_t = np.zeros(m.nt)
    c0_errors(m.arrays(), vz, np.arange(m.nt), err_t)
    return err_t
