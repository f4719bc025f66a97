"""The method end to end: cells -> grid -> fit -> refine -> trim -> quality.

``triangulate`` validates and casts its inputs once, then runs the stages as
a straight line, each timed.  Every stage is a function on arrays, so a rule
can be replaced in one place: ``fit.unify`` (and the rules a ``Method``
lists) for vertex heights, ``refine.choose_split`` for the paper's splits,
``refine.wants_split`` for split-or-pin, ``refine.refine`` for the stopping
rule, ``trim.trim`` for which empty area goes.  ``METHODS`` holds the two
configurations of the same stages: ours (the default) and the paper's.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import fit, optimise, quality, refine, stats, trim
from .cells import Cells, bounds, noise_estimate
from .errors import InputError, NothingToMesh, ParameterError
from .grid import assign_points, grid_lines, grid_topology
from .layout import C_NT, C_NV, Params
from .mesh import Mesh
from .moves import on_seam_lines, pin_on_outline, scratch
from .tolerances import (
    AREA_FLOOR_REL,
    BUDGET_MAX_RUNS,
    BUDGET_START,
    BUDGET_START_REL,
    BUDGET_STEP_REL,
    CLOSE_MIN_SPACINGS,
    COLLINEAR_REL,
    DEFAULT_SEG_LENGTH,
    FAR_SPREAD,
    FLAT_Z_REL,
    FLOAT32_HALF_ULP,
    GRID_PAD_SPACINGS,
    MAX_LEVERAGE,
    MAX_RECTANGLES_PER_POINT,
    MAX_ROUNDS,
    MAX_ROUNDS_PINNED,
    MIN_HOLE_SPACINGS,
    MIN_POINTS_PER_RECTANGLE,
    NOISE_MAX_PATCHES,
    NOISE_MIN_POINTS,
    NOISE_PATCH_POINTS,
    NOISE_SIGMAS,
    ORIGIN_FRACTION_OF_PRECISION,
    POINT_ROOM_DIV,
    POINT_ROOM_MIN,
    PRECISION_MARGIN_REL,
    SAME_XY_SPACINGS,
    SEAM_SEAT_SPLITS,
)
from .write import write_stl

Pair = str | tuple | list | int | float  # "NXxNY", (NX, NY) or one number for both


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


METHODS = {
    "ours": Method(
        rules=(fit.Z_LSQ,),
        max_leverage=MAX_LEVERAGE,
        strict=False,
        lepp=True,
        close_floor=True,
        pins=True,
        trim=True,
        quality_filter=False,
        max_rounds=MAX_ROUNDS_PINNED,
        optimise=("coarsen", "flip", "heights"),
    ),
    "paper": Method(
        rules=fit.PAPER_RULES,
        max_leverage=np.inf,
        strict=True,
        lepp=False,
        close_floor=False,
        pins=False,
        trim=False,
        quality_filter=True,
        max_rounds=MAX_ROUNDS,
        optimise=(),
    ),
}


class Triangulation:
    """Result of :func:`triangulate`.

    Attributes
    ----------
    vertices : (V, 3) float64 array
        Vertex coordinates as written to the STL (float32-exact values,
        relative to ``stats.origin``).
    triangles : (T, 3) int64 array
        Vertex indices of each facet, counter-clockwise seen from +Z.
    stats : stats.Stats
        The metrics of SPEC (points, points_covered, triangles, vertices,
        error, precision, ratio_height_max, unreachable_triangles, seconds,
        per-stage seconds) and every parameter used; ``stats.to_json()``
        is the JSON of ``--json``.
    """

    def __init__(self, vertices: np.ndarray, triangles: np.ndarray, stats: stats.Stats):
        self.vertices = vertices
        self.triangles = triangles
        self.stats = stats

    def facets(self) -> np.ndarray:
        """(T, 3, 3) float64 facet corners in the cloud's frame (the origin added back)."""
        return self.vertices[self.triangles] + np.asarray(self.stats.origin, dtype=np.float64)

    def to_stl(self, path: str | os.PathLike, ascii: bool = False, units: str | None = None) -> None:
        """Write the STL; ``units`` is the cloud's unit for the header (default mm)."""
        s = self.stats
        # the origin goes first: the header holds 80 characters and check reads it back
        note = "origin %s; precision %g, error %.4g" % (",".join("%.17g" % o for o in s.origin), s.precision, s.error)
        write_stl(path, self.vertices, self.triangles, ascii=ascii, note=note, units=units)


def _pair(value, name, kind):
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


def choose_origin(lo, hi, precision):
    """Local origin for the STL: zero unless float32 cannot hold the precision there."""
    big = max(abs(float(v)) for v in (*lo, *hi))
    if big * FLOAT32_HALF_ULP <= ORIGIN_FRACTION_OF_PRECISION * precision:
        return (0.0, 0.0, 0.0)
    return tuple(float(math.floor(v)) for v in lo)


def default_cells(extent):
    """200 cells along the longer XY side, proportional along the other (Table 1)."""
    ex, ey = extent
    if ex >= ey:
        return 200, max(1, int(round(200 * ey / ex)))
    return max(1, int(round(200 * ex / ey))), 200


def check_options(
    precision=0.05,
    *,
    cells=None,
    nseg=None,
    seg_length=None,
    area_min=0.05,
    percent_subd=0.30,
    ratio_height=10.0,
    origin=None,
    method="ours",
    min_hole=None,
    max_triangles=None,
    **_,
):
    """Refuse every option that is wrong whatever the cloud (the CLI calls this before reading it)."""
    if max_triangles is not None and not (
        float(max_triangles) == int(max_triangles) and 2 <= int(max_triangles) < 2**31
    ):
        raise ParameterError(f"max-triangles must be a whole number of at least 2, got {max_triangles!r}")
    if precision is None:
        if max_triangles is None:
            raise ParameterError("a precision is needed unless max-triangles is given")
        precision = BUDGET_START
    _check_params(precision, area_min, percent_subd, ratio_height, method, min_hole)
    for name, value, kind in (("cells", cells, int), ("nseg", nseg, int), ("seg-length", seg_length, float)):
        pair = _pair(value, name, kind)
        if pair is not None and not all(np.isfinite(v) and v > 0 for v in pair):
            raise ParameterError(f"{name} must be > 0 in each direction, got {value!r}")
    if origin is not None and (len(origin) != 3 or not np.all(np.isfinite(origin))):
        raise ParameterError(f"origin must be three finite numbers, got {origin!r}")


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


def _as_cloud(points):
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise InputError(f"points must be an (N, 3) array, got shape {pts.shape}")
    if pts.shape[1] > 3:
        pts = pts[:, :3]
    if not np.issubdtype(pts.dtype, np.number):
        raise InputError(f"points must be numeric, got {pts.dtype}")
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    dropped = 0
    if not np.isfinite(pts.sum()):  # one cheap pass; the row mask only when something is off
        finite = np.isfinite(pts).all(axis=1)
        dropped = int(len(pts) - finite.sum())
        pts = pts[finite]
    if len(pts) < 3:
        raise InputError(f"need at least 3 usable points, got {len(pts)}")
    return pts, dropped


def _refuse_absurd_spread(cloud, pmin, pmax):
    """A few points a million times farther out than the rest of the cloud are an error in the file, not a part."""
    sample = cloud[:: max(1, len(cloud) // 100000)]
    lo, hi = np.percentile(sample, [1, 99], axis=0)
    core = float(np.max(hi - lo))
    spread = float(np.max(pmax - pmin))
    if len(sample) >= 100 and core > 0 and spread > FAR_SPREAD * core:
        far = np.abs(cloud - 0.5 * (lo + hi)).max(axis=1) > 0.5 * FAR_SPREAD * core
        first = cloud[np.argmax(far)]
        raise InputError(
            f"{int(far.sum())} point(s) lie more than {FAR_SPREAD:.0e} times the cloud's size away "
            f"(e.g. {first[0]:.6g},{first[1]:.6g},{first[2]:.6g}): --remove-outliers drops them"
        )


class Frame(NamedTuple):
    """Where the cloud is: everything inside runs in coordinates centred on ``centre``."""

    pmin: np.ndarray
    pmax: np.ndarray
    centre: np.ndarray
    lo: np.ndarray  # pmin - centre
    hi: np.ndarray  # pmax - centre
    extent: np.ndarray
    origin: tuple  # subtracted from the written coordinates
    shift: np.ndarray  # centre - origin: centred -> written coordinates


class Survey(NamedTuple):
    """What meshing needs to know of the whole cloud before any part of it: where it is, its point
    spacing and occupied area, and the start grid's lines (centred). ``_run`` surveys the cloud it
    is given; a tiled run (tiles.py) surveys the whole cloud once and gives each part that survey,
    so every tile has the same frame, grid lines and parameters."""

    frame: Frame
    spacing: float
    occupied_area: float
    n_points: int  # of the whole cloud
    gx: np.ndarray
    gy: np.ndarray


class Seams(NamedTuple):
    """A part of a tiled run (tiles.py): its seam lines (centred x0, x1, y0, y1; NaN where none),
    the vertices pinned before refinement (centred x, y, z), and ``lock``: a tile, whose seams
    were decided before it (no vertex is added on them), or a seam's own strip (False), which
    decides its seam: no triangle crosses the line and the vertices on it are its answer."""

    lines: tuple
    xyz: np.ndarray
    lock: bool


def frame(cloud, precision, origin):
    pmin, pmax = bounds(cloud)
    _refuse_absurd_spread(cloud, pmin, pmax)
    centre = 0.5 * (pmin + pmax)
    extent = pmax - pmin
    sample = cloud[:: max(1, len(cloud) // 100000), :2] - centre[:2]
    cov = np.cov(sample.T)
    tr = float(np.trace(cov))
    if not (extent[0] > 0 and extent[1] > 0) or np.linalg.det(cov) <= COLLINEAR_REL * tr * tr:
        raise InputError("all points lie on one line (or one point) in XY: nothing to triangulate")
    return frame_of(pmin, pmax, precision, origin)


def frame_of(pmin, pmax, precision, origin):
    """The Frame of a cloud with these bounds (the origin chosen when None)."""
    centre = 0.5 * (pmin + pmax)
    if origin is None:
        origin = choose_origin(pmin, pmax, precision)
    origin = tuple(float(v) for v in origin)
    return Frame(pmin, pmax, centre, pmin - centre, pmax - centre, pmax - pmin, origin, centre - np.array(origin))


def bucket_cells(cloud, fr, cells):
    """Cells (3.1) and the mean point spacing over the occupied ones (holes and cutouts left out)."""
    n = len(cloud)
    ncx, ncy = _pair(cells, "cells", int) or default_cells(fr.extent[:2])
    if ncx < 1 or ncy < 1:
        raise ParameterError(f"cells must be >= 1 in each direction, got {ncx}x{ncy}")
    if ncx * ncy > 10 * n + 10**6:
        raise ParameterError(f"cells {ncx}x{ncy} is far more than the {n} points need")
    cel = Cells(cloud[:, 0], cloud[:, 1], fr.centre, fr.lo, fr.hi, ncx, ncy)
    occupied_area = np.count_nonzero(np.diff(cel.start)) * cel.width[0] * cel.width[1]
    return cel, float(np.sqrt(occupied_area / n)), occupied_area


def grid_size(fr, nseg, seg_length, occupied_area, n, check_memory=True):
    """Nseg_x, Nseg_y (3.3): given, or from the segment length (lengthened for sparse clouds)."""
    if nseg is not None:
        nsx, nsy = _pair(nseg, "nseg", int)
    else:
        lx, ly = _pair(DEFAULT_SEG_LENGTH if seg_length is None else seg_length, "seg-length", float)
        if not (lx > 0 and ly > 0):
            raise ParameterError(f"seg-length must be > 0, got {seg_length}")
        if seg_length is None:
            grow = max(1.0, math.sqrt(MIN_POINTS_PER_RECTANGLE * occupied_area / n / (lx * ly)))
            lx, ly = lx * grow, ly * grow
        fx, fy = fr.extent[0] / lx, fr.extent[1] / ly
        if not (fx * fy < 1e12):
            raise ParameterError(f"seg-length {seg_length} makes a grid of about {fx * fy:.3g} rectangles")
        nsx = max(1, int(round(fx)))
        nsy = max(1, int(round(fy)))
        # a few stray points stretch the box: the default grid is sized for the points, not for the empty box
        cap = max(16, MAX_RECTANGLES_PER_POINT * n)
        if seg_length is None and nsx * nsy > cap:
            shrink = math.sqrt(cap / (nsx * nsy))
            nsx, nsy = max(1, int(nsx * shrink)), max(1, int(nsy * shrink))
            if nsx * nsy > cap:  # one side was floored at 1 segment: the other takes the rest
                nsx, nsy = (max(1, int(cap // nsy)), nsy) if nsx >= nsy else (nsx, max(1, int(cap // nsx)))
    if nsx < 1 or nsy < 1:
        raise ParameterError(f"nseg must be >= 1 in each direction, got {nsx}x{nsy}")
    need = peak_bytes(n, nsx * nsy)
    have = physical_memory()
    if check_memory and need > have:
        raise ParameterError(
            f"nseg {nsx}x{nsy} on {n:,} points needs about {need / 2**30:.1f} GiB, this machine has "
            f"{have / 2**30:.1f}; use fewer segments"
        )
    return nsx, nsy


def peak_bytes(n_points, n_rectangles):
    """Peak memory of a run, estimated: the mesher's arrays grow to twice the grid's triangles (about
    200 bytes each), the points take about 64 bytes each with the cloud and its cells, plus the
    interpreter and the compiled kernels (measured: 212 MB at 200,000 points, 898 MB at 13.9 M)."""
    return 2 * 2 * n_rectangles * 200 + 64 * n_points + 200 * 2**20


def physical_memory():
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def start_lines(fr, nsx, nsy, pad):
    """The start grid's lines (3.3) over the bounding box grown by ``pad``."""
    return (
        grid_lines(fr.lo[0] - pad, fr.hi[0] + pad, nsx, fr.shift[0]),
        grid_lines(fr.lo[1] - pad, fr.hi[1] + pad, nsy, fr.shift[1]),
    )


def initial_mesh(cloud, fr, gx, gy):
    """The regular grid on the lines gx, gy (3.3), every point assigned to its triangle."""
    nsx, nsy = len(gx) - 1, len(gy) - 1
    tv0, tn0 = grid_topology(nsx, nsy)
    nt0, nv0 = len(tv0), (nsx + 1) * (nsy + 1)
    n = len(cloud)
    cap = n + max(POINT_ROOM_MIN, n // POINT_ROOM_DIV)  # room for the points of cavity insertions
    mesh = Mesh(np.empty(cap), np.empty(cap), np.empty(cap), vcap=2 * nv0 + 1024, tcap=2 * nt0 + 1024, used=n)
    mesh.tv[:nt0] = tv0
    mesh.tn[:nt0] = tn0
    mesh.vx[:nv0] = np.tile(gx, nsy + 1)
    mesh.vy[:nv0] = np.repeat(gy, nsx + 1)
    mesh.ctr[C_NV] = nv0
    mesh.ctr[C_NT] = nt0
    assign_points(cloud, fr.centre, gx, gy, mesh.px, mesh.py, mesh.pz, mesh.ts, mesh.tc)
    return mesh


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
        tcap_limit=float(4 * n_points + 4 * nt0),  # a hard cap on triangles makes termination unconditional
        min_close=min_close if method.close_floor else 0.0,
        strict=1.0 if method.strict else 0.0,
        lepp=1.0 if method.lepp else 0.0,
        min_hole=float(min_hole),
    )


class NamedReport(NamedTuple):
    """The points refinement named, measured against the final mesh."""

    non_height_field: int
    outliers: int
    removed: int  # named points removed on request (--top-surface / --remove-outliers)
    error: float  # max vertical error of the named points kept
    worst: list  # the worst few kept, as [x, y, z, error] in the cloud's frame
    owners: np.ndarray  # the triangle holding each named point (-1: none)


def measure_named(mesh, named, vz, fr, remove_non_height_field, remove_outliers):
    from .condition import NON_HEIGHT_FIELD, OUTLIER

    live = mesh.live()
    owner = trim.locate(mesh, live, named.xyz[:, 0], named.xyz[:, 1])
    removed = ((named.kind == NON_HEIGHT_FIELD) & remove_non_height_field) | ((named.kind == OUTLIER) & remove_outliers)
    err = np.zeros(len(owner))
    ok = owner >= 0
    if ok.any():
        v = mesh.tv[owner[ok]]
        x, y = named.xyz[ok, 0], named.xyz[ok, 1]
        # barycentric interpolation of the vertex heights at each named point
        x0, y0, x1, y1, x2, y2 = (
            mesh.vx[v[:, 0]],
            mesh.vy[v[:, 0]],
            mesh.vx[v[:, 1]],
            mesh.vy[v[:, 1]],
            mesh.vx[v[:, 2]],
            mesh.vy[v[:, 2]],
        )
        d = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        l1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / d
        l2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / d
        zm = (1 - l1 - l2) * vz[v[:, 0]] + l1 * vz[v[:, 1]] + l2 * vz[v[:, 2]]
        err[ok] = np.abs(named.xyz[ok, 2] - zm)
    kept = ok & ~removed
    order = np.flatnonzero(kept)[np.argsort(-err[kept], kind="stable")][:5]
    worst = [[*(named.xyz[i] + fr.centre).tolist(), float(err[i])] for i in order]
    return NamedReport(
        int((named.kind == NON_HEIGHT_FIELD).sum()),
        int((named.kind == OUTLIER).sum()),
        int(removed.sum()),
        float(err[kept].max()) if kept.any() else 0.0,
        worst,
        np.where(removed, -1, owner),
    )


def output_arrays(mesh, vz, fr):
    """Used vertices only, in output coordinates (float32-exact), and the live triangles."""
    live = mesh.live()
    tri = mesh.tv[live].astype(np.int64)
    used, inverse = np.unique(tri.ravel(), return_inverse=True)
    vertices = np.empty((len(used), 3))
    vertices[:, 0] = mesh.vx[used] + fr.shift[0]
    vertices[:, 1] = mesh.vy[used] + fr.shift[1]
    vertices[:, 2] = vz[used] + fr.shift[2]
    return vertices.astype(np.float32).astype(np.float64), inverse.reshape(-1, 3).astype(np.int64)


class _Clock:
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


def regular_heights(mesh, fr, meth, nsx, nsy):
    """Planes of the initial triangles (3.4-3.5) and the first vertex heights."""
    fit.fit_mesh(mesh, meth.strict)
    h = fit.unify(mesh, float(fr.shift[2]), meth.rules, meth.max_leverage)
    if len(mesh.live()) == 0:
        raise NothingToMesh(
            f"no triangle of the {nsx}x{nsy} grid holds 3 points off one line: "
            + ("use a coarser --nseg or a denser cloud" if nsx * nsy > 1 else "the cloud is too sparse")
        )
    return h


def robust_relief(cloud):
    """The z range between the 1st and 99th percentiles (of at most 100,000 points)."""
    zs = np.sort(cloud[:: max(1, len(cloud) // 100000), 2])
    return float(zs[int(0.99 * (len(zs) - 1))] - zs[int(0.01 * (len(zs) - 1))])


def same_xy_radius(fr, spacing):
    """Points closer than this in XY are one place to the mesh: a tenth of a spacing (refine.pin_or_name
    widens it to float32's resolution at each candidate's own coordinates)."""
    return SAME_XY_SPACINGS * spacing


def optimise_mesh(mesh, h, prm, meth):
    """The optimise stage (ours): rounds of its passes; the heights' per-triangle errors measured again.
    Returns (Heights, (collapses, flips, height moves))."""
    if not meth.optimise:
        return h, (0, 0, 0)
    vz = h.vz.copy()
    done = optimise.optimise(mesh, vz, prm, meth.optimise)
    err_t = optimise.errors(mesh, vz)
    return fit.Heights(vz, err_t, float(err_t.max()) if mesh.nt else 0.0, h.rule), done


def _holding_named(mesh, nr):
    """Triangles that hold a named point: trim keeps them (the points are covered there)."""
    keep = np.zeros(mesh.nt, bool)
    keep[nr.owners[nr.owners >= 0]] = True
    return keep


def filter_boundary(mesh, h, fr, ratio_height):
    """The paper's T_height / P_height filter of boundary triangles (3.9): (removed, largest ratio)."""
    flat = FLAT_Z_REL * max(float(fr.extent[2]), float(max(fr.extent[0], fr.extent[1])))
    return quality.filter_poor(mesh.nt, mesh.tv, mesh.tn, mesh.tflag, mesh.tstat, h.vz, ratio_height, flat)


class Options(NamedTuple):
    """triangulate's keyword options, as given (see its docstring)."""

    precision: float
    cells: object
    nseg: object
    seg_length: object
    area_min: float
    percent_subd: float
    ratio_height: float
    origin: object
    regular: bool
    method: str
    min_hole: object
    remove_non_height_field: bool
    remove_outliers: bool


def triangulate(
    points: ArrayLike,
    precision: float | None = 0.05,
    *,
    cells: Pair | None = None,
    nseg: Pair | None = None,
    seg_length: float | Pair | None = None,
    area_min: float = 0.05,
    percent_subd: float = 0.30,
    ratio_height: float = 10.0,
    origin: tuple[float, float, float] | None = None,
    regular: bool = False,
    method: str = "ours",
    min_hole: float | None = None,
    remove_non_height_field: bool = False,
    remove_outliers: bool = False,
    max_triangles: int | None = None,
    progress: Callable[..., None] | None = None,
) -> Triangulation:
    """Triangulate a height-field point cloud so every covered point is within ``precision``.

    ``points`` is an (N, 3) array (x, y, z), Z the tool axis; non-finite rows
    are dropped and counted.  ``precision`` is the largest allowed vertical
    distance between a covered point and the mesh.  Options (SPEC, Table 1):

    - ``cells``, ``nseg``: bucketing cells and initial grid rectangles, as
      (NX, NY) or "NXxNY"; default 200 cells along the longer side, and the
      grid from ``seg_length`` (default 5, lengthened for sparse clouds so a
      rectangle holds ``MIN_POINTS_PER_RECTANGLE`` points on average);
    - ``area_min``, ``percent_subd``, ``ratio_height``: Table 1's
      area_min_tr, percent_subd and ratio_height (it filters only with
      ``method="paper"``);
    - ``origin``: subtracted from the output; default zero unless float32
      cannot hold the precision there (UTM-sized coordinates);
    - ``regular``: stop after the initial regular triangulation;
    - ``method``: "ours" (least-squares heights, pinned points, hole rules:
      the precision on any height field) or "paper" (the published method);
    - ``min_hole``: enclosed empty regions narrower than this stay meshed
      (default ``MIN_HOLE_SPACINGS`` point spacings);
    - ``remove_non_height_field``, ``remove_outliers``: leave the points
      refinement names (walls, gross outliers) out of the error;
    - ``max_triangles``: the finest mesh of at most this many triangles
      (see ``within_budget``); ``precision`` is then the finest error
      wanted, and None asks for no floor;
    - ``progress``: called as ``progress(stage, **info)``; stage "noise"
      comes before meshing with ``supported_precision``.
    """
    asked = None if precision is None else float(precision)
    opts = Options(
        BUDGET_START if asked is None else asked,
        cells,
        nseg,
        seg_length,
        area_min,
        percent_subd,
        ratio_height,
        origin,
        regular,
        method,
        min_hole,
        remove_non_height_field,
        remove_outliers,
    )
    check_options(
        precision,
        max_triangles=max_triangles,
        cells=cells,
        nseg=nseg,
        seg_length=seg_length,
        area_min=area_min,
        percent_subd=percent_subd,
        ratio_height=ratio_height,
        origin=origin,
        method=method,
        min_hole=min_hole,
    )
    cloud, dropped = _as_cloud(points)
    if max_triangles is None:
        return _run(cloud, dropped, opts, progress)
    return within_budget(cloud, dropped, opts, asked, int(max_triangles), progress)


def within_budget(cloud, dropped, o, asked, budget, progress):
    """The finest mesh of at most ``budget`` triangles: whole runs at precisions searched by bisection
    (on a log scale) between one that gives too many triangles and one that fits, until they are
    within BUDGET_STEP_REL; never finer than ``asked``. When even the coarsest precision tried
    (the cloud's relief) gives too many (the outline alone needs them), that mesh is returned.
    ``stats.precision`` is ``asked`` when given (so a budget that forces a coarser mesh is reported
    as the precision not met), otherwise the precision reached; ``stats.max_triangles`` the budget."""
    relief = max(robust_relief(cloud), float(np.ptp(cloud[:, 2])), np.finfo(float).tiny)
    runs = {}

    def run(p):
        if p not in runs:
            runs[p] = _run(cloud, dropped, o._replace(precision=p), progress)
        return runs[p]

    def fits(p):
        return run(p).stats.triangles <= budget

    p = o.precision if asked is not None else BUDGET_START_REL * relief
    lo, hi = None, None  # lo: too many triangles there; hi: fits
    if fits(p):
        hi = p
        if asked is None:  # finer until it no longer fits (or the noise stops it)
            while lo is None and hi > run(hi).stats.supported_precision and len(runs) < BUDGET_MAX_RUNS:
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
    best = run(hi if hi is not None else lo)
    st = best.stats
    st.max_triangles = budget
    st.budget_runs = len(runs)
    if asked is not None:
        st.precision_met = bool(st.precision_met and st.error <= asked)
        st.precision = asked
    return best


def survey(cloud, o, meth):
    """The Survey of a cloud held in memory: its frame, spacing (from the cells) and start grid;
    and the cells."""
    fr = frame(cloud, o.precision, o.origin)
    cel, spacing, occupied_area = bucket_cells(cloud, fr, o.cells)
    nsx, nsy = grid_size(fr, o.nseg, o.seg_length, occupied_area, len(cloud))
    # ours pads the grid so no point lies within float32 rounding of its outline (a pin there is a sliver)
    gx, gy = start_lines(fr, nsx, nsy, GRID_PAD_SPACINGS * spacing if meth.pins else 0.0)
    return Survey(fr, spacing, occupied_area, len(cloud), gx, gy), cel


def seam_params(prm, seams):
    """prm with a tiled part's seam lines (refine and optimise keep them)."""
    if seams is None:
        return prm
    x0, x1, y0, y1 = (float(v) for v in seams.lines)
    return prm._replace(seam_x0=x0, seam_x1=x1, seam_y0=y0, seam_y1=y1, seam_lock=1.0 if seams.lock else 0.0)


def pin_seams(mesh, prm, seams):
    """Pin the seam vertices a part is given: a grid vertex at the place takes the height; on a tile,
    the rest are put on its outline (moves.pin_on_outline). Raises when one lies on neither."""
    if seams is None or len(seams.xyz) == 0:
        return
    xyz = seams.xyz
    room = (SEAM_SEAT_SPLITS + 1) * 2 * len(xyz)  # a seat's splits make two triangles and one vertex each
    mesh.ensure(mesh.nv + room + 1024, mesh.nt + room + 1024)
    gx, gy = mesh.vx[: mesh.nv], mesh.vy[: mesh.nv]
    border = np.full(mesh.nt + room + 1, -1, np.int64)
    edge = np.flatnonzero((mesh.tn[: mesh.nt] < 0).any(1))
    border[: len(edge)] = edge
    nb = np.array([len(edge)], np.int64)
    S = scratch()
    grid = {(x, y): v for v, (x, y) in enumerate(zip(gx.tolist(), gy.tolist(), strict=True))}
    for x, y, z in xyz.tolist():
        v = grid.get((x, y))
        if v is not None:
            mesh.vpin[v] = z
        elif not seams.lock or pin_on_outline(mesh.arrays(), S, prm, x, y, z, border, nb) < 0:
            raise InputError(f"seam vertex ({x:.17g}, {y:.17g}) is on no grid vertex or side of its part")


def seam_line_vertices(mesh, vz, prm):
    """A strip's answer: its vertices on its seam line (centred x, y, z), in order along the line."""
    nv = mesh.nv
    on = on_seam_lines(mesh.vx[:nv], mesh.vy[:nv], prm)
    xyz = np.column_stack([mesh.vx[:nv][on], mesh.vy[:nv][on], vz[:nv][on]])
    xyz = xyz[np.lexsort((xyz[:, 0], xyz[:, 1]))]
    # a vertex only empty triangles touch has no height of its own: both tiles need the same one
    bad = ~np.isfinite(xyz[:, 2])
    if bad.any():
        xyz[bad, 2] = line_heights(xyz[bad, :2], xyz[~bad])
    return xyz


def line_heights(xy, known):
    """Heights at the places xy along a seam line, interpolated between the ``known`` (x, y, z) along
    it (0 without any: a stretch with no point, where any height is one both sides agree on)."""
    if len(known) == 0:
        return np.zeros(len(xy))
    axis = 1 if np.ptp(np.concatenate([xy[:, 0], known[:, 0]])) == 0 else 0  # a vertical line runs along y
    order = np.argsort(known[:, axis], kind="stable")
    return np.interp(xy[:, axis], known[order, axis], known[order, 2])


def _run(cloud, dropped, o, progress, part=None, seams=None, meth=None):
    """The stages on a clean (N, 3) float64 cloud, each timed; ``o`` holds triangulate's options.
    A tiled run (tiles.py) passes the whole cloud's Survey as ``part``, the part's ``seams``, and the
    method it meshes the part with."""
    clock = _Clock()
    meth = METHODS[o.method] if meth is None else meth
    n_points = len(cloud)
    with clock("cells"):
        if part is None:
            sv, cel = survey(cloud, o, meth)
        else:
            sv, cel = part, bucket_cells(cloud, part.frame, o.cells)[0]
        fr, spacing, occupied_area = sv.frame, sv.spacing, sv.occupied_area
        noise, supported = noise_estimate(
            cloud,
            fr.centre,
            cel,
            NOISE_PATCH_POINTS,
            NOISE_MIN_POINTS,
            NOISE_MAX_PATCHES,
            NOISE_SIGMAS,
        )
        del cel  # the grid assigns points from their coordinates
    if progress:
        progress("noise", noise_rms=noise, supported_precision=supported)
    # an empty corner whose nearest point is under half a min-hole cannot hold a hole that opens: no cut
    min_hole = MIN_HOLE_SPACINGS * spacing if o.min_hole is None else float(o.min_hole)
    min_close = max(CLOSE_MIN_SPACINGS * spacing, 0.5 * min_hole)
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    with clock("grid"):
        mesh = initial_mesh(cloud, fr, sv.gx, sv.gy)
        prm = refine_params(
            fr, o.precision, o.area_min, o.percent_subd, min_close, n_points, mesh.nt, meth, occupied_area, min_hole
        )
        prm = seam_params(prm, seams)
        pin_seams(mesh, prm, seams)
    with clock("fit"):
        h = regular_heights(mesh, fr, meth, nsx, nsy)
    regular_error, regular_triangles = h.error, int(len(mesh.live()))
    if progress:
        progress("grid", triangles=regular_triangles, round=0, error=h.error)
    res = refine.Refinement(h, False, [], refine.Named(np.empty((0, 3)), np.empty(0, np.int8)))
    with clock("subdivide"):  # stage 2 recovers outlines and holes even where the grid meets the precision
        if not o.regular:
            r_same = same_xy_radius(fr, spacing)
            res = refine.refine(mesh, prm, meth, float(fr.shift[2]), r_same, robust_relief(cloud), progress)
    with clock("quality"):  # trim empty area (3.9)
        nr = measure_named(mesh, res.named, res.heights.vz, fr, o.remove_non_height_field, o.remove_outliers)
        tr = trim.trim(mesh, _holding_named(mesh, nr), min_hole) if meth.trim else None
    with clock("optimise"):  # fewer triangles; the outline (fixed by trim) and every point's bound kept
        h, changed = optimise_mesh(mesh, res.heights, prm, meth) if not o.regular else (res.heights, (0, 0, 0))
        if any(changed):
            nr = measure_named(mesh, res.named, h.vz, fr, o.remove_non_height_field, o.remove_outliers)
    with clock("quality"):  # the quality of boundary triangles (3.9)
        removed, ratio_max = filter_boundary(mesh, h, fr, o.ratio_height if meth.quality_filter else np.inf)
    vertices, triangles = output_arrays(mesh, h.vz, fr)
    facts = stats.RunFacts(
        options=o._asdict(),
        points=n_points,
        dropped=dropped,
        spacing=spacing,
        noise=noise,
        supported=supported,
        regular_error=regular_error,
        regular_triangles=regular_triangles,
        rounds=res.rounds,
        capped=res.capped,
        collapsed=changed[0],
        flips=changed[1],
        height_moves=changed[2],
        quality_filtered=removed,
        ratio_max=ratio_max,
        min_hole=min_hole,
        seconds=clock.total(),
        nseg=(nsx, nsy),
        cells=_pair(o.cells, "cells", int) or default_cells(fr.extent[:2]),
    )
    result = Triangulation(vertices, triangles, stats.build(mesh, fr, h, nr, tr, len(vertices), facts))
    if seams is not None and not seams.lock:
        result.seam = seam_line_vertices(mesh, h.vz, prm)
    return result
