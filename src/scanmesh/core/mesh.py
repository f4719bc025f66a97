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

from collections import namedtuple

import numpy as np
from numba import njit

from .layout import C_NT, C_NV, C_PEND, C_QHEAD, C_QLEN, FILTERED, N_CTR, N_STAT
from .tolerances import NUMBA_OPTS

# The mesh kernels take these arrays as one named tuple M (numba unpacks it as a plain tuple): M.tv,
# not M[6]. Only the arrays that grow with the mesh are in it; a kernel takes the heights vz apart.
MeshArrays = namedtuple("MeshArrays", "px py pz vx vy vpin tv tn ts tc tplane terr tstat tflag tlast queue ctr")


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
        return MeshArrays(*(getattr(self, name) for name in MeshArrays._fields))

    def live(self):
        """Indices of the triangles that are not filtered."""
        nt = self.nt
        return np.flatnonzero((self.tflag[:nt] & FILTERED) == 0)


@njit(**NUMBA_OPTS)
def _compact(px, py, pz, ts, tc, order, qx, qy, qz):
    """Copy the triangles' ranges, in ``order`` of their starts, to the front of q* and point ts there.

    q* may be p* itself: each range moves to a start no later than its own, so
    a forward copy never overwrites a point before it is read.
    """
    k = 0
    for t in order:
        s = ts[t]
        ts[t] = k
        for i in range(s, s + tc[t]):
            qx[k] = px[i]
            qy[k] = py[i]
            qz[k] = pz[i]
            k += 1


@njit(**NUMBA_OPTS)
def settle(px, py, pz, ts, tc, tris, n, s0, c0, count, end, sx, sy, sz):
    """Triangles tris[:n] whose new points (count each) are one after another in sx, sy, sz, their
    old ranges [s0, s0 + c0) now free (merged where they touch): each goes into the free block of
    its own old range when it fits there, else into the first block with room left, else after
    ``end``, closed up. Sets their ranges; returns the new end. Fewer points move to the end, so
    the point arrays are compacted less often (each compaction moves every point).

    s* may be the point arrays' own room from ``end`` on (px[end:], ...): the old ranges lie
    before it, and each range closed up moves to a place no later than its own."""
    # the old ranges merged where one ends at the next one's start: free blocks, in memory order
    order = np.argsort(s0[:n])
    pos = np.empty(n, np.int64)  # each block's first free place, and its room
    room = np.empty(n, np.int64)
    block = np.empty(n, np.int64)  # the block each old range is in
    nb = -1
    for k in range(n):
        q = order[k]
        if nb >= 0 and pos[nb] + room[nb] == s0[q]:
            room[nb] += c0[q]
        else:
            nb += 1
            pos[nb], room[nb] = s0[q], c0[q]
        block[q] = nb
    nb += 1
    home = np.full(n, -1, np.int64)
    for q in range(n):
        if count[q] == 0:
            continue
        j = block[q]  # its own block first, else the first with room
        r = 0
        while room[j] < count[q] and r < nb:
            j = r
            r += 1
        if room[j] >= count[q]:
            home[q] = pos[j]
            pos[j] += count[q]
            room[j] -= count[q]
    src = 0
    for q in range(n):  # into the old ranges first: nothing after end is overwritten yet
        if home[q] >= 0:
            for i in range(count[q]):
                px[home[q] + i], py[home[q] + i], pz[home[q] + i] = sx[src + i], sy[src + i], sz[src + i]
        src += count[q]
    src = 0
    dst = end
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


def _grow(a, cap, fill):
    out = np.full((cap,) + a.shape[1:], fill, a.dtype)
    out[: len(a)] = a
    return out
