"""Stage: cells. Bucket the cloud into n_x x n_y rectangular XY cells (paper 3.1).

The result is a counting sort: ``cell_pts[cell_start[c]:cell_start[c+1]]``
are the indices of the points in cell ``c = j * n_x + i``.  The grid stage
then tests each triangle only against the points of the cells it overlaps.
"""

import numpy as np
from numba import njit

from .tolerances import NUMBA_OPTS


@njit(**NUMBA_OPTS)
def cell_of(v, lo, width, n):
    """Index of the cell holding coordinate v (the last cell is closed)."""
    i = int((v - lo) / width)
    if i < 0:
        return 0
    if i >= n:
        return n - 1
    return i


@njit(**NUMBA_OPTS)
def _bucket(x, y, cx, cy, x0, y0, wx, wy, nx, ny, pts):
    n = x.shape[0]
    cell = np.empty(n, np.int32)
    start = np.zeros(nx * ny + 1, np.int64)
    for p in range(n):
        c = cell_of(y[p] - cy, y0, wy, ny) * nx + cell_of(x[p] - cx, x0, wx, nx)
        cell[p] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for p in range(n):
        c = cell[p]
        pts[fill[c]] = p
        fill[c] += 1
    return start


class Cells:
    """Points bucketed into XY cells; ``lo``/``width`` are in centred coordinates."""

    def __init__(self, x, y, centre, lo, hi, nx, ny):
        self.nx, self.ny = nx, ny
        self.lo = lo
        self.width = ((hi[0] - lo[0]) / nx, (hi[1] - lo[1]) / ny)
        self.pts = np.empty(len(x), np.int32 if len(x) < 2**31 else np.int64)
        self.start = _bucket(
            x, y, centre[0], centre[1], lo[0], lo[1], self.width[0], self.width[1], nx, ny, self.pts
        )

    def sizes(self):
        """Number of points in each cell, shaped (n_y, n_x)."""
        return np.diff(self.start).reshape(self.ny, self.nx)
