"""Geometric predicates and the float32 snap every kernel shares (orientation, in-circle, a fine
triangle, a facet's plane)."""

import cython

from .tolerances import SLIVER_REL

_SLIVER_REL = cython.declare(cython.double, SLIVER_REL)

if cython.compiled:

    @cython.cfunc
    @cython.inline
    @cython.nogil
    @cython.exceptval(check=False)
    def _float32(v: float) -> cython.float:
        return v

else:
    import numpy as np

    def _float32(v):
        """Uncompiled, a cast keeps the double: numpy rounds it to float32."""
        return float(np.float32(v))


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def orient(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    """Twice the signed area of (a, b, c): > 0 when c is left of a -> b."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def incircle(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float) -> float:
    """> 0 when d lies inside the circumcircle of the counter-clockwise (a, b, c)."""
    adx: float = ax - dx
    ady: float = ay - dy
    bdx: float = bx - dx
    bdy: float = by - dy
    cdx: float = cx - dx
    cdy: float = cy - dy
    ad: float = adx * adx + ady * ady
    bd: float = bdx * bdx + bdy * bdy
    cd: float = cdx * cdx + cdy * cdy
    return adx * (bdy * cd - bd * cdy) - ady * (bdx * cd - bd * cdx) + ad * (bdx * cdy - bdy * cdx)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def fine(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, floor: float, rel: float = _SLIVER_REL
) -> cython.bint:
    """Whether (a, b, c) may be a child: counter-clockwise, at least ``floor`` in area, and
    not a sliver (its height at least ``rel`` of its longest side, which a referee
    would otherwise read as a vertex on an edge, a T-junction)."""
    o: float = orient(ax, ay, bx, by, cx, cy)
    longest2: float = max(
        (bx - ax) * (bx - ax) + (by - ay) * (by - ay),
        (cx - bx) * (cx - bx) + (cy - by) * (cy - by),
        (ax - cx) * (ax - cx) + (ay - cy) * (ay - cy),
    )
    return o >= 2.0 * floor and o >= rel * longest2


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def snap(v: float, shift: float) -> float:
    """The float64 value of ``v`` once written as float32 at ``v + shift``."""
    return cython.cast(cython.double, _float32(v + shift)) - shift


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def facet_plane(
    x0: float, y0: float, z0: float, x1: float, y1: float, z1: float, x2: float, y2: float, z2: float
) -> tuple[cython.double, cython.double, cython.double]:
    """Coefficients (A, B, C) of the plane through three vertices."""
    ux: float = x1 - x0
    uy: float = y1 - y0
    uz: float = z1 - z0
    wx: float = x2 - x0
    wy: float = y2 - y0
    wz: float = z2 - z0
    d: float = ux * wy - uy * wx
    a: float = (uz * wy - uy * wz) / d
    b: float = (ux * wz - uz * wx) / d
    return a, b, z0 - a * x0 - b * y0
