"""The data's surface of a raster: the bilinear interpolant of its pixel centres (nodata left out)."""

import cython
import numpy as np
from cython.parallel import prange

from ...core.tolerances import RASTER_LATTICE_REL

if cython.compiled:
    from cython.cimports.libc.math import INFINITY, fabs, floor, rint
    from cython.cimports.scanmesh.core.layout import D_BOTH, D_INSIDE, D_OUTSIDE
else:
    from math import fabs, floor
    from math import inf as INFINITY

    from numpy import rint

    from ...core.layout import D_BOTH, D_INSIDE, D_OUTSIDE


class RasterGrid:
    """A raster's pixel centres: z (ny, nx), row 0 at y0, NaN for nodata; centre (i, j) at (x0 + i sx, y0 + j sy)."""

    def __init__(self, z, x0, y0, sx, sy):
        self.z, self.x0, self.y0, self.sx, self.sy = z, float(x0), float(y0), float(sx), float(sy)


def raster_grid(cloud, centre, sx, sy, pmin, pmax):
    """The RasterGrid (centred on ``centre``) of a cloud that is a raster's pixel centres, or None
    when it is not one lattice of pitch (sx, sy) (a rotated or conditioned raster is a cloud); pmin,
    pmax its bounds. One pass over the points, no temporaries of the cloud's size (7.5 M pixels:
    30 ms, not 0.7 s)."""
    if not (sx > 0 and sy > 0) or len(cloud) < 4:
        return None
    xmin, ymin = float(pmin[0]), float(pmin[1])
    nx = int(np.rint((float(pmax[0]) - xmin) / sx)) + 1
    ny = int(np.rint((float(pmax[1]) - ymin) / sy)) + 1
    if nx * ny > 4 * len(cloud) + 16:
        return None  # mostly empty: a sparse lattice is better served as a cloud
    z = np.full((ny, nx), np.nan)
    if not _fill(cloud, xmin, ymin, sx, sy, float(centre[2]), RASTER_LATTICE_REL, z):
        return None  # off the lattice, or two points on one pixel: not one raster
    return RasterGrid(z, xmin - float(centre[0]), ymin - float(centre[1]), sx, sy)


@cython.boundscheck(False)
@cython.wraparound(False)
@cython.ccall
def _fill(
    cloud: cython.double[:, :],
    xmin: cython.double,
    ymin: cython.double,
    sx: cython.double,
    sy: cython.double,
    cz: cython.double,
    tol: cython.double,
    z: cython.double[:, ::1],
) -> cython.bint:
    """z[row, col] = each point's height less ``cz``; False at a point off the lattice (``tol`` of a
    pixel) or on a pixel already filled."""
    k: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    col: cython.double
    row: cython.double
    for k in range(cloud.shape[0]):
        col = rint((cloud[k, 0] - xmin) / sx)
        row = rint((cloud[k, 1] - ymin) / sy)
        if fabs(cloud[k, 0] - (xmin + col * sx)) > tol * sx:
            return False
        if fabs(cloud[k, 1] - (ymin + row * sy)) > tol * sy:
            return False
        i, j = cython.cast(cython.Py_ssize_t, col), cython.cast(cython.Py_ssize_t, row)
        if i < 0 or j < 0 or i >= z.shape[1] or j >= z.shape[0] or z[j, i] == z[j, i]:
            return False
        z[j, i] = cloud[k, 2] - cz
    return True


def raster_bounds(g, qx, qy, out):
    """out[:, j] for each query (see Surface.bounds)."""
    _raster_bounds(g.z, g.x0, g.y0, g.sx, g.sy, qx, qy, out)


@cython.ccall
def _raster_bounds(
    z: cython.double[:, ::1],
    x0: cython.double,
    y0: cython.double,
    sx: cython.double,
    sy: cython.double,
    qx: cython.double[::1],
    qy: cython.double[::1],
    out: cython.double[:, ::1],
) -> cython.void:
    j: cython.Py_ssize_t
    for j in prange(qx.shape[0], nogil=True, schedule="static"):
        _raster_one(z, (qx[j] - x0) / sx, (qy[j] - y0) / sy, out, j)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _raster_one(
    z: cython.double[:, ::1], u: cython.double, v: cython.double, out: cython.double[:, ::1], j: cython.Py_ssize_t
) -> cython.void:
    """The bilinear value at pixel coordinates (u, v) over every cell that touches it (a point on a
    cell's side touches two, on a corner four): inside when one holds four pixels, outside when one
    does not (both when both)."""
    ny: cython.Py_ssize_t = z.shape[0]
    nx: cython.Py_ssize_t = z.shape[1]
    i0 = cython.cast(cython.Py_ssize_t, floor(u))
    j0 = cython.cast(cython.Py_ssize_t, floor(v))
    dlo: cython.double = INFINITY
    dhi: cython.double = -INFINITY
    good: cython.int = 0
    bad: cython.int = 0
    ci: cython.Py_ssize_t
    cj: cython.Py_ssize_t
    for cj in range(j0 - (1 if v == j0 else 0), j0 + 1):
        for ci in range(i0 - (1 if u == i0 else 0), i0 + 1):
            if ci < 0 or cj < 0 or ci + 1 >= nx or cj + 1 >= ny:
                bad += 1
                continue
            a, b, c, d = z[cj, ci], z[cj, ci + 1], z[cj + 1, ci], z[cj + 1, ci + 1]
            if not (a == a and b == b and c == c and d == d):
                bad += 1
                continue
            fu, fv = u - ci, v - cj
            val = (a * (1.0 - fu) + b * fu) * (1.0 - fv) + (c * (1.0 - fu) + d * fu) * fv
            dlo, dhi = min(dlo, val), max(dhi, val)
            good += 1
    if good:
        out[0, j], out[1, j] = dlo, dhi
    out[2, j] = D_INSIDE if not bad else (D_BOTH if good else D_OUTSIDE)
    i1: cython.Py_ssize_t = min(max(cython.cast(cython.Py_ssize_t, floor(u + 0.5)), 0), nx - 1)
    j1: cython.Py_ssize_t = min(max(cython.cast(cython.Py_ssize_t, floor(v + 0.5)), 0), ny - 1)
    out[3, j] = z[j1, i1]  # the nearest pixel's z (NaN where it is nodata)
