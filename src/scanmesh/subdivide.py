"""Stage: subdivide. Adaptive subdivision of triangles (paper 3.6-3.8, stage 2).

Every split is built from two topology moves, each of which also splits the
triangle across every side it puts a new point on, so the triangulation is
conforming after every move (no T-junction, ever):

split_side (categories 3 and 5): a new point m on side a->b of t::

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
Category 1 keeps the points in K (the quadrilateral is empty and filtered);
categories 2 and 4 filter the empty corner.

A move first partitions the affected point ranges and fits every child; it
is refused (nothing is changed) when a child would be smaller than the area
floor or would hold points it cannot fit (1-2 or collinear points): that is
what guarantees termination without silently uncovering points.
"""

import numpy as np
from numba import njit

from .fit import FIT_DEGENERATE, FIT_OK, N_STAT, ST_FAR_S, ST_NEAR_M, ST_NEAR_S, fit_range, snap
from .mesh import C_CAT, C_NT, C_NV, C_QHEAD, C_QLEN, C_REFUSED, FILTERED, FORCED, QUEUED, STUCK
from .tolerances import LEPP_MAX_PATH, LONGEST_TIE_REL, NUMBA_OPTS, SIDE_MARGIN_REL

# prm slots
P_PRECISION, P_AREA_MIN, P_PERCENT, P_AREA_FLOOR, P_XSHIFT, P_YSHIFT, P_TCAP_LIMIT, P_MIN_CLOSE = range(8)
N_PRM = 8

# run_queue return codes
DONE, NEED_SPACE, PAUSED, CAPPED = 0, 1, 2, 3

# room one pop of the queue may need: a LEPP path of splits (2 triangles and
# 1 vertex each) plus a fallback split or a corner cut
ROOM_TRIANGLES = 2 * LEPP_MAX_PATH + 8
ROOM_VERTICES = LEPP_MAX_PATH + 4

# temporary child rows: 0-2 children of t, 3-4 first neighbour, 5-6 second
N_TMP = 7


@njit(**NUMBA_OPTS)
def orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of (a, b, c): > 0 when c is left of a -> b."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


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
    tflag[t] &= ~QUEUED
    return t


@njit(**NUMBA_OPTS)
def _swap(px, py, pz, i, j):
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
            _swap(px, py, pz, lo, mid)
            lo += 1
            mid += 1
        elif r == 1:
            mid += 1
        else:
            _swap(px, py, pz, mid, hi)
            hi -= 1
    return lo - s, hi + 1 - lo


@njit(**NUMBA_OPTS)
def _fit_child(px, py, pz, s, c, ax, ay, bx, by, cx, cy, row, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c):
    st, err = fit_range(px, py, pz, s, c, ax, ay, bx, by, cx, cy, tmp_plane[row], tmp_stat[row])
    tmp_err[row] = err
    tmp_st[row] = st
    tmp_s[row] = s
    tmp_c[row] = c


@njit(**NUMBA_OPTS)
def _set(t, a, b, c, n0, n1, n2, tv, tn):
    tv[t, 0] = a
    tv[t, 1] = b
    tv[t, 2] = c
    tn[t, 0] = n0
    tn[t, 1] = n1
    tn[t, 2] = n2


@njit(**NUMBA_OPTS)
def _relink(n, old, new, tn):
    """Make triangle n point at ``new`` where it pointed at ``old``."""
    if n < 0:
        return
    for k in range(3):
        if tn[n, k] == old:
            tn[n, k] = new
            return


@njit(**NUMBA_OPTS)
def _store(t, row, parent_filtered, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c):
    """Copy a fitted child into slot t; a child of a filtered triangle stays filtered."""
    ts[t] = tmp_s[row]
    tc[t] = tmp_c[row]
    for k in range(3):
        tplane[t, k] = tmp_plane[row, k]
    for k in range(N_STAT):
        tstat[t, k] = tmp_stat[row, k]
    terr[t] = tmp_err[row]
    queued = tflag[t] & QUEUED
    tflag[t] = queued
    if parent_filtered or tmp_st[row] != FIT_OK:
        tflag[t] |= FILTERED


@njit(**NUMBA_OPTS)
def _child_ok(row, parent_filtered, tmp_st):
    return parent_filtered or tmp_st[row] != FIT_DEGENERATE


@njit(**NUMBA_OPTS)
def _side_index(n, p, q, tv):
    """Index k of side p -> q in triangle n."""
    for k in range(3):
        if tv[n, k] == p and tv[n, (k + 1) % 3] == q:
            return k
    return -1


@njit(**NUMBA_OPTS)
def _prepare_neighbour(n, p, q, mx, my, row, px, py, pz, vx, vy, tv, ts, tc, tflag, floor,
                       tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
    """Partition and fit the two children of neighbour n split at m on its side p -> q.

    Children: first = (p, m, d) in ``row``, second = (m, q, d) in ``row + 1``.
    Returns False when the split would break a child.
    """
    k = _side_index(n, p, q, tv)
    if k < 0:
        return False
    d = tv[n, (k + 2) % 3]
    xp, yp, xq, yq, xd, yd = vx[p], vy[p], vx[q], vy[q], vx[d], vy[d]
    if orient(xp, yp, mx, my, xd, yd) < 2.0 * floor or orient(mx, my, xq, yq, xd, yd) < 2.0 * floor:
        return False
    line[0] = mx
    line[1] = my
    line[2] = xd
    line[3] = yd
    c0, c1 = partition(px, py, pz, ts[n], tc[n], line, line, False)
    _fit_child(px, py, pz, ts[n], c0, xp, yp, mx, my, xd, yd, row, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    _fit_child(px, py, pz, ts[n] + c0, c1, mx, my, xq, yq, xd, yd, row + 1, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    filt = (tflag[n] & FILTERED) != 0
    return _child_ok(row, filt, tmp_st) and _child_ok(row + 1, filt, tmp_st)


@njit(**NUMBA_OPTS)
def _commit_neighbour(n, p, q, m, partner_first, partner_second, second, row, tv, tn, ts, tc, tplane, terr, tstat,
                      tflag, queue, ctr, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c):
    """Rewrite neighbour n as (p, m, d) and create ``second`` = (m, q, d)."""
    k = _side_index(n, p, q, tv)
    d = tv[n, (k + 2) % 3]
    o_qd = tn[n, (k + 1) % 3]
    o_dp = tn[n, (k + 2) % 3]
    filt = (tflag[n] & FILTERED) != 0
    _set(n, p, m, d, partner_first, second, o_dp, tv, tn)
    _set(second, m, q, d, partner_second, o_qd, n, tv, tn)
    _relink(o_qd, n, second, tn)
    _store(n, row, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    tflag[second] = 0
    _store(second, row + 1, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    push(n, tflag, queue, ctr)
    push(second, tflag, queue, ctr)


@njit(**NUMBA_OPTS)
def split_side(t, k, mx, my, px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, floor,
               tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
    """Insert (mx, my) on side k of t and on the same side of its neighbour."""
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    c = tv[t, (k + 2) % 3]
    n = tn[t, k]
    nb = tn[t, (k + 1) % 3]
    nc = tn[t, (k + 2) % 3]
    xa, ya, xb, yb, xc, yc = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
    if orient(xa, ya, mx, my, xc, yc) < 2.0 * floor or orient(mx, my, xb, yb, xc, yc) < 2.0 * floor:
        return False
    line[0] = mx
    line[1] = my
    line[2] = xc
    line[3] = yc
    c0, c1 = partition(px, py, pz, ts[t], tc[t], line, line, False)
    _fit_child(px, py, pz, ts[t], c0, xa, ya, mx, my, xc, yc, 0, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    _fit_child(px, py, pz, ts[t] + c0, c1, mx, my, xb, yb, xc, yc, 1, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    filt = (tflag[t] & FILTERED) != 0
    if not (_child_ok(0, filt, tmp_st) and _child_ok(1, filt, tmp_st)):
        return False
    if n >= 0:
        if not _prepare_neighbour(n, b, a, mx, my, 3, px, py, pz, vx, vy, tv, ts, tc, tflag, floor,
                                  tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
            return False
    # commit
    m = ctr[C_NV]
    ctr[C_NV] += 1
    vx[m] = mx
    vy[m] = my
    t2 = ctr[C_NT]
    n2 = -1
    ctr[C_NT] += 1
    if n >= 0:
        n2 = ctr[C_NT]
        ctr[C_NT] += 1
    _set(t, a, m, c, n2, t2, nc, tv, tn)
    _set(t2, m, b, c, n, nb, t, tv, tn)
    _relink(nb, t, t2, tn)
    _store(t, 0, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    tflag[t2] = 0
    _store(t2, 1, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    push(t, tflag, queue, ctr)
    push(t2, tflag, queue, ctr)
    if n >= 0:
        _commit_neighbour(n, b, a, m, t2, t, n2, 3, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr,
                          tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    return True


@njit(**NUMBA_OPTS)
def cut_corner(t, k, dist, px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, floor,
               xshift, yshift, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line, line2):
    """Cut the corner at vertex k of t with C2, C1 at ``dist`` from it on both sides."""
    s1 = tv[t, k]
    s2 = tv[t, (k + 1) % 3]
    s3 = tv[t, (k + 2) % 3]
    n0 = tn[t, k]  # across S1 -> S2
    n1 = tn[t, (k + 1) % 3]  # across S2 -> S3
    n2 = tn[t, (k + 2) % 3]  # across S3 -> S1
    x1, y1, x2, y2, x3, y3 = vx[s1], vy[s1], vx[s2], vy[s2], vx[s3], vy[s3]
    l12 = np.hypot(x2 - x1, y2 - y1)
    l13 = np.hypot(x3 - x1, y3 - y1)
    if not (dist > SIDE_MARGIN_REL * max(l12, l13)) or dist > (1.0 - SIDE_MARGIN_REL) * min(l12, l13):
        return False
    c2x = snap(x1 + dist * (x2 - x1) / l12, xshift)
    c2y = snap(y1 + dist * (y2 - y1) / l12, yshift)
    c1x = snap(x1 + dist * (x3 - x1) / l13, xshift)
    c1y = snap(y1 + dist * (y3 - y1) / l13, yshift)
    diag_a = np.hypot(x3 - c2x, y3 - c2y) <= np.hypot(x2 - c1x, y2 - c1y)  # C2-S3 shorter than C1-S2
    # children of t: K = (S1, C2, C1) in row 0, Q1 row 1, Q2 row 2
    if diag_a:
        q1 = (c2x, c2y, x2, y2, x3, y3)
        q2 = (c2x, c2y, x3, y3, c1x, c1y)
        line2[0], line2[1], line2[2], line2[3] = x3, y3, c2x, c2y
    else:
        q1 = (c2x, c2y, x2, y2, c1x, c1y)
        q2 = (x2, y2, x3, y3, c1x, c1y)
        line2[0], line2[1], line2[2], line2[3] = x2, y2, c1x, c1y
    if (orient(x1, y1, c2x, c2y, c1x, c1y) < 2.0 * floor
            or orient(q1[0], q1[1], q1[2], q1[3], q1[4], q1[5]) < 2.0 * floor
            or orient(q2[0], q2[1], q2[2], q2[3], q2[4], q2[5]) < 2.0 * floor):
        return False
    line[0], line[1], line[2], line[3] = c2x, c2y, c1x, c1y
    ck, cq1 = partition(px, py, pz, ts[t], tc[t], line, line2, True)
    s = ts[t]
    _fit_child(px, py, pz, s, ck, x1, y1, c2x, c2y, c1x, c1y, 0, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    _fit_child(px, py, pz, s + ck, cq1, q1[0], q1[1], q1[2], q1[3], q1[4], q1[5], 1,
               tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    _fit_child(px, py, pz, s + ck + cq1, tc[t] - ck - cq1, q2[0], q2[1], q2[2], q2[3], q2[4], q2[5], 2,
               tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    filt = (tflag[t] & FILTERED) != 0
    if not (_child_ok(0, filt, tmp_st) and _child_ok(1, filt, tmp_st) and _child_ok(2, filt, tmp_st)):
        return False
    if n0 >= 0:
        if not _prepare_neighbour(n0, s2, s1, c2x, c2y, 3, px, py, pz, vx, vy, tv, ts, tc, tflag, floor,
                                  tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
            return False
    if n2 >= 0:
        if not _prepare_neighbour(n2, s1, s3, c1x, c1y, 5, px, py, pz, vx, vy, tv, ts, tc, tflag, floor,
                                  tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
            return False
    # commit: vertices C2, C1; triangles K (= t), Q1, Q2, and the neighbours' second halves
    c2 = ctr[C_NV]
    c1 = c2 + 1
    ctr[C_NV] += 2
    vx[c2], vy[c2], vx[c1], vy[c1] = c2x, c2y, c1x, c1y
    tq1 = ctr[C_NT]
    tq2 = tq1 + 1
    ctr[C_NT] += 2
    n0b = -1
    n2b = -1
    if n0 >= 0:
        n0b = ctr[C_NT]
        ctr[C_NT] += 1
    if n2 >= 0:
        n2b = ctr[C_NT]
        ctr[C_NT] += 1
    if diag_a:
        _set(t, s1, c2, c1, n0b, tq2, n2, tv, tn)
        _set(tq1, c2, s2, s3, n0, n1, tq2, tv, tn)
        _set(tq2, c2, s3, c1, tq1, n2b, t, tv, tn)
        _relink(n1, t, tq1, tn)
    else:
        _set(t, s1, c2, c1, n0b, tq1, n2, tv, tn)
        _set(tq1, c2, s2, c1, n0, tq2, t, tv, tn)
        _set(tq2, s2, s3, c1, n1, n2b, tq1, tv, tn)
        _relink(n1, t, tq2, tn)
    _store(t, 0, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    tflag[tq1] = 0
    tflag[tq2] = 0
    _store(tq1, 1, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    _store(tq2, 2, filt, ts, tc, tplane, terr, tstat, tflag, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    push(t, tflag, queue, ctr)
    push(tq1, tflag, queue, ctr)
    push(tq2, tflag, queue, ctr)
    if n0 >= 0:
        _commit_neighbour(n0, s2, s1, c2, tq1, t, n0b, 3, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr,
                          tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    if n2 >= 0:
        _commit_neighbour(n2, s1, s3, c1, t, tq2, n2b, 5, tv, tn, ts, tc, tplane, terr, tstat,
                          tflag, queue, ctr, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c)
    return True


@njit(**NUMBA_OPTS)
def choose_split(t, vx, vy, tv, tstat, area_min, percent, min_close):
    """Which of categories 1-4 applies to t (paper 3.7-3.8), as (category, vertex or side, distance).

    Returns category 0 when none applies.  Side k runs v[k] -> v[k+1]; the
    distance is where C1/C2 go from the vertex (categories 1, 2, 4).  No
    threshold is taken below ``min_close`` (a few point spacings): a gap
    smaller than that is sampling, not an empty region.
    """
    x0, y0 = vx[tv[t, 0]], vy[tv[t, 0]]
    x1, y1 = vx[tv[t, 1]], vy[tv[t, 1]]
    x2, y2 = vx[tv[t, 2]], vy[tv[t, 2]]
    area = 0.5 * orient(x0, y0, x1, y1, x2, y2)
    if area < area_min:
        return 0, -1, 0.0
    side = np.empty(3)
    side[0] = np.hypot(x1 - x0, y1 - y0)
    side[1] = np.hypot(x2 - x1, y2 - y1)
    side[2] = np.hypot(x0 - x2, y0 - y2)
    nclose = 0
    last_close = -1
    last_far = -1
    for k in range(3):
        # eq. 3 and 5: vertex k touches sides k and k-1
        thr = max(percent * max(side[k], side[(k + 2) % 3]), min_close)
        if tstat[t, ST_NEAR_S + k] <= thr:
            nclose += 1
            last_close = k
        else:
            last_far = k
    if nclose == 1:
        # category 1: points cluster at vertex k; cut at R / cos(half angle)
        k = last_close
        xs, ys = vx[tv[t, k]], vy[tv[t, k]]
        xb, yb = vx[tv[t, (k + 1) % 3]], vy[tv[t, (k + 1) % 3]]
        xc, yc = vx[tv[t, (k + 2) % 3]], vy[tv[t, (k + 2) % 3]]
        lb = np.hypot(xb - xs, yb - ys)
        lc = np.hypot(xc - xs, yc - ys)
        ux = (xb - xs) / lb + (xc - xs) / lc
        uy = (yb - ys) / lb + (yc - ys) / lc
        cos_half = ((xb - xs) / lb * ux + (yb - ys) / lb * uy) / np.hypot(ux, uy)
        return 1, k, tstat[t, ST_FAR_S + k] / cos_half
    if nclose == 2:
        # category 2: points are far from vertex k only
        return 2, last_far, tstat[t, ST_NEAR_S + last_far]
    if nclose == 0:
        # category 4: category 2 at the vertex whose nearest point is farthest
        k = 0
        for j in range(1, 3):
            if tstat[t, ST_NEAR_S + j] > tstat[t, ST_NEAR_S + k]:
                k = j
        return 4, k, tstat[t, ST_NEAR_S + k]
    # category 3: all vertices close; the midpoint farthest beyond its threshold (eq. 4 and 6)
    best = -1
    worst = 1.0
    for k in range(3):
        thr = max(percent * side[k], min_close)
        r = tstat[t, ST_NEAR_M + k] / thr if thr > 0.0 else 0.0
        if r > worst:
            worst = r
            best = k
    if best >= 0:
        return 3, best, 0.0
    return 0, -1, 0.0


@njit(**NUMBA_OPTS)
def longest_side(t, vx, vy, tv):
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
def split_longest(t, px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, floor, xshift, yshift,
                  tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
    """Category 5: split t at the midpoint of its longest side.

    The neighbour across that side is split there too, but only once that
    side is its longest as well: until then the neighbour is first split at
    its own longest side, and so on along the longest-edge propagation path
    (Rivara's LEPP bisection).  This keeps triangles from turning into
    slivers, whatever the order of refinement.  When a split on the path is
    refused (a sparse neighbour), t is split directly at its longest side as
    the paper does, else at its other sides, longest first.  Returns False
    when every one of these is refused.
    """
    path = np.empty(LEPP_MAX_PATH, np.int64)
    top = 0
    path[0] = t
    while top >= 0:
        u = path[top]
        k, length = longest_side(u, vx, vy, tv)
        n = tn[u, k]
        if n >= 0 and top + 1 < LEPP_MAX_PATH:
            kn, ln = longest_side(n, vx, vy, tv)
            if tn[n, kn] != u and ln > length * (1.0 + LONGEST_TIE_REL):
                path[top + 1] = n
                top += 1
                continue
        a = tv[u, k]
        b = tv[u, (k + 1) % 3]
        if not split_side(u, k, snap(0.5 * (vx[a] + vx[b]), xshift), snap(0.5 * (vy[a] + vy[b]), yshift),
                          px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, floor,
                          tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
            break
        if top > 0:
            ctr[C_CAT + 4] += 1  # the propagation splits count as category 5 too
        top -= 1
    if top < 0:
        return True
    # the path was refused somewhere: plain splits of t itself, longest side first
    length = np.empty(3)
    for j in range(3):
        a = tv[t, j]
        b = tv[t, (j + 1) % 3]
        length[j] = np.hypot(vx[b] - vx[a], vy[b] - vy[a])
    for k in np.argsort(-length, kind="mergesort"):
        a = tv[t, k]
        b = tv[t, (k + 1) % 3]
        if split_side(t, k, snap(0.5 * (vx[a] + vx[b]), xshift), snap(0.5 * (vy[a] + vy[b]), yshift),
                      px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, floor,
                      tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line):
            return True
    return False


@njit(**NUMBA_OPTS)
def run_queue(px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, prm, max_splits):
    """Stage 2: pop triangles and split them until the queue is empty.

    Returns DONE, NEED_SPACE (the caller grows the arrays and calls again),
    PAUSED (after max_splits, so the caller can show progress) or CAPPED (the
    triangle cap was reached; the caller reports it).
    """
    precision = prm[P_PRECISION]
    area_min = prm[P_AREA_MIN]
    percent = prm[P_PERCENT]
    floor = prm[P_AREA_FLOOR]
    xshift = prm[P_XSHIFT]
    yshift = prm[P_YSHIFT]
    tcap_limit = prm[P_TCAP_LIMIT]
    min_close = prm[P_MIN_CLOSE]
    tmp_plane = np.zeros((N_TMP, 3))
    tmp_stat = np.zeros((N_TMP, N_STAT))
    tmp_err = np.zeros(N_TMP)
    tmp_st = np.zeros(N_TMP, np.int64)
    tmp_s = np.zeros(N_TMP, np.int64)
    tmp_c = np.zeros(N_TMP, np.int64)
    line = np.zeros(4)
    line2 = np.zeros(4)
    done = 0
    while ctr[C_QLEN] > 0:
        # one pop may split a whole propagation path, then t itself
        if ctr[C_NT] + ROOM_TRIANGLES > tv.shape[0] or ctr[C_NV] + ROOM_VERTICES > vx.shape[0]:
            return NEED_SPACE
        if ctr[C_NT] + ROOM_TRIANGLES > tcap_limit:
            return CAPPED
        if done >= max_splits:
            return PAUSED
        t = pop(tflag, queue, ctr)
        if tflag[t] & FILTERED:
            continue
        forced = (tflag[t] & FORCED) != 0
        tflag[t] &= ~FORCED
        ok = False
        cat, k, dist = choose_split(t, vx, vy, tv, tstat, area_min, percent, min_close)
        if cat == 3:
            a = tv[t, k]
            b = tv[t, (k + 1) % 3]
            ok = split_side(t, k, snap(0.5 * (vx[a] + vx[b]), xshift), snap(0.5 * (vy[a] + vy[b]), yshift),
                            px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr, floor,
                            tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line)
        elif cat != 0:
            ok = cut_corner(t, k, dist, px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr,
                            floor, xshift, yshift, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line, line2)
        if not ok and (terr[t] > precision or forced):
            # category 5: midpoint of the longest side
            cat = 5
            ok = split_longest(t, px, py, pz, vx, vy, tv, tn, ts, tc, tplane, terr, tstat, tflag, queue, ctr,
                               floor, xshift, yshift, tmp_plane, tmp_stat, tmp_err, tmp_st, tmp_s, tmp_c, line)
            if not ok:
                tflag[t] |= STUCK
                ctr[C_REFUSED] += 1
        if ok:
            ctr[C_CAT + cat - 1] += 1
            done += 1
    return DONE


@njit(**NUMBA_OPTS)
def push_many(idx, tflag, queue, ctr):
    for t in idx:
        push(t, tflag, queue, ctr)
