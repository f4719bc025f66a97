"""The run's metrics (SPEC's JSON keys) as one defined shape: ``Stats``.

``build`` fills it from the stages' results; the CLI adds what only it
knows (input, unit, read and write times) to the fields marked "CLI".
``Stats.to_json`` is the JSON the ``--json`` option writes: every metric,
the CLI's fields when they were set, and no NaN or infinity (JSON has none:
they are written as null).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, NamedTuple

import numpy as np

from .core.layout import C_CAT, C_PINS, C_REFUSED, Z_RULE_NAMES
from .core.tolerances import MIN_COVERED_FRACTION

CATEGORY_NAMES = ("cat1_corner_kept", "cat2_corner_cut", "cat3_midpoint", "cat4_far_corner_cut", "cat5_longest_side")

# set by the CLI only: left out of the JSON while None
_CLI_FIELDS = (
    "input",
    "input_format",
    "units",
    "units_source",
    "points_read",
    "points_removed",
    "output",
    "peak_memory_mb",
    "dem_encoding",
    "pixel_size",
    "raster_shape",
    "georeference",
    "tiles",
    "budget_met",
    "output_format",
    "output_units",
    "printed",
    "solid",
)


@dataclass
class Stats:
    """Every figure of a run; the names are SPEC's (see README's table of the JSON keys)."""

    method: str
    points: int
    points_dropped_nonfinite: int
    points_covered: int
    points_uncovered: int
    covered_fraction: float
    triangles: int
    vertices: int
    error: float
    precision: float
    precision_met: bool  # both sides within the precision (every covered point, every vertex), the data covered
    max_vertex_error: float  # the largest |z - data's surface| of a vertex inside the data's domain
    vertices_over: int  # vertices further than the precision from the data (or, outside it, its points)
    vertices_measured: int  # vertices inside the data's domain
    vertices_outside: int  # ... and outside it: held within their triangles' points' z range
    vertex_outside_excess: float  # the farthest a vertex outside lies beyond that range
    vertices_clamped: int  # vertices the final guard moved into their range (pinned there)
    guard_pins: int  # pins the guard made to hold the points around them
    ratio_height_max: float
    quality_filtered: int
    unreachable_triangles: int
    unreachable_max_error: float
    unreachable_points: int
    non_height_field_points: int
    outlier_points: int
    named_points_removed: int
    named_max_error: float
    named_worst: list
    pinned_points: int
    collapsed_edges: int
    flipped_edges: int
    height_moves: int
    triangle_cap_reached: bool
    noise_rms: float
    supported_precision: float
    precision_below_noise: bool
    min_hole: float
    holes_opened: int | None
    gaps_meshed: int | None
    gap_widest: float | None
    trimmed_triangles: int | None
    regular_error: float
    regular_triangles: int
    vertex_rule: str
    rounds: list
    splits: dict
    splits_refused: int
    origin: list
    point_spacing: float
    bbox_min: list
    bbox_max: list
    seconds: float
    stage_seconds: dict
    parameters: dict
    # CLI
    input: str | None = None
    input_format: str | None = None
    units: str | None = None
    units_source: str | None = None  # where the unit came from: the file, a format's convention, --units
    points_read: int | None = None
    points_removed: dict = field(default_factory=dict)
    max_triangles: int | None = None  # the budget of --max-triangles, when given
    budget_runs: int = 0  # whole runs the budget's search made
    budget_met: bool | None = None  # with --max-triangles: whether the mesh is within it
    output: str | None = None
    peak_memory_mb: float | None = None
    dem_encoding: str | None = None
    pixel_size: Any = None
    raster_shape: Any = None
    georeference: dict | None = None  # ESRI grids and SRTM tiles: where the grid lies
    tiles: list | None = None  # a tiled run: each tile's points, triangles, error and seconds
    output_format: str | None = None  # stl, obj, ply, glb, 3mf or landxml
    output_units: str | None = None  # the unit the output states (mm unless the cloud said otherwise)
    printed: dict | None = None  # --print-size / --z-scale: ground units per mm, the size, the z scale
    solid: dict | None = None  # a --solid output: volume, base_z and its triangles (top, walls, base)

    def to_json(self) -> dict:
        """A plain dict for ``json.dumps``: non-finite floats become None, unset CLI fields are left out."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _CLI_FIELDS and (value is None or value == {}):
                continue
            out[f.name] = json_safe(value)
        return out


def json_safe(value):
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


class RunFacts(NamedTuple):
    """What a run measured and used, besides the stages' own results."""

    options: dict  # the run's Options (options.Options), as a dict
    points: int
    dropped: int
    spacing: float
    noise: float
    supported: float
    regular_error: float
    regular_triangles: int
    rounds: list
    capped: bool
    collapsed: int
    flips: int
    height_moves: int
    quality_filtered: int
    ratio_max: float
    min_hole: float
    seconds: dict
    nseg: tuple
    cells: tuple


def build(mesh, fr, h, nr, tr, n_vertices, f: RunFacts, vs) -> Stats:
    """The metrics from the mesh, its heights ``h``, the named points ``nr``, the trim ``tr``, the
    facts ``f`` and the vertex side ``vs`` (stages/guard.VertexSide)."""
    o = f.options
    precision = o["precision"]

    live = mesh.live()
    err_live = h.err_t[live]
    error = max(float(err_live.max()) if len(live) else 0.0, nr.error)
    unreachable = err_live > precision
    kept = f.points - nr.removed
    covered = int(mesh.tc[live].sum()) + int((nr.owners >= 0).sum())
    covered_fraction = covered / kept if kept else 0.0
    return Stats(
        method=o["method"],
        points=f.points,
        points_dropped_nonfinite=f.dropped,
        points_covered=covered,
        points_uncovered=kept - covered,
        covered_fraction=covered_fraction,
        triangles=int(len(live)),
        vertices=int(n_vertices),
        error=error,
        precision=precision,
        precision_met=bool(
            error <= precision and vs.over == 0 and covered_fraction >= MIN_COVERED_FRACTION and len(live) > 0
        ),
        max_vertex_error=vs.max_error,
        vertices_over=vs.over,
        vertices_measured=vs.measured,
        vertices_outside=vs.outside,
        vertex_outside_excess=vs.outside_excess,
        vertices_clamped=vs.clamped,
        guard_pins=vs.pins,
        ratio_height_max=float(f.ratio_max),
        quality_filtered=int(f.quality_filtered),
        unreachable_triangles=int(unreachable.sum()),
        unreachable_max_error=float(err_live[unreachable].max()) if unreachable.any() else 0.0,
        unreachable_points=int(mesh.tc[live][unreachable].sum()),
        non_height_field_points=nr.non_height_field,
        outlier_points=nr.outliers,
        named_points_removed=nr.removed,
        named_max_error=nr.error,
        named_worst=nr.worst,
        pinned_points=int(mesh.ctr[C_PINS]),
        collapsed_edges=int(f.collapsed),
        flipped_edges=int(f.flips),
        height_moves=int(f.height_moves),
        triangle_cap_reached=bool(f.capped),
        noise_rms=f.noise,
        supported_precision=f.supported,
        precision_below_noise=bool(precision < f.supported),
        min_hole=f.min_hole,
        **_trim_figures(tr),
        regular_error=f.regular_error,
        regular_triangles=f.regular_triangles,
        vertex_rule=Z_RULE_NAMES[h.rule],
        rounds=[dict(r, rule=Z_RULE_NAMES[r["rule"]]) for r in f.rounds],
        splits={name: int(mesh.ctr[C_CAT + i]) for i, name in enumerate(CATEGORY_NAMES)},
        splits_refused=int(mesh.ctr[C_REFUSED]),
        origin=list(fr.origin),
        point_spacing=f.spacing,
        bbox_min=[float(c) for c in fr.pmin],
        bbox_max=[float(c) for c in fr.pmax],
        seconds=f.seconds["total"],
        stage_seconds={k: t for k, t in f.seconds.items() if k != "total"},
        parameters=_parameters(o, f, fr),
    )


def _trim_figures(tr):
    """How empty area went (None without trimming: the paper's method)."""
    return dict(
        holes_opened=tr.holes_opened if tr else None,
        gaps_meshed=tr.gaps_meshed if tr else None,
        gap_widest=tr.gap_widest if tr else None,
        trimmed_triangles=tr.trimmed if tr else None,
    )


def _parameters(o, f, fr):
    """Every parameter the run used, as it used them (the grid's Nseg and segment lengths included)."""
    nsx, nsy = f.nseg
    return dict(
        precision=o["precision"],
        method=o["method"],
        cells=[int(c) for c in f.cells],
        nseg=[int(nsx), int(nsy)],
        seg_length=[float(fr.extent[0] / nsx), float(fr.extent[1] / nsy)],
        area_min=float(o["area_min"]),
        percent_subd=float(o["percent_subd"]),
        ratio_height=float(o["ratio_height"]),
        min_hole=f.min_hole,
        regular=bool(o["regular"]),
        origin=list(fr.origin),
    )
