"""Stage: refine. Adaptive subdivision (paper 3.6-3.10, stages 2 and 3) and pinned points.

Stage 2 (``run_queue``) pops triangles and gives each the paper's split
(``choose_split``: categories 1-4 by which vertices and side midpoints have
points near them, category 5 at the longest side when its plane misses the
precision).  Stage 3 (``refine``) unifies the vertex heights, and sends the
triangles whose mesh error is still above the precision back:

- to a category-5 split while splitting pays (the triangle holds enough
  points and its last split lowered its error: ``wants_split``);
- otherwise, our guarantee: its worst point is pinned as a vertex at the
  point's own z (``pin_worst``), unless ``condition.name_points`` finds it is
  a point no height field can hold (a wall, a gross outlier), which is then
  taken out of the mesh's points and named.

Each pin satisfies one point for good and a triangle may hold 0, 1 or 2
points, so refinement ends on any height field with every covered point
within the precision.  ``--method paper`` turns pins off and keeps the
paper's termination (children must hold 3 points off a line).
"""

from typing import NamedTuple

import cython
import numpy as np

from ..core.threads import adapt
from ..core.tolerances import (
    BOX_OUTSIDE_ROUNDS,
    LOCAL_MAX_FRACTION,
    LOCAL_RINGS,
    PIN_SNAP_FLOORS,
    POINT_ROOM_MIN,
    SPLIT_GAIN,
    SPLIT_MIN_POINTS,
    WORST_FIRST,
    WORST_FIRST_ROUNDS,
)
from .fit import Heights, c0_errors, unify
from .guard import box_outside
from .lsq import NormalBlocks, extend_heights
from .moves.base import scratch
from .moves.insert import insert_cavity, insert_point
from .pins import Named, local_triangles, pin_or_name, points_of
from .subdivide import push_all, run_stage2
from .surface import clamp_heights

if cython.compiled:
    from cython.cimports.scanmesh.core.layout import (
        ALL_FLAGS,
        C_NT,
        C_NV,
        C_PINS,
        CAPPED,
        DIRTY,
        FILTERED,
        FORCED,
        MADE,
        ROOM_TRIANGLES,
        ROOM_VERTICES,
        STUCK,
    )
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from ..core.layout import (
        ALL_FLAGS,
        C_NT,
        C_NV,
        C_PINS,
        CAPPED,
        DIRTY,
        FILTERED,
        FORCED,
        MADE,
        ROOM_TRIANGLES,
        ROOM_VERTICES,
        STUCK,
    )
    from ..core.views import MeshArrays


class Refinement(NamedTuple):
    heights: Heights  # the final unification
    capped: bool  # the triangle cap stopped refinement
    rounds: list  # one dict per stage-3 round: triangles, error, rule
    named: Named


def wants_split(mesh, tris, err_t, prm):
    """Which of the triangles ``tris`` above the precision get a category-5 split (the rest a pin).

    A split pays while the triangle holds enough points to shape its
    children and its last forced split lowered its error by SPLIT_GAIN.
    """
    v = mesh.tv[tris]
    ax, ay, bx, by = mesh.vx[v[:, 0]], mesh.vy[v[:, 0]], mesh.vx[v[:, 1]], mesh.vy[v[:, 1]]
    cx, cy = mesh.vx[v[:, 2]], mesh.vy[v[:, 2]]
    area = 0.5 * ((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))  # predicates.orient, on arrays
    return (
        (mesh.tc[tris] >= SPLIT_MIN_POINTS)
        & (err_t[tris] <= SPLIT_GAIN * mesh.tlast[tris])
        & (area >= 8.0 * prm.area_floor)
    )


@cython.ccall
def grow_free(M: MeshArrays, rings: cython.int, stale: cython.uchar[::1]):
    """Vertices within ``rings`` rings of the DIRTY triangles (clearing the bit, and their kept
    normal blocks' ``stale`` entry), and the live triangles touching one; returns (free mask,
    touching triangles, number of DIRTY triangles)."""
    tv, tflag = M.tv, M.tflag
    nt: cython.Py_ssize_t = M.ctr[C_NT]
    nv: cython.Py_ssize_t = M.ctr[C_NV]
    free_ = np.zeros(nv, np.uint8)
    mark_ = np.zeros(nt, np.uint8)
    free: cython.uchar[::1] = free_
    mark: cython.uchar[::1] = mark_
    ndirty: cython.Py_ssize_t = 0
    t: cython.Py_ssize_t
    k: cython.int
    r: cython.int
    for t in range(nt):
        if tflag[t] & DIRTY:
            tflag[t] &= ALL_FLAGS ^ DIRTY
            stale[t] = 0
            if not (tflag[t] & FILTERED):
                ndirty += 1
                for k in range(3):
                    free[tv[t, k]] = True
    for r in range(rings + 1):
        for t in range(nt):
            if mark[t] or (tflag[t] & FILTERED):
                continue
            if free[tv[t, 0]] or free[tv[t, 1]] or free[tv[t, 2]]:
                mark[t] = True
        if r < rings:
            for t in range(nt):
                if mark[t]:
                    for k in range(3):
                        free[tv[t, k]] = True
    return free_.view(np.bool_), np.flatnonzero(mark_), ndirty


def reunify(mesh, zshift, method, h, local_only=False):
    """The heights after a round: all over again, or (ours, few changes, or ``local_only``) only
    around what changed.

    The vertices within LOCAL_RINGS rings of the triangles the round made
    (DIRTY) are solved again, the others keep their heights, and only the
    triangles touching a solved vertex are measured again: the error is
    still exact, the heights are the least-squares ones of that region.
    """
    nt = mesh.nt
    stale = mesh.blocks.fit(nt).ok if mesh.blocks is not None else np.zeros(nt, np.uint8)  # none kept
    free, touch, ndirty = grow_free(mesh.arrays(), LOCAL_RINGS, stale)
    guess = None if h is None else extend_heights(mesh, h.vz, touch)  # new vertices lie in touch
    if h is None or not method.pins or (ndirty > LOCAL_MAX_FRACTION * nt and not local_only):
        return unify(mesh, zshift, method.rules, method.max_leverage, guess)
    # the touching triangles' vertices outside the rings stay as they are
    return unify(mesh, zshift, guess=guess, local=(h, free, touch))


def refine(mesh, prm, method, zshift, r_same_xy, relief, progress=None):
    """Stages 2 and 3: subdivide, unify, and act on the triangles still above precision.

    Stops when the mesh error meets the precision, when nothing more can be
    done (every triangle above it is STUCK), when the triangle cap is
    reached, or after ``method.max_rounds`` rounds.
    """
    mesh.blocks = NormalBlocks()  # the rounds make only the normal blocks of what changed
    try:
        h, capped, rounds, named = _rounds(mesh, prm, method, zshift, r_same_xy, relief, progress)
    finally:
        mesh.blocks = None  # DIRTY is no longer cleared through it
    return Refinement(h, capped, rounds, join_named(named))


def join_named(parts):
    """One Named of (xyz, kind) parts (or Named ones)."""
    parts = [p for p in parts if len(p[0])]
    if not parts:
        return Named(np.empty((0, 3)), np.empty(0, np.int8))
    return Named(np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]))


def repair(mesh, prm, method, zshift, r_same_xy, relief, h, moved):
    """The mesh after the vertices ``moved`` were given new heights (the guard, stages/guard.py): the
    triangles around them measured again, and those above the precision given pins at their worst
    points, every other height held (a new vertex of a split takes its neighbours' mean, in its
    box), until none is above it. Returns (Heights, pins made, the named points' parts)."""
    moved_mask = np.zeros(mesh.nv, bool)
    moved_mask[moved] = True
    live = mesh.live()
    vz, err_t = extend_heights(mesh, h.vz, repin=False), np.zeros(mesh.nt)  # anchor's pins are new
    err_t[: len(h.err_t)] = h.err_t[: mesh.nt]
    dirty = (mesh.tflag[: mesh.nt] & DIRTY) != 0
    mesh.tflag[: mesh.nt] &= np.uint8(ALL_FLAGS ^ DIRTY)
    changed = live[moved_mask[mesh.tv[live]].any(axis=1) | dirty[live]]
    mesh.tflag[changed] &= np.uint8(ALL_FLAGS ^ STUCK)  # what no move could help before may take a pin now
    S = scratch()
    named, pins = [], 0
    for _ in range(method.max_rounds):
        c0_errors(mesh.arrays(), vz, np.ascontiguousarray(changed, np.int64), err_t)
        live = mesh.live()
        bad = live[(err_t[live] > prm.precision) & ((mesh.tflag[live] & STUCK) == 0)]
        if len(bad) == 0:
            break
        pins += pin_or_name(mesh, S, prm, bad, vz, named, r_same_xy, relief)
        nt = mesh.nt
        vz = extend_heights(mesh, vz, repin=False)
        clamp_heights(mesh, vz, zshift, np.arange(mesh.nv) >= len(h.vz))  # new split vertices in their boxes
        err_t = np.concatenate([err_t, np.zeros(nt - len(err_t))])
        dirty = (mesh.tflag[:nt] & DIRTY) != 0
        mesh.tflag[:nt][dirty] &= np.uint8(ALL_FLAGS ^ DIRTY)
        changed = np.flatnonzero(dirty & ((mesh.tflag[:nt] & FILTERED) == 0))
    live = mesh.live()
    return Heights(vz, err_t, float(err_t[live].max()) if len(live) else 0.0, h.rule), pins, named


def _box_outside(mesh, prm, h):
    """guard.box_outside, and the triangles around each vertex it boxed DIRTY (solved again, in
    their boxes, by the next round's reunify); whether it boxed any."""
    verts = box_outside(mesh, h.vz, prm)
    if not len(verts):
        return False
    live = mesh.live()
    at = np.zeros(mesh.nv, bool)
    at[verts] = True
    mesh.tflag[live[at[mesh.tv[live]].any(axis=1)]] |= DIRTY
    return True


ANCHOR_RINGS = 3  # how far round a seam vertex anchor looks for a point near its height
EVACUATE_PINS = 32  # the most points evacuate pins around one seam vertex (more: anchor)


def evacuate(mesh, prm, vz, verts):
    """For each vertex of ``verts`` (a tile's seam vertex the guard may not move, outside the data
    and beyond its own triangles' points: in a hole or a notch the seam crosses), pin every point of
    its triangles, then leave out those triangles, holding none but at their corners: it is then no
    vertex of the tile's, whose outline runs past it through those pins (the tile across may keep
    it). More than EVACUATE_PINS points there: the point nearest it within the precision is pinned
    beside it instead (``anchor``). Returns the pins made."""
    made = 0
    for v in verts:
        own = _own(mesh, v)
        if mesh.tc[own].sum() > EVACUATE_PINS:
            made += anchor(mesh, prm, vz, [v])
            continue
        for _ in range(EVACUATE_PINS):  # a pin may leave a point in a new triangle at v
            i, t = _loose_point(mesh, prm, _own(mesh, v))
            if i < 0 or not _pin_at(mesh, prm, t, i):
                break
            made += 1
        own = _own(mesh, v)
        if len(own) and _loose_point(mesh, prm, own)[0] < 0:
            mesh.tflag[own] |= FILTERED
            mesh.tn[np.isin(mesh.tn, own)] = -1  # their neighbours now end on the outline there
    return made


def _own(mesh, v):
    live = mesh.live()
    return live[(mesh.tv[live] == v).any(axis=1)]


def _loose_point(mesh, prm, tris):
    """(a point of ``tris`` not at a corner of its triangle, its triangle), (-1, -1) when none."""
    floor = PIN_SNAP_FLOORS * np.sqrt(prm.area_floor)
    for t in tris:
        c = mesh.tv[t]
        for i in range(mesh.ts[t], mesh.ts[t] + mesh.tc[t]):
            if np.hypot(mesh.vx[c] - mesh.px[i], mesh.vy[c] - mesh.py[i]).min() > floor:
                return i, t
    return -1, -1


def _pin_at(mesh, prm, t, i):
    """Pin point i of triangle t as a vertex (a Delaunay cavity, else a split); whether it was."""
    mesh.ensure(mesh.nv + ROOM_VERTICES, mesh.nt + ROOM_TRIANGLES)
    mesh.ensure_points(POINT_ROOM_MIN)
    x, y, z = mesh.px[i], mesh.py[i], mesh.pz[i]
    if insert_cavity(mesh.arrays(), prm, t, x, y, z, np.zeros(len(mesh.tv), np.uint8)) == MADE:
        return True
    return bool(insert_point(mesh.arrays(), scratch(), prm, t, x, y, z))


def anchor(mesh, prm, vz, verts):
    """For each vertex of ``verts`` (one the guard may not move: a tiled part's seam vertex), pin the
    point nearest it whose z lies within the precision of its height, among the points of its
    triangles (of the rings of triangles around them, up to ANCHOR_RINGS, when those hold none): a
    corner of its triangles then, that point holds the vertex within the rule outside the data.
    Returns the pins made."""
    made = 0
    for v in verts:
        live = mesh.live()
        around = live[(mesh.tv[live] == v).any(axis=1)]
        for _ in range(ANCHOR_RINGS + 1):
            idx = points_of(mesh, around)
            idx = idx[np.abs(mesh.pz[idx] - vz[v]) <= prm.precision]
            if len(idx):
                break
            around = local_triangles(mesh, around)
        floor = PIN_SNAP_FLOORS * np.sqrt(prm.area_floor)  # a point this near a corner is one already
        for i in idx[np.argsort(np.hypot(mesh.px[idx] - mesh.vx[v], mesh.py[idx] - mesh.vy[v]), kind="stable")]:
            t = around[(mesh.ts[around] <= i) & (i < mesh.ts[around] + mesh.tc[around])][0]
            corners = mesh.tv[t]
            if np.hypot(mesh.vx[corners] - mesh.px[i], mesh.vy[corners] - mesh.py[i]).min() <= floor:
                continue  # a corner already (of a triangle of v's, or one beyond: the next)
            made += int(_pin_at(mesh, prm, t, i))
            break
    return made


def _rounds(mesh, prm, method, zshift, r_same_xy, relief, progress):
    """refine's rounds; returns (the last Heights, capped, the rounds' dicts, the named points' parts)."""
    S = scratch()
    push_all(mesh, mesh.live())
    rounds, named = [], []
    round_no = boxed = 0
    h = None
    while True:
        adapt()
        capped = run_stage2(mesh, S, prm, progress, round_no) == CAPPED
        h = reunify(mesh, zshift, method, h)
        live = mesh.live()
        rounds.append(
            dict(round=round_no, triangles=int(len(live)), error=h.error, rule=h.rule, pins=int(mesh.ctr[C_PINS]))
        )
        if progress:
            progress("unify", triangles=len(live), round=round_no, error=h.error)
        if capped or round_no >= method.max_rounds:
            break
        if h.error <= prm.precision:
            if not method.two_sided or mesh.surface is None or boxed >= BOX_OUTSIDE_ROUNDS:
                break
            boxed += 1  # the vertices outside the data beyond their points' range: in it, and on
            if not _box_outside(mesh, prm, h):
                break
            round_no += 1
            continue
        # greedy by rounds: act on the worst WORST_FIRST of the triangles above the precision
        # (after WORST_FIRST_ROUNDS rounds on all of them, so the round cap is never what stops)
        bad = live[(h.err_t[live] > prm.precision) & ((mesh.tflag[live] & STUCK) == 0)]
        if method.pins and round_no < WORST_FIRST_ROUNDS and len(bad) > 1:
            keep = max(1, int(np.ceil(WORST_FIRST * len(bad))))
            bad = bad[np.argsort(-h.err_t[bad], kind="stable")[:keep]]
        if len(bad) == 0:
            break
        split = wants_split(mesh, bad, h.err_t, prm) if method.pins else np.ones(len(bad), bool)
        forced = bad[split]
        mesh.tlast[forced] = h.err_t[forced]
        mesh.tflag[forced] |= FORCED
        push_all(mesh, forced)
        if method.pins and not split.all():
            pin_or_name(mesh, S, prm, bad[~split], h.vz, named, r_same_xy, relief)
        round_no += 1
    return h, capped, rounds, named
