"""Stage: grid. The initial regular triangulation and its points (paper 3.3).

Nseg_x x Nseg_y rectangles, each cut along the diagonal v(i,j) -> v(i+1,j+1):
the lower triangle (v00, v10, v11) and the upper (v00, v11, v01).  Points are
assigned to triangles with the cells each rectangle overlaps: a box test
against the rectangle (half-open, so a point on a grid line has exactly one
owner) and a cross-product test against the diagonal.
"""

import numpy as np
from numba import njit, prange

from .cells import cell_of
from .fit import snap
from .tolerances import NUMBA_OPTS


def grid_lines(lo, hi, nseg, shift):
    """Vertex coordinates along one axis, snapped to float32 output positions.

    The two outer lines are snapped outward so every point stays inside the grid.
    """
    v = lo + (hi - lo) * np.arange(nseg + 1) / nseg
    g = np.array([snap(float(a), shift) for a in v])
    f32 = np.float32
    if g[0] > lo:
        g[0] = float(np.nextafter(f32(g[0] + shift), f32(-np.inf))) - shift
    if g[-1] < hi:
        g[-1] = float(np.nextafter(f32(g[-1] + shift), f32(np.inf))) - shift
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


@njit(**NUMBA_OPTS)
def in_slab(v, lines, i):
    """Whether v lies in [lines[i], lines[i+1]) (the first and last slabs are open outward)."""
    n = lines.shape[0] - 1
    return (i == 0 or v >= lines[i]) and (i == n - 1 or v < lines[i + 1])


@njit(parallel=True, **NUMBA_OPTS)
def assign_points(x, y, z, centre, gx, gy, cstart, cpts, clo, cw, cnx, cny, px, py, pz, ts, tc):
    """Fill px/py/pz (centred) in triangle order and the ranges ts/tc."""
    nsx = gx.shape[0] - 1
    nsy = gy.shape[0] - 1
    nr = nsx * nsy
    cx, cy, cz = centre[0], centre[1], centre[2]
    count = np.zeros(2 * nr, np.int64)
    for pas in range(2):
        if pas == 1:
            s = 0
            for t in range(2 * nr):
                ts[t] = s
                tc[t] = count[t]
                s += count[t]
        for r in prange(nr):
            i = r % nsx
            j = r // nsx
            bx0 = gx[i]
            bx1 = gx[i + 1]
            by0 = gy[j]
            by1 = gy[j + 1]
            c0 = cell_of(bx0, clo[0], cw[0], cnx)
            c1 = cell_of(bx1, clo[0], cw[0], cnx)
            d0 = cell_of(by0, clo[1], cw[1], cny)
            d1 = cell_of(by1, clo[1], cw[1], cny)
            # next free slot (fill pass) or count so far (count pass) of the lower, upper triangle
            k0 = ts[2 * r] if pas == 1 else 0
            k1 = ts[2 * r + 1] if pas == 1 else 0
            for cj in range(d0, d1 + 1):
                for ci in range(c0, c1 + 1):
                    c = cj * cnx + ci
                    for q in range(cstart[c], cstart[c + 1]):
                        p = cpts[q]
                        xx = x[p] - cx
                        yy = y[p] - cy
                        if not (in_slab(xx, gx, i) and in_slab(yy, gy, j)):
                            continue
                        # cross product against the diagonal (bx0,by0)->(bx1,by1):
                        # right of it is the lower triangle, on or left the upper
                        lower = (bx1 - bx0) * (yy - by0) - (by1 - by0) * (xx - bx0) < 0.0
                        k = k0 if lower else k1
                        if pas == 1:
                            px[k] = xx
                            py[k] = yy
                            pz[k] = z[p] - cz
                        if lower:
                            k0 += 1
                        else:
                            k1 += 1
            if pas == 0:
                count[2 * r] = k0
                count[2 * r + 1] = k1
