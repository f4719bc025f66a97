"""Our guarantee: the worst point of a triangle no split helps is pinned as a vertex at its own z,
or named when no height field can hold it (a wall, a gross outlier: ``condition.name_points``).
Each pin satisfies one point for good, so refinement ends."""

from __future__ import annotations

from typing import NamedTuple

import cython
import numpy as np

from ..core.tolerances import FLOAT32_HALF_ULP, NAME_NEIGHBOURS, PIN_SNAP_FLOORS, POINT_ROOM_MIN
from . import condition, trim

if cython.compiled:
    from cython.cimports.libc.math import fabs, isnan
    from cython.cimports.scanmesh.core.layout import (
        C_CAT,
        C_NT,
        C_NV,
        C_PINS,
        DIRTY,
        FILTERED,
        MADE,
        NEED_POINTS,
        REFUSED,
        ROOM_TRIANGLES,
        ROOM_VERTICES,
        STUCK,
    )
    from cython.cimports.scanmesh.core.predicates import facet_plane
    from cython.cimports.scanmesh.core.views import MeshArrays, Params
    from cython.cimports.scanmesh.stages.moves.base import Scratch, swap_points
    from cython.cimports.scanmesh.stages.moves.flip import unsliver
    from cython.cimports.scanmesh.stages.moves.insert import insert_cavity, insert_point
    from cython.cimports.scanmesh.stages.moves.split import split_longest
else:
    from math import fabs, isnan

    from ..core.layout import (
        C_CAT,
        C_NT,
        C_NV,
        C_PINS,
        DIRTY,
        FILTERED,
        MADE,
        NEED_POINTS,
        REFUSED,
        ROOM_TRIANGLES,
        ROOM_VERTICES,
        STUCK,
    )
    from ..core.predicates import facet_plane
    from ..core.views import MeshArrays, Params
    from .moves.base import Scratch, swap_points
    from .moves.flip import unsliver
    from .moves.insert import insert_cavity, insert_point
    from .moves.split import split_longest


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def worst_point(M: MeshArrays, vz: cython.double[::1], t: cython.Py_ssize_t) -> tuple[cython.Py_ssize_t, float]:
    """(index, |error|) of the point of t farthest from the mesh; (-1, 0) when t is empty."""
    i0, i1, i2 = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
    a, b, c = facet_plane(M.vx[i0], M.vy[i0], vz[i0], M.vx[i1], M.vy[i1], vz[i1], M.vx[i2], M.vy[i2], vz[i2])
    best: cython.Py_ssize_t = -1
    worst: float = 0.0
    i: cython.Py_ssize_t
    for i in range(M.ts[t], M.ts[t] + M.tc[t]):
        e = fabs(M.pz[i] - (a * M.px[i] + b * M.py[i] + c))
        if e > worst:
            worst = e
            best = i
    return best, worst


@cython.ccall
def worst_points(M: MeshArrays, vz: cython.double[::1], tris: cython.longlong[::1]):
    """worst_point of each triangle of ``tris``."""
    idx = np.empty(tris.shape[0], np.int64)
    err = np.empty(tris.shape[0])
    idx_: cython.longlong[::1] = idx
    err_: cython.double[::1] = err
    j: cython.Py_ssize_t
    for j in range(tris.shape[0]):
        idx_[j], err_[j] = worst_point(M, vz, tris[j])
    return idx, err


@cython.ccall
def take_out(M: MeshArrays, tris: cython.longlong[::1], idx: cython.longlong[::1]) -> cython.void:
    """Take point idx[j] out of triangle tris[j]'s range (it moves to a slot no triangle owns)."""
    px, py, pz, ts, tc = M.px, M.py, M.pz, M.ts, M.tc
    j: cython.Py_ssize_t
    for j in range(tris.shape[0]):
        t = tris[j]
        last = ts[t] + tc[t] - 1
        swap_points(px, py, pz, idx[j], last)
        tc[t] -= 1
        M.tflag[t] |= DIRTY


@cython.ccall
def pin_worst(
    M: MeshArrays,
    S: Scratch,
    prm: Params,
    tris: cython.longlong[::1],
    vz: cython.double[::1],
    cand: cython.longlong[::1],
    cand_xyz: cython.double[:, ::1],
    cand_z: cython.double[::1],
    first: cython.Py_ssize_t,
    in_cav: cython.uchar[::1],
) -> tuple[cython.Py_ssize_t, cython.Py_ssize_t]:
    """Pin the worst point of each triangle of ``tris`` still above the precision.

    ``vz`` holds the current heights and room for the new vertices; a pinned
    vertex's height is written into it, so later triangles of the same pass
    see the mesh as it now is.  The worst point must still be the candidate
    ``cand[j]`` (slot) at ``cand_xyz[j]``: it is pinned at ``cand_z[j]`` (the
    middle of the points at its XY); else t is left for the next round.
    Where the pin would make a sliver, t gets a category-5 split instead and
    the next round pins again; when that is refused too, t is
    marked STUCK.  Starts at ``tris[first]``; returns (moves made, where it
    stopped): j short of the end when the arrays need to grow, -1 - j when
    the point arrays need room for a cavity.
    """
    vx, vpin, tv, tc, tflag, ctr = M.vx, M.vpin, M.tv, M.tc, M.tflag, M.ctr
    made: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    k: cython.int
    for j in range(first, tris.shape[0]):
        if ctr[C_NT] + ROOM_TRIANGLES > tv.shape[0] or ctr[C_NV] + ROOM_VERTICES > vx.shape[0]:
            return made, j  # the caller grows the arrays and resumes at j
        t = tris[j]
        if (tflag[t] & FILTERED) or tc[t] == 0:
            continue
        i, e = worst_point(M, vz, t)
        if e <= prm.precision:
            continue
        # an earlier move of this pass may have reordered t's points: the same slot, the same point?
        c = cand[j]
        same: cython.bint = (
            i == c and M.px[i] == cand_xyz[j, 0] and M.py[i] == cand_xyz[j, 1] and M.pz[i] == cand_xyz[j, 2]
        )
        if not same:
            continue  # t changed under this pass: the next round names or pins its worst point afresh
        z = cand_z[j]
        made_cavity: cython.int = REFUSED
        if prm.lepp > 0.0:  # ours: Delaunay insertion first
            made_cavity = insert_cavity(M, prm, t, M.px[i], M.py[i], z, in_cav)
            if made_cavity == NEED_POINTS:
                return made, -1 - j  # the caller makes room in the point arrays and resumes at j
        if made_cavity == MADE or insert_point(M, S, prm, t, M.px[i], M.py[i], z):
            for k in range(3):
                v = tv[t, k]
                if not isnan(vpin[v]):
                    vz[v] = vpin[v]
            made += 1
            ctr[C_PINS] += 1
        elif split_longest(M, S, prm, t):
            # the pin would make a sliver here: change the geometry, the next round pins again
            ctr[C_CAT + 4] += 1
            made += 1
        else:
            flipped = unsliver(M, prm, t)  # t is a sliver no move enters: its longest side flips
            if flipped == NEED_POINTS:
                return made, -1 - j
            if flipped == MADE:
                made += 1
            else:
                tflag[t] |= STUCK
    return made, tris.shape[0]


class Named(NamedTuple):
    """Points taken out of the mesh because no height field can hold them (centred coordinates)."""

    xyz: np.ndarray  # (K, 3)
    kind: np.ndarray  # (K,) condition.NON_HEIGHT_FIELD or condition.OUTLIER


@cython.ccall
def sharing(M: MeshArrays, tris: cython.longlong[::1]):
    tv, tflag = M.tv, M.tflag
    nt: cython.Py_ssize_t = M.ctr[C_NT]
    nv: cython.Py_ssize_t = M.ctr[C_NV]
    near_ = np.zeros(nv, np.uint8)
    mark_ = np.zeros(nt, np.uint8)
    near: cython.uchar[::1] = near_
    mark: cython.uchar[::1] = mark_
    j: cython.Py_ssize_t
    t: cython.Py_ssize_t
    k: cython.int
    for j in range(tris.shape[0]):
        for k in range(3):
            near[tv[tris[j], k]] = True
    for t in range(nt):
        if not (tflag[t] & FILTERED) and (near[tv[t, 0]] or near[tv[t, 1]] or near[tv[t, 2]]):
            mark[t] = True
    return np.flatnonzero(mark_)


def local_triangles(mesh, tris):
    """The live triangles sharing a vertex with ``tris``."""
    return sharing(mesh.arrays(), np.ascontiguousarray(tris, np.int64))


def points_of(mesh, near):
    """Indices of the points of the triangles ``near``."""
    counts = mesh.tc[near]
    starts = np.repeat(mesh.ts[near] - np.cumsum(counts) + counts, counts)
    return starts + np.arange(int(counts.sum()))


def pin_or_name(mesh, S, prm, tris, vz, named, r_same_xy, relief):
    """Pin the worst point of each triangle of ``tris``, or name it when no height field holds it."""
    M = mesh.arrays()
    idx, _ = worst_points(M, vz, np.ascontiguousarray(tris, np.int64))
    has = idx >= 0
    tris, idx = tris[has], idx[has]
    around = local_triangles(mesh, tris)
    near = points_of(mesh, around)
    cand = np.column_stack([mesh.px[idx], mesh.py[idx], mesh.pz[idx]])
    # the pinned vertices around stand for the points they were pinned at (indices -1 - v: no point's)
    seen = np.zeros(mesh.nv, bool)
    seen[mesh.tv[around].ravel()] = True
    pv = np.flatnonzero(seen)
    pv = pv[~np.isnan(mesh.vpin[pv])]
    local = np.empty((len(near) + len(pv), 3))
    for c, (points, vertices) in enumerate(((mesh.px, mesh.vx), (mesh.py, mesh.vy), (mesh.pz, mesh.vpin))):
        local[: len(near), c] = points[near]
        local[len(near) :, c] = vertices[pv]
    near = np.concatenate([near, -1 - pv])
    r_pin = PIN_SNAP_FLOORS * np.sqrt(prm.area_floor)  # insert_point's own resolution
    # float32 resolves a written coordinate to its own magnitude: a stray point far away coarsens only itself
    written = np.maximum(np.abs(cand[:, 0] + prm.xshift), np.abs(cand[:, 1] + prm.yshift))
    r_same = np.maximum(r_same_xy, 4 * FLOAT32_HALF_ULP * written)[:, None]
    kind, pin_z = condition.name_points(cand, idx, local, near, prm.precision, r_same, r_pin, NAME_NEIGHBOURS, relief)
    out = kind != condition.KEPT
    if out.any():
        named.append((cand[out], kind[out]))
        take_out(M, tris[out], idx[out])
    keep = ~out
    tris, idx, cand, pin_z = tris[keep].astype(np.int64), idx[keep], cand[keep], pin_z[keep]
    made, j = 0, 0
    while j < len(tris):
        mesh.ensure(mesh.nv + 2 * len(tris) + ROOM_VERTICES + 1024, mesh.nt + 3 * len(tris) + ROOM_TRIANGLES + 1024)
        room = np.zeros(len(mesh.vx))
        room[: len(vz)] = vz
        in_cav = np.zeros(len(mesh.tv), np.uint8)  # bool, as bytes the kernel can take
        done, j = pin_worst(mesh.arrays(), S, prm, tris, room, idx, cand, pin_z, j, in_cav)
        made, vz = made + done, room
        if j < 0:
            j = -1 - j
            mesh.ensure_points(POINT_ROOM_MIN)  # compacts in place while the room allows
    return made + int(out.sum())


class NamedReport(NamedTuple):
    """The points refinement named, measured against the final mesh."""

    non_height_field: int
    outliers: int
    removed: int  # named points removed on request (--top-surface / --remove-outliers)
    error: float  # max vertical error of the named points kept
    worst: list  # the worst few kept, as [x, y, z, error] in the cloud's frame
    owners: np.ndarray  # the triangle holding each named point (-1: none)
    removed_xyz: np.ndarray  # (removed, 3) the removed points in the cloud's frame (check --exclude)


def measure_named(mesh, named, vz, fr, remove_non_height_field, remove_outliers):
    from .condition import NON_HEIGHT_FIELD, OUTLIER

    live = mesh.live()
    owner = trim.locate(mesh, live, named.xyz[:, 0], named.xyz[:, 1])
    removed = ((named.kind == NON_HEIGHT_FIELD) & remove_non_height_field) | ((named.kind == OUTLIER) & remove_outliers)
    err = np.zeros(len(owner))
    ok = owner >= 0
    if ok.any():
        v = mesh.tv[owner[ok]]
        x, y = named.xyz[ok, 0], named.xyz[ok, 1]
        # barycentric interpolation of the vertex heights at each named point
        x0, y0, x1, y1, x2, y2 = (
            mesh.vx[v[:, 0]],
            mesh.vy[v[:, 0]],
            mesh.vx[v[:, 1]],
            mesh.vy[v[:, 1]],
            mesh.vx[v[:, 2]],
            mesh.vy[v[:, 2]],
        )
        d = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        l1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / d
        l2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / d
        zm = (1 - l1 - l2) * vz[v[:, 0]] + l1 * vz[v[:, 1]] + l2 * vz[v[:, 2]]
        err[ok] = np.abs(named.xyz[ok, 2] - zm)
    kept = ok & ~removed
    order = np.flatnonzero(kept)[np.argsort(-err[kept], kind="stable")][:5]
    worst = [[*(named.xyz[i] + fr.centre).tolist(), float(err[i])] for i in order]
    return NamedReport(
        int((named.kind == NON_HEIGHT_FIELD).sum()),
        int((named.kind == OUTLIER).sum()),
        int(removed.sum()),
        float(err[kept].max()) if kept.any() else 0.0,
        worst,
        np.where(removed, -1, owner),
        named.xyz[removed] + fr.centre,
    )


def holding_named(mesh, nr):
    """Triangles that hold a named point: trim keeps them (the points are covered there)."""
    keep = np.zeros(mesh.nt, bool)
    keep[nr.owners[nr.owners >= 0]] = True
    return keep
