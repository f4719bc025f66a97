"""Geometric predicates and the float32 snap every kernel shares (orientation, in-circle, a fine
triangle, a facet's plane)."""

import numpy as np
from numba import njit

from .tolerances import NUMBA_OPTS, SLIVER_REL


@njit(**NUMBA_OPTS)
def orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of (a, b, c): > 0 when c is left of a -> b."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(**NUMBA_OPTS)
def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """> 0 when d lies inside the circumcircle of the counter-clockwise (a, b, c)."""
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    ad = adx * adx + ady * ady
    bd = bdx * bdx + bdy * bdy
    cd = cdx * cdx + cdy * cdy
    return adx * (bdy * cd - bd * cdy) - ady * (bdx * cd - bd * cdx) + ad * (bdx * cdy - bdy * cdx)


@njit(**NUMBA_OPTS)
def fine(ax, ay, bx, by, cx, cy, floor, rel=SLIVER_REL):
    """Whether (a, b, c) may be a child: counter-clockwise, at least ``floor`` in area, and
    not a sliver (its height at least ``rel`` of its longest side, which a referee
    would otherwise read as a vertex on an edge, a T-junction)."""
    o = orient(ax, ay, bx, by, cx, cy)
    longest2 = max((bx - ax) ** 2 + (by - ay) ** 2, (cx - bx) ** 2 + (cy - by) ** 2, (ax - cx) ** 2 + (ay - cy) ** 2)
    return o >= 2.0 * floor and o >= rel * longest2


@njit(**NUMBA_OPTS)
def snap(v, shift):
    """The float64 value of ``v`` once written as float32 at ``v + shift``."""
    return np.float64(np.float32(v + shift)) - shift


@njit(**NUMBA_OPTS)
def facet_plane(x0, y0, z0, x1, y1, z1, x2, y2, z2):
    """Coefficients (A, B, C) of the plane through three vertices."""
    ux = x1 - x0
    uy = y1 - y0
    uz = z1 - z0
    wx = x2 - x0
    wy = y2 - y0
    wz = z2 - z0
    d = ux * wy - uy * wx
    a = (uz * wy - uy * wz) / d
    b = (ux * wz - uz * wx) / d
    return a, b, z0 - a * x0 - b * y0
