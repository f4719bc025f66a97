"""The data's surface of a cloud, its buckets: every point in the square bucket of its XY
(buckets of about SURFACE_BUCKET_POINTS points where there are points), and points left out of it
once named and removed. stages/surface/cloud.py queries them."""

import cython
import numpy as np
from cython.parallel import prange

from ...core.tolerances import FILL_CHUNKS, SURFACE_BUCKET_POINTS
from ..cells import plan_places

if cython.compiled:
    from cython.cimports.libc.math import floor
    from cython.cimports.scanmesh.core.tolerances import SURFACE_BLOCK
else:
    from math import floor

    from ...core.tolerances import SURFACE_BLOCK


class CloudIndex:
    """The points sorted into square buckets of side h: bucket b's are cloud[items[start[b]:start[b + 1]]],
    centred by ``centre`` (as the mesh's points are); ``dead`` marks the ones left out since."""

    def __init__(self, cloud, centre, items, start, x0, y0, h, nx, ny):
        self.cloud, self.centre, self.items, self.start = cloud, centre, items, start
        self.dead = np.zeros(len(items), np.uint8)
        self.x0, self.y0, self.h, self.nx, self.ny = float(x0), float(y0), float(h), int(nx), int(ny)

    def args(self):
        """The index as the kernels take it."""
        return (self.cloud, self.centre, self.items, self.start, self.dead, self.x0, self.y0, self.h, self.nx, self.ny)


def cloud_index(cloud, centre, lo, hi, spacing):
    """The CloudIndex of an (N, 3) cloud centred by ``centre`` (lo, hi its centred XY corners), buckets
    holding SURFACE_BUCKET_POINTS on average at the points' ``spacing``."""
    h = float(spacing) * np.sqrt(SURFACE_BUCKET_POINTS)
    x0, y0 = float(lo[0]), float(lo[1])
    n = len(cloud)
    while True:  # a stray point far out: coarser buckets, not a huge table
        nx, ny = int((float(hi[0]) - x0) / h) + 1, int((float(hi[1]) - y0) / h) + 1
        if nx * ny <= 2 * n + 16:
            break
        h *= 2.0
    start = np.zeros(nx * ny + 1, np.int64)
    items = np.empty(n, np.int32)  # a cloud past 2**31 points is meshed in tiles
    cloud = np.ascontiguousarray(cloud, np.float64)
    centre = np.ascontiguousarray(centre, np.float64)
    _fill_index(cloud, centre, x0, y0, h, nx, ny, start, np.zeros(nx * ny, np.int64), items)
    return CloudIndex(cloud, centre, items, start, x0, y0, h, nx, ny)


def mark_dead(ix, xyz):
    """Leave the points ``xyz`` (centred) out of the index from now on."""
    _mark_dead(*ix.args(), np.ascontiguousarray(xyz, np.float64))


@cython.ccall
def _fill_index(
    cloud: cython.const[cython.double][:, ::1],
    centre: cython.double[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    start: cython.longlong[::1],
    at: cython.longlong[::1],
    items: cython.int[::1],
) -> cython.void:
    """A counting sort of the points into their buckets, each bucket's in input order; by blocks of
    SURFACE_BLOCK x SURFACE_BLOCK buckets first, so a cloud in no spatial order (a random sample)
    does not pay a cache miss per point and pass. Each pass runs on the cores, in FILL_CHUNKS
    slices of the input or block by block, and gives the serial pass's arrays."""
    n: cython.Py_ssize_t = cloud.shape[0]
    bx: cython.Py_ssize_t = (nx + SURFACE_BLOCK - 1) // SURFACE_BLOCK
    by: cython.Py_ssize_t = (ny + SURFACE_BLOCK - 1) // SURFACE_BLOCK
    chunks: cython.Py_ssize_t = max(1, min(FILL_CHUNKS, n // max(bx * by, 1)))
    bid = np.empty(n, np.int32)
    slot = np.zeros((chunks, bx * by), np.int64)  # each slice's points per block, then its first place
    _bucket_ids(cloud, centre, x0, y0, h, nx, ny, bx, chunks, bid, slot)
    bstart = np.zeros(bx * by + 1, np.int64)
    plan_places(slot, bstart)
    order = np.empty(n, np.int32)
    obid = np.empty(n, np.int32)  # each point's bucket in block order: the passes after read in sequence
    _block_order(bid, nx, bx, chunks, slot, order, obid)
    del bid, slot
    _fill_in_order(obid, order, bstart, start, at, items)


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _block_of(b: cython.Py_ssize_t, nx: cython.Py_ssize_t, bx: cython.Py_ssize_t) -> cython.Py_ssize_t:
    return ((b // nx) // SURFACE_BLOCK) * bx + (b % nx) // SURFACE_BLOCK


@cython.ccall
def _bucket_ids(
    cloud: cython.const[cython.double][:, ::1],
    centre: cython.double[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    bx: cython.Py_ssize_t,
    chunks: cython.Py_ssize_t,
    bid: cython.int[::1],
    slot: cython.longlong[:, ::1],
) -> cython.void:
    """Each point's bucket, and (slot[c]) how many points of slice c each block of buckets holds."""
    n: cython.Py_ssize_t = cloud.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    i: cython.Py_ssize_t
    b: cython.Py_ssize_t
    cx, cy = centre[0], centre[1]
    for c in prange(chunks, nogil=True, schedule="static"):
        for i in range(c * step, min(n, (c + 1) * step)):
            b = _bucket(cloud[i, 0] - cx, cloud[i, 1] - cy, x0, y0, h, nx, ny)
            bid[i] = cython.cast(cython.int, b)
            slot[c, _block_of(b, nx, bx)] += 1


@cython.ccall
def _block_order(
    bid: cython.int[::1],
    nx: cython.Py_ssize_t,
    bx: cython.Py_ssize_t,
    chunks: cython.Py_ssize_t,
    slot: cython.longlong[:, ::1],
    order: cython.int[::1],
    obid: cython.int[::1],
) -> cython.void:
    """The points block by block, each block's in input order (order), and their buckets (obid)."""
    n: cython.Py_ssize_t = bid.shape[0]
    step: cython.Py_ssize_t = (n + chunks - 1) // chunks
    c: cython.Py_ssize_t
    i: cython.Py_ssize_t
    k: cython.Py_ssize_t
    for c in prange(chunks, nogil=True, schedule="static"):
        for i in range(c * step, min(n, (c + 1) * step)):
            k = _block_of(bid[i], nx, bx)
            order[slot[c, k]] = cython.cast(cython.int, i)
            obid[slot[c, k]] = bid[i]
            slot[c, k] += 1


@cython.ccall
def _fill_in_order(
    obid: cython.int[::1],
    order: cython.int[::1],
    bstart: cython.longlong[::1],
    start: cython.longlong[::1],
    at: cython.longlong[::1],
    items: cython.int[::1],
) -> cython.void:
    """The counting sort into buckets, the points taken block by block (input order within each);
    a block's buckets are its own, so the blocks are counted and filled on the cores."""
    nblocks: cython.Py_ssize_t = bstart.shape[0] - 1
    k: cython.Py_ssize_t
    q: cython.Py_ssize_t
    b: cython.Py_ssize_t
    for k in prange(nblocks, nogil=True, schedule="dynamic", chunksize=16):
        for q in range(bstart[k], bstart[k + 1]):
            start[obid[q] + 1] += 1
    with cython.nogil:
        for b in range(at.shape[0]):
            start[b + 1] += start[b]
            at[b] = start[b]
    for k in prange(nblocks, nogil=True, schedule="dynamic", chunksize=16):
        for q in range(bstart[k], bstart[k + 1]):
            b = obid[q]
            items[at[b]] = order[q]
            at[b] += 1


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def clamp_cell(v: cython.double, n: cython.Py_ssize_t) -> cython.Py_ssize_t:
    """The cell of coordinate ``v`` (in cells) among n, the edge's when beyond (or NaN)."""
    if not v >= 0.0:
        return 0
    if v >= n:
        return n - 1
    return cython.cast(cython.Py_ssize_t, v)


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _bucket(
    x: cython.double,
    y: cython.double,
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
) -> cython.Py_ssize_t:
    return clamp_cell(floor((y - y0) / h), ny) * nx + clamp_cell(floor((x - x0) / h), nx)


@cython.ccall
def _mark_dead(
    cloud: cython.const[cython.double][:, ::1],
    centre: cython.double[::1],
    items: cython.int[::1],
    start: cython.longlong[::1],
    dead: cython.uchar[::1],
    x0: cython.double,
    y0: cython.double,
    h: cython.double,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    xyz: cython.double[:, ::1],
) -> cython.void:
    """Mark each point of ``xyz`` dead in its bucket (one copy of it, the first alive)."""
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    for j in range(xyz.shape[0]):
        b = _bucket(xyz[j, 0], xyz[j, 1], x0, y0, h, nx, ny)
        for i in range(start[b], start[b + 1]):
            p = items[i]
            if dead[i] or cloud[p, 2] - centre[2] != xyz[j, 2]:
                continue
            if cloud[p, 0] - centre[0] == xyz[j, 0] and cloud[p, 1] - centre[1] == xyz[j, 1]:
                dead[i] = 1
                break
