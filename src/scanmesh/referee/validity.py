"""Whether a mesh is a valid height-field surface: XY overlaps between facets and T-junctions."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..core.tolerances import NUMBA_OPTS
from .locate import _cell


@njit(**NUMBA_OPTS)
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(**NUMBA_OPTS)
def _separated(vx, vy, ta, tb, tol):
    """Whether an edge line of facet ta separates facet tb from it (touching allowed)."""
    sa = 1.0 if _orient(vx[ta[0]], vy[ta[0]], vx[ta[1]], vy[ta[1]], vx[ta[2]], vy[ta[2]]) > 0 else -1.0
    for k in range(3):
        a = ta[k]
        b = ta[(k + 1) % 3]
        length = np.hypot(vx[b] - vx[a], vy[b] - vy[a])
        if length == 0.0:
            return True
        out = True
        for j in range(3):
            # signed distance of tb's vertex to the edge line, positive inside ta
            d = sa * _orient(vx[a], vy[a], vx[b], vy[b], vx[tb[j]], vy[tb[j]]) / length
            if d > tol * length:
                out = False
                break
        if out:
            return True
    return False


@njit(**NUMBA_OPTS)
def count_overlaps(vx, vy, tri, start, items, x0, y0, w, nx, ny, tol):
    """Pairs of facets whose XY projections overlap with positive area."""
    found = 0
    for c in range(nx * ny):
        ci = c % nx
        cj = c // nx
        for qa in range(start[c], start[c + 1]):
            ta = items[qa]
            for qb in range(qa + 1, start[c + 1]):
                tb = items[qb]
                # test each pair once: in the bucket holding the low corner of the bbox overlap
                ax0 = max(
                    min(vx[tri[ta, 0]], vx[tri[ta, 1]], vx[tri[ta, 2]]),
                    min(vx[tri[tb, 0]], vx[tri[tb, 1]], vx[tri[tb, 2]]),
                )
                ay0 = max(
                    min(vy[tri[ta, 0]], vy[tri[ta, 1]], vy[tri[ta, 2]]),
                    min(vy[tri[tb, 0]], vy[tri[tb, 1]], vy[tri[tb, 2]]),
                )
                if _cell(ax0, x0, w, nx) != ci or _cell(ay0, y0, w, ny) != cj:
                    continue
                if _separated(vx, vy, tri[ta], tri[tb], tol) or _separated(vx, vy, tri[tb], tri[ta], tol):
                    continue
                found += 1
    return found


@njit(**NUMBA_OPTS)
def count_tjunctions(vx, vy, edges, vstart, vitems, x0, y0, w, nx, ny, tol):
    """Edges with a vertex (not an end) lying on them in XY."""
    found = 0
    for e in range(edges.shape[0]):
        a = edges[e, 0]
        b = edges[e, 1]
        ax, ay, bx, by = vx[a], vy[a], vx[b], vy[b]
        length = np.hypot(bx - ax, by - ay)
        if length == 0.0:
            continue
        i0 = _cell(min(ax, bx), x0, w, nx)
        i1 = _cell(max(ax, bx), x0, w, nx)
        j0 = _cell(min(ay, by), y0, w, ny)
        j1 = _cell(max(ay, by), y0, w, ny)
        hit = False
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                for q in range(vstart[c], vstart[c + 1]):
                    v = vitems[q]
                    if v == a or v == b:
                        continue
                    s = ((vx[v] - ax) * (bx - ax) + (vy[v] - ay) * (by - ay)) / (length * length)
                    if s <= tol or s >= 1.0 - tol:
                        continue
                    d = abs(_orient(ax, ay, bx, by, vx[v], vy[v])) / length
                    if d <= tol * length:
                        hit = True
                        break
                if hit:
                    break
            if hit:
                break
        if hit:
            found += 1
    return found
