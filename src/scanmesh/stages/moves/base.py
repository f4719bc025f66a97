"""What every topology move shares: the scratch rows of the children being built, the queue,
the in-place partition of a triangle's points, and slot bookkeeping (new triangles and vertices,
neighbour links)."""

from collections import namedtuple

import numpy as np
from numba import njit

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
from ...core.tolerances import LONGEST_TIE_REL, NUMBA_OPTS
from ..fit import fit_range

# The scratch S of a move: its fitted children (rows 0-2 the children of t, 3-4 of its first
# neighbour, 5-6 of the second) waiting to be committed, and two cut lines (x0, y0, x1, y1).
Scratch = namedtuple("Scratch", "plane stat err status start count line line2")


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


@njit(**NUMBA_OPTS)
def on_seam(prm, ax, ay, bx, by):
    """Whether the side a-b lies on one of a tiled run's seam lines (``prm.seam_*``, tiles/)."""
    return (ax == bx and (ax == prm.seam_x0 or ax == prm.seam_x1)) or (
        ay == by and (ay == prm.seam_y0 or ay == prm.seam_y1)
    )


def on_seam_lines(vx, vy, prm):
    """Which of the points (vx, vy) lie on one of the seam lines of ``prm`` (NaN lines: none)."""
    return (vx == prm.seam_x0) | (vx == prm.seam_x1) | (vy == prm.seam_y0) | (vy == prm.seam_y1)


@njit(**NUMBA_OPTS)
def push(M, t):
    tflag, queue, ctr = M.tflag, M.queue, M.ctr
    if tflag[t] & QUEUED:
        return
    tflag[t] |= QUEUED
    queue[(ctr[C_QHEAD] + ctr[C_QLEN]) % queue.shape[0]] = t
    ctr[C_QLEN] += 1


@njit(**NUMBA_OPTS)
def pop(M):
    tflag, queue, ctr = M.tflag, M.queue, M.ctr
    t = queue[ctr[C_QHEAD]]
    ctr[C_QHEAD] = (ctr[C_QHEAD] + 1) % queue.shape[0]
    ctr[C_QLEN] -= 1
    tflag[t] &= ALL_FLAGS ^ QUEUED
    return t


@njit(**NUMBA_OPTS)
def swap_points(px, py, pz, i, j):
    px[i], px[j] = px[j], px[i]
    py[i], py[j] = py[j], py[i]
    pz[i], pz[j] = pz[j], pz[i]


@njit(**NUMBA_OPTS)
def partition(px, py, pz, s, c, l1, l2, has_l2):
    """Three-way in-place partition of points [s, s+c).

    Region 0: left of or on line l1 (ax, ay, bx, by); region 1: otherwise left
    of or on l2 (or everything else when has_l2 is False); region 2: the rest.
    Returns the sizes of regions 0 and 1.
    """
    lo = s
    mid = s
    hi = s + c - 1
    while mid <= hi:
        x = px[mid]
        y = py[mid]
        if orient(l1[0], l1[1], l1[2], l1[3], x, y) >= 0.0:
            r = 0
        elif (not has_l2) or orient(l2[0], l2[1], l2[2], l2[3], x, y) >= 0.0:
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


@njit(**NUMBA_OPTS)
def all_left(px, py, s, c, ax, ay, bx, by):
    """Whether every point of [s, s+c) is left of or on the line a -> b.

    A vertex put on a side is snapped to its float32 position, which can move
    the new side across a point lying within rounding of the old one; the
    move is then refused, so a point is always inside the triangle owning it.
    """
    for i in range(s, s + c):
        if orient(ax, ay, bx, by, px[i], py[i]) < 0.0:
            return False
    return True


@njit(**NUMBA_OPTS)
def star_region(mx, my, ax, ay, bx, by, cx, cy, x, y):
    """Which child of the star (a, b, m), (b, c, m), (c, a, m) holds (x, y): 0, 1 or 2.

    The rays m->a, m->b, m->c cut t into three wedges; a point on a ray goes
    to the first wedge that has it, so every point has exactly one owner.
    """
    if orient(bx, by, mx, my, x, y) >= 0.0 and orient(mx, my, ax, ay, x, y) >= 0.0:
        return 0
    if orient(cx, cy, mx, my, x, y) >= 0.0 and orient(mx, my, bx, by, x, y) >= 0.0:
        return 1
    return 2


@njit(**NUMBA_OPTS)
def partition_star(px, py, pz, s, c, mx, my, ax, ay, bx, by, cx, cy):
    """Three-way in-place partition of points [s, s+c) into the wedges of star_region."""
    lo = s
    mid = s
    hi = s + c - 1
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


@njit(**NUMBA_OPTS)
def fit_child(M, S, row, s, c, ax, ay, bx, by, cx, cy):
    """Fit the points [s, s+c) of a future child (a, b, c) into scratch row ``row``."""
    px, py, pz = M.px, M.py, M.pz
    tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c = S.plane, S.stat, S.err, S.status, S.start, S.count
    st, err = fit_range(px, py, pz, s, c, ax, ay, bx, by, cx, cy, tmp_plane[row], tmp_stat[row])
    tmp_err[row] = err
    tmp_st[row] = st
    tmp_s[row] = s
    tmp_c[row] = c


@njit(**NUMBA_OPTS)
def set_triangle(M, t, a, b, c, n0, n1, n2):
    tv, tn = M.tv, M.tn
    tv[t, 0] = a
    tv[t, 1] = b
    tv[t, 2] = c
    tn[t, 0] = n0
    tn[t, 1] = n1
    tn[t, 2] = n2


@njit(**NUMBA_OPTS)
def relink(tn, n, old, new):
    """Make triangle n point at ``new`` where it pointed at ``old``."""
    if n < 0:
        return
    for k in range(3):
        if tn[n, k] == old:
            tn[n, k] = new
            return


@njit(**NUMBA_OPTS)
def store(M, S, t, row, parent_filtered, strict, last):
    """Copy a fitted child into slot t and queue it.

    A child of a filtered triangle stays filtered; with ``strict`` (the
    paper) so is a child without a plane of its own.  ``last`` is the parent's
    error before its forced split (refine's "did the split help" test).
    """
    ts, tc, tplane, terr, tstat, tflag, tlast = M.ts, M.tc, M.tplane, M.terr, M.tstat, M.tflag, M.tlast
    tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c = S.plane, S.stat, S.err, S.status, S.start, S.count
    ts[t] = tmp_s[row]
    tc[t] = tmp_c[row]
    for k in range(3):
        tplane[t, k] = tmp_plane[row, k]
    for k in range(N_STAT):
        tstat[t, k] = tmp_stat[row, k]
    terr[t] = tmp_err[row]
    tlast[t] = last
    tflag[t] = (tflag[t] & QUEUED) | DIRTY
    if parent_filtered or (strict and tmp_st[row] != FIT_OK):
        tflag[t] |= FILTERED
    push(M, t)


@njit(**NUMBA_OPTS)
def new_triangle(M):
    """Index of a fresh triangle slot (its flags cleared)."""
    tflag, ctr = M.tflag, M.ctr
    t = ctr[C_NT]
    ctr[C_NT] += 1
    tflag[t] = 0
    return t


@njit(**NUMBA_OPTS)
def new_vertex(M, x, y, pin_z):
    """Index of a new vertex at (x, y); ``pin_z`` is its fixed height (NaN: free)."""
    vx, vy, vpin, ctr = M.vx, M.vy, M.vpin, M.ctr
    m = ctr[C_NV]
    ctr[C_NV] += 1
    vx[m] = x
    vy[m] = y
    vpin[m] = pin_z
    return m


@njit(**NUMBA_OPTS)
def child_ok(S, row, parent_filtered, strict):
    return parent_filtered or not strict or S.status[row] != FIT_DEGENERATE


@njit(**NUMBA_OPTS)
def side_index(tv, n, p, q):
    """Index k of side p -> q in triangle n."""
    for k in range(3):
        if tv[n, k] == p and tv[n, (k + 1) % 3] == q:
            return k
    return -1


@njit(**NUMBA_OPTS)
def longest_side(M, t):
    """(index, length) of the longest side of t; ties go to the lowest index."""
    vx, vy, tv = M.vx, M.vy, M.tv
    best = -1.0
    k = 0
    for j in range(3):
        a = tv[t, j]
        b = tv[t, (j + 1) % 3]
        length = np.hypot(vx[b] - vx[a], vy[b] - vy[a])
        if length > best * (1.0 + LONGEST_TIE_REL):
            best = length
            k = j
    return k, best
