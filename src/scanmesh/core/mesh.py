"""The working triangulation: flat arrays, grown by doubling.

Topology follows delatin/hmm: ``tv[t]`` are the three vertex indices in
counter-clockwise XY order, side ``k`` of ``t`` runs ``tv[t, k] -> tv[t, k+1]``
and ``tn[t, k]`` is the triangle across it (-1 on the outline).  The
triangulation is conforming at all times, filtered triangles included, so a
side has exactly one triangle on each side of it.

Vertex ``v`` is at ``(vx[v], vy[v])``; ``vpin[v]`` is its fixed height when
it was inserted at a data point (a pin) and NaN when its height is free.

Points live in ``px, py, pz`` (centred float64), sorted so that triangle
``t`` owns the contiguous range ``[ts[t], ts[t] + tc[t])``.  A split only
partitions its parent's range in place: points are never rescanned.  A move
that remakes several triangles at once (a cavity insertion) copies their
points to the end of the used part, ``[0, ctr[C_PEND])``, and partitions them
there; the ranges it leaves are dead until ``ensure_points`` compacts.
"""

import cython
import numpy as np

from .layout import C_NT, C_NV, C_PEND, C_QHEAD, C_QLEN, FILTERED, N_CTR, N_STAT
from .views import MESH_FIELDS, MeshArrays

if cython.compiled:
    from cython.cimports.scanmesh.core.tolerances import COARSEN_MAX_STAR
else:
    from .tolerances import COARSEN_MAX_STAR


class Mesh:
    """Arrays of the triangulation under construction (see module doc)."""

    def __init__(self, px, py, pz, vcap, tcap, used=None):
        self.px, self.py, self.pz = px, py, pz
        self.vx = np.zeros(vcap)
        self.vy = np.zeros(vcap)
        self.vpin = np.full(vcap, np.nan)
        # optimise: how far the outline edge leaving each vertex lies outside trimming's outline
        self.overhang = np.zeros(vcap)
        self.tv = np.full((tcap, 3), -1, np.int32)
        self.tn = np.full((tcap, 3), -1, np.int32)
        self.ts = np.zeros(tcap, np.int64)
        self.tc = np.zeros(tcap, np.int64)
        self.tplane = np.zeros((tcap, 3))
        self.terr = np.zeros(tcap)
        self.tstat = np.zeros((tcap, N_STAT))
        self.tflag = np.zeros(tcap, np.uint8)
        self.tlast = np.full(tcap, np.inf)  # C0 error before the last forced split (refine)
        self.queue = np.zeros(tcap, np.int32)
        self.ctr = np.zeros(N_CTR, np.int64)
        self.ctr[C_PEND] = len(px) if used is None else used
        self.lsq_eps = None  # the least-squares prior weight, fixed by the first global solve
        self.blocks = None  # lsq.NormalBlocks while refinement runs
        # the two-sided guarantee (ours): the data's surface (stages/surface.py), each vertex's box of
        # heights (NaN: not worked out yet) and where it lies against the data's domain (D_INSIDE, ...)
        self.surface = None
        self.surface_precision = 0.0
        self.vlo = np.full(vcap, np.nan)
        self.vhi = np.full(vcap, np.nan)
        self.vkind = np.zeros(vcap, np.int8)

    @property
    def nv(self):
        return int(self.ctr[C_NV])

    @property
    def nt(self):
        return int(self.ctr[C_NT])

    def ensure(self, vneed, tneed):
        """Grow the arrays so that vneed vertices and tneed triangles fit."""
        if vneed > len(self.vx):
            cap = max(vneed, 2 * len(self.vx))
            self.vx = _grow(self.vx, cap, 0.0)
            self.vy = _grow(self.vy, cap, 0.0)
            self.vpin = _grow(self.vpin, cap, np.nan)
            self.overhang = _grow(self.overhang, cap, 0.0)
            self.vlo = _grow(self.vlo, cap, np.nan)
            self.vhi = _grow(self.vhi, cap, np.nan)
            self.vkind = _grow(self.vkind, cap, 0)
        if tneed > len(self.tv):
            cap = max(tneed, 2 * len(self.tv))
            self.tv = _grow(self.tv, cap, -1)
            self.tn = _grow(self.tn, cap, -1)
            self.ts = _grow(self.ts, cap, 0)
            self.tc = _grow(self.tc, cap, 0)
            self.tplane = _grow(self.tplane, cap, 0.0)
            self.terr = _grow(self.terr, cap, 0.0)
            self.tstat = _grow(self.tstat, cap, 0.0)
            self.tflag = _grow(self.tflag, cap, 0)
            self.tlast = _grow(self.tlast, cap, np.inf)
            # the ring buffer is unrolled so its live part starts at 0
            q = self.queue
            head, qlen = int(self.ctr[C_QHEAD]), int(self.ctr[C_QLEN])
            live = np.take(q, np.arange(head, head + qlen) % len(q))
            self.queue = np.zeros(cap, np.int32)
            self.queue[:qlen] = live
            self.ctr[C_QHEAD] = 0

    def ensure_points(self, extra):
        """Room for ``extra`` more points at the end: compact the live ranges (in place), growing if need be."""
        if int(self.ctr[C_PEND]) + extra <= len(self.px):
            return
        nt = self.nt
        used = int(self.tc[:nt].sum())
        order = np.argsort(self.ts[:nt], kind="stable")
        if used + extra <= len(self.px):
            _compact(self.px, self.py, self.pz, self.ts, self.tc, order, self.px, self.py, self.pz)
        else:
            cap = used + extra + max(len(self.px) // 4, 4096)
            out = [np.empty(cap), np.empty(cap), np.empty(cap)]
            _compact(self.px, self.py, self.pz, self.ts, self.tc, order, out[0], out[1], out[2])
            self.px, self.py, self.pz = out
        self.ctr[C_PEND] = used

    def arrays(self):
        """The arrays as one MeshArrays, the M every mesh kernel takes (made again after ``ensure``)."""
        return MeshArrays(*(getattr(self, name) for name in MESH_FIELDS))

    def live(self):
        """Indices of the triangles that are not filtered."""
        nt = self.nt
        return np.flatnonzero((self.tflag[:nt] & FILTERED) == 0)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _compact(
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
    ts: cython.longlong[::1],
    tc: cython.longlong[::1],
    order: cython.longlong[::1],
    qx: cython.double[::1],
    qy: cython.double[::1],
    qz: cython.double[::1],
) -> cython.void:
    """Copy the triangles' ranges, in ``order`` of their starts, to the front of q* and point ts there.

    q* may be p* itself: each range moves to a start no later than its own, so
    a forward copy never overwrites a point before it is read.
    """
    k: cython.Py_ssize_t = 0
    j: cython.Py_ssize_t
    i: cython.Py_ssize_t
    for j in range(order.shape[0]):
        t = order[j]
        s = ts[t]
        ts[t] = k
        for i in range(s, s + tc[t]):
            qx[k] = px[i]
            qy[k] = py[i]
            qz[k] = pz[i]
            k += 1


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def argsort_small(key: cython.p_longlong, n: cython.Py_ssize_t, out: cython.p_longlong) -> cython.void:
    """An argsort (quicksort, median of three; insertion sort under 16 items) of key[:n] into out:
    numba's np.argsort, which the reference meshes were made with, so equal keys keep its order."""
    i: cython.Py_ssize_t
    for i in range(n):
        out[i] = i
    if n < 2:
        return
    stack_lo = cython.declare(cython.Py_ssize_t[100])
    stack_hi = cython.declare(cython.Py_ssize_t[100])
    stack_lo[0], stack_hi[0] = 0, n - 1
    depth: cython.Py_ssize_t = 1
    while depth > 0:
        depth -= 1
        low = stack_lo[depth]
        high = stack_hi[depth]
        while high - low >= 15:
            p = _partition(key, out, low, high)
            if high - p > p - low:
                if high > p:
                    stack_lo[depth], stack_hi[depth] = p + 1, high
                    depth += 1
                high = p - 1
            else:
                if p > low:
                    stack_lo[depth], stack_hi[depth] = low, p - 1
                    depth += 1
                low = p + 1
        for i in range(low + 1, high + 1):  # insertion sort of [low, high]
            k = out[i]
            v = key[k]
            j = i
            while j > low and v < key[out[j - 1]]:
                out[j] = out[j - 1]
                j -= 1
            out[j] = k


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _partition(
    key: cython.p_longlong, r: cython.p_longlong, low: cython.Py_ssize_t, high: cython.Py_ssize_t
) -> cython.Py_ssize_t:
    """argsort_small's quicksort partition of r[low:high + 1] by key (median of three)."""
    mid = (low + high) >> 1
    if key[r[mid]] < key[r[low]]:
        r[low], r[mid] = r[mid], r[low]
    if key[r[high]] < key[r[mid]]:
        r[high], r[mid] = r[mid], r[high]
    if key[r[mid]] < key[r[low]]:
        r[low], r[mid] = r[mid], r[low]
    pivot = key[r[mid]]
    r[high], r[mid] = r[mid], r[high]
    i = low
    j = high - 1
    while True:
        while i < high and key[r[i]] < pivot:
            i += 1
        while j >= low and pivot < key[r[j]]:
            j -= 1
        if i >= j:
            break
        r[i], r[j] = r[j], r[i]
        i += 1
        j -= 1
    r[i], r[high] = r[high], r[i]
    return i


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def settle_homes(
    s0: cython.p_longlong, c0: cython.p_longlong, count: cython.p_longlong, n: cython.Py_ssize_t,
    home: cython.p_longlong,
) -> cython.void:  # fmt: skip
    """Where settle_ptr puts each of n triangles' new points (count each) when their old ranges
    [s0, s0 + c0) are free (merged where they touch): home[q], the start of its place in the free
    block of its own old range when it fits there, else in the first block with room left; -1 when
    none has room (it goes after the end)."""
    order = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    pos = cython.declare(cython.longlong[COARSEN_MAX_STAR])  # each block's first free place, and its room
    room = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    block = cython.declare(cython.longlong[COARSEN_MAX_STAR])  # the block each old range is in
    k: cython.Py_ssize_t
    q: cython.Py_ssize_t
    # the old ranges merged where one ends at the next one's start: free blocks, in memory order
    argsort_small(s0, n, order)
    nb: cython.Py_ssize_t = -1
    for k in range(n):
        q = order[k]
        if nb >= 0 and pos[nb] + room[nb] == s0[q]:
            room[nb] += c0[q]
        else:
            nb += 1
            pos[nb], room[nb] = s0[q], c0[q]
        block[q] = nb
    nb += 1
    for q in range(n):
        home[q] = -1
        if count[q] == 0:
            continue
        j = block[q]  # its own block first, else the first with room
        r: cython.Py_ssize_t = 0
        while room[j] < count[q] and r < nb:
            j = r
            r += 1
        if room[j] >= count[q]:
            home[q] = pos[j]
            pos[j] += count[q]
            room[j] -= count[q]


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def settle_ptr(
    px: cython.double[::1],
    py: cython.double[::1],
    pz: cython.double[::1],
    ts: cython.longlong[::1],
    tc: cython.longlong[::1],
    tris: cython.p_longlong,
    n: cython.Py_ssize_t,
    s0: cython.p_longlong,
    c0: cython.p_longlong,
    count: cython.p_longlong,
    end: cython.Py_ssize_t,
    sx: cython.double[::1],
    sy: cython.double[::1],
    sz: cython.double[::1],
) -> cython.Py_ssize_t:
    """Triangles tris[:n] (n <= COARSEN_MAX_STAR) whose new points (count each) are one after another in
    sx, sy, sz, their old ranges [s0, s0 + c0) now free (merged where they touch): each goes into the free
    block of its own old range when it fits there, else into the first block with room left, else after
    ``end``, closed up. Sets their ranges; returns the new end. Fewer points move to the end, so
    the point arrays are compacted less often (each compaction moves every point).

    s* may be the point arrays' own room from ``end`` on (px[end:], ...): the old ranges lie
    before it, and each range closed up moves to a place no later than its own."""
    home = cython.declare(cython.longlong[COARSEN_MAX_STAR])
    settle_homes(s0, c0, count, n, home)
    q: cython.Py_ssize_t
    i: cython.Py_ssize_t
    src: cython.Py_ssize_t = 0
    for q in range(n):  # into the old ranges first: nothing after end is overwritten yet
        if home[q] >= 0:
            for i in range(count[q]):
                px[home[q] + i], py[home[q] + i], pz[home[q] + i] = sx[src + i], sy[src + i], sz[src + i]
        src += count[q]
    src = 0
    dst: cython.Py_ssize_t = end
    for q in range(n):
        t = tris[q]
        if count[q] == 0:
            ts[t] = s0[q]
        elif home[q] >= 0:
            ts[t] = home[q]
        else:  # forward, never past its own source
            for i in range(count[q]):
                px[dst + i], py[dst + i], pz[dst + i] = sx[src + i], sy[src + i], sz[src + i]
            ts[t] = dst
            dst += count[q]
        tc[t] = count[q]
        src += count[q]
    return dst


def settle(px, py, pz, ts, tc, tris, n, s0, c0, count, end, sx, sy, sz):
    """``settle_ptr`` on numpy arrays (the kernels call settle_ptr on their own small arrays)."""
    tris, s0, c0, count = (np.ascontiguousarray(a, np.int64) for a in (tris, s0, c0, count))
    if not cython.compiled:
        return settle_ptr(px, py, pz, ts, tc, tris, n, s0, c0, count, end, sx, sy, sz)
    t_: cython.longlong[::1] = tris
    s_: cython.longlong[::1] = s0
    c_: cython.longlong[::1] = c0
    k_: cython.longlong[::1] = count
    if n == 0:
        return end
    return settle_ptr(
        px,
        py,
        pz,
        ts,
        tc,
        cython.address(t_[0]),
        n,
        cython.address(s_[0]),
        cython.address(c_[0]),
        cython.address(k_[0]),
        end,
        sx,
        sy,
        sz,
    )


def _grow(a, cap, fill):
    out = np.full((cap,) + a.shape[1:], fill, a.dtype)
    out[: len(a)] = a
    return out
