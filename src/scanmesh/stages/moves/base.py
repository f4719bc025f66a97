"""What every topology move shares: the scratch rows of the children being built, the queue,
the in-place partition of a triangle's points, and slot bookkeeping (new triangles and vertices,
neighbour links)."""

import cython
import numpy as np

from ...core.tolerances import LONGEST_TIE_REL

if cython.compiled:
    from cython.cimports.libc.math import hypot
    from cython.cimports.scanmesh.core.layout import (
        ALL_FLAGS,
        C_NT,
        C_NV,
        C_QHEAD,
        C_QLEN,
        DIRTY,
        FILTERED,
        FIT_DEGENERATE,
        FIT_OK,
        N_STAT,
        N_TMP,
        QUEUED,
    )
    from cython.cimports.scanmesh.core.predicates import orient
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.fit import fit_range
else:
    from math import hypot

    from ...core.layout import (
        ALL_FLAGS,
        C_NT,
        C_NV,
        C_QHEAD,
        C_QLEN,
        DIRTY,
        FILTERED,
        FIT_DEGENERATE,
        FIT_OK,
        N_STAT,
        N_TMP,
        QUEUED,
    )
    from ...core.predicates import orient
    from ...core.views import MeshArrays, Params
    from ..fit import fit_range

_LONGEST_TIE_REL = cython.declare(cython.double, LONGEST_TIE_REL)


@cython.cclass
class Scratch:
    """The scratch S of a move: its fitted children (rows 0-2 the children of t, 3-4 of its first
    neighbour, 5-6 of the second) waiting to be committed, and two cut lines (x0, y0, x1, y1)."""

    def __init__(self, plane, stat, err, status, start, count, line, line2):
        self.plane, self.stat, self.err = plane, stat, err
        self.status, self.start, self.count = status, start, count
        self.line, self.line2 = line, line2


def scratch():
    """A fresh Scratch S."""
    return Scratch(
        np.zeros((N_TMP, 3)),
        np.zeros((N_TMP, N_STAT)),
        np.zeros(N_TMP),
        np.zeros(N_TMP, np.int64),
        np.zeros(N_TMP, np.int64),
        np.zeros(N_TMP, np.int64),
        np.zeros(4),
        np.zeros(4),
    )


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def on_seam(prm: Params, ax: float, ay: float, bx: float, by: float) -> cython.bint:
    """Whether the side a-b lies on one of a tiled run's seam lines (``prm.seam_*``, tiles/)."""
    return (ax == bx and (ax == prm.seam_x0 or ax == prm.seam_x1)) or (
        ay == by and (ay == prm.seam_y0 or ay == prm.seam_y1)
    )


def in_tiled_run(prm):
    """Whether ``prm`` has seam lines: a tiled run's part or strip (tiles/)."""
    return not np.isnan([prm.seam_x0, prm.seam_x1, prm.seam_y0, prm.seam_y1]).all()


def on_seam_lines(vx, vy, prm):
    """Which of the points (vx, vy) lie on one of the seam lines of ``prm`` (NaN lines: none)."""
    return (vx == prm.seam_x0) | (vx == prm.seam_x1) | (vy == prm.seam_y0) | (vy == prm.seam_y1)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def push(M: MeshArrays, t: cython.Py_ssize_t) -> cython.void:
    if M.tflag[t] & QUEUED:
        return
    M.tflag[t] |= QUEUED
    M.queue[(M.ctr[C_QHEAD] + M.ctr[C_QLEN]) % M.queue.shape[0]] = t
    M.ctr[C_QLEN] += 1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def pop(M: MeshArrays) -> cython.Py_ssize_t:
    t: cython.Py_ssize_t = M.queue[M.ctr[C_QHEAD]]
    M.ctr[C_QHEAD] = (M.ctr[C_QHEAD] + 1) % M.queue.shape[0]
    M.ctr[C_QLEN] -= 1
    M.tflag[t] &= ALL_FLAGS ^ QUEUED
    return t


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def swap_points(
    px: cython.double[::1], py: cython.double[::1], pz: cython.double[::1], i: cython.Py_ssize_t, j: cython.Py_ssize_t
) -> cython.void:
    px[i], px[j] = px[j], px[i]
    py[i], py[j] = py[j], py[i]
    pz[i], pz[j] = pz[j], pz[i]


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def partition(
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
    s: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    l1: cython.double[::1],
    l2: cython.double[::1],
    has_l2: cython.bint,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t]:
    """Three-way in-place partition of points [s, s+c).

    Region 0: left of or on line l1 (ax, ay, bx, by); region 1: otherwise left
    of or on l2 (or everything else when has_l2 is False); region 2: the rest.
    Returns the sizes of regions 0 and 1.
    """
    lo: cython.Py_ssize_t = s
    mid: cython.Py_ssize_t = s
    hi: cython.Py_ssize_t = s + c - 1
    r: cython.int
    # orient(a, b, point) of each line, its sums written out: another module's function is a call
    # per point, never inlined
    ax1, ay1, ex1, ey1 = l1[0], l1[1], l1[2] - l1[0], l1[3] - l1[1]
    ax2: cython.double = 0.0
    ay2: cython.double = 0.0
    ex2: cython.double = 0.0
    ey2: cython.double = 0.0
    if has_l2:
        ax2, ay2, ex2, ey2 = l2[0], l2[1], l2[2] - l2[0], l2[3] - l2[1]
    while mid <= hi:
        x = px[mid]
        y = py[mid]
        if ex1 * (y - ay1) - ey1 * (x - ax1) >= 0.0:
            r = 0
        elif (not has_l2) or ex2 * (y - ay2) - ey2 * (x - ax2) >= 0.0:
            r = 1
        else:
            r = 2
        if r == 0:
            swap_points(px, py, pz, lo, mid)
            lo += 1
            mid += 1
        elif r == 1:
            mid += 1
        else:
            swap_points(px, py, pz, mid, hi)
            hi -= 1
    return lo - s, hi + 1 - lo


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def all_left(
    px: cython.double[::1],
    py: cython.double[::1],
    s: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    ax: float,
    ay: float,
    bx: float,
    by: float,
) -> cython.bint:
    """Whether every point of [s, s+c) is left of or on the line a -> b.

    A vertex put on a side is snapped to its float32 position, which can move
    the new side across a point lying within rounding of the old one; the
    move is then refused, so a point is always inside the triangle owning it.
    """
    i: cython.Py_ssize_t
    for i in range(s, s + c):
        if orient(ax, ay, bx, by, px[i], py[i]) < 0.0:
            return False
    return True


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def star_region(
    mx: float, my: float, ax: float, ay: float, bx: float, by: float, cx: float, cy: float, x: float, y: float
) -> cython.int:
    """Which child of the star (a, b, m), (b, c, m), (c, a, m) holds (x, y): 0, 1 or 2.

    The rays m->a, m->b, m->c cut t into three wedges; a point on a ray goes
    to the first wedge that has it, so every point has exactly one owner.
    """
    if orient(bx, by, mx, my, x, y) >= 0.0 and orient(mx, my, ax, ay, x, y) >= 0.0:
        return 0
    if orient(cx, cy, mx, my, x, y) >= 0.0 and orient(mx, my, bx, by, x, y) >= 0.0:
        return 1
    return 2


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def partition_star(
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
    s: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    mx: float,
    my: float,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    cx: float,
    cy: float,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t]:
    """Three-way in-place partition of points [s, s+c) into the wedges of star_region."""
    lo: cython.Py_ssize_t = s
    mid: cython.Py_ssize_t = s
    hi: cython.Py_ssize_t = s + c - 1
    while mid <= hi:
        r = star_region(mx, my, ax, ay, bx, by, cx, cy, px[mid], py[mid])
        if r == 0:
            swap_points(px, py, pz, lo, mid)
            lo += 1
            mid += 1
        elif r == 1:
            mid += 1
        else:
            swap_points(px, py, pz, mid, hi)
            hi -= 1
    return lo - s, hi + 1 - lo


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def fit_child(
    M: MeshArrays,
    S: Scratch,
    row: cython.Py_ssize_t,
    s: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    cx: float,
    cy: float,
) -> cython.void:
    """Fit the points [s, s+c) of a future child (a, b, c) into scratch row ``row``."""
    st, err = fit_range(M.px, M.py, M.pz, s, c, ax, ay, bx, by, cx, cy, S.plane[row], S.stat[row])
    S.err[row] = err
    S.status[row] = st
    S.start[row] = s
    S.count[row] = c


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def set_triangle(
    M: MeshArrays,
    t: cython.Py_ssize_t,
    a: cython.Py_ssize_t,
    b: cython.Py_ssize_t,
    c: cython.Py_ssize_t,
    n0: cython.Py_ssize_t,
    n1: cython.Py_ssize_t,
    n2: cython.Py_ssize_t,
) -> cython.void:
    M.tv[t, 0] = a
    M.tv[t, 1] = b
    M.tv[t, 2] = c
    M.tn[t, 0] = n0
    M.tn[t, 1] = n1
    M.tn[t, 2] = n2


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def relink(tn: cython.int[:, ::1], n: cython.Py_ssize_t, old: cython.Py_ssize_t, new: cython.Py_ssize_t) -> cython.void:
    """Make triangle n point at ``new`` where it pointed at ``old``."""
    k: cython.int
    if n < 0:
        return
    for k in range(3):
        if tn[n, k] == old:
            tn[n, k] = new
            return


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def store(
    M: MeshArrays,
    S: Scratch,
    t: cython.Py_ssize_t,
    row: cython.Py_ssize_t,
    parent_filtered: cython.bint,
    strict: cython.bint,
    last: float,
) -> cython.void:
    """Copy a fitted child into slot t and queue it.

    A child of a filtered triangle stays filtered; with ``strict`` (the
    paper) so is a child without a plane of its own.  ``last`` is the parent's
    error before its forced split (refine's "did the split help" test).
    """
    k: cython.int
    M.ts[t] = S.start[row]
    M.tc[t] = S.count[row]
    for k in range(3):
        M.tplane[t, k] = S.plane[row, k]
    for k in range(N_STAT):
        M.tstat[t, k] = S.stat[row, k]
    M.terr[t] = S.err[row]
    M.tlast[t] = last
    M.tflag[t] = (M.tflag[t] & QUEUED) | DIRTY
    if parent_filtered or (strict and S.status[row] != FIT_OK):
        M.tflag[t] |= FILTERED
    push(M, t)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def new_triangle(M: MeshArrays) -> cython.Py_ssize_t:
    """Index of a fresh triangle slot (its flags cleared)."""
    t: cython.Py_ssize_t = M.ctr[C_NT]
    M.ctr[C_NT] += 1
    M.tflag[t] = 0
    return t


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def new_vertex(M: MeshArrays, x: float, y: float, pin_z: float) -> cython.Py_ssize_t:
    """Index of a new vertex at (x, y); ``pin_z`` is its fixed height (NaN: free)."""
    m: cython.Py_ssize_t = M.ctr[C_NV]
    M.ctr[C_NV] += 1
    M.vx[m] = x
    M.vy[m] = y
    M.vpin[m] = pin_z
    return m


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def child_ok(S: Scratch, row: cython.Py_ssize_t, parent_filtered: cython.bint, strict: cython.bint) -> cython.bint:
    return parent_filtered or not strict or S.status[row] != FIT_DEGENERATE


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def side_index(tv: cython.int[:, ::1], n: cython.Py_ssize_t, p: cython.Py_ssize_t, q: cython.Py_ssize_t) -> cython.int:
    """Index k of side p -> q in triangle n."""
    k: cython.int
    for k in range(3):
        if tv[n, k] == p and tv[n, (k + 1) % 3] == q:
            return k
    return -1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def longest_side(M: MeshArrays, t: cython.Py_ssize_t) -> tuple[cython.int, float]:
    """(index, length) of the longest side of t; ties go to the lowest index."""
    best: float = -1.0
    k: cython.int = 0
    j: cython.int
    for j in range(3):
        a = M.tv[t, j]
        b = M.tv[t, (j + 1) % 3]
        length = hypot(M.vx[b] - M.vx[a], M.vy[b] - M.vy[a])
        if length > best * (1.0 + _LONGEST_TIE_REL):
            best = length
            k = j
    return k, best
