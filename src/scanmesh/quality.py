"""Stage: quality. Filter poor boundary triangles by T_height / P_height (paper 3.9).

T_height is the z range of a triangle's three vertices, P_height the z range
of its points.  A boundary triangle (a side with no unfiltered triangle across
it) whose ratio exceeds ratio_height is filtered; its neighbours then become
boundary triangles and are examined in turn, until nothing changes.

Only ``--method paper`` filters here: our default never drops a triangle that
holds data (an exactly flat patch has P_height 0 and would go), so it calls
``filter_poor`` with no limit and only reports the largest ratio.
"""

import numpy as np
from numba import njit

from .layout import FILTERED, ST_ZMAX, ST_ZMIN
from .tolerances import NUMBA_OPTS


@njit(**NUMBA_OPTS)
def height_ratio(t, tv, vz, tstat, flat):
    z0 = vz[tv[t, 0]]
    z1 = vz[tv[t, 1]]
    z2 = vz[tv[t, 2]]
    th = max(z0, z1, z2) - min(z0, z1, z2)
    ph = tstat[t, ST_ZMAX] - tstat[t, ST_ZMIN]
    if th <= flat:
        return 0.0
    return th / max(ph, flat)


@njit(**NUMBA_OPTS)
def is_boundary(t, tn, tflag):
    for k in range(3):
        n = tn[t, k]
        if n < 0 or (tflag[n] & FILTERED):
            return True
    return False


@njit(**NUMBA_OPTS)
def filter_poor(nt, tv, tn, tflag, tstat, vz, ratio_limit, flat):
    """Filter poor boundary triangles until stable; return (filtered count, largest ratio left)."""
    stack = np.empty(nt + 3 * nt, np.int32)
    top = 0
    for t in range(nt):
        if not (tflag[t] & FILTERED) and is_boundary(t, tn, tflag):
            stack[top] = t
            top += 1
    removed = 0
    while top > 0:
        top -= 1
        t = stack[top]
        if tflag[t] & FILTERED:
            continue
        if height_ratio(t, tv, vz, tstat, flat) > ratio_limit:
            tflag[t] |= FILTERED
            removed += 1
            for k in range(3):
                n = tn[t, k]
                if n >= 0 and not (tflag[n] & FILTERED) and top < stack.shape[0]:
                    stack[top] = n
                    top += 1
    # the ratio reported: over boundary triangles whose points span some height
    worst = 0.0
    for t in range(nt):
        if not (tflag[t] & FILTERED) and is_boundary(t, tn, tflag) and tstat[t, ST_ZMAX] - tstat[t, ST_ZMIN] > flat:
            worst = max(worst, height_ratio(t, tv, vz, tstat, flat))
    return removed, worst
