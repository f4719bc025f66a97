"""Stage: grid. The initial regular triangulation and its points (paper 3.3).

Nseg_x x Nseg_y rectangles, each cut along the diagonal v(i,j) -> v(i+1,j+1):
the lower triangle (v00, v10, v11) and the upper (v00, v11, v01).  Each point
goes to its rectangle by arithmetic on its coordinates (half-open, so a point
on a grid line has exactly one owner: the owner the paper's cells give) and
to a triangle by a cross product against the diagonal.
"""

from __future__ import annotations

import cython
import numpy as np
from cython.parallel import prange

from ..core.layout import C_NT, C_NV
from ..core.mesh import Mesh
from ..core.predicates import snap
from ..core.tolerances import FILL_CHUNKS, POINT_ROOM_DIV, POINT_ROOM_MIN
from .cells import sort_plan

index = cython.fused_type(cython.int, cython.longlong)  # triangle indices: int32 unless past 2**31


def grid_lines(lo, hi, nseg, shift):
    """Vertex coordinates along one axis, snapped to float32 output positions.

    The two outer lines are snapped outward so every point stays inside the grid.
    """
    v = lo + (hi - lo) * np.arange(nseg + 1) / nseg
    g = np.array([snap(float(a), shift) for a in v])
    f32 = np.float32
    if g[0] > lo:
        g[0] = float(np.nextafter(f32(g[0] + shift), f32(-np.inf))) - shift
    if g[nseg] < hi:
        g[nseg] = float(np.nextafter(f32(g[nseg] + shift), f32(np.inf))) - shift
    return g


def grid_topology(nsx, nsy):
    """Vertex indices and neighbours of the 2 * nsx * nsy grid triangles."""
    i, j = np.meshgrid(np.arange(nsx), np.arange(nsy))
    i, j = i.ravel(), j.ravel()
    w = nsx + 1
    v00, v10, v11, v01 = j * w + i, j * w + i + 1, (j + 1) * w + i + 1, (j + 1) * w + i
    r = j * nsx + i
    lower, upper = 2 * r, 2 * r + 1
    nt = 2 * nsx * nsy
    tv = np.empty((nt, 3), np.int32)
    tn = np.full((nt, 3), -1, np.int32)
    tv[lower] = np.stack([v00, v10, v11], 1)
    tv[upper] = np.stack([v00, v11, v01], 1)
    # lower: bottom -> upper of (i, j-1); right -> upper of (i+1, j); diagonal
    tn[lower, 0] = np.where(j > 0, 2 * (r - nsx) + 1, -1)
    tn[lower, 1] = np.where(i < nsx - 1, 2 * (r + 1) + 1, -1)
    tn[lower, 2] = upper
    # upper: diagonal; top -> lower of (i, j+1); left -> lower of (i-1, j)
    tn[upper, 0] = lower
    tn[upper, 1] = np.where(j < nsy - 1, 2 * (r + nsx), -1)
    tn[upper, 2] = np.where(i > 0, 2 * (r - 1), -1)
    return tv, tn


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def slab(v: cython.double, lines: cython.const[cython.double][::1]) -> cython.Py_ssize_t:
    """The i with v in [lines[i], lines[i+1]) (the first and last slabs open outward): from the
    coordinate, then stepped to the exact line (the lines are float32-snapped, not equally spaced)."""
    n: cython.Py_ssize_t = lines.shape[0] - 1
    i: cython.Py_ssize_t = 0
    if lines[n] > lines[0]:
        i = cython.cast(cython.Py_ssize_t, (v - lines[0]) / (lines[n] - lines[0]) * n)
    i = min(max(i, 0), n - 1)
    while i > 0 and v < lines[i]:
        i -= 1
    while i < n - 1 and v >= lines[i + 1]:
        i += 1
    return i


def grid_owner(
    x: cython.const[cython.double][:],
    y: cython.const[cython.double][:],
    centre: cython.const[cython.double][:],
    gx: cython.const[cython.double][::1],
    gy: cython.const[cython.double][::1],
    out: index[::1],
) -> cython.void:
    """The grid triangle of every point: its rectangle from its coordinates, then the side of the
    diagonal (right of v00 -> v11 is the lower triangle, on or left the upper)."""
    nsx: cython.Py_ssize_t = gx.shape[0] - 1
    cx: cython.double = centre[0]
    cy: cython.double = centre[1]
    p: cython.Py_ssize_t
    for p in prange(x.shape[0], nogil=True, schedule="static"):
        xx = x[p] - cx
        yy = y[p] - cy
        i = slab(xx, gx)
        j = slab(yy, gy)
        bx0, bx1, by0, by1 = gx[i], gx[i + 1], gy[j], gy[j + 1]
        if (bx1 - bx0) * (yy - by0) - (by1 - by0) * (xx - bx0) < 0.0:  # lower
            out[p] = 2 * (j * nsx + i)
        else:
            out[p] = 2 * (j * nsx + i) + 1


def fill_by_owner(x, y, z, centre, owner, nt, chunks, px, py, pz, ts, tc):
    """px/py/pz (centred) in triangle order, each triangle's points in input order; the ranges ts/tc.

    cells.sort_plan in ``chunks`` contiguous slices of the input, filled on the cores: the order is
    the input order whatever the number of threads."""
    start, at = sort_plan(owner, nt, chunks)
    ts[:nt] = start[:nt]
    tc[:nt] = np.diff(start)
    _fill(x, y, z, centre, owner, chunks, at, px, py, pz)


def _fill(
    x: cython.const[cython.double][:],
    y: cython.const[cython.double][:],
    z: cython.const[cython.double][:],
    centre: cython.const[cython.double][:],
    owner: cython.const[index][::1],
    chunks: cython.Py_ssize_t,
    at: cython.longlong[:, ::1],
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
) -> cython.void:
    n: cython.Py_ssize_t = owner.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    cx: cython.double = centre[0]
    cy: cython.double = centre[1]
    cz: cython.double = centre[2]
    c: cython.Py_ssize_t
    p: cython.Py_ssize_t
    for c in prange(chunks, nogil=True, schedule="static"):
        for p in range(c * step, min(n, (c + 1) * step)):
            t = owner[p]
            k = at[c, t]
            at[c, t] = k + 1
            px[k] = x[p] - cx
            py[k] = y[p] - cy
            pz[k] = z[p] - cz


def assign_points(cloud, centre, gx, gy, px, py, pz, ts, tc):
    """Every point of ``cloud`` to its grid triangle (the paper's ownership rule: a half-open box
    test against the rectangle and a cross product against its diagonal), sorted by triangle."""
    owner = np.empty(len(cloud), np.int32 if 2 * (len(gx) - 1) * (len(gy) - 1) < 2**31 else np.int64)
    x, y, z = cloud[:, 0], cloud[:, 1], cloud[:, 2]
    grid_owner(x, y, centre, gx, gy, owner)
    nt = 2 * (len(gx) - 1) * (len(gy) - 1)
    # a few slices: enough for the cores, few enough that their counts (chunks x triangles) stay small
    chunks = int(max(1, min(FILL_CHUNKS, len(cloud) // max(nt, 1))))
    fill_by_owner(x, y, z, centre, owner, nt, chunks, px, py, pz, ts, tc)


def initial_mesh(cloud, fr, gx, gy):
    """The regular grid on the lines gx, gy (3.3), every point assigned to its triangle."""
    nsx, nsy = len(gx) - 1, len(gy) - 1
    tv0, tn0 = grid_topology(nsx, nsy)
    nt0, nv0 = len(tv0), (nsx + 1) * (nsy + 1)
    n = len(cloud)
    cap = n + max(POINT_ROOM_MIN, n // POINT_ROOM_DIV)  # room for the points of cavity insertions
    mesh = Mesh(np.empty(cap), np.empty(cap), np.empty(cap), vcap=2 * nv0 + 1024, tcap=2 * nt0 + 1024, used=n)
    mesh.tv[:nt0] = tv0
    mesh.tn[:nt0] = tn0
    mesh.vx[:nv0] = np.tile(gx, nsy + 1)
    mesh.vy[:nv0] = np.repeat(gy, nsx + 1)
    mesh.ctr[C_NV] = nv0
    mesh.ctr[C_NT] = nt0
    assign_points(cloud, fr.centre, gx, gy, mesh.px, mesh.py, mesh.pz, mesh.ts, mesh.tc)
    return mesh
