"""Side splits and corner cuts (categories 1-5): every new vertex on a side splits the triangle
across it too, so the mesh stays conforming."""

import cython

from ...core.tolerances import CUT_SLIVER_REL, LONGEST_TIE_REL, SIDE_MARGIN_REL, SLIVER_REL

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, NAN, hypot, nextafterf
    from cython.cimports.scanmesh.core.layout import C_CAT, C_NT, FILTERED
    from cython.cimports.scanmesh.core.predicates import fine, snap
    from cython.cimports.scanmesh.core.tolerances import LEPP_MAX_PATH, SEAM_SEAT_SPLITS
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.moves.base import (
        Scratch,
        all_left,
        child_ok,
        fit_child,
        longest_side,
        new_triangle,
        new_vertex,
        on_seam,
        partition,
        relink,
        set_triangle,
        side_index,
        store,
    )
else:
    from math import hypot
    from math import inf as INFINITY
    from math import nan as NAN

    import numpy as np

    from ...core.layout import C_CAT, C_NT, FILTERED
    from ...core.predicates import fine, snap
    from ...core.tolerances import LEPP_MAX_PATH, SEAM_SEAT_SPLITS
    from ...core.views import MeshArrays, Params
    from .base import (
        Scratch,
        all_left,
        child_ok,
        fit_child,
        longest_side,
        new_triangle,
        new_vertex,
        on_seam,
        partition,
        relink,
        set_triangle,
        side_index,
        store,
    )

    def nextafterf(x, y):
        return np.nextafter(np.float32(x), np.float32(y))


_CUT_SLIVER_REL = cython.declare(cython.double, CUT_SLIVER_REL)
_LONGEST_TIE_REL = cython.declare(cython.double, LONGEST_TIE_REL)
_SIDE_MARGIN_REL = cython.declare(cython.double, SIDE_MARGIN_REL)
_SLIVER_REL = cython.declare(cython.double, SLIVER_REL)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def split_in_two(
    M: MeshArrays,
    S: Scratch,
    prm: Params,
    t: cython.Py_ssize_t,
    k: cython.int,
    mx: float,
    my: float,
    row: cython.Py_ssize_t,
    shape: cython.bint = True,
) -> cython.bint:
    """Partition and fit the two children of t split at m on its side k.

    Children: (a, m, c) in ``row``, (m, b, c) in ``row + 1``, with side k =
    a -> b and c opposite.  Returns False when the split would break a child
    (with ``shape``, also when a child would be a sliver).
    """
    vx, vy, tv, ts, tc, tflag = M.vx, M.vy, M.tv, M.ts, M.tc, M.tflag
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    c = tv[t, (k + 2) % 3]
    xa, ya, xb, yb, xc, yc = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
    if shape and not (fine(xa, ya, mx, my, xc, yc, prm.area_floor) and fine(mx, my, xb, yb, xc, yc, prm.area_floor)):
        return False
    line = S.line
    line[0], line[1], line[2], line[3] = mx, my, xc, yc
    c0, c1 = partition(M.px, M.py, M.pz, ts[t], tc[t], line, line, False)
    if not (all_left(M.px, M.py, ts[t], c0, xa, ya, mx, my) and all_left(M.px, M.py, ts[t] + c0, c1, mx, my, xb, yb)):
        return False
    fit_child(M, S, row, ts[t], c0, xa, ya, mx, my, xc, yc)
    fit_child(M, S, row + 1, ts[t] + c0, c1, mx, my, xb, yb, xc, yc)
    filt: cython.bint = (tflag[t] & FILTERED) != 0
    strict: cython.bint = prm.strict > 0.0
    return child_ok(S, row, filt, strict) and child_ok(S, row + 1, filt, strict)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def commit_in_two(
    M: MeshArrays,
    S: Scratch,
    prm: Params,
    t: cython.Py_ssize_t,
    k: cython.int,
    m: cython.Py_ssize_t,
    partner_first: cython.Py_ssize_t,
    partner_second: cython.Py_ssize_t,
    second: cython.Py_ssize_t,
    row: cython.Py_ssize_t,
) -> cython.void:
    """Rewrite t as (a, m, c) and create ``second`` = (m, b, c) from rows ``row``, ``row + 1``.

    ``partner_first`` / ``partner_second`` are the triangles across a -> m
    and m -> b (the other side's halves).
    """
    tv, tn, tflag, tlast = M.tv, M.tn, M.tflag, M.tlast
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    c = tv[t, (k + 2) % 3]
    o_bc = tn[t, (k + 1) % 3]
    o_ca = tn[t, (k + 2) % 3]
    filt: cython.bint = (tflag[t] & FILTERED) != 0
    last: float = tlast[t]
    set_triangle(M, t, a, m, c, partner_first, second, o_ca)
    set_triangle(M, second, m, b, c, partner_second, o_bc, t)
    relink(tn, o_bc, t, second)
    strict: cython.bint = prm.strict > 0.0
    store(M, S, t, row, filt, strict, last)
    store(M, S, second, row + 1, filt, strict, last)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def float32_step(v: float, shift: float, step: cython.int) -> float:
    """The float32 output position ``step`` (-1, 0, +1) ulps from the float32-exact ``v``."""
    if step == 0:
        return v
    toward: cython.float = INFINITY if step > 0 else -INFINITY
    return cython.cast(cython.double, nextafterf(cython.cast(cython.float, v + shift), toward)) - shift


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def split_side(
    M: MeshArrays, S: Scratch, prm: Params, t: cython.Py_ssize_t, k: cython.int, mx: float, my: float, pin_z: float
) -> cython.bint:
    """Insert a vertex at (mx, my) on side k of t and on the same side of its neighbour.

    (mx, my) is float32-exact, so it lies on the side only to within rounding;
    when that puts a point of t or of the neighbour outside its child (points
    exactly on the side: lattice data), the eight float32 positions around it
    are tried in turn, the first that keeps every point inside wins.
    """
    vx, vy, tv, tn = M.vx, M.vy, M.tv, M.tn
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    if prm.seam_lock > 0.0 and on_seam(prm, vx[a], vy[a], vx[b], vy[b]):
        return False  # a tile's seam was decided with its neighbour's points: it gets no vertex here
    n: cython.Py_ssize_t = tn[t, k]
    kn: cython.int = side_index(tv, n, b, a) if n >= 0 else -1
    if n >= 0 and kn < 0:
        return False
    seam: cython.bint = on_seam(prm, vx[a], vy[a], vx[b], vy[b])
    found: cython.bint = False
    trial: cython.int
    sx: cython.int
    sy: cython.int
    for trial in range(9):
        if trial > 0:
            sx, sy = trial % 3 - 1, trial // 3 - 1
        else:
            sx, sy = 0, 0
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
    n2: cython.Py_ssize_t = new_triangle(M) if n >= 0 else -1
    # t = (a, m, c) faces n's second half (m, a, d); t2 = (m, b, c) faces n's first (b, m, d)
    commit_in_two(M, S, prm, t, k, m, n2, n, t2, 0)
    if n >= 0:
        commit_in_two(M, S, prm, n, kn, m, t2, t, n2, 3)
    return True


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _outline_side(
    M: MeshArrays, x: float, y: float, border: cython.longlong[::1], nb: cython.longlong[::1]
) -> tuple[cython.Py_ssize_t, cython.int, cython.Py_ssize_t]:
    """(t, k, v): the axis-parallel outline side k of t that (x, y) lies inside of, among the triangles
    border[:nb[0]]; or v, a vertex already at (x, y); (-1, -1, -1) when neither."""
    vx, vy, tv, tn = M.vx, M.vy, M.tv, M.tn
    j: cython.Py_ssize_t
    k: cython.int
    for j in range(nb[0]):
        t = border[j]
        for k in range(3):
            if tn[t, k] >= 0:
                continue
            a = tv[t, k]
            b = tv[t, (k + 1) % 3]
            if vx[a] == x and vy[a] == y:
                return -1, -1, a
            if vx[b] == x and vy[b] == y:
                return -1, -1, b
            if (vx[a] == x and vx[b] == x and min(vy[a], vy[b]) < y < max(vy[a], vy[b])) or (
                vy[a] == y and vy[b] == y and min(vx[a], vx[b]) < x < max(vx[a], vx[b])
            ):
                return t, k, -1
    return -1, -1, -1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def pin_on_outline(
    M: MeshArrays,
    S: Scratch,
    prm: Params,
    x: float,
    y: float,
    z: float,
    border: cython.longlong[::1],
    nb: cython.longlong[::1],
) -> cython.Py_ssize_t:
    """Put a vertex pinned at height z at (x, y), which lies on an axis-parallel outline side: a
    tile's seam vertex, decided before the tile (tiles/) by a mesh of its own. The triangle on that
    side is first split at its longest side while that is another side (as longest-edge bisection
    would reach it: each seam vertex gets triangles of its own size, not a sliver of a fan from one
    grid corner), then the side is split there whatever the shape of the halves. ``border[:nb[0]]``
    lists the triangles that may hold such sides (new ones are appended). A vertex already at (x, y)
    is pinned. Returns the vertex, or -1 when (x, y) is on no such side or a point would leave its half."""
    vpin, ctr = M.vpin, M.ctr
    t, k, v = _outline_side(M, x, y, border, nb)
    if v >= 0:
        vpin[v] = z
        return v
    _i: cython.int
    u: cython.Py_ssize_t
    for _i in range(SEAM_SEAT_SPLITS):
        if t < 0:
            return -1
        kl, _ = longest_side(M, t)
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


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def split_midpoint(M: MeshArrays, S: Scratch, prm: Params, t: cython.Py_ssize_t, k: cython.int) -> cython.bint:
    """split_side at the midpoint of side k (snapped to its float32 output position)."""
    vx, vy, tv = M.vx, M.vy, M.tv
    a = tv[t, k]
    b = tv[t, (k + 1) % 3]
    mx = snap(0.5 * (vx[a] + vx[b]), prm.xshift)
    my = snap(0.5 * (vy[a] + vy[b]), prm.yshift)
    return split_side(M, S, prm, t, k, mx, my, NAN)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def cut_corner(M: MeshArrays, S: Scratch, prm: Params, t: cython.Py_ssize_t, k: cython.int, dist: float) -> cython.bint:
    """Cut the corner at vertex k of t with C2, C1 at ``dist`` from it on both sides."""
    vx, vy, tv, tn, ts, tc, tflag, tlast = M.vx, M.vy, M.tv, M.tn, M.ts, M.tc, M.tflag, M.tlast
    s1 = tv[t, k]
    s2 = tv[t, (k + 1) % 3]
    s3 = tv[t, (k + 2) % 3]
    n0: cython.Py_ssize_t = tn[t, k]  # across S1 -> S2
    n1: cython.Py_ssize_t = tn[t, (k + 1) % 3]  # across S2 -> S3
    n2: cython.Py_ssize_t = tn[t, (k + 2) % 3]  # across S3 -> S1
    x1, y1, x2, y2, x3, y3 = vx[s1], vy[s1], vx[s2], vy[s2], vx[s3], vy[s3]
    if prm.seam_lock > 0.0 and (on_seam(prm, x1, y1, x2, y2) or on_seam(prm, x3, y3, x1, y1)):
        return False
    l12 = hypot(x2 - x1, y2 - y1)
    l13 = hypot(x3 - x1, y3 - y1)
    if not (dist > _SIDE_MARGIN_REL * max(l12, l13)) or dist > (1.0 - _SIDE_MARGIN_REL) * min(l12, l13):
        return False
    c2x = snap(x1 + dist * (x2 - x1) / l12, prm.xshift)
    c2y = snap(y1 + dist * (y2 - y1) / l12, prm.yshift)
    c1x = snap(x1 + dist * (x3 - x1) / l13, prm.xshift)
    c1y = snap(y1 + dist * (y3 - y1) / l13, prm.yshift)
    diag_a: cython.bint = hypot(x3 - c2x, y3 - c2y) <= hypot(x2 - c1x, y2 - c1y)  # C2-S3 shorter than C1-S2
    line, line2 = S.line, S.line2
    # children of t: K = (S1, C2, C1) in row 0, Q1 row 1, Q2 row 2
    if diag_a:
        q1ax, q1ay, q1bx, q1by, q1cx, q1cy = c2x, c2y, x2, y2, x3, y3
        q2ax, q2ay, q2bx, q2by, q2cx, q2cy = c2x, c2y, x3, y3, c1x, c1y
        line2[0], line2[1], line2[2], line2[3] = x3, y3, c2x, c2y
    else:
        q1ax, q1ay, q1bx, q1by, q1cx, q1cy = c2x, c2y, x2, y2, c1x, c1y
        q2ax, q2ay, q2bx, q2by, q2cx, q2cy = x2, y2, x3, y3, c1x, c1y
        line2[0], line2[1], line2[2], line2[3] = x2, y2, c1x, c1y
    # a cut is optional (the category falls through to a split): it may not leave a needle behind,
    # which no later split or pin could enter without a sliver
    rel: float = _CUT_SLIVER_REL if prm.strict == 0.0 else _SLIVER_REL
    if not (
        fine(x1, y1, c2x, c2y, c1x, c1y, prm.area_floor, rel)
        and fine(q1ax, q1ay, q1bx, q1by, q1cx, q1cy, prm.area_floor, rel)
        and fine(q2ax, q2ay, q2bx, q2by, q2cx, q2cy, prm.area_floor, rel)
    ):
        return False
    line[0], line[1], line[2], line[3] = c2x, c2y, c1x, c1y
    ck, cq1 = partition(M.px, M.py, M.pz, ts[t], tc[t], line, line2, True)
    s = ts[t]
    # the new sides on S1 -> S2 and S3 -> S1 (see all_left): K's two, and the quadrilateral's
    cq2 = tc[t] - ck - cq1
    if not (all_left(M.px, M.py, s, ck, x1, y1, c2x, c2y) and all_left(M.px, M.py, s, ck, c1x, c1y, x1, y1)):
        return False
    if not (
        all_left(M.px, M.py, s + ck, cq1 + cq2, c2x, c2y, x2, y2)
        and all_left(M.px, M.py, s + ck, cq1 + cq2, x3, y3, c1x, c1y)
    ):
        return False
    fit_child(M, S, 0, s, ck, x1, y1, c2x, c2y, c1x, c1y)
    fit_child(M, S, 1, s + ck, cq1, q1ax, q1ay, q1bx, q1by, q1cx, q1cy)
    fit_child(M, S, 2, s + ck + cq1, cq2, q2ax, q2ay, q2bx, q2by, q2cx, q2cy)
    filt: cython.bint = (tflag[t] & FILTERED) != 0
    strict: cython.bint = prm.strict > 0.0
    if not (child_ok(S, 0, filt, strict) and child_ok(S, 1, filt, strict) and child_ok(S, 2, filt, strict)):
        return False
    k0: cython.int = side_index(tv, n0, s2, s1) if n0 >= 0 else -1
    k2: cython.int = side_index(tv, n2, s1, s3) if n2 >= 0 else -1
    if n0 >= 0 and (k0 < 0 or not split_in_two(M, S, prm, n0, k0, c2x, c2y, 3)):
        return False
    if n2 >= 0 and (k2 < 0 or not split_in_two(M, S, prm, n2, k2, c1x, c1y, 5)):
        return False
    # commit: vertices C2, C1; triangles K (= t), Q1, Q2, and the neighbours' second halves
    c2 = new_vertex(M, c2x, c2y, NAN)
    c1 = new_vertex(M, c1x, c1y, NAN)
    tq1 = new_triangle(M)
    tq2 = new_triangle(M)
    n0b: cython.Py_ssize_t = new_triangle(M) if n0 >= 0 else -1
    n2b: cython.Py_ssize_t = new_triangle(M) if n2 >= 0 else -1
    if diag_a:
        set_triangle(M, t, s1, c2, c1, n0b, tq2, n2)
        set_triangle(M, tq1, c2, s2, s3, n0, n1, tq2)
        set_triangle(M, tq2, c2, s3, c1, tq1, n2b, t)
        relink(tn, n1, t, tq1)
    else:
        set_triangle(M, t, s1, c2, c1, n0b, tq1, n2)
        set_triangle(M, tq1, c2, s2, c1, n0, tq2, t)
        set_triangle(M, tq2, s2, s3, c1, n1, n2b, tq1)
        relink(tn, n1, t, tq2)
    last: float = tlast[t]
    store(M, S, t, 0, filt, strict, last)
    store(M, S, tq1, 1, filt, strict, last)
    store(M, S, tq2, 2, filt, strict, last)
    if n0 >= 0:
        commit_in_two(M, S, prm, n0, k0, c2, tq1, t, n0b, 3)
    if n2 >= 0:
        commit_in_two(M, S, prm, n2, k2, c1, t, tq2, n2b, 5)
    return True


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def split_longest(M: MeshArrays, S: Scratch, prm: Params, t: cython.Py_ssize_t) -> cython.bint:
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
    vx, vy, tv, tn, ctr = M.vx, M.vy, M.tv, M.tn, M.ctr
    path = cython.declare(cython.longlong[LEPP_MAX_PATH])
    if prm.lepp > 0.0:
        top: cython.Py_ssize_t = 0
        path[0] = t
        while top >= 0:
            u = path[top]
            k, length = longest_side(M, u)
            n = tn[u, k]
            if n >= 0 and top + 1 < LEPP_MAX_PATH:
                kn, ln = longest_side(M, n)
                if tn[n, kn] != u and ln > length * (1.0 + _LONGEST_TIE_REL):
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
    # plain splits of t itself, longest side first (ties in side order, as a stable sort gives)
    side = cython.declare(cython.double[3])
    order = cython.declare(cython.int[3])
    j: cython.int
    for j in range(3):
        a = tv[t, j]
        b = tv[t, (j + 1) % 3]
        side[j] = hypot(vx[b] - vx[a], vy[b] - vy[a])
        order[j] = j
    for j in range(1, 3):
        key = order[j]
        i = j
        while i > 0 and side[order[i - 1]] < side[key]:
            order[i] = order[i - 1]
            i -= 1
        order[i] = key
    for j in range(3):
        if split_midpoint(M, S, prm, t, order[j]):
            return True
    return False
