"""Stage: quality. Filter poor boundary triangles by T_height / P_height (paper 3.9).

T_height is the z range of a triangle's three vertices, P_height the z range
of its points.  A boundary triangle (a side with no unfiltered triangle across
it) whose ratio exceeds ratio_height is filtered; its neighbours then become
boundary triangles and are examined in turn, until nothing changes.

Only ``--method paper`` filters here: our default never drops a triangle that
holds data (an exactly flat patch has P_height 0 and would go), so it calls
``filter_poor`` with no limit and only reports the largest ratio.
"""

from __future__ import annotations

import cython
import numpy as np

from ..core.tolerances import FLAT_Z_REL

if cython.compiled:
    from cython.cimports.scanmesh.core.layout import C_NT, FILTERED, ST_ZMAX, ST_ZMIN
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from ..core.layout import C_NT, FILTERED, ST_ZMAX, ST_ZMIN
    from ..core.views import MeshArrays


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def height_ratio(M: MeshArrays, vz: cython.double[::1], t: cython.Py_ssize_t, flat: float) -> float:
    tv, tstat = M.tv, M.tstat
    z0 = vz[tv[t, 0]]
    z1 = vz[tv[t, 1]]
    z2 = vz[tv[t, 2]]
    th = max(z0, z1, z2) - min(z0, z1, z2)
    ph = tstat[t, ST_ZMAX] - tstat[t, ST_ZMIN]
    if th <= flat:
        return 0.0
    return th / max(ph, flat)


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def is_boundary(M: MeshArrays, t: cython.Py_ssize_t) -> cython.bint:
    k: cython.int
    for k in range(3):
        n = M.tn[t, k]
        if n < 0 or (M.tflag[n] & FILTERED):
            return True
    return False


@cython.ccall
def filter_poor(M: MeshArrays, vz: cython.double[::1], ratio_limit: float, flat: float):
    """Filter poor boundary triangles until stable; return (filtered count, largest ratio left)."""
    tn, tflag, tstat = M.tn, M.tflag, M.tstat
    nt: cython.Py_ssize_t = M.ctr[C_NT]
    stack_ = np.empty(nt + 3 * nt, np.int32)
    stack: cython.int[::1] = stack_
    top: cython.Py_ssize_t = 0
    t: cython.Py_ssize_t
    k: cython.int
    for t in range(nt):
        if not (tflag[t] & FILTERED) and is_boundary(M, t):
            stack[top] = t
            top += 1
    removed: cython.Py_ssize_t = 0
    while top > 0:
        top -= 1
        t = stack[top]
        if tflag[t] & FILTERED:
            continue
        if height_ratio(M, vz, t, flat) > ratio_limit:
            tflag[t] |= FILTERED
            removed += 1
            for k in range(3):
                n = tn[t, k]
                if n >= 0 and not (tflag[n] & FILTERED) and top < stack.shape[0]:
                    stack[top] = n
                    top += 1
    # the ratio reported: over boundary triangles whose points span some height
    worst: float = 0.0
    for t in range(nt):
        if not (tflag[t] & FILTERED) and is_boundary(M, t) and tstat[t, ST_ZMAX] - tstat[t, ST_ZMIN] > flat:
            worst = max(worst, height_ratio(M, vz, t, flat))
    return removed, worst


def filter_boundary(mesh, h, fr, ratio_height):
    """The paper's T_height / P_height filter of boundary triangles (3.9): (removed, largest ratio)."""
    flat = FLAT_Z_REL * max(float(fr.extent[2]), float(max(fr.extent[0], fr.extent[1])))
    return filter_poor(mesh.arrays(), h.vz, ratio_height, flat)
