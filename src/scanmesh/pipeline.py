"""The paper's method end to end: cells -> grid -> fit -> subdivide -> quality.

``triangulate`` validates and casts its inputs once, then runs the stages as
a straight line, each timed.  Every stage is a function on arrays, so a rule
(how a vertex gets its height, which split a triangle gets, when to stop) can
be replaced in one place: ``unify`` for heights, ``subdivide.choose_split``
for splits, ``_refine`` for the stopping rule.
"""

import math
import time

import numpy as np

from . import fit, quality, subdivide
from .cells import Cells
from .errors import InputError, ParameterError
from .grid import assign_points, grid_lines, grid_topology
from .mesh import C_CAT, C_NT, C_NV, C_QLEN, C_REFUSED, FILTERED, FORCED, STUCK, Mesh
from .tolerances import (
    AREA_FLOOR_REL,
    FLAT_Z_REL,
    FLOAT32_HALF_ULP,
    LSQ_PRIOR_WEIGHT,
    CLOSE_MIN_SPACINGS,
    COLLINEAR_REL,
    MAX_LEVERAGE,
    DEFAULT_SEG_LENGTH,
    MAX_ROUNDS,
    MIN_POINTS_PER_RECTANGLE,
    NOISE_MIN_POINTS,
    NOISE_SIGMAS,
    ORIGIN_FRACTION_OF_PRECISION,
)
from .write import write_stl

CATEGORY_NAMES = ("cat1_corner_kept", "cat2_corner_cut", "cat3_midpoint", "cat4_far_corner_cut", "cat5_longest_side")


class Triangulation:
    """Result of :func:`triangulate`.

    Attributes
    ----------
    vertices : (V, 3) float64 array
        Vertex coordinates as written to the STL (float32-exact values,
        relative to ``stats["origin"]``).
    triangles : (T, 3) int64 array
        Vertex indices of each facet, counter-clockwise seen from +Z.
    stats : dict
        The metrics of SPEC (points, points_covered, triangles, vertices,
        error, precision, ratio_height_max, unreachable_triangles, seconds,
        per-stage seconds) and every parameter used.
    """

    def __init__(self, vertices, triangles, stats):
        self.vertices = vertices
        self.triangles = triangles
        self.stats = stats

    def to_stl(self, path, ascii=False):
        s = self.stats
        # the origin goes first: the header holds 80 characters and check reads it back
        note = "origin %s; precision %g, error %.4g" % (",".join("%.17g" % o for o in s["origin"]), s["precision"], s["error"])
        write_stl(path, self.vertices, self.triangles, ascii=ascii, note=note)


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


def _check_params(precision, area_min, percent_subd, ratio_height):
    if not (np.isfinite(precision) and precision > 0):
        raise ParameterError(f"precision must be a positive number of mm, got {precision}")
    if not (np.isfinite(area_min) and area_min >= 0):
        raise ParameterError(f"area-min must be >= 0 mm^2, got {area_min}")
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


def unify(mesh, zshift, max_leverage=MAX_LEVERAGE, lsq=True):
    """Stage 1/3 vertex unification: one height rule for all vertices.

    Tries the paper's z_max, z_min and z_avg and, when ``lsq``, the
    least-squares heights (robust where triangles hold few points); keeps the
    candidate with the lowest mesh error.  Returns (vertex z, per-triangle C0
    error, mesh error, rule index).
    """
    nt, nv = mesh.nt, mesh.nv
    best = None
    z_avg = None
    for rule in (fit.Z_MAX, fit.Z_MIN, fit.Z_AVG, fit.Z_LSQ):
        vz = np.zeros(nv)
        if rule == fit.Z_LSQ:
            if not lsq:
                break
            vz = fit.lsq_heights(
                nt, nv, mesh.tv, mesh.ts, mesh.tc, mesh.tflag, mesh.vx, mesh.vy, mesh.px, mesh.py, mesh.pz,
                z_avg, LSQ_PRIOR_WEIGHT, zshift,
            )
        else:
            fit.vertex_heights(
                nt, nv, mesh.tv, mesh.tplane, mesh.tstat, mesh.tflag, mesh.vx, mesh.vy, rule, zshift, max_leverage, vz
            )
        if rule == fit.Z_AVG:
            z_avg = vz
        err_t = np.zeros(nt)
        fit.c0_errors(nt, mesh.tv, mesh.ts, mesh.tc, mesh.tflag, mesh.vx, mesh.vy, vz, mesh.px, mesh.py, mesh.pz, err_t)
        err = float(err_t.max()) if nt else 0.0
        if best is None or err < best[2]:
            best = (vz, err_t, err, rule)
    return best


def _noise_estimate(mesh, live):
    """Noise of the data from the residuals of the local plane fits.

    The median RMS residual over triangles with enough points to tell noise
    from shape; ``NOISE_SIGMAS`` times it is the precision the data supports
    (a max over millions of points of Gaussian noise reaches about 5 sigma).
    """
    rms = np.zeros(mesh.nt)
    fit.plane_rms(mesh.nt, mesh.ts, mesh.tc, mesh.tflag, mesh.tplane, mesh.px, mesh.py, mesh.pz, rms)
    counts = mesh.tc[live]
    pick = live[counts >= NOISE_MIN_POINTS] if (counts >= NOISE_MIN_POINTS).any() else live
    if len(pick) == 0:
        return 0.0, 0.0
    sigma = float(np.median(rms[pick]))
    supported = NOISE_SIGMAS * sigma
    if supported > 0:
        digits = 1 - int(math.floor(math.log10(supported)))
        supported = math.ceil(supported * 10**digits) / 10**digits  # two significant digits, rounded up
    return sigma, supported


def _run_stage2(mesh, prm, progress, round_no):
    """Run the subdivision queue to its end, growing arrays and reporting progress."""
    while True:
        code = subdivide.run_queue(
            mesh.px, mesh.py, mesh.pz, mesh.vx, mesh.vy, mesh.tv, mesh.tn, mesh.ts, mesh.tc, mesh.tplane,
            mesh.terr, mesh.tstat, mesh.tflag, mesh.queue, mesh.ctr, prm, 20000,
        )
        if code == subdivide.NEED_SPACE:
            mesh.ensure(mesh.nv + subdivide.ROOM_VERTICES + 1024, mesh.nt + subdivide.ROOM_TRIANGLES + 1024)
        elif code == subdivide.PAUSED:
            if progress:
                progress("subdivide", triangles=mesh.nt, round=round_no, queue=int(mesh.ctr[C_QLEN]))
        else:
            return code


def _push_all(mesh, idx):
    subdivide.push_many(idx.astype(np.int64), mesh.tflag, mesh.queue, mesh.ctr)


def _refine(mesh, prm, precision, zshift, progress, rounds_log):
    """Stages 2 and 3: subdivide, unify, and split the triangles still above precision.

    Stops when the mesh error meets the precision, when no triangle above it
    can be split any more (reported as unreachable), or after MAX_ROUNDS.
    Returns the final (vz, per-triangle C0 error, error, rule, capped).
    """
    _push_all(mesh, mesh.live())
    capped = False
    round_no = 0
    while True:
        code = _run_stage2(mesh, prm, progress, round_no)
        capped = code == subdivide.CAPPED
        vz, err_t, err, rule = unify(mesh, zshift)
        live = mesh.live()
        rounds_log.append(
            dict(round=round_no, triangles=int(len(live)), error=err, rule=fit.Z_RULE_NAMES[rule])
        )
        if progress:
            progress("unify", triangles=len(live), round=round_no, error=err)
        if err <= precision or capped or round_no >= MAX_ROUNDS:
            return vz, err_t, err, rule, capped
        flags = mesh.tflag[live]
        bad = live[(err_t[live] > precision) & ((flags & STUCK) == 0)]
        if len(bad) == 0:
            return vz, err_t, err, rule, capped
        mesh.tflag[bad] |= FORCED
        _push_all(mesh, bad)
        round_no += 1


def triangulate(
    points,
    precision=0.05,
    *,
    cells=None,
    nseg=None,
    seg_length=None,
    area_min=0.05,
    percent_subd=0.30,
    ratio_height=10.0,
    origin=None,
    regular=False,
    progress=None,
):
    """Triangulate a height-field point cloud so every covered point is within ``precision``.

    Parameters
    ----------
    points : (N, 3) array
        The cloud (x, y, z), Z being the tool axis.  Non-finite rows are
        dropped and counted.
    precision : float
        Largest allowed vertical distance (mm) between a covered point and
        the mesh.
    cells : (int, int) or "NXxNY", optional
        Bucketing cells n_x, n_y; default 200 along the longer side.
    nseg : (int, int) or "NXxNY", optional
        Initial grid rectangles Nseg_x, Nseg_y; default from ``seg_length``.
    seg_length : float or (float, float), optional
        Target initial segment lengths L_x, L_y (mm), used when ``nseg`` is
        None.  Default 5 mm, lengthened for sparse clouds so the initial
        rectangles hold at least ``MIN_POINTS_PER_RECTANGLE`` points on average.
    area_min, percent_subd, ratio_height : float
        area_min_tr (mm^2), percent_subd (fraction) and ratio_height of Table 1.
    origin : (float, float, float), optional
        Subtracted from the output coordinates; default chosen so float32
        holds the precision (zero unless the coordinates are UTM-sized).
    regular : bool
        Stop after the initial regular triangulation (the tables' first rows).
    progress : callable, optional
        Called as ``progress(stage, **info)`` during long stages.

    Returns
    -------
    Triangulation
    """
    t_start = time.perf_counter()
    seconds = {}
    _check_params(precision, area_min, percent_subd, ratio_height)
    cloud, dropped = _as_cloud(points)
    n_points = len(cloud)

    # bounding box and centre: everything inside runs in centred float64
    pmin = cloud.min(axis=0)
    pmax = cloud.max(axis=0)
    centre = 0.5 * (pmin + pmax)
    lo = pmin - centre
    hi = pmax - centre
    extent = pmax - pmin
    cov = np.cov(cloud[:: max(1, n_points // 100000), :2].T)
    tr = float(np.trace(cov))
    if not (extent[0] > 0 and extent[1] > 0) or np.linalg.det(cov) <= COLLINEAR_REL * tr * tr:
        raise InputError("all points lie on one line (or one point) in XY: nothing to triangulate")
    scale = float(max(extent[0], extent[1]))
    if origin is None:
        origin = choose_origin(pmin, pmax, precision)
    origin = tuple(float(v) for v in origin)
    shift = centre - np.array(origin)

    # cells (3.1)
    t0 = time.perf_counter()
    ncx, ncy = _pair(cells, "cells", int) or default_cells(extent[:2])
    if ncx < 1 or ncy < 1:
        raise ParameterError(f"cells must be >= 1 in each direction, got {ncx}x{ncy}")
    if ncx * ncy > 10 * n_points + 10**6:
        raise ParameterError(f"cells {ncx}x{ncy} is far more than the {n_points} points need")
    cel = Cells(cloud[:, 0], cloud[:, 1], centre, lo, hi, ncx, ncy)
    # mean point spacing over the occupied cells (holes and cutouts left out)
    occupied_area = np.count_nonzero(np.diff(cel.start)) * cel.width[0] * cel.width[1]
    spacing = float(np.sqrt(occupied_area / n_points))
    seconds["cells"] = time.perf_counter() - t0

    # initial grid (3.3) and point assignment
    t0 = time.perf_counter()
    if nseg is not None:
        nsx, nsy = _pair(nseg, "nseg", int)
    else:
        lx, ly = _pair(DEFAULT_SEG_LENGTH if seg_length is None else seg_length, "seg-length", float)
        if not (lx > 0 and ly > 0):
            raise ParameterError(f"seg-length must be > 0 mm, got {seg_length}")
        if seg_length is None:
            # a sparse cloud: lengthen the default so rectangles are not mostly empty
            grow = max(1.0, math.sqrt(MIN_POINTS_PER_RECTANGLE * occupied_area / n_points / (lx * ly)))
            lx, ly = lx * grow, ly * grow
        nsx = max(1, int(round(extent[0] / lx)))
        nsy = max(1, int(round(extent[1] / ly)))
    if nsx < 1 or nsy < 1:
        raise ParameterError(f"nseg must be >= 1 in each direction, got {nsx}x{nsy}")
    grid_bytes = 2 * nsx * nsy * 200
    if grid_bytes > 8 * 2**30:
        raise ParameterError(
            f"nseg {nsx}x{nsy} needs about {grid_bytes / 2**30:.0f} GiB for the initial grid alone; use fewer segments"
        )
    gx = grid_lines(lo[0], hi[0], nsx, shift[0])
    gy = grid_lines(lo[1], hi[1], nsy, shift[1])
    tv0, tn0 = grid_topology(nsx, nsy)
    nt0 = len(tv0)
    nv0 = (nsx + 1) * (nsy + 1)
    px = np.empty(n_points)
    py = np.empty(n_points)
    pz = np.empty(n_points)
    mesh = Mesh(px, py, pz, vcap=2 * nv0 + 1024, tcap=2 * nt0 + 1024)
    mesh.tv[:nt0] = tv0
    mesh.tn[:nt0] = tn0
    mesh.vx[:nv0] = np.tile(gx, nsy + 1)
    mesh.vy[:nv0] = np.repeat(gy, nsx + 1)
    mesh.ctr[C_NV] = nv0
    mesh.ctr[C_NT] = nt0
    assign_points(
        cloud[:, 0], cloud[:, 1], cloud[:, 2], centre, gx, gy, cel.start, cel.pts,
        np.array(cel.lo), np.array(cel.width), ncx, ncy, px, py, pz, mesh.ts, mesh.tc,
    )
    del cel
    seconds["grid"] = time.perf_counter() - t0

    # planes and filtering (3.4-3.5)
    t0 = time.perf_counter()
    fit.fit_all(nt0, mesh.tv, mesh.ts, mesh.tc, mesh.vx, mesh.vy, px, py, pz, mesh.tplane, mesh.terr, mesh.tstat, mesh.tflag)
    zshift = float(shift[2])
    vz, err_t, err, rule = unify(mesh, zshift)
    regular_error = err
    regular_triangles = int(len(mesh.live()))
    if regular_triangles == 0:
        raise InputError(
            f"no triangle of the {nsx}x{nsy} grid holds 3 points off one line: use a coarser --nseg or a denser cloud"
        )
    seconds["fit"] = time.perf_counter() - t0
    if progress:
        progress("grid", triangles=regular_triangles, round=0, error=err)

    # adaptive subdivision (3.6-3.10)
    t0 = time.perf_counter()
    rounds_log = []
    capped = False
    bbox_area = float(extent[0] * extent[1])
    if not regular and err > precision:
        prm = np.zeros(subdivide.N_PRM)
        prm[subdivide.P_PRECISION] = precision
        prm[subdivide.P_AREA_MIN] = area_min
        prm[subdivide.P_PERCENT] = percent_subd
        prm[subdivide.P_AREA_FLOOR] = AREA_FLOOR_REL * bbox_area
        prm[subdivide.P_XSHIFT] = shift[0]
        prm[subdivide.P_YSHIFT] = shift[1]
        # a hard cap on triangles makes termination unconditional
        prm[subdivide.P_TCAP_LIMIT] = 4 * n_points + 4 * nt0
        prm[subdivide.P_MIN_CLOSE] = CLOSE_MIN_SPACINGS * spacing
        vz, err_t, err, rule, capped = _refine(mesh, prm, precision, zshift, progress, rounds_log)
    seconds["subdivide"] = time.perf_counter() - t0

    # quality of boundary triangles (3.9)
    t0 = time.perf_counter()
    nt = mesh.nt
    zext = float(extent[2])
    removed, ratio_max = quality.filter_poor(
        nt, mesh.tv, mesh.tn, mesh.tflag, mesh.tstat, vz, ratio_height, FLAT_Z_REL * max(zext, scale)
    )
    live = mesh.live()
    err_live = err_t[live]
    error = float(err_live.max()) if len(live) else 0.0
    unreachable = err_live > precision
    seconds["quality"] = time.perf_counter() - t0

    # output arrays: used vertices only, in output coordinates
    tri = mesh.tv[live].astype(np.int64)
    used, inverse = np.unique(tri.ravel(), return_inverse=True)
    triangles = inverse.reshape(-1, 3).astype(np.int64)
    vertices = np.empty((len(used), 3))
    vertices[:, 0] = mesh.vx[used] + shift[0]
    vertices[:, 1] = mesh.vy[used] + shift[1]
    vertices[:, 2] = vz[used] + shift[2]
    vertices = vertices.astype(np.float32).astype(np.float64)
    covered = int(mesh.tc[live].sum())
    noise, supported = _noise_estimate(mesh, live)

    cats = {name: int(mesh.ctr[C_CAT + i]) for i, name in enumerate(CATEGORY_NAMES)}
    seconds["total"] = time.perf_counter() - t_start
    stats = dict(
        points=n_points,
        points_dropped_nonfinite=dropped,
        points_covered=covered,
        points_uncovered=n_points - covered,
        covered_fraction=covered / n_points,
        triangles=int(len(triangles)),
        vertices=int(len(vertices)),
        error=error,
        precision=float(precision),
        precision_met=bool(error <= precision),
        ratio_height_max=float(ratio_max),
        quality_filtered=int(removed),
        unreachable_triangles=int(unreachable.sum()),
        unreachable_max_error=float(err_live[unreachable].max()) if unreachable.any() else 0.0,
        unreachable_points=int(mesh.tc[live][unreachable].sum()),
        triangle_cap_reached=bool(capped),
        noise_rms=noise,
        supported_precision=supported,
        regular_error=regular_error,
        regular_triangles=regular_triangles,
        vertex_rule=fit.Z_RULE_NAMES[rule],
        rounds=rounds_log,
        splits=cats,
        splits_refused=int(mesh.ctr[C_REFUSED]),
        origin=list(origin),
        point_spacing=spacing,
        bbox_min=[float(v) for v in pmin],
        bbox_max=[float(v) for v in pmax],
        seconds=seconds["total"],
        stage_seconds={k: v for k, v in seconds.items() if k != "total"},
        parameters=dict(
            precision=float(precision),
            cells=[int(ncx), int(ncy)],
            nseg=[int(nsx), int(nsy)],
            seg_length=[float(extent[0] / nsx), float(extent[1] / nsy)],
            area_min=float(area_min),
            percent_subd=float(percent_subd),
            ratio_height=float(ratio_height),
            regular=bool(regular),
            origin=list(origin),
        ),
    )
    return Triangulation(vertices, triangles, stats)
