"""The stage line: cells -> grid -> fit -> subdivide -> trim -> optimise -> quality -> output.

``run`` takes a clean cloud (api.py reads, checks and conditions it) and
runs the stages in order, each one function of the run's ``State``, each
timed. A rule is replaced in one place: ``fit.unify`` (and the rules a
``Method`` lists) for vertex heights, ``subdivide.choose_split`` for the
paper's splits, ``refine.wants_split`` for split-or-pin, ``refine.refine``
for the stopping rule, ``trim.trim`` for which empty area goes,
``optimise.PASSES`` for what the optimiser may change. ``methods.METHODS``
holds the two configurations of the same stages: ours and the paper's.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import asdict, dataclass

import numpy as np

from . import stats
from .core.mesh import Mesh
from .core.threads import adapt, free_cores, one_blas_thread
from .core.tolerances import (
    CLOSE_MIN_SPACINGS,
    NOISE_MAX_PATCHES,
    NOISE_MIN_POINTS,
    NOISE_PATCH_POINTS,
    NOISE_SIGMAS,
    NOISE_VERTEX_SHARE,
    TRIM_MIN_SPACINGS,
)
from .errors import BelowNoise
from .methods import METHODS, Method, refine_params
from .options import Options, parse_pair
from .result import Triangulation, output_arrays
from .seams import Seams, pin_seams, seam_line_vertices, seam_params
from .stages import guard, optimise, refine, trim
from .stages.cells import noise_estimate, vertex_share
from .stages.fit import Heights, regular_heights
from .stages.grid import initial_mesh
from .stages.pins import Named, NamedReport, holding_named, measure_named
from .stages.quality import filter_boundary
from .stages.surface import Surface, bbox_spacing, build_surface, snap_into
from .survey import Survey, bucket_cells, default_cells, min_hole_width, robust_relief, same_xy_radius, survey


@dataclass
class State:
    """What one stage hands the next (``run(..., until=STAGE)`` returns it after that stage)."""

    cloud: np.ndarray
    o: Options
    method: Method
    progress: Callable | None
    part: Survey | None  # a tiled run's part is given the whole cloud's survey
    seams: Seams | None  # ... and the seams it must keep
    context: np.ndarray | None = None  # ... and the points beyond its edges (its data's surface there)
    survey: Survey | None = None
    noise: float = 0.0
    supported: float = 0.0
    min_hole: float = 0.0
    mesh: Mesh | None = None
    surface: Surface | None = None  # the data's own surface (the vertex side of the error)
    prm: tuple | None = None  # the kernels' Params
    heights: Heights | None = None  # the current vertex heights and the errors they give
    regular_error: float = 0.0
    regular_triangles: int = 0
    refinement: refine.Refinement | None = None
    named: NamedReport | None = None
    trim: trim.Trim | None = None
    changed: tuple = (0, 0, 0)  # collapses, flips, height moves
    relief: float = 0.0  # the cloud's robust z range (naming gross outliers)
    vertex_side: guard.VertexSide | None = None
    quality_filtered: int = 0
    ratio_max: float = 0.0


def cells_stage(s):
    """Where the cloud is, its spacing and start grid's lines (3.1), and the noise of its data."""
    if s.part is None:
        s.survey, cel = survey(s.cloud, s.o, s.method)
    else:
        s.survey, cel = s.part, bucket_cells(s.cloud, s.part.frame, s.o.cells)[0]
    s.noise, s.supported, patch_rms = noise_estimate(
        s.cloud, s.survey.frame.centre, cel, NOISE_PATCH_POINTS, NOISE_MIN_POINTS, NOISE_MAX_PATCHES, NOISE_SIGMAS
    )
    share = vertex_share(patch_rms, s.o.precision)
    if s.method.pins and not s.o.below_noise and share > NOISE_VERTEX_SHARE:
        # pins would meet it, one point at a time: minutes for a mesh of every point (docs/decisions.md)
        raise BelowNoise(
            f"precision {s.o.precision:g} is far below the noise of the data (it supports about {s.supported:g}, "
            f"noise RMS {s.noise:.3g}): about {share:.0%} of the points lie farther than it from a smooth surface "
            f"through their neighbours, so the mesh would hold about a vertex per point; "
            f"give a precision near {s.supported:g}, or --below-noise to make that mesh anyway"
        )
    if s.progress:
        s.progress("noise", noise_rms=s.noise, supported_precision=s.supported)


def grid_stage(s):
    """The regular grid (3.3), every point assigned to its triangle, and the kernels' parameters."""
    sv = s.survey
    s.min_hole = min_hole_width(s.o, sv.spacing)
    # an empty corner whose nearest point is under half a min-hole cannot hold a hole that opens: no cut
    min_close = max(CLOSE_MIN_SPACINGS * sv.spacing, 0.5 * s.min_hole)
    s.mesh = initial_mesh(s.cloud, sv.frame, sv.gx, sv.gy)
    o, n = s.o, len(s.cloud)
    prm = refine_params(
        sv.frame,
        o.precision,
        o.area_min,
        o.percent_subd,
        min_close,
        n,
        s.mesh.nt,
        s.method,
        sv.occupied_area,
        s.min_hole,
    )
    s.prm = seam_params(prm, s.seams)
    points = s.cloud if s.context is None or not len(s.context) else np.concatenate([s.cloud, s.context])
    s.surface = build_surface(points, sv.frame, sv.n_points, sv.spacing, o.raster)
    if s.method.two_sided:  # the vertices' boxes: heights stay within the precision of the data
        s.mesh.surface, s.mesh.surface_precision = s.surface, s.prm.precision
    pin_seams(s.mesh, s.prm, s.seams)


def fit_stage(s):
    """Planes of the start triangles (3.4) and the first vertex heights (3.5)."""
    nsx, nsy = len(s.survey.gx) - 1, len(s.survey.gy) - 1
    s.heights = regular_heights(s.mesh, s.survey.frame, s.method, nsx, nsy)
    s.regular_error, s.regular_triangles = s.heights.error, int(len(s.mesh.live()))
    if s.progress:
        s.progress("grid", triangles=s.regular_triangles, round=0, error=s.heights.error)


def subdivide_stage(s):
    """Stages 2 and 3 (3.6-3.10): splits, heights, pins, until the precision is met. Stage 2 runs even
    where the grid meets the precision: it recovers the outline and the holes."""
    s.refinement = refine.Refinement(s.heights, False, [], Named(np.empty((0, 3)), np.empty(0, np.int8)))
    if not s.o.regular:
        fr = s.survey.frame
        r_same = same_xy_radius(fr, s.survey.spacing)
        s.relief = robust_relief(s.cloud)
        s.refinement = refine.refine(s.mesh, s.prm, s.method, float(fr.shift[2]), r_same, s.relief, s.progress)
    s.heights = s.refinement.heights


def trim_stage(s):
    """Empty area out (3.9), the triangles that hold a named point kept."""
    o = s.o
    s.named = measure_named(
        s.mesh, s.refinement.named, s.heights.vz, s.survey.frame, o.remove_non_height_field, o.remove_outliers
    )
    keep = holding_named(s.mesh, s.named)
    surface = s.mesh.surface  # ours: a triangle inside the data's domain is no empty area
    before = _live_vertices(s.mesh)
    s.trim = (
        trim.trim(s.mesh, keep, s.min_hole, TRIM_MIN_SPACINGS * s.survey.spacing, surface) if s.method.trim else None
    )
    if surface is not None:  # the vertices of what came back that were no live vertex: on the data's surface
        new = np.flatnonzero(_live_vertices(s.mesh) & ~before)
        dlo, dhi, _, _ = surface.bounds(s.mesh.vx[new], s.mesh.vy[new])
        mid = 0.5 * (dlo + dhi)
        ok = np.isfinite(mid)
        s.heights.vz[new[ok]] = snap_into(mid[ok], mid[ok], mid[ok], float(s.survey.frame.shift[2]))


def _live_vertices(mesh):
    used = np.zeros(mesh.nv, bool)
    used[mesh.tv[mesh.live()].ravel()] = True
    return used


def optimise_stage(s):
    """Fewer triangles; the outline trim fixed and every point's bound kept."""
    if s.o.regular:
        return
    s.heights, s.changed = optimise.run(s.mesh, s.heights, s.prm, s.method)
    if any(s.changed):
        o = s.o
        s.named = measure_named(
            s.mesh, s.refinement.named, s.heights.vz, s.survey.frame, o.remove_non_height_field, o.remove_outliers
        )


def guard_stage(s):
    """The vertex side of the error on the final mesh: measured, and (ours) held (stages/guard.py)."""
    o, fr = s.o, s.survey.frame
    removed = _removed_named(s.refinement.named, o)
    if len(removed):  # named and removed: no longer the data (their boxes are made again)
        s.surface.remove(removed)
        s.surface.spacing = bbox_spacing(s.survey.frame.extent, s.survey.n_points - len(removed))
        s.mesh.vlo[: s.mesh.nv] = np.nan
    r_same = same_xy_radius(fr, s.survey.spacing)
    parts = []

    def repair(h, moved, anchors):
        # a tile leaves out its triangles at a seam vertex it cannot hold (the tile across may keep
        # its own); elsewhere the point nearest such a vertex is pinned beside it
        tile = s.seams is not None and s.seams.lock
        made = (refine.evacuate if tile else refine.anchor)(s.mesh, s.prm, h.vz, anchors)
        moved = np.concatenate([moved, anchors])
        h, pins, named = refine.repair(s.mesh, s.prm, s.method, float(fr.shift[2]), r_same, s.relief, h, moved)
        parts.extend(named)
        return h, made + pins

    held = s.method.two_sided and not o.regular  # the regular grid (--regular) is measured as it is
    s.heights, s.vertex_side = guard.hold(s.mesh, s.surface, s.heights, s.prm, repair if held else None)
    if s.vertex_side.pins or parts:
        s.refinement = s.refinement._replace(named=refine.join_named([s.refinement.named, *parts]))
        s.named = measure_named(
            s.mesh, s.refinement.named, s.heights.vz, fr, o.remove_non_height_field, o.remove_outliers
        )


def _removed_named(named, o):
    """The named points the options remove from the data (centred)."""
    from .stages.condition import NON_HEIGHT_FIELD, OUTLIER

    gone = ((named.kind == NON_HEIGHT_FIELD) & o.remove_non_height_field) | (
        (named.kind == OUTLIER) & o.remove_outliers
    )
    return named.xyz[gone]


def quality_stage(s):
    """The quality of boundary triangles (3.9): T_height / P_height, a filter in the paper's method."""
    limit = s.o.ratio_height if s.method.quality_filter else np.inf
    s.quality_filtered, s.ratio_max = filter_boundary(s.mesh, s.heights, s.survey.frame, limit)


# (name for ``until``, the clock it is timed on, the stage)
STAGES = (
    ("cells", "cells", cells_stage),
    ("grid", "grid", grid_stage),
    ("fit", "fit", fit_stage),
    ("subdivide", "subdivide", subdivide_stage),
    ("trim", "quality", trim_stage),
    ("optimise", "optimise", optimise_stage),
    ("guard", "guard", guard_stage),
    ("quality", "quality", quality_stage),
)


def run(cloud, dropped, o, progress=None, part=None, seams=None, method=None, until=None, context=None):
    """The stages on a clean (N, 3) float64 cloud, each timed; ``o`` the run's Options (a precision
    given). A tiled run (tiles/) passes the whole cloud's Survey as ``part``, the part's ``seams``,
    the ``method`` it meshes the part with and the ``context``: the points just beyond the part
    (not meshed, only the data's surface near its edges). Returns a Triangulation, or with
    ``until`` (a stage's name) the State after that stage."""
    clock = Clock()
    s = State(cloud, o, METHODS[o.method] if method is None else method, progress, part, seams, context)
    with free_cores(), one_blas_thread():
        for name, timer, stage in STAGES:
            adapt()
            with clock(timer):
                stage(s)
            if name == until:
                return s
        return output(s, dropped, clock)


def output(s, dropped, clock):
    """The Triangulation of a finished run: its arrays in output coordinates and its figures."""
    fr, nsx, nsy = s.survey.frame, len(s.survey.gx) - 1, len(s.survey.gy) - 1
    vertices, triangles = output_arrays(s.mesh, s.heights.vz, fr)
    r = s.refinement
    facts = stats.RunFacts(
        options=asdict(s.o),
        points=len(s.cloud),
        dropped=dropped,
        spacing=s.survey.spacing,
        noise=s.noise,
        supported=s.supported,
        regular_error=s.regular_error,
        regular_triangles=s.regular_triangles,
        rounds=r.rounds,
        capped=r.capped,
        collapsed=s.changed[0],
        flips=s.changed[1],
        height_moves=s.changed[2],
        quality_filtered=s.quality_filtered,
        ratio_max=s.ratio_max,
        min_hole=s.min_hole,
        seconds=clock.total(),
        nseg=(nsx, nsy),
        cells=parse_pair(s.o.cells, "cells", int) or default_cells(fr.extent[:2]),
    )
    st = stats.build(s.mesh, fr, s.heights, s.named, s.trim, len(vertices), facts, s.vertex_side)
    result = Triangulation(vertices, triangles, st)
    if s.seams is not None and not s.seams.lock:
        result.seam = seam_line_vertices(s.mesh, s.heights.vz, s.prm)
    if s.named is not None:
        result.removed_points = s.named.removed_xyz
    return result


class Clock:
    """Seconds per stage: ``with clock("fit"):`` adds the block's time to ``clock.seconds["fit"]``."""

    def __init__(self):
        self.start = time.perf_counter()
        self.seconds = {}

    @contextmanager
    def __call__(self, stage):
        t0 = time.perf_counter()
        yield
        self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - t0

    def total(self):
        return dict(self.seconds, total=time.perf_counter() - self.start)
