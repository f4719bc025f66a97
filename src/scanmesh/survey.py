"""What meshing must know of the whole cloud before any part of it: where it is (the frame and the
STL origin), its point spacing and occupied area, the start grid's lines, and whether it fits in
memory."""

from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

from .core.tolerances import (
    COLLINEAR_WIDTH_REL,
    DEFAULT_SEG_LENGTH,
    FAR_SPREAD,
    FLOAT32_HALF_ULP,
    GRID_PAD_SPACINGS,
    MAX_RECTANGLES_PER_GIVEN_POINT,
    MAX_RECTANGLES_PER_POINT,
    MIN_HOLE_SPACINGS,
    MIN_POINTS_PER_RECTANGLE,
    ORIGIN_FRACTION_OF_PRECISION,
    PLANAR_MAX_SQUARES_PER_POINT,
    PLANAR_START_REL,
    PLANE_CHUNK,
    SAME_XY_SPACINGS,
)
from .errors import BeyondFloat32, InputError, ParameterError
from .options import parse_pair
from .stages.cells import Cells, bounds, every_cell_holds
from .stages.grid import grid_lines


def choose_origin(lo, hi, precision):
    """Local origin for the STL: zero unless float32 cannot hold the precision there; then the
    whole numbers below the cloud, or, on an axis where even they are too far (a tiny relief at a
    tinier precision), the cloud's centre on that axis."""
    big = max(abs(float(v)) for v in (*lo, *hi))
    if big * FLOAT32_HALF_ULP <= ORIGIN_FRACTION_OF_PRECISION * precision:
        return (0.0, 0.0, 0.0)
    out = []
    for a, b in zip(lo, hi, strict=True):
        o = float(math.floor(a))
        if not _holds(a, b, o, precision):
            o = _short_centre(float(a), float(b), precision)
        out.append(o)
    return tuple(out)


def _holds(a, b, o, precision):
    return max(abs(a - o), abs(b - o)) * FLOAT32_HALF_ULP <= ORIGIN_FRACTION_OF_PRECISION * precision


def _short_centre(a, b, precision):
    """The centre of [a, b] with the fewest significant digits that still holds the precision, or
    reaches no further than the centre itself does (the origin is written as text: an STL's header
    has 80 characters for it and the unit)."""
    centre = 0.5 * (a + b)
    reach = (1.0 + 1e-6) * max(abs(a - centre), abs(b - centre))
    for digits in range(1, 18):
        o = float("%.*g" % (digits, centre))
        if _holds(a, b, o, precision) or max(abs(a - o), abs(b - o)) <= reach:
            return o
    return centre


def check_origin(lo, hi, origin, precision, given=True):
    """Refuse an origin so far from the cloud that float32 coordinates relative to it cannot hold
    the precision in z, or the cloud's own size in x and y; and (``given`` False: the origin
    chosen) a precision float32 cannot hold over the cloud's z span from any origin."""
    reach = [
        max(abs(float(a) - o), abs(float(b) - o)) * FLOAT32_HALF_ULP for a, b, o in zip(lo, hi, origin, strict=True)
    ]
    size = max(float(hi[0] - lo[0]), float(hi[1] - lo[1]))
    if not given and reach[2] > 0.5 * precision:
        span = float(hi[2] - lo[2])
        raise BeyondFloat32(
            f"precision {precision:g} is finer than float32 (every mesh format's vertices) can hold over this "
            f"cloud's z span of {span:.6g}: about {FLOAT32_HALF_ULP * span:.2g} at the finest"
        )
    if reach[2] > 0.5 * precision or max(reach[:2]) > ORIGIN_FRACTION_OF_PRECISION * size:
        raise ParameterError(
            f"--origin {','.join('%.6g' % o for o in origin)} is too far from the cloud: float32 coordinates "
            f"relative to it would lose the precision (leave --origin out: one is chosen that holds it)"
        )


def default_cells(extent):
    """200 cells along the longer XY side, proportional along the other (Table 1)."""
    ex, ey = extent
    if ex >= ey:
        return 200, max(1, int(round(200 * ey / ex)))
    return max(1, int(round(200 * ex / ey))), 200


def refuse_absurd_spread(cloud, pmin, pmax):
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
    is given; a tiled run (tiles/) surveys the whole cloud once and gives each part that survey,
    so every tile has the same frame, grid lines and parameters."""

    frame: Frame
    spacing: float
    occupied_area: float
    n_points: int  # of the whole cloud
    gx: np.ndarray
    gy: np.ndarray


def frame(cloud, precision, origin):
    pmin, pmax = bounds(cloud)
    refuse_absurd_spread(cloud, pmin, pmax)
    centre = 0.5 * (pmin + pmax)
    extent = pmax - pmin
    sample = cloud[:: max(1, len(cloud) // 100000), :2] - centre[:2]
    width, length = np.sqrt(np.maximum(np.linalg.eigvalsh(np.cov(sample.T)), 0.0))
    # one line when the spread across it is rounding of the coordinates, whatever the strip's aspect
    size = max(float(length), float(np.abs(centre[:2]).max()))
    if not (extent[0] > 0 and extent[1] > 0) or width <= COLLINEAR_WIDTH_REL * size:
        if extent[0] > 0 and extent[1] > 0 and width > COLLINEAR_WIDTH_REL * float(length):
            raise InputError(
                f"the points spread only {min(extent[0], extent[1]):.3g} across in XY, at coordinates of "
                f"{float(np.abs(centre[:2]).max()):.3g}: too little for their size to tell them apart (shift "
                "the cloud nearer 0, or scale it)"
            )
        raise InputError("all points lie on one line (or one point) in XY: nothing to triangulate")
    return frame_of(pmin, pmax, precision, origin)


def frame_of(pmin, pmax, precision, origin):
    """The Frame of a cloud with these bounds (the origin chosen when None)."""
    centre = 0.5 * (pmin + pmax)
    given = origin is not None
    if origin is None:
        origin = choose_origin(pmin, pmax, precision)
    origin = tuple(float(v) for v in origin)
    check_origin(pmin, pmax, origin, precision, given)
    return Frame(pmin, pmax, centre, pmin - centre, pmax - centre, pmax - pmin, origin, centre - np.array(origin))


def bucket_cells(cloud, fr, cells):
    """Cells (3.1) and the mean point spacing over the occupied ones (holes and cutouts left out)."""
    n = len(cloud)
    ncx, ncy = parse_pair(cells, "cells", int) or default_cells(fr.extent[:2])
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
        nsx, nsy = parse_pair(nseg, "nseg", int)
    else:
        lx, ly = parse_pair(DEFAULT_SEG_LENGTH if seg_length is None else seg_length, "seg-length", float)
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
    most = max(10_000, MAX_RECTANGLES_PER_GIVEN_POINT * n)
    if nseg is not None and nsx * nsy > most:
        raise ParameterError(
            f"nseg {nsx}x{nsy} makes {nsx * nsy:,} rectangles for {n:,} points: most would hold no point "
            f"(at most {most:,}); use fewer segments"
        )
    return nsx, nsy


def peak_bytes(n_points, n_rectangles):
    """Peak memory of a run, estimated: the mesher's arrays grow to twice the grid's triangles (about
    200 bytes each), the points take about 64 bytes each with the cloud and its cells, plus the
    interpreter and the compiled kernels (docs/decisions.md)."""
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


def plane_max_residual(cloud, centre, limit):
    """The largest |z - plane| over the cloud, the plane fitted by least squares (centred, in
    chunks); stops early, returning a value above ``limit``, once a sample of the points shows one."""
    step = max(1, len(cloud) // 10000)
    for part in (cloud[::step], cloud):  # the sample first: a cloud with relief leaves in microseconds
        prod, tot = np.zeros((3, 3)), np.zeros(3)
        for a in range(0, len(part), PLANE_CHUNK):
            q = part[a : a + PLANE_CHUNK] - centre
            prod += q.T @ q
            tot += np.ones(len(q)) @ q  # a product, not q.sum(axis=0): twice as fast on the strided columns
        # the normal equations of z = c0 x + c1 y + c2
        sums = np.array(
            [[prod[0, 0], prod[0, 1], tot[0]], [prod[0, 1], prod[1, 1], tot[1]], [tot[0], tot[1], len(part)]]
        )
        try:
            c0, c1, c2 = np.linalg.solve(sums, [prod[0, 2], prod[1, 2], tot[2]])
        except np.linalg.LinAlgError:
            return math.inf
        worst = 0.0
        w = np.array([-c0, -c1, 1.0])
        off = c2 + float(centre @ w)  # z - plane = p @ w - off, the points taken as they are
        for a in range(0, len(part), PLANE_CHUNK):
            r = part[a : a + PLANE_CHUNK] @ w - off
            worst = max(worst, float(np.abs(r).max()))
            if worst > limit:
                return worst
    return worst


def min_hole_width(o, spacing):
    """The narrowest enclosed empty region that opens as a hole: ``--min-hole``, or MIN_HOLE_SPACINGS spacings."""
    return MIN_HOLE_SPACINGS * spacing if o.min_hole is None else float(o.min_hole)


def planar_start(cloud, fr, o, meth, nsx, nsy, spacing):
    """Ours starts from one rectangle (two triangles) when one plane holds every point within half
    the precision and the points leave no empty place a hole or a notch could open in: every
    rectangle of the start grid holds a point, and so does every square of half the smallest
    hole's width. A flat raster is then two triangles, not a fine grid coarsened edge by edge
    (minutes on millions of points); refinement still meets the precision. A given grid,
    ``regular`` and the paper's method keep their grid."""
    if not meth.pins or o.regular or o.nseg is not None or o.seg_length is not None or nsx * nsy == 1:
        return False
    limit = PLANAR_START_REL * o.precision
    if plane_max_residual(cloud, fr.centre, limit) > limit:
        return False
    side = 0.5 * min_hole_width(o, spacing)
    mx, my = (max(1, math.ceil(float(e) / side)) for e in fr.extent[:2])
    if mx * my > PLANAR_MAX_SQUARES_PER_POINT * len(cloud):  # finer than the points: there are empty squares
        return False
    x, y = cloud[:, 0], cloud[:, 1]
    return every_cell_holds(x, y, fr.centre, fr.lo, fr.hi, nsx, nsy) and every_cell_holds(
        x, y, fr.centre, fr.lo, fr.hi, mx, my
    )


def survey(cloud, o, meth):
    """The Survey of a cloud held in memory: its frame, spacing (from the cells) and start grid;
    and the cells."""
    fr = frame(cloud, o.precision, o.origin)
    cel, spacing, occupied_area = bucket_cells(cloud, fr, o.cells)
    nsx, nsy = grid_size(fr, o.nseg, o.seg_length, occupied_area, len(cloud))
    if planar_start(cloud, fr, o, meth, nsx, nsy, spacing):
        nsx, nsy = 1, 1
    gx, gy = start_lines(fr, nsx, nsy, grid_pad(o, meth, spacing))
    return Survey(fr, spacing, occupied_area, len(cloud), gx, gy), cel


def grid_pad(o, meth, spacing):
    """How far the start grid reaches past the points' box. Ours pads a cloud's grid so no point lies
    within float32 rounding of its outline (a pin there is a sliver); a raster's grid ends on its
    outermost pixel centres, which lie on it exactly: no vertex half a pixel out, beyond the data's
    surface (the two-sided guarantee would hold it to its few points' z range there)."""
    return GRID_PAD_SPACINGS * spacing if meth.pins and o.raster is None else 0.0


def robust_relief(cloud):
    """The z range between the 1st and 99th percentiles (of at most 100,000 points)."""
    zs = np.sort(cloud[:: max(1, len(cloud) // 100000), 2])
    return float(zs[int(0.99 * (len(zs) - 1))] - zs[int(0.01 * (len(zs) - 1))])


def same_xy_radius(fr, spacing):
    """Points closer than this in XY are one place to the mesh: a tenth of a spacing (pins.pin_or_name
    widens it to float32's resolution at each candidate's own coordinates)."""
    return SAME_XY_SPACINGS * spacing
