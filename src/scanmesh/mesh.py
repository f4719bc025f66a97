"""The working triangulation: flat arrays, grown by doubling.

Topology follows delatin/hmm: ``tv[t]`` are the three vertex indices in
counter-clockwise XY order, side ``k`` of ``t`` runs ``tv[t, k] -> tv[t, k+1]``
and ``tn[t, k]`` is the triangle across it (-1 on the outline).  The
triangulation is conforming at all times, filtered triangles included, so a
side has exactly one triangle on each side of it.

Points live in ``px, py, pz`` (centred float64), sorted so that triangle
``t`` owns the contiguous range ``[ts[t], ts[t] + tc[t])``.  A split only
partitions its parent's range in place: points are never rescanned.
"""

import numpy as np

from .fit import N_STAT

# tflag bits
FILTERED = 1  # dropped from the output (paper 3.4 / categories 1, 2, 4 / quality)
STUCK = 2  # a split was refused (child too small or with too few points)
FORCED = 4  # stage 3 asks for a category-5 split (its C0 error > precision)
QUEUED = 8  # waiting in the subdivision queue

# ctr slots (counters shared with the kernels)
C_NV, C_NT, C_QHEAD, C_QLEN = 0, 1, 2, 3
C_CAT = 4  # 4..8: splits done per category 1..5
C_REFUSED = 9  # splits refused
N_CTR = 10


class Mesh:
    """Arrays of the triangulation under construction (see module doc)."""

    def __init__(self, px, py, pz, vcap, tcap):
        self.px, self.py, self.pz = px, py, pz
        self.vx = np.zeros(vcap)
        self.vy = np.zeros(vcap)
        self.tv = np.full((tcap, 3), -1, np.int32)
        self.tn = np.full((tcap, 3), -1, np.int32)
        self.ts = np.zeros(tcap, np.int64)
        self.tc = np.zeros(tcap, np.int64)
        self.tplane = np.zeros((tcap, 3))
        self.terr = np.zeros(tcap)
        self.tstat = np.zeros((tcap, N_STAT))
        self.tflag = np.zeros(tcap, np.uint8)
        self.queue = np.zeros(tcap, np.int32)
        self.ctr = np.zeros(N_CTR, np.int64)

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
            # the ring buffer is unrolled so its live part starts at 0
            q = self.queue
            head, qlen = int(self.ctr[C_QHEAD]), int(self.ctr[C_QLEN])
            live = np.take(q, np.arange(head, head + qlen) % len(q))
            self.queue = np.zeros(cap, np.int32)
            self.queue[:qlen] = live
            self.ctr[C_QHEAD] = 0

    def live(self):
        """Indices of the triangles that are not filtered."""
        nt = self.nt
        return np.flatnonzero((self.tflag[:nt] & FILTERED) == 0)


def _grow(a, cap, fill):
    out = np.full((cap,) + a.shape[1:], fill, a.dtype)
    out[: len(a)] = a
    return out
