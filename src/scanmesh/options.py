"""The options of a run: one dataclass holding every default and every check (CLI, API, tiles)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .core.tolerances import BUDGET_START, MAX_GRID_SIDE
from .errors import ParameterError
from .io.axes import up_axis
from .methods import METHODS

Pair = str | tuple | list | int | float  # "NXxNY", (NX, NY) or one number for both


def parse_pair(value, name, kind):
    """Parse 'AxB', a number or a pair into a tuple of two ``kind``."""
    if value is None:
        return None
    if isinstance(value, str):
        parts = value.lower().split("x")
        try:
            vals = [kind(p) for p in parts]
        except ValueError:
            raise ParameterError(f"{name} must look like NXxNY, got {value!r}") from None
    elif np.ndim(value) == 0:
        vals = [kind(value)]
    else:
        vals = [kind(v) for v in value]
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2:
        raise ParameterError(f"{name} must have one or two values, got {value!r}")
    return tuple(vals)


@dataclass(frozen=True)
class Options:
    """Every option of a triangulation, with its default: the one home of both (the CLI's flags, the
    API's keywords and a tiled run's parts all take theirs from here). Table 1's parameters, then ours.

    - ``cells``, ``nseg``: bucketing cells and initial grid rectangles, as (NX, NY) or "NXxNY";
      default 200 cells along the longer side, and the grid from ``seg_length`` (default 5,
      lengthened for sparse clouds so a rectangle holds MIN_POINTS_PER_RECTANGLE points on average);
    - ``area_min``, ``percent_subd``, ``ratio_height``: Table 1's area_min_tr, percent_subd and
      ratio_height (it filters only with ``method="paper"``);
    - ``origin``: subtracted from the output; default zero unless float32 cannot hold the precision
      there (UTM-sized coordinates);
    - ``regular``: stop after the initial regular triangulation;
    - ``method``: "ours" (least-squares heights, pinned points, hole rules: the precision on any
      height field) or "paper" (the published method);
    - ``min_hole``: enclosed empty regions narrower than this stay meshed (default
      MIN_HOLE_SPACINGS point spacings);
    - ``max_triangles``: the finest mesh of at most this many triangles (budget.within_budget);
      ``precision`` is then the finest error wanted, and None asks for no floor;
    - ``below_noise``: mesh even where the precision is so far below the data's noise that most
      points would be vertices (refused by default: minutes of work for a mesh of every point);
    - ``remove_non_height_field``, ``remove_outliers``: leave the points refinement names (walls,
      gross outliers) out of the error;
    - conditioning before the cells (stages/condition.apply): ``up``, the cloud's tool axis ("+z",
      "-z", "+y", ...); ``dedupe``, collapse exactly repeated points; ``outlier_filter``, the
      statistical outlier filter; ``top_surface``, keep only the points seen from the tool axis
      (and drop the lower of each pair no height field holds);
    - ``raster``: the pixel size (sx, sy) when the cloud is a raster's pixel centres (the data's
      surface is then their bilinear interpolant, not a Delaunay triangulation's; the readers of
      DEM rasters set it).
    """

    precision: float | None = 0.05
    cells: Pair | None = None
    nseg: Pair | None = None
    seg_length: float | Pair | None = None
    area_min: float = 0.05
    percent_subd: float = 0.30
    ratio_height: float = 10.0
    origin: tuple[float, float, float] | None = None
    regular: bool = False
    method: str = "ours"
    min_hole: float | None = None
    max_triangles: int | None = None
    below_noise: bool = False
    remove_non_height_field: bool = False
    remove_outliers: bool = False
    up: str = "+z"
    dedupe: bool = False
    outlier_filter: bool = False
    top_surface: bool = False
    raster: tuple[float, float] | None = None

    def check(self):
        """Refuse every option that is wrong whatever the cloud (the CLI asks before reading it); self."""
        mt = self.max_triangles
        if mt is not None and not (float(mt) == int(mt) and 2 <= int(mt) < 2**31):
            raise ParameterError(f"max-triangles must be a whole number of at least 2, got {mt!r}")
        if self.precision is None and mt is None:
            raise ParameterError("a precision is needed unless max-triangles is given")
        precision = BUDGET_START if self.precision is None else self.precision
        _check_params(precision, self.area_min, self.percent_subd, self.ratio_height, self.method, self.min_hole)
        for name, value, kind in (
            ("cells", self.cells, int),
            ("nseg", self.nseg, int),
            ("seg-length", self.seg_length, float),
        ):
            pair = parse_pair(value, name, kind)
            if pair is not None and kind is int and max(pair) > MAX_GRID_SIDE:  # before isfinite: no int64 holds it
                raise ParameterError(f"{name} must be at most {MAX_GRID_SIDE:,} in each direction, got {value!r}")
            if pair is not None and not all(np.isfinite(v) and v > 0 for v in pair):
                raise ParameterError(f"{name} must be > 0 in each direction, got {value!r}")
        if self.origin is not None and (len(self.origin) != 3 or not np.all(np.isfinite(self.origin))):
            raise ParameterError(f"origin must be three finite numbers, got {self.origin!r}")
        up_axis(self.up)
        return self

    def meshing(self):
        """These options as one run meshes with: a precision always (BUDGET_START stands in for none)."""
        return self if self.precision is not None else replace(self, precision=BUDGET_START)


DEFAULTS = Options()


def _check_params(precision, area_min, percent_subd, ratio_height, method, min_hole):
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if min_hole is not None and not (np.isfinite(min_hole) and min_hole >= 0):
        raise ParameterError(f"min-hole must be >= 0, got {min_hole}")
    if not (np.isfinite(precision) and precision > 0):
        raise ParameterError(f"precision must be a positive number, got {precision}")
    if not (np.isfinite(area_min) and area_min >= 0):
        raise ParameterError(f"area-min must be >= 0 (an area in the cloud's unit squared), got {area_min}")
    if not (0 < percent_subd < 1):
        raise ParameterError(f"percent-subd must be between 0 and 1 (exclusive), got {percent_subd}")
    if not (ratio_height > 0):
        raise ParameterError(f"ratio-height must be > 0, got {ratio_height}")
