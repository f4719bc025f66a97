"""Conforming topology moves on the mesh arrays (the kernels of refine.py).

Every move also splits the triangle across every side it puts a new vertex
on, so the triangulation is conforming after every move (no T-junction, ever):

split_side (categories 3 and 5, and a pin that falls on a side): a new
vertex m on side a->b of t::

            c                       c
           / \\                     /|\\
          /   \\                   / | \\
         /  t  \\                 /t1|t2\\
        a-------b      ->       a---m---b
         \\  n  /                 \\n2|n1/
          \\   /                   \\ | /
            d                       d

cut_corner (categories 1, 2, 4): points C2 on S1->S2 and C1 on S3->S1 at the
same distance from S1 cut t into the corner K = (S1, C2, C1) and the
quadrilateral (C2, S2, S3, C1), which is split along its shorter diagonal.

insert_cavity (a pin, ours): Bowyer-Watson; the triangles around t whose
circumcircle holds the new vertex m are remade as a fan around m, so pinned
points grow well-shaped triangles as greedy insertion does.  Their points go
to the end of the point arrays (see mesh.py), the one move that does not
partition in place.

insert_star (a pin where the cavity is refused): a new vertex m cuts t into
(a, b, m), (b, c, m) and (c, a, m).

A move first partitions the affected point ranges and fits every child; it
is refused (nothing is changed) when a child would be smaller than the area
floor or a sliver (``fine``), or, with ``prm.strict`` (the paper's termination), would hold points it
cannot fit a plane to.

Kernels take the mesh arrays as one tuple ``M`` (see ``Mesh.arrays``) and the
scratch rows of the children being built as ``S`` (see ``scratch``).
"""

import numpy as np
from numba import njit

from .fit import fit_range, snap
from .layout import (
    ALL_FLAGS,
    C_CAT,
    C_NT,
    C_NV,
    C_PEND,
    C_QHEAD,
    C_QLEN,
    DIRTY,
    FILTERED,
    FIT_DEGENERATE,
    FIT_OK,
    MADE,
    N_STAT,
    NEED_POINTS,
    QUEUED,
    REFUSED,
)
from .mesh import settle
from .tolerances import (
    CUT_SLIVER_REL,
    LEPP_MAX_PATH,
    LONGEST_TIE_REL,
    MAX_CAVITY,
    NUMBA_OPTS,
    PIN_SNAP_FLOORS,
    SEAM_SEAT_SPLITS,
    SIDE_MARGIN_REL,
    SLIVER_REL,
)

# room one pop of the queue may need: a LEPP path of splits (2 triangles and
# 1 vertex each) plus a fallback split or a corner cut
ROOM_TRIANGLES = 2 * LEPP_MAX_PATH + 8
ROOM_VERTICES = LEPP_MAX_PATH + 4

# scratch child rows: 0-2 children of t, 3-4 first neighbour, 5-6 second
N_TMP = 7


def scratch():
    """The scratch tuple S: fitted children waiting to be committed, and two cut lines."""
    return (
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
def orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of (a, b, c): > 0 when c is left of a -> b."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(**NUMBA_OPTS)
def on_seam(prm, ax, ay, bx, by):
    """Whether the side a-b lies on one of a tiled run's seam lines (``prm.seam_*``, tiles.py)."""
    return (ax == bx and (ax == prm.seam_x0 or ax == prm.seam_x1)) or (
        ay == by and (ay == prm.seam_y0 or ay == prm.seam_y1)
    )


def on_seam_lines(vx, vy, prm):
    """Which of the points (vx, vy) lie on one of the seam lines of ``prm`` (NaN lines: none)."""
    return (vx == prm.seam_x0) | (vx == prm.seam_x1) | (vy == prm.seam_y0) | (vy == prm.seam_y1)


@njit(**NUMBA_OPTS)
def fine(ax, ay, bx, by, cx, cy, floor, rel=SLIVER_REL):
    """Whether (a, b, c) may be a child: counter-clockwise, at least ``floor`` in area, and
    not a sliver (its height at least ``rel`` of its longest side, which a referee
    would otherwise read as a vertex on an edge, a T-junction)."""
    o = orient(ax, ay, bx, by, cx, cy)
    longest2 = max((bx - ax) ** 2 + (by - ay) ** 2, (cx - bx) ** 2 + (cy - by) ** 2, (ax - cx) ** 2 + (ay - cy) ** 2)
    return o >= 2.0 * floor and o >= rel * longest2


@njit(**NUMBA_OPTS)
def push(t, tflag, queue, ctr):
    if tflag[t] & QUEUED:
        return
    tflag[t] |= QUEUED
    queue[(ctr[C_QHEAD] + ctr[C_QLEN]) % queue.shape[0]] = t
    ctr[C_QLEN] += 1


@njit(**NUMBA_OPTS)
def pop(tflag, queue, ctr):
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
    px, py, pz = M[0], M[1], M[2]
    tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c = S[0], S[1], S[2], S[3], S[4], S[5]
    st, err = fit_range(px, py, pz, s, c, ax, ay, bx, by, cx, cy, tmp_plane[row], tmp_stat[row])
    tmp_err[row] = err
    tmp_st[row] = st
    tmp_s[row] = s
    tmp_c[row] = c


@njit(**NUMBA_OPTS)
def set_triangle(tv, tn, t, a, b, c, n0, n1, n2):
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
    ts, tc, tplane, terr, tstat, tflag, tlast, queue, ctr = M[8], M[9], M[10], M[11], M[12], M[13], M[14], M[15], M[16]
    tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c = S[0], S[1], S[2], S[3], S[4], S[5]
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
    push(t, tflag, queue, ctr)


@njit(**NUMBA_OPTS)
def new_triangle(M):
    """Index of a fresh triangle slot (its flags cleared)."""
    tflag, ctr = M[13], M[16]
    t = ctr[C_NT]
    ctr[C_NT] += 1
    tflag[t] = 0
    return t


@njit(**NUMBA_OPTS)
def new_vertex(M, x, y, pin_z):
    """Index of a new vertex at (x, y); ``pin_z`` is its fixed height (NaN: free)."""
    vx, vy, vpin, ctr = M[3], M[4], M[5], M[16]
    m = ctr[C_NV]
    ctr[C_NV] += 1
    vx[m] = x
    vy[m] = y
    vpin[m] = pin_z
    return m


@njit(**NUMBA_OPTS)
def child_ok(S, row, parent_filtered, strict):
    return parent_filtered or not strict or S[3][row] != FIT_DEGENERATE


@njit(**NUMBA_OPTS)
def side_index(tv, n, p, q):
    """Index k of side p -> q in triangle n."""
    for k in range(3):
        if tv[n, k] == p and tv[n, (k + 1) % 3] == q:
            return k
    return -1


@njit(**NUMBA_OPTS)
def split_in_two(M, S, prm, t, k, mx, my, row, shape=True):
    """Partition and fit the two children of t split at m on its side k.

    Children: (a, m, c) in ``row``, (m, b, c) in ``row + 1``, with side k =
    a -> b and c opposite.  Returns False when the split would break a child
    (with ``shape``, also when a child would be a sliver).
    """
    vx, vy, tv, ts, tc, tflag = M[3], M[4], M[6], M[8], M[9], M[13]
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    c = tv[t, (k + 2) % 3]
    xa, ya, xb, yb, xc, yc = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
    if shape and not (fine(xa, ya, mx, my, xc, yc, prm.area_floor) and fine(mx, my, xb, yb, xc, yc, prm.area_floor)):
        return False
    line = S[6]
    line[0], line[1], line[2], line[3] = mx, my, xc, yc
    c0, c1 = partition(M[0], M[1], M[2], ts[t], tc[t], line, line, False)
    if not (all_left(M[0], M[1], ts[t], c0, xa, ya, mx, my) and all_left(M[0], M[1], ts[t] + c0, c1, mx, my, xb, yb)):
        return False
    fit_child(M, S, row, ts[t], c0, xa, ya, mx, my, xc, yc)
    fit_child(M, S, row + 1, ts[t] + c0, c1, mx, my, xb, yb, xc, yc)
    filt = (tflag[t] & FILTERED) != 0
    strict = prm.strict > 0.0
    return child_ok(S, row, filt, strict) and child_ok(S, row + 1, filt, strict)


@njit(**NUMBA_OPTS)
def commit_in_two(M, S, prm, t, k, m, partner_first, partner_second, second, row):
    """Rewrite t as (a, m, c) and create ``second`` = (m, b, c) from rows ``row``, ``row + 1``.

    ``partner_first`` / ``partner_second`` are the triangles across a -> m
    and m -> b (the other side's halves).
    """
    tv, tn, tflag, tlast = M[6], M[7], M[13], M[14]
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    c = tv[t, (k + 2) % 3]
    o_bc = tn[t, (k + 1) % 3]
    o_ca = tn[t, (k + 2) % 3]
    filt = (tflag[t] & FILTERED) != 0
    last = tlast[t]
    set_triangle(tv, tn, t, a, m, c, partner_first, second, o_ca)
    set_triangle(tv, tn, second, m, b, c, partner_second, o_bc, t)
    relink(tn, o_bc, t, second)
    strict = prm.strict > 0.0
    store(M, S, t, row, filt, strict, last)
    store(M, S, second, row + 1, filt, strict, last)


@njit(**NUMBA_OPTS)
def float32_step(v, shift, step):
    """The float32 output position ``step`` (-1, 0, +1) ulps from the float32-exact ``v``."""
    if step == 0:
        return v
    return np.float64(np.nextafter(np.float32(v + shift), np.float32(step * np.inf))) - shift


@njit(**NUMBA_OPTS)
def split_side(M, S, prm, t, k, mx, my, pin_z):
    """Insert a vertex at (mx, my) on side k of t and on the same side of its neighbour.

    (mx, my) is float32-exact, so it lies on the side only to within rounding;
    when that puts a point of t or of the neighbour outside its child (points
    exactly on the side: lattice data), the eight float32 positions around it
    are tried in turn, the first that keeps every point inside wins.
    """
    vx, vy, tv, tn = M[3], M[4], M[6], M[7]
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    if prm.seam_lock > 0.0 and on_seam(prm, vx[a], vy[a], vx[b], vy[b]):
        return False  # a tile's seam was decided with its neighbour's points: it gets no vertex here
    n = tn[t, k]
    kn = side_index(tv, n, b, a) if n >= 0 else -1
    if n >= 0 and kn < 0:
        return False
    seam = on_seam(prm, vx[a], vy[a], vx[b], vy[b])
    found = False
    for trial in range(9):
        sx, sy = (trial % 3 - 1, trial // 3 - 1) if trial > 0 else (0, 0)
        if trial == 4 or (seam and ((vx[a] == vx[b] and sx != 0) or (vy[a] == vy[b] and sy != 0))):
            continue  # (0, 0): the first trial; a vertex on a seam stays on its line
        x = float32_step(mx, prm.xshift, sx)
        y = float32_step(my, prm.yshift, sy)
        if split_in_two(M, S, prm, t, k, x, y, 0) and (n < 0 or split_in_two(M, S, prm, n, kn, x, y, 3)):
            found = True
            mx, my = x, y
            break
    if not found:
        return False
    m = new_vertex(M, mx, my, pin_z)
    t2 = new_triangle(M)
    n2 = new_triangle(M) if n >= 0 else -1
    # t = (a, m, c) faces n's second half (m, a, d); t2 = (m, b, c) faces n's first (b, m, d)
    commit_in_two(M, S, prm, t, k, m, n2, n, t2, 0)
    if n >= 0:
        commit_in_two(M, S, prm, n, kn, m, t2, t, n2, 3)
    return True


@njit(**NUMBA_OPTS)
def _outline_side(M, x, y, border, nb):
    """(t, k, v): the axis-parallel outline side k of t that (x, y) lies inside of, among the triangles
    border[:nb[0]]; or v, a vertex already at (x, y); (-1, -1, -1) when neither."""
    vx, vy, tv, tn = M[3], M[4], M[6], M[7]
    for j in range(nb[0]):
        t = border[j]
        for k in range(3):
            if tn[t, k] >= 0:
                continue
            a, b = tv[t, k], tv[t, (k + 1) % 3]
            for v in (a, b):
                if vx[v] == x and vy[v] == y:
                    return -1, -1, v
            if (vx[a] == x and vx[b] == x and min(vy[a], vy[b]) < y < max(vy[a], vy[b])) or (
                vy[a] == y and vy[b] == y and min(vx[a], vx[b]) < x < max(vx[a], vx[b])
            ):
                return t, k, -1
    return -1, -1, -1


@njit(**NUMBA_OPTS)
def pin_on_outline(M, S, prm, x, y, z, border, nb):
    """Put a vertex pinned at height z at (x, y), which lies on an axis-parallel outline side: a
    tile's seam vertex, decided before the tile (tiles.py) by a mesh of its own. The triangle on that
    side is first split at its longest side while that is another side (as longest-edge bisection
    would reach it: each seam vertex gets triangles of its own size, not a sliver of a fan from one
    grid corner), then the side is split there whatever the shape of the halves. ``border[:nb[0]]``
    lists the triangles that may hold such sides (new ones are appended). A vertex already at (x, y)
    is pinned. Returns the vertex, or -1 when (x, y) is on no such side or a point would leave its half."""
    vx, vy, vpin, tv, ctr = M[3], M[4], M[5], M[6], M[16]
    t, k, v = _outline_side(M, x, y, border, nb)
    if v >= 0:
        vpin[v] = z
        return v
    for _ in range(SEAM_SEAT_SPLITS):
        if t < 0:
            return -1
        kl, _ = longest_side(vx, vy, tv, t)
        if kl == k:
            break
        first = ctr[C_NT]
        if not split_midpoint(M, S, prm, t, kl):  # prm locks the seams: no vertex lands on one here
            break
        for u in range(first, ctr[C_NT]):
            border[nb[0]] = u
            nb[0] += 1
        t, k, v = _outline_side(M, x, y, border, nb)
    if t < 0 or not split_in_two(M, S, prm, t, k, x, y, 0, False):
        return -1
    m = new_vertex(M, x, y, z)
    t2 = new_triangle(M)
    commit_in_two(M, S, prm, t, k, m, -1, -1, t2, 0)
    border[nb[0]] = t2
    nb[0] += 1
    return m


@njit(**NUMBA_OPTS)
def split_midpoint(M, S, prm, t, k):
    """split_side at the midpoint of side k (snapped to its float32 output position)."""
    vx, vy, tv = M[3], M[4], M[6]
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    mx = snap(0.5 * (vx[a] + vx[b]), prm.xshift)
    my = snap(0.5 * (vy[a] + vy[b]), prm.yshift)
    return split_side(M, S, prm, t, k, mx, my, np.nan)


@njit(**NUMBA_OPTS)
def cut_corner(M, S, prm, t, k, dist):
    """Cut the corner at vertex k of t with C2, C1 at ``dist`` from it on both sides."""
    vx, vy, tv, tn, ts, tc, tflag, tlast = M[3], M[4], M[6], M[7], M[8], M[9], M[13], M[14]
    s1 = tv[t, k]
    s2 = tv[t, (k + 1) % 3]
    s3 = tv[t, (k + 2) % 3]
    n0 = tn[t, k]  # across S1 -> S2
    n1 = tn[t, (k + 1) % 3]  # across S2 -> S3
    n2 = tn[t, (k + 2) % 3]  # across S3 -> S1
    x1, y1, x2, y2, x3, y3 = vx[s1], vy[s1], vx[s2], vy[s2], vx[s3], vy[s3]
    if prm.seam_lock > 0.0 and (on_seam(prm, x1, y1, x2, y2) or on_seam(prm, x3, y3, x1, y1)):
        return False
    l12 = np.hypot(x2 - x1, y2 - y1)
    l13 = np.hypot(x3 - x1, y3 - y1)
    if not (dist > SIDE_MARGIN_REL * max(l12, l13)) or dist > (1.0 - SIDE_MARGIN_REL) * min(l12, l13):
        return False
    c2x = snap(x1 + dist * (x2 - x1) / l12, prm.xshift)
    c2y = snap(y1 + dist * (y2 - y1) / l12, prm.yshift)
    c1x = snap(x1 + dist * (x3 - x1) / l13, prm.xshift)
    c1y = snap(y1 + dist * (y3 - y1) / l13, prm.yshift)
    diag_a = np.hypot(x3 - c2x, y3 - c2y) <= np.hypot(x2 - c1x, y2 - c1y)  # C2-S3 shorter than C1-S2
    line, line2 = S[6], S[7]
    # children of t: K = (S1, C2, C1) in row 0, Q1 row 1, Q2 row 2
    if diag_a:
        q1 = (c2x, c2y, x2, y2, x3, y3)
        q2 = (c2x, c2y, x3, y3, c1x, c1y)
        line2[0], line2[1], line2[2], line2[3] = x3, y3, c2x, c2y
    else:
        q1 = (c2x, c2y, x2, y2, c1x, c1y)
        q2 = (x2, y2, x3, y3, c1x, c1y)
        line2[0], line2[1], line2[2], line2[3] = x2, y2, c1x, c1y
    # a cut is optional (the category falls through to a split): it may not leave a needle behind,
    # which no later split or pin could enter without a sliver
    rel = CUT_SLIVER_REL if prm.strict == 0.0 else SLIVER_REL
    if not (
        fine(x1, y1, c2x, c2y, c1x, c1y, prm.area_floor, rel)
        and fine(q1[0], q1[1], q1[2], q1[3], q1[4], q1[5], prm.area_floor, rel)
        and fine(q2[0], q2[1], q2[2], q2[3], q2[4], q2[5], prm.area_floor, rel)
    ):
        return False
    line[0], line[1], line[2], line[3] = c2x, c2y, c1x, c1y
    ck, cq1 = partition(M[0], M[1], M[2], ts[t], tc[t], line, line2, True)
    s = ts[t]
    # the new sides on S1 -> S2 and S3 -> S1 (see all_left): K's two, and the quadrilateral's
    cq2 = tc[t] - ck - cq1
    if not (all_left(M[0], M[1], s, ck, x1, y1, c2x, c2y) and all_left(M[0], M[1], s, ck, c1x, c1y, x1, y1)):
        return False
    if not (
        all_left(M[0], M[1], s + ck, cq1 + cq2, c2x, c2y, x2, y2)
        and all_left(M[0], M[1], s + ck, cq1 + cq2, x3, y3, c1x, c1y)
    ):
        return False
    fit_child(M, S, 0, s, ck, x1, y1, c2x, c2y, c1x, c1y)
    fit_child(M, S, 1, s + ck, cq1, q1[0], q1[1], q1[2], q1[3], q1[4], q1[5])
    fit_child(M, S, 2, s + ck + cq1, cq2, q2[0], q2[1], q2[2], q2[3], q2[4], q2[5])
    filt = (tflag[t] & FILTERED) != 0
    strict = prm.strict > 0.0
    if not (child_ok(S, 0, filt, strict) and child_ok(S, 1, filt, strict) and child_ok(S, 2, filt, strict)):
        return False
    k0 = side_index(tv, n0, s2, s1) if n0 >= 0 else -1
    k2 = side_index(tv, n2, s1, s3) if n2 >= 0 else -1
    if n0 >= 0 and (k0 < 0 or not split_in_two(M, S, prm, n0, k0, c2x, c2y, 3)):
        return False
    if n2 >= 0 and (k2 < 0 or not split_in_two(M, S, prm, n2, k2, c1x, c1y, 5)):
        return False
    # commit: vertices C2, C1; triangles K (= t), Q1, Q2, and the neighbours' second halves
    c2 = new_vertex(M, c2x, c2y, np.nan)
    c1 = new_vertex(M, c1x, c1y, np.nan)
    tq1 = new_triangle(M)
    tq2 = new_triangle(M)
    n0b = new_triangle(M) if n0 >= 0 else -1
    n2b = new_triangle(M) if n2 >= 0 else -1
    if diag_a:
        set_triangle(tv, tn, t, s1, c2, c1, n0b, tq2, n2)
        set_triangle(tv, tn, tq1, c2, s2, s3, n0, n1, tq2)
        set_triangle(tv, tn, tq2, c2, s3, c1, tq1, n2b, t)
        relink(tn, n1, t, tq1)
    else:
        set_triangle(tv, tn, t, s1, c2, c1, n0b, tq1, n2)
        set_triangle(tv, tn, tq1, c2, s2, c1, n0, tq2, t)
        set_triangle(tv, tn, tq2, s2, s3, c1, n1, n2b, tq1)
        relink(tn, n1, t, tq2)
    last = tlast[t]
    store(M, S, t, 0, filt, strict, last)
    store(M, S, tq1, 1, filt, strict, last)
    store(M, S, tq2, 2, filt, strict, last)
    if n0 >= 0:
        commit_in_two(M, S, prm, n0, k0, c2, tq1, t, n0b, 3)
    if n2 >= 0:
        commit_in_two(M, S, prm, n2, k2, c1, t, tq2, n2b, 5)
    return True


@njit(**NUMBA_OPTS)
def longest_side(vx, vy, tv, t):
    """(index, length) of the longest side of t; ties go to the lowest index."""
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


@njit(**NUMBA_OPTS)
def split_longest(M, S, prm, t):
    """Category 5: split t at the midpoint of its longest side.

    With ``prm.lepp`` the neighbour across that side is split there too only
    once that side is its longest as well: until then the neighbour is first
    split at its own longest side, and so on along the longest-edge
    propagation path (Rivara's LEPP bisection), which keeps triangles from
    turning into slivers.  When a split on the path is refused (a sparse
    neighbour), or without ``prm.lepp`` (the paper), t is split directly at
    its longest side, else at its other sides, longest first.  Returns False
    when every one of these is refused.
    """
    vx, vy, tv, tn, ctr = M[3], M[4], M[6], M[7], M[16]
    if prm.lepp > 0.0:
        path = np.empty(LEPP_MAX_PATH, np.int64)
        top = 0
        path[0] = t
        while top >= 0:
            u = path[top]
            k, length = longest_side(vx, vy, tv, u)
            n = tn[u, k]
            if n >= 0 and top + 1 < LEPP_MAX_PATH:
                kn, ln = longest_side(vx, vy, tv, n)
                if tn[n, kn] != u and ln > length * (1.0 + LONGEST_TIE_REL):
                    path[top + 1] = n
                    top += 1
                    continue
            if not split_midpoint(M, S, prm, u, k):
                break
            if top > 0:
                ctr[C_CAT + 4] += 1  # the propagation splits count as category 5 too
            top -= 1
        if top < 0:
            return True
    # plain splits of t itself, longest side first
    length = np.empty(3)
    for j in range(3):
        a = tv[t, j]
        b = tv[t, (j + 1) % 3]
        length[j] = np.hypot(vx[b] - vx[a], vy[b] - vy[a])
    for k in np.argsort(-length, kind="mergesort"):
        if split_midpoint(M, S, prm, t, k):
            return True
    return False


@njit(**NUMBA_OPTS)
def insert_star(M, S, prm, t, mx, my, pin_z):
    """Insert a vertex at (mx, my) strictly inside t: children (a, b, m), (b, c, m), (c, a, m)."""
    vx, vy, tv, tn, ts, tc, tflag, tlast = M[3], M[4], M[6], M[7], M[8], M[9], M[13], M[14]
    a = tv[t, 0]
    b = tv[t, 1]
    c = tv[t, 2]
    xa, ya, xb, yb, xc, yc = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
    if not (
        fine(xa, ya, xb, yb, mx, my, prm.area_floor)
        and fine(xb, yb, xc, yc, mx, my, prm.area_floor)
        and fine(xc, yc, xa, ya, mx, my, prm.area_floor)
    ):
        return False
    s = ts[t]
    c0, c1 = partition_star(M[0], M[1], M[2], s, tc[t], mx, my, xa, ya, xb, yb, xc, yc)
    fit_child(M, S, 0, s, c0, xa, ya, xb, yb, mx, my)
    fit_child(M, S, 1, s + c0, c1, xb, yb, xc, yc, mx, my)
    fit_child(M, S, 2, s + c0 + c1, tc[t] - c0 - c1, xc, yc, xa, ya, mx, my)
    n0, n1, n2 = tn[t, 0], tn[t, 1], tn[t, 2]
    filt = (tflag[t] & FILTERED) != 0
    last = tlast[t]
    m = new_vertex(M, mx, my, pin_z)
    t1 = new_triangle(M)
    t2 = new_triangle(M)
    set_triangle(tv, tn, t, a, b, m, n0, t1, t2)
    set_triangle(tv, tn, t1, b, c, m, n1, t2, t)
    set_triangle(tv, tn, t2, c, a, m, n2, t, t1)
    relink(tn, n1, t, t1)
    relink(tn, n2, t, t2)
    store(M, S, t, 0, filt, False, last)
    store(M, S, t1, 1, filt, False, last)
    store(M, S, t2, 2, filt, False, last)
    return True


@njit(**NUMBA_OPTS)
def insert_point(M, S, prm, t, x, y, z):
    """Pin the point (x, y, z) of t as a vertex at its own height, conformingly.

    Inside t: a 1-to-3 split; on (or too close to) a side: a side split there
    (2 + 2 with the neighbour); at a free vertex: that vertex is pinned.
    Returns False when none of these can be made (the point coincides with a
    vertex already pinned elsewhere: no height field holds both).
    """
    vx, vy, vpin, tv = M[3], M[4], M[5], M[6]
    mx = snap(x, prm.xshift)
    my = snap(y, prm.yshift)
    mz = snap(z, prm.zshift)
    if insert_star(M, S, prm, t, mx, my, mz):
        return True
    # too close to a side: put the vertex on the side nearest to the point, at its foot
    best = -1
    dmin = np.inf
    for k in range(3):
        a = tv[t, k]
        b = tv[t, (k + 1) % 3]
        length = np.hypot(vx[b] - vx[a], vy[b] - vy[a])
        d = abs(orient(vx[a], vy[a], vx[b], vy[b], mx, my)) / length
        if d < dmin:
            dmin = d
            best = k
    a = tv[t, best]
    b = tv[t, (best + 1) % 3]
    ex, ey = vx[b] - vx[a], vy[b] - vy[a]
    u = ((mx - vx[a]) * ex + (my - vy[a]) * ey) / (ex * ex + ey * ey)
    if SIDE_MARGIN_REL < u < 1.0 - SIDE_MARGIN_REL:
        fx = snap(vx[a] + u * ex, prm.xshift)
        fy = snap(vy[a] + u * ey, prm.yshift)
        if split_side(M, S, prm, t, best, fx, fy, mz):
            return True
    # at a vertex: pin the nearest one if it is still free
    v = tv[t, 0]
    for k in range(1, 3):
        w = tv[t, k]
        if np.hypot(vx[w] - mx, vy[w] - my) < np.hypot(vx[v] - mx, vy[v] - my):
            v = w
    if np.isnan(vpin[v]) and np.hypot(vx[v] - mx, vy[v] - my) <= PIN_SNAP_FLOORS * np.sqrt(prm.area_floor):
        vpin[v] = mz
        M[13][t] |= DIRTY
        return True
    return False


@njit(**NUMBA_OPTS)
def flip_side(M, t, k, s, d):
    """Replace t = (a, b, c) (side k is a -> b) and s = (b, a, d) by (c, a, d) in t's slot and
    (d, b, c) in s's; their points partitioned by c-d (mesh.settle: back into an old range that
    holds them, else to the end of the point arrays)."""
    px, py, pz, vx, vy, tv, tn, ts, tc, tflag, ctr = M[0], M[1], M[2], M[3], M[4], M[6], M[7], M[8], M[9], M[13], M[16]
    a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
    n_bc, n_ca = tn[t, (k + 1) % 3], tn[t, (k + 2) % 3]
    m = 0
    while tv[s, m] != b:
        m += 1
    n_ad, n_db = tn[s, (m + 1) % 3], tn[s, (m + 2) % 3]  # s: b -> a is side m, a -> d m+1, d -> b m+2
    start = ctr[C_PEND]
    k_out = start
    mid = start
    for r in range(2):  # (c, a, d)'s points (left of d -> c, or on it) first, then (d, b, c)'s
        for rr in range(2):
            src = t if rr == 0 else s
            for i in range(ts[src], ts[src] + tc[src]):
                if (orient(vx[d], vy[d], vx[c], vy[c], px[i], py[i]) >= 0.0) == (r == 0):
                    px[k_out], py[k_out], pz[k_out] = px[i], py[i], pz[i]
                    k_out += 1
        if r == 0:
            mid = k_out
    pair = np.array([t, s])
    count = np.array([mid - start, k_out - mid])
    # the pair's points were partitioned into the room from start on: settle reads them there
    new = px[start:], py[start:], pz[start:]
    ctr[C_PEND] = settle(px, py, pz, ts, tc, pair, 2, ts[pair], tc[pair], count, start, *new)
    tv[t, 0], tv[t, 1], tv[t, 2] = c, a, d
    tn[t, 0], tn[t, 1], tn[t, 2] = n_ca, n_ad, s
    tv[s, 0], tv[s, 1], tv[s, 2] = d, b, c
    tn[s, 0], tn[s, 1], tn[s, 2] = n_db, n_bc, t
    for kk in range(3):  # a -> d now borders t, b -> c borders s
        if n_ad >= 0 and tn[n_ad, kk] == s:
            tn[n_ad, kk] = t
        if n_bc >= 0 and tn[n_bc, kk] == t:
            tn[n_bc, kk] = s
    tflag[t] |= DIRTY
    tflag[s] |= DIRTY


@njit(**NUMBA_OPTS)
def _thinness(ax, ay, bx, by, cx, cy):
    """Height over longest side of (a, b, c) (signed: < 0 when clockwise)."""
    longest2 = max((bx - ax) ** 2 + (by - ay) ** 2, (cx - bx) ** 2 + (cy - by) ** 2, (ax - cx) ** 2 + (ay - cy) ** 2)
    return orient(ax, ay, bx, by, cx, cy) / longest2 if longest2 > 0.0 else 0.0


@njit(**NUMBA_OPTS)
def unsliver(M, prm, t):
    """Flip the longest side of t, a triangle no split or pin could enter (a sliver a cavity left
    along a side at a high point density), when that makes two fatter, fine triangles: the pair is
    then refined again. Returns MADE, REFUSED or NEED_POINTS (the point arrays need room first)."""
    px, py, pz, vx, vy, tv, tn, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[7], M[8], M[9]
    tplane, terr, tstat, tflag, tlast, queue, ctr = M[10], M[11], M[12], M[13], M[14], M[15], M[16]
    k, _ = longest_side(vx, vy, tv, t)
    s = tn[t, k]
    if s < 0 or (tflag[s] & FILTERED):
        return REFUSED
    a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
    if on_seam(prm, vx[a], vy[a], vx[b], vy[b]):
        return REFUSED
    m = side_index(tv, s, b, a)
    if m < 0:
        return REFUSED
    d = tv[s, (m + 2) % 3]
    if not (
        fine(vx[c], vy[c], vx[a], vy[a], vx[d], vy[d], prm.area_floor)
        and fine(vx[d], vy[d], vx[b], vy[b], vx[c], vy[c], prm.area_floor)
    ):
        return REFUSED
    old = min(_thinness(vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]), _thinness(vx[b], vy[b], vx[a], vy[a], vx[d], vy[d]))
    new = min(_thinness(vx[c], vy[c], vx[a], vy[a], vx[d], vy[d]), _thinness(vx[d], vy[d], vx[b], vy[b], vx[c], vy[c]))
    if not new > old:
        return REFUSED
    if ctr[C_PEND] + tc[t] + tc[s] > px.shape[0]:
        return NEED_POINTS
    flip_side(M, t, k, s, d)
    for r in range(2):
        u = t if r == 0 else np.int64(s)
        i0, i1, i2 = tv[u, 0], tv[u, 1], tv[u, 2]
        x0, y0, x1, y1, x2, y2 = vx[i0], vy[i0], vx[i1], vy[i1], vx[i2], vy[i2]
        _, err = fit_range(px, py, pz, ts[u], tc[u], x0, y0, x1, y1, x2, y2, tplane[u], tstat[u])
        terr[u] = err
        tlast[u] = np.inf
        tflag[u] = (tflag[u] & (QUEUED | FILTERED)) | DIRTY
        push(u, tflag, queue, ctr)
    return MADE


@njit(**NUMBA_OPTS)
def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """> 0 when d lies inside the circumcircle of the counter-clockwise (a, b, c)."""
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    ad = adx * adx + ady * ady
    bd = bdx * bdx + bdy * bdy
    cd = cdx * cdx + cdy * cdy
    return adx * (bdy * cd - bd * cdy) - ady * (bdx * cd - bd * cdx) + ad * (bdx * cdy - bdy * cdx)


@njit(**NUMBA_OPTS)
def cavity_boundary(tv, tn, cav, ncav, in_cav, ea, eb, en, eo):
    """The sides of the cavity's triangles that face outside it: a -> b, the triangle across, the owner."""
    ne = 0
    for j in range(ncav):
        t = cav[j]
        for k in range(3):
            n = tn[t, k]
            if n < 0 or not in_cav[n]:
                ea[ne] = tv[t, k]
                eb[ne] = tv[t, (k + 1) % 3]
                en[ne] = n
                eo[ne] = t
                ne += 1
    return ne


@njit(**NUMBA_OPTS)
def insert_cavity(M, prm, t, x, y, z, in_cav):
    """Pin (x, y, z) of t as a vertex by Bowyer-Watson: remake its Delaunay cavity as a fan.

    The cavity is t and the live triangles around it, across sides, whose
    circumcircle holds the point (at most MAX_CAVITY); it is shrunk, last
    added first, until it is a disc with no vertex inside and every fan
    triangle (a side of its outline and the new vertex) is ``fine``.  Its
    points are copied to the end of the point arrays and partitioned there
    among the fan triangles.  Returns MADE, REFUSED (the caller falls back to
    ``insert_point``) or NEED_POINTS (the caller makes room and calls again).
    ``in_cav`` is a scratch flag per triangle, all False, left all False.
    """
    px, py, pz, vx, vy, tv, tn, ts, tc = M[0], M[1], M[2], M[3], M[4], M[6], M[7], M[8], M[9]
    tplane, terr, tstat, tflag, tlast, queue, ctr = M[10], M[11], M[12], M[13], M[14], M[15], M[16]
    mx = snap(x, prm.xshift)
    my = snap(y, prm.yshift)
    mz = snap(z, prm.zshift)
    cav = np.empty(MAX_CAVITY, np.int64)
    cav[0] = t
    ncav = 1
    in_cav[t] = True
    head = 0
    while head < ncav and ncav < MAX_CAVITY:
        u = cav[head]
        head += 1
        for k in range(3):
            n = tn[u, k]
            if n < 0 or in_cav[n] or (tflag[n] & FILTERED) or ncav >= MAX_CAVITY:
                continue
            p, q = tv[u, k], tv[u, (k + 1) % 3]
            if on_seam(prm, vx[p], vy[p], vx[q], vy[q]):
                continue  # a seam stays a line of sides: the tiles on both sides are meshed against it
            a, b, c = tv[n, 0], tv[n, 1], tv[n, 2]
            if incircle(vx[a], vy[a], vx[b], vy[b], vx[c], vy[c], mx, my) > 0.0:
                cav[ncav] = n
                ncav += 1
                in_cav[n] = True
    ea = np.empty(MAX_CAVITY + 2, np.int64)
    eb = np.empty(MAX_CAVITY + 2, np.int64)
    en = np.empty(MAX_CAVITY + 2, np.int64)
    eo = np.empty(MAX_CAVITY + 2, np.int64)
    ok = False
    ne = 0
    while True:
        ne = cavity_boundary(tv, tn, cav, ncav, in_cav, ea, eb, en, eo)
        ok = ne == ncav + 2 and ne <= MAX_CAVITY + 2  # a disc with no vertex inside it
        if ok:
            for j in range(ne):
                if not fine(vx[ea[j]], vy[ea[j]], vx[eb[j]], vy[eb[j]], mx, my, prm.area_floor):
                    ok = False
                    break
        if ok or ncav == 1:
            break
        ncav -= 1
        in_cav[cav[ncav]] = False
    if ok:
        total = 0
        for j in range(ncav):
            total += tc[cav[j]]
        if ctr[C_PEND] + total > px.shape[0]:
            ok = False
            for j in range(ncav):
                in_cav[cav[j]] = False
            return NEED_POINTS
    for j in range(ncav):
        in_cav[cav[j]] = False
    if not ok:
        return REFUSED
    # order the outline as a counter-clockwise cycle: edge j + 1 starts where edge j ends
    for j in range(ne - 1):
        for i in range(j + 1, ne):
            if ea[i] == eb[j]:
                ea[j + 1], ea[i] = ea[i], ea[j + 1]
                eb[j + 1], eb[i] = eb[i], eb[j + 1]
                en[j + 1], en[i] = en[i], en[j + 1]
                eo[j + 1], eo[i] = eo[i], eo[j + 1]
                break
    # copy the cavity's points to the end, by fan triangle (counting sort)
    count = np.zeros(ne + 1, np.int64)
    for pas in range(2):
        if pas == 1:
            for j in range(ne):
                count[j + 1] += count[j]
            fill = count[:ne].copy()
            base = ctr[C_PEND]
        for c in range(ncav):
            u = cav[c]
            for i in range(ts[u], ts[u] + tc[u]):
                w = 0
                for j in range(ne):
                    # fan triangle j = (a_j, b_j, m): between the rays m -> a_j (on) and m -> b_j (not on)
                    if (
                        orient(mx, my, vx[ea[j]], vy[ea[j]], px[i], py[i]) >= 0.0
                        and orient(mx, my, vx[eb[j]], vy[eb[j]], px[i], py[i]) < 0.0
                    ):
                        w = j
                        break
                if pas == 0:
                    count[w + 1] += 1
                else:
                    k = base + fill[w]
                    px[k], py[k], pz[k] = px[i], py[i], pz[i]
                    fill[w] += 1
    ctr[C_PEND] += count[ne]
    # slots: the cavity's triangles, then two new ones
    slot = np.empty(ne, np.int64)
    for j in range(ncav):
        slot[j] = cav[j]
    m = new_vertex(M, mx, my, mz)
    slot[ncav] = new_triangle(M)
    slot[ncav + 1] = new_triangle(M)
    for j in range(ne):
        s = slot[j]
        a, b = ea[j], eb[j]
        set_triangle(tv, tn, s, a, b, m, en[j], slot[(j + 1) % ne], slot[(j - 1) % ne])
        if en[j] >= 0:  # by the side itself: a slot may be reused by another part of the outline
            tn[en[j], side_index(tv, en[j], b, a)] = s
        ts[s] = base + count[j]
        tc[s] = count[j + 1] - count[j]
        st, err = fit_range(px, py, pz, ts[s], tc[s], vx[a], vy[a], vx[b], vy[b], mx, my, tplane[s], tstat[s])
        terr[s] = err
        tlast[s] = np.inf
        tflag[s] = (tflag[s] & QUEUED) | DIRTY
        push(s, tflag, queue, ctr)
    return MADE
