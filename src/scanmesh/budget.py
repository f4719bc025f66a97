"""--max-triangles: the finest mesh within a triangle budget, by whole runs at precisions searched
by bisection on a log scale."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .core.tolerances import BUDGET_MAX_RUNS, BUDGET_START_REL, BUDGET_STEP_REL
from .errors import BelowNoise, BeyondFloat32
from .pipeline import run
from .survey import robust_relief


def within_budget(cloud, dropped, o, asked, budget, progress):
    """The finest mesh of at most ``budget`` triangles: whole runs at precisions searched by bisection
    (on a log scale) between one that gives too many triangles and one that fits, until they are
    within BUDGET_STEP_REL; never finer than ``asked``. When even the coarsest precision tried
    (the cloud's relief) gives too many (the outline alone needs them), that mesh is returned.
    ``stats.precision`` is ``asked`` when given (so a budget that forces a coarser mesh is reported
    as the precision not met), otherwise the precision reached; ``stats.max_triangles`` the budget."""
    relief = max(robust_relief(cloud), float(np.ptp(cloud[:, 2])), np.finfo(float).tiny)
    runs = {}

    def at(p):
        if p not in runs:
            runs[p] = run(cloud, dropped, replace(o, precision=p), progress)
        return runs[p]

    def fits(p):
        try:
            return at(p).stats.triangles <= budget
        except (BeyondFloat32, BelowNoise):  # finer than float32 or the noise holds: as if too many triangles there
            if asked is not None and p == asked:
                raise
            return False

    p = o.precision if asked is not None else BUDGET_START_REL * relief
    lo, hi = None, None  # lo: too many triangles there; hi: fits
    if fits(p):
        hi = p
        if asked is None:  # finer until it no longer fits (or the noise stops it)
            while lo is None and hi > at(hi).stats.supported_precision and len(runs) < BUDGET_MAX_RUNS:
                q = hi / 4
                if fits(q):
                    hi = q
                else:
                    lo = q
    else:
        lo = p
        while hi is None and lo < relief and len(runs) < BUDGET_MAX_RUNS:
            q = min(lo * 4, relief)
            if fits(q):
                hi = q
            else:
                lo = q
    while lo is not None and hi is not None and hi > lo * (1 + BUDGET_STEP_REL) and len(runs) < BUDGET_MAX_RUNS:
        q = float(np.sqrt(lo * hi))
        if fits(q):
            hi = q
        else:
            lo = q
    best = at(hi if hi is not None else lo)
    st = best.stats
    st.max_triangles = budget
    st.budget_runs = len(runs)
    st.budget_met = st.triangles <= budget  # not when even the coarsest mesh (the outline's) needs more
    if asked is not None:
        st.precision_met = bool(st.precision_met and st.error <= asked)
        st.precision = asked
    return best
