"""Stage: optimise. Passes after refinement that take triangles away and keep the guarantee.

Three passes, each one function to replace (``PASSES``), run in rounds until
a round changes nothing: ``coarsen`` (error-bounded edge collapses, along the
outline too: coarsen.py, outline.py), ``flip`` (data-dependent edge flips:
flip.py) and ``fit_heights`` (each vertex at the height that minimises its
star's max error: heights.py). Every change is checked against every point
it touches before it is made, so a pass never breaks the bound and needs no
undo; a pass leaves the mesh valid (conforming, up, every covered point
within the precision). A mark per vertex says whose star changed since a pass
last looked, so later rounds look only where something moved. The method
and its measurements: docs/method.md, docs/decisions.md.
"""

from __future__ import annotations

import numpy as np

from ...core.layout import MARK_ALL
from ...core.threads import adapt
from ...core.tolerances import OPTIMISE_ROUNDS
from ..fit import Heights
from . import coarsen, flip, heights
from .outline import detach_filtered
from .stars import TUNING, errors, worst_first_all

PASSES = {"coarsen": coarsen.coarsen, "flip": flip.flip, "heights": heights.fit_heights}
"""The passes ``optimise`` may run, by name (methods.Method.optimise picks them): each takes
(mesh, vz, prm, marks, tune), changes the mesh or vz in place, and returns how many changes it made."""


def optimise(mesh, vz, prm, passes=("coarsen", "flip", "heights"), tune=TUNING):
    """Rounds of the ``passes`` (vz in place) until a round changes nothing (at most OPTIMISE_ROUNDS);
    returns the (collapses, flips, height moves) made."""
    marks = np.full(mesh.nv, MARK_ALL, np.uint8)
    detach_filtered(mesh)
    worst_first_all(mesh.arrays(), vz)
    done = dict.fromkeys(PASSES, 0)
    for _ in range(OPTIMISE_ROUNDS):
        adapt()
        step = {name: PASSES[name](mesh, vz, prm, marks, tune) for name in passes}
        for name, n in step.items():
            done[name] += n
        if not any(step.values()):
            break
    return done["coarsen"], done["flip"], done["heights"]


def run(mesh, h, prm, meth):
    """The optimise stage (ours): rounds of its passes; the heights' per-triangle errors measured again.
    Returns (Heights, (collapses, flips, height moves))."""
    if not meth.optimise:
        return h, (0, 0, 0)
    vz = h.vz.copy()
    done = optimise(mesh, vz, prm, meth.optimise)
    err_t = errors(mesh, vz)
    return Heights(vz, err_t, float(err_t.max()) if mesh.nt else 0.0, h.rule), done
