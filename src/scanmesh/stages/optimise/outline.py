"""Coarsening along the outline: a vertex merges into an outline neighbour where the outline is
straight or convex, and at a reflex corner over a low empty ear (their heights add up along the
outline) that no other part of the outline enters, a hole it shrinks kept at least --min-hole wide."""

import cython
import numpy as np

from ...core.tolerances import HOLE_MARGIN_REL, SLIVER_REL

if cython.compiled:
    from cython.cimports.libc.math import hypot
    from cython.cimports.scanmesh.core.layout import FILTERED
    from cython.cimports.scanmesh.core.predicates import orient
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.optimise.stars import open_star
else:
    from math import hypot

    from ...core.layout import FILTERED
    from ...core.predicates import orient
    from ...core.views import MeshArrays, Params
    from .stars import open_star

_HOLE_MARGIN_REL = cython.declare(cython.double, HOLE_MARGIN_REL)
_SLIVER_REL = cython.declare(cython.double, SLIVER_REL)


@cython.cclass
class Outline:
    """What a coarsening pass keeps of the outline: its edges (oe), whether each is still there
    (olive) and how many (ctr_e), for the ear test; each vertex's hole and each hole's area and
    perimeter; how far the outline edge leaving each vertex may lie outside trimming's (overhang);
    the ear height reflex merges may add up to (0: no reflex merges)."""

    def __init__(self, oe, olive, ctr_e, hole_of, hole_area, hole_perim, overhang, ear_height):
        self.oe, self.olive, self.ctr_e = oe, olive.view(np.uint8), ctr_e
        self.hole_of, self.hole_area, self.hole_perim = hole_of, hole_area, hole_perim
        self.overhang, self.ear_height = overhang, ear_height


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _ear_clear(
    vx: cython.double[::1],
    vy: cython.double[::1],
    oe: cython.longlong[:, ::1],
    olive: cython.uchar[::1],
    ne: cython.Py_ssize_t,
    b: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    a: cython.Py_ssize_t,
) -> cython.bint:
    """Whether no other part of the outline enters the ear (b, v, a) (clockwise: v is a reflex
    corner): no outline vertex in it or on its new side b-a, no outline edge across b-a."""
    # a vertex a hair outside b-a would sit on the new side: the referee reads that as a T-junction
    near: cython.double = -_SLIVER_REL * ((vx[a] - vx[b]) ** 2 + (vy[a] - vy[b]) ** 2)
    e: cython.Py_ssize_t
    for e in range(ne):
        if not olive[e]:
            continue
        p, q = oe[e, 0], oe[e, 1]
        if p != b and p != v and p != a:
            if (
                orient(vx[b], vy[b], vx[a], vy[a], vx[p], vy[p]) >= near
                and orient(vx[a], vy[a], vx[v], vy[v], vx[p], vy[p]) >= 0.0
                and orient(vx[v], vy[v], vx[b], vy[b], vx[p], vy[p]) >= 0.0
            ):
                return False
        if p == a or p == b or q == a or q == b:
            continue  # it meets b-a at b or a only
        d1 = orient(vx[b], vy[b], vx[a], vy[a], vx[p], vy[p])
        d2 = orient(vx[b], vy[b], vx[a], vy[a], vx[q], vy[q])
        d3 = orient(vx[p], vy[p], vx[q], vy[q], vx[b], vy[b])
        d4 = orient(vx[p], vy[p], vx[q], vy[q], vx[a], vy[a])
        if ((d1 <= 0.0 <= d2) or (d2 <= 0.0 <= d1)) and ((d3 <= 0.0 <= d4) or (d4 <= 0.0 <= d3)):
            return False
    return True


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def outline_merge(ol: Outline, b: cython.Py_ssize_t, v: cython.Py_ssize_t, a: cython.Py_ssize_t) -> cython.void:
    """The outline edges b -> v and v -> a go; b -> a comes (the list has room: one edge per merge)."""
    oe, olive, ctr_e = ol.oe, ol.olive, ol.ctr_e
    e: cython.Py_ssize_t
    for e in range(ctr_e[0]):
        if olive[e] and ((oe[e, 0] == b and oe[e, 1] == v) or (oe[e, 0] == v and oe[e, 1] == a)):
            olive[e] = False
    n = ctr_e[0]
    oe[n, 0], oe[n, 1] = b, a
    olive[n] = True
    ctr_e[0] = n + 1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def merged_hole(
    vx: cython.double[::1],
    vy: cython.double[::1],
    area: cython.double,
    perim: cython.double,
    b: cython.Py_ssize_t,
    v: cython.Py_ssize_t,
    a: cython.Py_ssize_t,
) -> tuple[cython.double, cython.double]:
    """A hole's area and perimeter once its outline b -> v -> a becomes b -> a."""
    turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
    grow = hypot(vx[a] - vx[b], vy[a] - vy[b]) - hypot(vx[v] - vx[b], vy[v] - vy[b])
    return area + 0.5 * turn, perim + grow - hypot(vx[a] - vx[v], vy[a] - vy[v])


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def outline_move(
    M: MeshArrays,
    prm: Params,
    v: cython.Py_ssize_t,
    t0: cython.Py_ssize_t,
    deg: cython.longlong[::1],
    star: cython.longlong[::1],
    ol: Outline,
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t, cython.Py_ssize_t]:
    """For an outline vertex v: its fan into star, and the outline neighbours (a, b) it may merge
    into along the outline b -> v -> a (mesh on the left); (count, a, b), count -1 when it may not.

    Straight or convex there, the merged fan covers the same area or less (the cut-off corner must
    hold no point: the error test finds every point a new triangle). At a reflex corner it grows
    over the empty ear (b, v, a): only when the new side b -> a stays within ear_height of the
    outline trimming made (overhang: how far each outline edge, by the vertex it leaves, may already
    lie outside it, plus the ear's height), no other part of the outline enters the ear, and a hole
    it shrinks stays at least --min-hole wide (4 area / perimeter). ``ol``: the Outline."""
    vx, vy, tv = M.vx, M.vy, M.tv
    overhang, ear_height = ol.overhang, ol.ear_height
    ns = open_star(M, t0, v, star)
    if ns < 2 or ns != deg[v]:
        return -1, -1, -1  # the outline touches itself at v (two fans): merging one would leave the other
    t, t1 = star[0], star[ns - 1]
    k: cython.int = 0
    while tv[t, k] != v:
        k += 1
    k1: cython.int = 0
    while tv[t1, k1] != v:
        k1 += 1
    a: cython.Py_ssize_t = tv[t, (k + 1) % 3]
    b: cython.Py_ssize_t = tv[t1, (k1 + 2) % 3]
    turn = orient(vx[b], vy[b], vx[v], vy[v], vx[a], vy[a])
    if turn < 0.0:
        if -turn > (ear_height - max(overhang[b], overhang[v])) * hypot(vx[a] - vx[b], vy[a] - vy[b]):
            return -1, -1, -1
        h = ol.hole_of[v]
        if h >= 0:
            area, perim = merged_hole(vx, vy, ol.hole_area[h], ol.hole_perim[h], b, v, a)
            if perim <= 0.0 or 4.0 * area < prm.min_hole * (1.0 + _HOLE_MARGIN_REL) * perim:
                return -1, -1, -1
        if not _ear_clear(vx, vy, ol.oe, ol.olive, ol.ctr_e[0], b, v, a):
            return -1, -1, -1
    return ns, a, b


def outline_edges(mesh, live):
    """The outline's edges (sides of live triangles with nothing across), mesh on their left, in an
    array with room for one more per merge; whether each is still there; how many."""
    tv, tn = mesh.tv[live], mesh.tn[live]
    t_k = np.argwhere(tn < 0)
    edges = np.column_stack([tv[t_k[:, 0], t_k[:, 1]], tv[t_k[:, 0], (t_k[:, 1] + 1) % 3]]).astype(np.int64)
    oe = np.zeros((2 * len(edges) + 1, 2), np.int64)
    oe[: len(edges)] = edges
    olive = np.zeros(len(oe), np.bool_)
    olive[: len(edges)] = True
    return oe, olive, np.array([len(edges)], np.int64)


@cython.ccall
def hole_loops(
    oe: cython.longlong[:, ::1],
    ne: cython.Py_ssize_t,
    vx: cython.double[::1],
    vy: cython.double[::1],
    nv: cython.Py_ssize_t,
):
    """The outline edges traced into loops (mesh on the left; where loops touch at a vertex the
    first unused edge out of it is taken). A loop of negative area is a hole. Returns the hole of
    each vertex (-1: none), and each loop's area (positive for holes) and perimeter."""
    out_n_ = np.zeros(nv + 1, np.int64)
    out_e_ = np.empty(ne, np.int64)
    used_ = np.zeros(ne, np.uint8)
    hole_of_ = np.full(nv, -1, np.int64)
    area_ = np.zeros(ne + 1)
    perim_ = np.zeros(ne + 1)
    loop_ = np.empty(ne, np.int64)
    out_n: cython.longlong[::1] = out_n_
    out_e: cython.longlong[::1] = out_e_
    used: cython.uchar[::1] = used_
    hole_of: cython.longlong[::1] = hole_of_
    area: cython.double[::1] = area_
    perim: cython.double[::1] = perim_
    loop: cython.longlong[::1] = loop_
    e: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    with cython.nogil:
        for e in range(ne):
            out_n[oe[e, 0] + 1] += 1
        for i in range(nv):
            out_n[i + 1] += out_n[i]
    fill_ = out_n_[:nv].copy()
    fill: cython.longlong[::1] = fill_
    nl: cython.Py_ssize_t = 0
    with cython.nogil:
        for e in range(ne):
            out_e[fill[oe[e, 0]]] = e
            fill[oe[e, 0]] += 1
        for e0 in range(ne):
            if used[e0]:
                continue
            n: cython.Py_ssize_t = 0
            a2: cython.double = 0.0
            e = e0
            while e >= 0 and not used[e]:
                used[e] = True
                loop[n] = e
                n += 1
                p, q = oe[e, 0], oe[e, 1]
                a2 += vx[p] * vy[q] - vx[q] * vy[p]
                perim[nl] += hypot(vx[q] - vx[p], vy[q] - vy[p])
                nxt: cython.Py_ssize_t = -1
                for j in range(out_n[q], out_n[q + 1]):
                    if not used[out_e[j]]:
                        nxt = out_e[j]
                        break
                e = nxt
            area[nl] = -0.5 * a2
            if a2 < 0.0:
                for j in range(n):
                    hole_of[oe[loop[j], 0]] = nl
                    hole_of[oe[loop[j], 1]] = nl
            nl += 1
    return hole_of_, area_, perim_


def detach_filtered(mesh):
    """Make the sides of live triangles that face a filtered one outline sides (-1): the outline
    trimming left becomes the outline the passes see, so a vertex on a straight stretch of it (the
    start grid's staircase around a hole) can merge along it too. Nothing after this stage walks
    into filtered triangles."""
    live = mesh.live()
    tn = mesh.tn[live]
    across = tn >= 0
    across[across] = (mesh.tflag[tn[across]] & FILTERED) != 0
    tn[across] = -1
    mesh.tn[live] = tn
