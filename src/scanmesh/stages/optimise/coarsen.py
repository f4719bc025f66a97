"""Error-bounded edge collapse: an interior vertex merges into a neighbour when every point of its
star stays within the precision (heights held), no triangle turns over or becomes a sliver, and
no point loses its triangle (one collapse: collapse.py). The points are checked before anything
changes, so a pass never breaks the bound. Vertices go cheapest first (``collapse_bounds``), and each batch's collapses
are worked out on the cores first (``think_ahead``), used only while no earlier collapse of the
batch touched that star: the serial pass's result, byte for byte."""

import cython
import numpy as np
from cython.parallel import prange, threadid

from ...core.threads import adapt, cores
from ...core.tolerances import (
    COARSEN_BATCH,
    COARSEN_BATCH_POINTS,
    COARSEN_MAX_POINTS,
    COARSEN_PASSES,
    EAR_HEIGHT_REL,
    EAR_MAX_OUTLINE,
)
from .outline import hole_loops, outline_edges
from .stars import seam_vertices, star_points

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, NAN, hypot
    from cython.cimports.scanmesh.core.layout import ALL_FLAGS, C_PEND, FILTERED, MARK_ALL, MARK_COARSEN, NOT_AHEAD
    from cython.cimports.scanmesh.core.predicates import orient
    from cython.cimports.scanmesh.core.tolerances import COARSEN_MAX_STAR
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.optimise.collapse import best, collapse_error, commit
    from cython.cimports.scanmesh.stages.optimise.outline import Outline, merged_hole, outline_merge, outline_move
    from cython.cimports.scanmesh.stages.optimise.stars import (
        closed_star,
        mark_corners,
        star_neighbours,
        star_total,
        worst_first,
    )
else:
    from math import hypot
    from math import inf as INFINITY
    from math import nan as NAN

    from ...core.layout import ALL_FLAGS, C_PEND, FILTERED, MARK_ALL, MARK_COARSEN, NOT_AHEAD
    from ...core.predicates import orient
    from ...core.tolerances import COARSEN_MAX_STAR
    from ...core.views import MeshArrays, Params
    from .collapse import best, collapse_error, commit
    from .outline import Outline, merged_hole, outline_merge, outline_move
    from .stars import closed_star, mark_corners, star_neighbours, star_total, worst_first


@cython.cclass
class Ahead:
    """think_ahead's answers for a batch: u[j] for order[j], its owners at owner[off[j]:], and
    the stamp of the last batch whose collapses touched each vertex's star."""

    u: cython.longlong[::1]
    off: cython.longlong[::1]
    owner: cython.schar[::1]
    stamp: cython.longlong[::1]
    batch: cython.longlong

    def __init__(self, u, off, owner, stamp, batch):
        self.u, self.off, self.owner, self.stamp, self.batch = u, off, owner, stamp, batch


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _degrees_after(
    tv: cython.int[:, ::1],
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    u: cython.Py_ssize_t,
    deg: cython.longlong[::1],
) -> cython.void:
    """The live triangles per vertex after v -> u: the two on v-u leave their corners, the others
    move from v to u."""
    q: cython.Py_ssize_t
    k: cython.int
    for q in range(ns):
        t = star[q]
        if tv[t, 0] == u or tv[t, 1] == u or tv[t, 2] == u:
            for k in range(3):
                deg[tv[t, k]] -= 1
        else:
            deg[u] += 1
    deg[v] = 0


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _outline_after(
    M: MeshArrays, ol: Outline, b: cython.Py_ssize_t, v: cython.Py_ssize_t, a: cython.Py_ssize_t
) -> cython.void:
    """The Outline after the outline vertex v goes: b -> v -> a becomes b -> a, its hole's area and
    perimeter and b's overhang kept up to date."""
    vx, vy = M.vx, M.vy
    h = ol.hole_of[v]
    if h >= 0:
        ol.hole_area[h], ol.hole_perim[h] = merged_hole(vx, vy, ol.hole_area[h], ol.hole_perim[h], b, v, a)
    # b -> a lies within the ear's height of b -> v -> a (not outside it at a convex corner)
    turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
    ear = -turn / hypot(vx[a] - vx[b], vy[a] - vy[b]) if turn < 0.0 else 0.0
    ol.overhang[b] = max(ol.overhang[b], ol.overhang[v]) + ear
    outline_merge(ol, b, v, a)


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def _candidates(
    M: MeshArrays,
    prm: Params,
    v: cython.Py_ssize_t,
    t0: cython.Py_ssize_t,
    deg: cython.longlong[::1],
    star: cython.longlong[::1],
    cand: cython.longlong[::1],
    ol: Outline,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t, cython.bint]:
    """(the star's size, how many candidates u in ``cand``, whether v is on the outline): an interior
    vertex goes into any neighbour, an outline vertex along the outline into either outline
    neighbour (outline_move: when it may)."""
    ns: cython.Py_ssize_t = closed_star(M, t0, v, star)
    nc: cython.Py_ssize_t = 0
    outline: cython.bint = ns < 0
    if ns >= 3:
        nc = star_neighbours(M.tv, star, ns, v, cand)
    elif outline:
        ns, cand[0], cand[1] = outline_move(M, prm, v, t0, deg, star, ol)
        nc = 2 if ns > 0 else 0
    return ns, nc, outline


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _after_commit(
    M: MeshArrays,
    vz: cython.double[::1],
    star: cython.longlong[::1],
    ns: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    marks: cython.uchar[::1],
) -> cython.void:
    """After v went: the star's live triangles' worst points to the front of their ranges, v no
    pin, and every corner of the star marked for every pass."""
    q: cython.Py_ssize_t
    for q in range(ns):
        if not (M.tflag[star[q]] & FILTERED):
            worst_first(M, vz, star[q])
    M.vpin[v] = NAN
    mark_corners(M, star, ns, marks, MARK_ALL)


@cython.cclass
class Room:
    """A pass's room for one star: its triangles, the candidates and their bounds, each point's new
    triangle (``own``; ``spare`` for the scans) and its points (``scratch``, 3 x COARSEN_MAX_POINTS)."""

    star: cython.longlong[::1]
    cand: cython.longlong[::1]
    bound: cython.double[::1]
    own: cython.schar[::1]
    spare: cython.schar[::1]
    scratch: cython.double[:, ::1]

    def __init__(self):
        self.star, self.cand = np.empty(COARSEN_MAX_STAR, np.int64), np.empty(COARSEN_MAX_STAR, np.int64)
        self.bound = np.empty(COARSEN_MAX_STAR)
        self.own, self.spare = np.empty(COARSEN_MAX_POINTS, np.int8), np.empty(COARSEN_MAX_POINTS, np.int8)
        self.scratch = np.empty((3, COARSEN_MAX_POINTS))


@cython.cfunc
@cython.exceptval(check=False)
def _choice(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    R: Room,
    ns: cython.Py_ssize_t,
    nc: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    j: cython.Py_ssize_t,
    total: cython.Py_ssize_t,
    outline: cython.bint,
    ahead: Ahead = None,
) -> cython.Py_ssize_t:
    """The u v goes into (-1: none), its points' new triangles in R.own: think_ahead's answer when
    it was worked out on the cores against this same star (no collapse since has touched it), else
    ``best``'s now. Marks every vertex whose star the collapse changes in the ahead's stamps."""
    i: cython.Py_ssize_t
    k: cython.int
    if ahead is not None and not outline and ahead.u[j] != NOT_AHEAD and ahead.stamp[v] != ahead.batch:
        u = ahead.u[j]
        if u >= 0:
            for i in range(total):
                R.own[i] = ahead.owner[ahead.off[j] + i]
    else:
        u = best(M, vz, R.star, ns, v, R.cand, nc, prm, R.bound, R.own, R.spare)
    if u >= 0 and ahead is not None:
        for i in range(ns):
            for k in range(3):
                ahead.stamp[M.tv[R.star[i], k]] = ahead.batch
    return u


@cython.ccall
def coarsen_pass(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    deg: cython.longlong[::1],
    order: cython.longlong[::1],
    marks: cython.uchar[::1],
    ol: Outline,
    R: Room,
    ahead: Ahead = None,
):
    """One pass of edge collapses over the marked vertices of ``order`` (vt: a live triangle at each
    vertex, deg: how many; ol: the Outline, kept up to date; R: the room for a star); returns
    (collapses made, where it stopped): short of the end when the point arrays need room, to resume
    there. ``ahead``: the answers of ``think_ahead`` for ``order`` and the vertex stamps it checks
    them by."""
    star: cython.longlong[::1] = R.star
    cand: cython.longlong[::1] = R.cand
    made: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    n_order: cython.Py_ssize_t = order.shape[0]
    for j in range(n_order):
        v = order[j]
        t0 = vt[v]
        if t0 < 0 or not (marks[v] & MARK_COARSEN):
            continue
        outline: cython.bint
        ns: cython.Py_ssize_t
        nc: cython.Py_ssize_t
        ns, nc, outline = _candidates(M, prm, v, t0, deg, star, cand, ol)
        if nc == 0:
            continue
        total: cython.Py_ssize_t = star_total(M, star, ns)
        if total > R.scratch.shape[1]:  # more than one collapse may move
            continue
        if M.ctr[C_PEND] + total > M.px.shape[0]:
            return made, j
        marks[v] &= ALL_FLAGS ^ MARK_COARSEN
        best_u = _choice(M, vz, prm, R, ns, nc, v, j, total, outline, ahead)
        if best_u < 0:
            continue
        _degrees_after(M.tv, star, ns, v, best_u, deg)
        if outline:  # b -> v -> a becomes b -> a
            _outline_after(M, ol, cand[1], v, cand[0])
        commit(M, star, ns, v, best_u, vt, R.own, R.scratch[0], R.scratch[1], R.scratch[2])
        _after_commit(M, vz, star, ns, v, marks)
        made += 1
    return made, n_order


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _ahead_total(
    M: MeshArrays,
    vt: cython.longlong[::1],
    v: cython.Py_ssize_t,
    marks: cython.uchar[::1],
    star: cython.longlong[::1],
    max_points: cython.Py_ssize_t,
) -> cython.Py_ssize_t:
    """The points of v's closed star when think_ahead should work v out (marked, interior, not
    past COARSEN_MAX_POINTS), else 0."""
    if vt[v] < 0 or not (marks[v] & MARK_COARSEN):
        return 0
    ns = closed_star(M, vt[v], v, star)
    if ns < 3:
        return 0
    total: cython.Py_ssize_t = star_total(M, star, ns)
    return total if total <= max_points else 0


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _ahead_one(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    v: cython.Py_ssize_t,
    vt: cython.longlong[::1],
    owner: cython.schar[::1],
    off: cython.Py_ssize_t,
    total: cython.Py_ssize_t,
    star: cython.longlong[::1],
    cand: cython.longlong[::1],
    bound: cython.double[::1],
) -> cython.longlong:
    ns = closed_star(M, vt[v], v, star)
    nc = star_neighbours(M.tv, star, ns, v, cand)
    return best(
        M, vz, star, ns, v, cand, nc, prm, bound, owner[off : off + total], owner[off + total : off + 2 * total]
    )


def _per_thread(*shape_dtype):
    """Scratch rows, one per thread of a parallel loop (the loop's threadid() picks its row)."""
    return [np.empty((cores(), n), dt) for n, dt in shape_dtype]


def think_ahead(M, vz, prm, vt, order, marks, u, off, owner, lower, stamp):
    """best_candidate for each marked interior vertex of ``order``, on the cores, against the mesh as
    it is: u[j] the answer for order[j] (NOT_AHEAD: left to the pass), its points' new triangles in
    owner[off[j]:]. Only reads the mesh (the scratch is per thread), so the answers do not depend
    on the number of threads; the vertices past COARSEN_BATCH_POINTS points are left to the pass.
    ``lower``: collapse_bounds of ``order`` at the pass's start, ``stamp`` the pass's vertex stamps:
    a vertex whose bound passes the precision everywhere and whose star no collapse has touched
    since gets no collapse (-1) without its scan (best's own first step, which would find the same)."""
    _think_ahead(
        M,
        vz,
        prm,
        vt,
        order,
        marks,
        u,
        off,
        owner,
        lower,
        stamp,
        COARSEN_MAX_POINTS,
        *_per_thread((COARSEN_MAX_STAR, np.int64), (COARSEN_MAX_STAR, np.int64), (COARSEN_MAX_STAR, np.float64)),
    )


@cython.ccall
def _think_ahead(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    order: cython.longlong[::1],
    marks: cython.uchar[::1],
    u: cython.longlong[::1],
    off: cython.longlong[::1],
    owner: cython.schar[::1],
    lower: cython.double[::1],
    stamp: cython.longlong[::1],
    max_points: cython.Py_ssize_t,
    star: cython.longlong[:, ::1],
    cand: cython.longlong[:, ::1],
    bound: cython.double[:, ::1],
) -> cython.void:
    n: cython.Py_ssize_t = order.shape[0]
    total_ = np.zeros(n, np.int64)
    total: cython.longlong[::1] = total_
    j: cython.Py_ssize_t
    for j in prange(n, nogil=True, schedule="dynamic"):
        u[j] = NOT_AHEAD
        total[j] = _ahead_total(M, vt, order[j], marks, star[threadid()], max_points)
        if total[j] > 0 and lower[j] == INFINITY and stamp[order[j]] < 0:
            u[j] = -1  # every candidate's bound passes the precision, on the star collapse_bounds saw
            total[j] = 0
    s: cython.Py_ssize_t = 0
    room: cython.Py_ssize_t = owner.shape[0]
    for j in range(n):  # room for the answer's owners and the candidate scans' spare
        off[j] = s
        if total[j] > 0 and s + 2 * total[j] <= room:
            s += 2 * total[j]
        else:
            total[j] = 0
    for j in prange(n, nogil=True, schedule="dynamic"):
        if total[j] > 0:
            u[j] = _ahead_one(
                M, vz, prm, order[j], vt, owner, off[j], total[j], star[threadid()], cand[threadid()], bound[threadid()]
            )


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _bound_one(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    v: cython.Py_ssize_t,
    star: cython.longlong[::1],
    cand: cython.longlong[::1],
) -> cython.double:
    if vt[v] < 0:
        return INFINITY
    ns = closed_star(M, vt[v], v, star)
    if ns < 0:
        return 0.0
    out: cython.double = INFINITY
    q: cython.Py_ssize_t
    for q in range(star_neighbours(M.tv, star, ns, v, cand)):
        out = min(out, collapse_error(M, vz, star, ns, v, cand[q], prm.precision, prm.area_floor, True))
    return out


def collapse_bounds(M, vz, prm, vt, order):
    """For each vertex of ``order``: the least lower bound, over its neighbours, of the error a
    collapse into it leaves (collapse_error on the star's worst points), inf where none is
    allowed; 0 for outline vertices (their merges are tested along the outline)."""
    out = np.full(len(order), np.inf)
    _collapse_bounds(
        M, vz, prm, vt, order, out, *_per_thread((COARSEN_MAX_STAR, np.int64), (COARSEN_MAX_STAR, np.int64))
    )
    return out


@cython.ccall
def _collapse_bounds(
    M: MeshArrays,
    vz: cython.double[::1],
    prm: Params,
    vt: cython.longlong[::1],
    order: cython.longlong[::1],
    out: cython.double[::1],
    star: cython.longlong[:, ::1],
    cand: cython.longlong[:, ::1],
) -> cython.void:
    j: cython.Py_ssize_t
    for j in prange(order.shape[0], nogil=True, schedule="dynamic"):  # read only: on the cores
        out[j] = _bound_one(M, vz, prm, vt, order[j], star[threadid()], cand[threadid()])


def _use_cores():
    """Whether coarsening works its collapses out ahead on the cores: not on one thread, where each
    answer a later collapse makes stale would only be worked out twice (the tiled runs' workers get
    one thread each)."""
    return cores() > 1


def coarsen(mesh, vz, prm, marks=None, tune=None):
    """Collapse edges while every point stays within the precision (heights held); returns the count.
    With ``marks``, only marked vertices are looked at (and the marks kept up to date); ``tune`` is unused."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8) if marks is None else marks
    room = Room()
    total = 0
    for _ in range(COARSEN_PASSES):
        nt, nv = mesh.nt, mesh.nv
        vt = np.full(nv, -1, np.int64)
        live = np.flatnonzero((mesh.tflag[:nt] & FILTERED) == 0)
        vt[mesh.tv[live].ravel()] = np.repeat(live, 3)
        deg = np.bincount(mesh.tv[live].ravel(), minlength=nv).astype(np.int64)
        oe, olive, ctr_e = outline_edges(mesh, live)
        hole_of, hole_area, hole_perim = hole_loops(oe, int(ctr_e[0]), mesh.vx, mesh.vy, nv)
        # reflex merges test the ear against the whole outline: off when that is too long to scan
        ear = EAR_HEIGHT_REL * prm.min_close if ctr_e[0] <= EAR_MAX_OUTLINE else 0.0
        ol = Outline(oe, olive, ctr_e, hole_of, hole_area, hole_perim, mesh.overhang, ear)
        # the collapses that look cheapest go first: by the least bound of the error each vertex's
        # collapse leaves (outline vertices first), then by the points of its star (fewest first):
        # fewer triangles and a smaller spread over Nseg than any order tried (docs/decisions.md)
        # (the marked vertices sorted alone: the same order as all sorted then picked, at the cost of
        # the few a later pass looks at)
        order = np.flatnonzero((vt >= 0) & ((marks[:nv] & MARK_COARSEN) != 0) & ~seam_vertices(mesh, prm))
        order = order[np.argsort(star_points(mesh, live)[order], kind="stable")]
        lower = collapse_bounds(mesh.arrays(), vz, prm, vt, order)
        by = np.argsort(lower, kind="stable")
        order, lower = order[by], lower[by]
        made, j = 0, 0
        u = np.empty(COARSEN_BATCH, np.int64)
        off = np.empty(COARSEN_BATCH, np.int64)
        owner = np.empty(COARSEN_BATCH_POINTS, np.int8)  # places in a star, as coarsen_pass's own
        stamp = np.full(nv, -1, np.int64)
        batch, on_cores = 0, True
        while j < len(order):
            adapt()  # batches on the cores while they are free; once on one thread, so is the rest of
            on_cores = on_cores and _use_cores()  # the pass (only the batches keep the stamps)
            ahead = None
            part = order[j:]
            if on_cores:  # the next batch's collapses worked out on the cores, then made in order
                part = order[j : j + COARSEN_BATCH]
                batch += 1
                think_ahead(mesh.arrays(), vz, prm, vt, part, marks, u, off, owner, lower[j : j + COARSEN_BATCH], stamp)
                ahead = Ahead(u, off, owner, stamp, batch)
            m, stop = coarsen_pass(mesh.arrays(), vz, prm, vt, deg, part, marks, ol, room, ahead)
            made, j = made + m, j + stop
            if stop < len(part):
                mesh.ensure_points(COARSEN_MAX_POINTS)  # compacts in place while the room allows
        total += made
        if made == 0:
            break
    return total
