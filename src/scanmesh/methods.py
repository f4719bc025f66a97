"""The two configurations of the same stages (``--method``): ours, the default, and the paper's."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core.layout import PAPER_RULES, ROOM_TRIANGLES, Z_LSQ
from .core.tolerances import (
    AREA_FLOOR_REL,
    MAX_LEVERAGE,
    MAX_ROUNDS,
    MAX_ROUNDS_PINNED,
    PRECISION_MARGIN_REL,
    TCAP_PER_POINT,
)
from .core.views import Params


@dataclass(frozen=True)
class Method:
    """One configuration of the stages (``--method``)."""

    rules: tuple  # vertex height rules that compete in unify (fit.Z_*)
    max_leverage: float  # fit.unify's leverage guard (inf: off)
    strict: bool  # a child must hold 3 points off a line (the paper's termination)
    lepp: bool  # category 5 by longest-edge propagation (else the paper's plain split)
    close_floor: bool  # a nearest point under CLOSE_MIN_SPACINGS always counts as close
    pins: bool  # pin the worst point where a split does not pay (our guarantee)
    trim: bool  # empty triangles by outline and hole width (else the paper's filtering)
    quality_filter: bool  # filter boundary triangles by T_height / P_height
    max_rounds: int
    optimise: tuple  # the passes of the optimise stage, in order (names of optimise.PASSES); () for none
    two_sided: bool  # every vertex within the precision of the data's surface too (stages/surface, guard)


METHODS = {
    "ours": Method(
        rules=(Z_LSQ,),
        max_leverage=MAX_LEVERAGE,
        strict=False,
        lepp=True,
        close_floor=True,
        pins=True,
        trim=True,
        quality_filter=False,
        max_rounds=MAX_ROUNDS_PINNED,
        optimise=("coarsen", "flip", "heights"),
        two_sided=True,
    ),
    "paper": Method(
        rules=PAPER_RULES,
        max_leverage=np.inf,
        strict=True,
        lepp=False,
        close_floor=False,
        pins=False,
        trim=False,
        quality_filter=True,
        max_rounds=MAX_ROUNDS,
        optimise=(),
        two_sided=False,
    ),
}


def refine_params(fr, precision, area_min, percent_subd, min_close, n_points, nt0, method, occupied_area, min_hole=0.0):
    # ours scales the area floor by the area the points occupy (a stray point must not coarsen the part);
    # the paper's by the bounding box
    area = occupied_area if method.pins else float(fr.extent[0] * fr.extent[1])
    return Params(
        # ours aims a hair inside the precision: the referee's own rounding must find it met too
        precision=float(precision) * (1.0 - PRECISION_MARGIN_REL if method.pins else 1.0),
        area_min=float(area_min),
        percent=float(percent_subd),
        area_floor=AREA_FLOOR_REL * float(area),
        xshift=float(fr.shift[0]),
        yshift=float(fr.shift[1]),
        zshift=float(fr.shift[2]),
        # a hard cap on triangles makes termination unconditional; the room one split reserves on top,
        # or a cloud of a few hundred points would be capped before its first split
        tcap_limit=float((TCAP_PER_POINT if method.pins else 4) * n_points + 4 * nt0 + ROOM_TRIANGLES),
        min_close=min_close if method.close_floor else 0.0,
        strict=1.0 if method.strict else 0.0,
        lepp=1.0 if method.lepp else 0.0,
        min_hole=float(min_hole),
    )
