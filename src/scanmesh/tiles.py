"""Tiled meshing on Dask: a cloud larger than memory, in tiles whose seams conform.

The data flow, every step on the coordinator streaming the input in chunks
(never the whole cloud in memory), the meshing on Dask workers:

1. survey: one pass for the bounds, one for the cells' occupancy; from them
   the frame, the point spacing and the start grid lines of the whole cloud,
   exactly what an untiled run computes (``pipeline.Survey``), and the tiles:
   blocks of whole grid rectangles sized for the memory budget;
2. bucket: a third pass writes each tile's points, and each seam strip's (the
   grid columns or rows on both sides of a seam), to temporary files;
3. seams: each seam is decided once, from the points on both sides of it: a
   strip of SEAM_STRIP_CELLS grid rectangles either side is meshed (our
   method without the optimise stage, no triangle crossing the seam line),
   and its vertices on the line, with their heights, are the seam.  Vertical
   seams first; a horizontal strip pins its crossings with them first, so a
   corner where four tiles meet has one height;
4. tiles: each tile is meshed with its seam vertices pinned on its outline
   and its seams locked (``pipeline.Seams``: no split, collapse or height
   move changes them), so two tiles meet on the same vertices and heights,
   and every point of a tile is still held within the precision by its own
   refinement (pins), like an untiled run;
5. merge: the tiles' vertices are welded where they are equal (the seams'
   are, bit for bit) and the facets written as one STL.

The points on a seam line itself are held by the seam's strip, whose mesh
has the seam's sides as sides.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import shutil
import tempfile
import time
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from . import stats as stats_mod
from .cells import cell_of
from .errors import InputError, ParameterError
from .grid import slab
from .pipeline import (
    METHODS,
    Frame,
    Options,
    Seams,
    Survey,
    Triangulation,
    _refuse_absurd_spread,
    _run,
    choose_origin,
    default_cells,
    grid_size,
    start_lines,
)
from .tolerances import (
    GRID_PAD_SPACINGS,
    NUMBA_OPTS,
    SEAM_STRIP_CELLS,
    TILE_BYTES_PER_POINT,
    TILE_CHUNK_POINTS,
    TILE_WORKER_BYTES,
)


class Tiling(NamedTuple):
    """The whole cloud's survey and its tiles: tile (a, b) spans grid columns cols[a]..cols[a+1]
    and rows rows[b]..rows[b+1]; a seam is an inner tile line."""

    survey: Survey
    cols: np.ndarray
    rows: np.ndarray
    points: int
    dropped: int


def parse_memory(text):
    """'4GB', '500MB', '2GiB', or bytes -> bytes."""
    if text is None:
        return None
    s = str(text).strip().upper().replace(" ", "")
    units = {"KB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12, "KIB": 2**10, "MIB": 2**20, "GIB": 2**30, "TIB": 2**40}
    for u in sorted(units, key=len, reverse=True):
        if s.endswith(u):
            s, scale = s[: -len(u)], units[u]
            break
    else:
        s, scale = s.rstrip("B"), 1.0
    try:
        value = float(s) * scale
    except ValueError:
        raise ParameterError(f"--memory must be like 4GB or 500MB, got {text!r}") from None
    if not value > 0:
        raise ParameterError(f"--memory must be > 0, got {text!r}")
    return int(value)


def parse_tiles(text):
    """'AUTO' -> None; 'NXxNY' -> (NX, NY)."""
    if text is None or str(text).strip().upper() == "AUTO":
        return None
    try:
        nx, ny = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ParameterError(f"--tiles must be AUTO or NXxNY, got {text!r}") from None
    if nx < 1 or ny < 1:
        raise ParameterError(f"--tiles must be >= 1 in each direction, got {text!r}")
    return nx, ny


# ---------------------------------------------------------------- reading in chunks


def chunks(path, size=TILE_CHUNK_POINTS):
    """The cloud's (n, 3) float64 rows, about ``size`` at a time: NPY by memory map, LAS/LAZ by
    laspy's chunk iterator, text by read_text's windows (about 30 bytes a point); other formats are
    read whole first (their readers have no chunks)."""
    from .read import _text_layout, sniff

    kind = sniff(path)
    if kind == "npy":
        try:
            a = np.load(path, mmap_mode="r", allow_pickle=False)
        except Exception as exc:
            raise InputError(f"{path}: unreadable NPY file ({exc})") from None
        if a.ndim != 2 or a.shape[1] < 3 or not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
            raise InputError(f"{path}: a tiled run reads NPY arrays of shape (N, 3) numbers, got {a.dtype} {a.shape}")
        for i in range(0, len(a), size):
            yield np.array(a[i : i + size, :3], dtype=np.float64)
    elif kind == "las":
        import laspy

        try:
            with laspy.open(path) as f:
                for p in f.chunk_iterator(size):
                    yield np.column_stack([np.asarray(p.x), np.asarray(p.y), np.asarray(p.z)]).astype(np.float64)
        except Exception as exc:
            raise InputError(f"{path}: unreadable LAS/LAZ file ({exc})") from None
    elif kind == "text":
        from .read_text import parse_chunks

        skip, delim, cols = _text_layout(path)
        try:
            yield from parse_chunks(path, skip, delim, cols, 30 * size)
        except ValueError as exc:
            raise InputError(f"{path}: not a numeric x y z table that can be streamed ({exc})") from None
    else:
        from .read import read_cloud

        a = read_cloud(path)
        for i in range(0, len(a), size):
            yield a[i : i + size]


def _finite(c):
    ok = np.isfinite(c).all(1)
    return (c, 0) if ok.all() else (c[ok], int((~ok).sum()))


@njit(parallel=True, **NUMBA_OPTS)
def _count_cells(x, y, cx, cy, x0, y0, wx, wy, nx, ny, counts, chunks_):
    """Add each point's cell (cells.Cells' rule) to counts (chunks_ x cells, summed by the caller)."""
    n = x.shape[0]
    step = (n + chunks_ - 1) // chunks_
    for c in prange(chunks_):
        for p in range(c * step, min(n, (c + 1) * step)):
            counts[c, cell_of(y[p] - cy, y0, wy, ny) * nx + cell_of(x[p] - cx, x0, wx, nx)] += 1


@njit(parallel=True, **NUMBA_OPTS)
def _slabs(v, c, lines, out):
    """Each coordinate's slab of ``lines`` (grid.slab, centred on c)."""
    for p in prange(v.shape[0]):
        out[p] = slab(v[p] - c, lines)


def survey_file(path, o, memory, tiles, workers):
    """Steps 1 of the module docstring: the whole cloud's Survey and its tiles."""
    meth = METHODS[o.method]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    n, dropped, sample = 0, 0, []
    for c in chunks(path):
        c, d = _finite(c)
        dropped += d
        if len(c):
            lo, hi = np.minimum(lo, c.min(0)), np.maximum(hi, c.max(0))
            n += len(c)
            sample.append(c[:: max(1, len(c) // 20000)])
    if n < 3:
        raise InputError(f"{path}: {n} finite points; a mesh needs at least 3")
    centre = 0.5 * (lo + hi)
    extent = hi - lo
    if not (extent[0] > 0 and extent[1] > 0):
        raise InputError("all points lie on one line (or one point) in XY: nothing to triangulate")
    origin = tuple(float(v) for v in (choose_origin(lo, hi, o.precision) if o.origin is None else o.origin))
    fr = Frame(lo, hi, centre, lo - centre, hi - centre, extent, origin, centre - np.array(origin))
    _refuse_absurd_spread(np.concatenate(sample), lo, hi)
    ncx, ncy = default_cells(extent[:2]) if o.cells is None else _cells(o.cells)
    wx, wy = (fr.hi[0] - fr.lo[0]) / ncx, (fr.hi[1] - fr.lo[1]) / ncy
    occ = np.zeros(ncx * ncy, np.int64)
    for c in chunks(path):
        c, _ = _finite(c)
        k = max(1, min(8, len(c) // 100000))
        part = np.zeros((k, ncx * ncy), np.int64)
        _count_cells(c[:, 0], c[:, 1], centre[0], centre[1], fr.lo[0], fr.lo[1], wx, wy, ncx, ncy, part, k)
        occ += part.sum(0)
    occupied_area = np.count_nonzero(occ) * wx * wy
    spacing = float(np.sqrt(occupied_area / n))
    nsx, nsy = grid_size(fr, o.nseg, o.seg_length, occupied_area, n, check_memory=False)
    gx, gy = start_lines(fr, nsx, nsy, GRID_PAD_SPACINGS * spacing if meth.pins else 0.0)
    sv = Survey(fr, spacing, occupied_area, n, gx, gy)
    # points per grid rectangle, from the cells (each cell's count at its centre): to size the tiles
    cxs = fr.lo[0] + wx * (np.arange(ncx) + 0.5)
    cys = fr.lo[1] + wy * (np.arange(ncy) + 0.5)
    ci = np.clip(np.searchsorted(gx, cxs, "right") - 1, 0, nsx - 1)
    cj = np.clip(np.searchsorted(gy, cys, "right") - 1, 0, nsy - 1)
    per = np.zeros((nsy, nsx), np.int64)
    np.add.at(per, (np.repeat(cj, ncx), np.tile(ci, ncy)), occ)
    cols, rows = plan_tiles(per, tiles, memory, workers)
    return Tiling(sv, cols, rows, n, dropped)


def _cells(cells):
    from .pipeline import _pair

    return _pair(cells, "cells", int)


def _split(counts, k, least):
    """k + 1 grid-line indices cutting the per-column counts into k runs of about equal sums, each
    at least ``least`` columns (the caller makes sure k * least fits)."""
    cum = np.concatenate([[0], np.cumsum(counts)])
    n = len(counts)
    cuts = [0]
    for i in range(1, k):
        j = int(np.searchsorted(cum, cum[-1] * i / k))
        cuts.append(min(max(j, cuts[-1] + least), n - (k - i) * least))
    cuts.append(n)
    return np.array(cuts)


def plan_tiles(per, tiles, memory, workers):
    """Tile lines (grid-line indices along x and y) for ``per`` (points per grid rectangle, rows x
    columns): NXxNY as asked, or (AUTO) the fewest tiles whose largest fits the memory budget with
    ``workers`` tiles meshed at once. Every tile is at least 2 * SEAM_STRIP_CELLS rectangles wide."""
    nsy, nsx = per.shape
    least = 2 * SEAM_STRIP_CELLS  # narrower, a tile would be mostly its seams' strips
    most_x, most_y = max(1, nsx // least), max(1, nsy // least)
    if tiles is not None:
        nx, ny = tiles
        if nx > most_x or ny > most_y:
            raise ParameterError(
                f"--tiles {nx}x{ny} on a {nsx}x{nsy} grid: a tile must span at least {2 * SEAM_STRIP_CELLS} "
                f"grid rectangles each way (at most {most_x}x{most_y} tiles); use fewer tiles or a finer --nseg"
            )
        return _split(per.sum(0), nx, least), _split(per.sum(1), ny, least)
    budget = (memory or 4 * 2**30) / max(1, workers) - TILE_WORKER_BYTES
    cap = max(1.0, budget / TILE_BYTES_PER_POINT)  # points a tile may hold
    total = per.sum()
    k = max(1, math.ceil(total / cap))
    while True:
        aspect = nsx / nsy
        nx = min(most_x, max(1, round(math.sqrt(k * aspect))))
        ny = min(most_y, max(1, math.ceil(k / nx)))
        cols, rows = _split(per.sum(0), nx, least), _split(per.sum(1), ny, least)
        biggest = max(per[rows[b] : rows[b + 1], cols[a] : cols[a + 1]].sum() for a in range(nx) for b in range(ny))
        if biggest <= cap:
            return cols, rows
        if nx == most_x and ny == most_y:
            raise ParameterError(
                f"the memory budget holds about {cap:,.0f} points a tile and the {nsx}x{nsy} grid cannot be cut "
                f"finer than {nx}x{ny} tiles ({biggest:,} points in the largest): raise --memory or --nseg"
            )
        k = max(k + 1, int(k * 1.25))


# ---------------------------------------------------------------- bucketing


class Parts(NamedTuple):
    """Where each part's points were written: tiles[b][a], vertical[k], horizontal[k] (file paths)."""

    tiles: list
    vertical: list
    horizontal: list


def bucket(path, tiling, folder):
    """Step 2: every finite point appended (raw float64 x, y, z) to its tile's file and to the file of
    each seam strip it lies in."""
    sv, cols, rows = tiling.survey, tiling.cols, tiling.rows
    nx, ny = len(cols) - 1, len(rows) - 1
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    w = SEAM_STRIP_CELLS
    tcol = np.repeat(np.arange(nx), np.diff(cols))  # grid column -> tile column
    trow = np.repeat(np.arange(ny), np.diff(rows))
    names = Parts(
        [[os.path.join(folder, f"tile_{a}_{b}.bin") for a in range(nx)] for b in range(ny)],
        [os.path.join(folder, f"vseam_{k}.bin") for k in range(1, nx)],
        [os.path.join(folder, f"hseam_{k}.bin") for k in range(1, ny)],
    )
    files = {}

    def out(name):
        if name not in files:
            files[name] = open(name, "wb")  # noqa: SIM115 (closed below, all at once)
        return files[name]

    try:
        for c in chunks(path):
            c, _ = _finite(c)
            if not len(c):
                continue
            i = np.empty(len(c), np.int64)
            j = np.empty(len(c), np.int64)
            _slabs(c[:, 0], sv.frame.centre[0], sv.gx, i)
            _slabs(c[:, 1], sv.frame.centre[1], sv.gy, j)
            tile = trow[j] * nx + tcol[i]
            order = np.argsort(tile, kind="stable")
            bounds = np.searchsorted(tile[order], np.arange(nx * ny + 1))
            for t in range(nx * ny):
                if bounds[t + 1] > bounds[t]:
                    out(names.tiles[t // nx][t % nx]).write(c[order[bounds[t] : bounds[t + 1]]].tobytes())
            for k in range(1, nx):
                sel = (i >= max(0, cols[k] - w)) & (i < min(nsx, cols[k] + w))
                if sel.any():
                    out(names.vertical[k - 1]).write(c[sel].tobytes())
            for k in range(1, ny):
                sel = (j >= max(0, rows[k] - w)) & (j < min(nsy, rows[k] + w))
                if sel.any():
                    out(names.horizontal[k - 1]).write(c[sel].tobytes())
    finally:
        for f in files.values():
            f.close()
    return names


def _load(name):
    if not os.path.exists(name):
        return np.empty((0, 3))
    return np.fromfile(name, dtype=np.float64).reshape(-1, 3)


# ---------------------------------------------------------------- the parts (run on the workers)

NAN = float("nan")


def mesh_strip(name, sv, o, lo, hi, axis, line, pins):
    """Step 3: a seam's strip (grid lines lo..hi across the seam at grid line ``line`` of ``axis``)
    meshed by our method without the optimise stage; returns its vertices on the seam line
    (centred x, y, z). An empty strip has no seam vertices."""
    cloud = _load(name)
    if len(cloud) < 3:
        return np.empty((0, 3))
    meth = dataclasses.replace(METHODS[o.method], optimise=())
    if axis == 0:
        part = sv._replace(gx=sv.gx[lo : hi + 1])
        lines = (sv.gx[line], NAN, NAN, NAN)
    else:
        part = sv._replace(gy=sv.gy[lo : hi + 1])
        lines = (NAN, NAN, sv.gy[line], NAN)
    try:
        r = _run(cloud, 0, o, None, part=part, seams=Seams(lines, pins, False), meth=meth)
    except InputError:  # too few points to mesh: nothing on both sides to agree on
        return np.empty((0, 3))
    return r.seam


def mesh_tile(name, sv, o, ix, iy, lines, xyz):
    """Step 4: one tile (grid lines ix[0]..ix[1], iy[0]..iy[1]) with its seam vertices pinned and its
    seams locked; returns its Triangulation (None when it holds no point)."""
    cloud = _load(name)
    if len(cloud) < 3:
        return None
    part = sv._replace(gx=sv.gx[ix[0] : ix[1] + 1], gy=sv.gy[iy[0] : iy[1] + 1])
    try:
        return _run(cloud, 0, o, None, part=part, seams=Seams(lines, xyz, True))
    except InputError as exc:
        if "no triangle" in str(exc):
            return None  # a tile of a few stray points: nothing to mesh there
        raise


# ---------------------------------------------------------------- coordinating


def _client(scheduler, workers, processes):
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    # the memory budget is kept by the tile sizes: Dask's own limit would restart a busy worker
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=processes,
        memory_limit=0,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def _on_line(xyz, axis, lo, hi):
    """The seam vertices of a line within [lo, hi] along it."""
    if len(xyz) == 0:
        return xyz
    v = xyz[:, 1 - axis]
    return xyz[(v >= lo) & (v <= hi)]


def triangulate_tiled(
    path, o, tiles=None, memory=None, scheduler=None, workers=None, processes=True, progress=None, folder=None
):
    """Mesh the cloud at ``path`` in tiles on Dask (see the module docstring); returns a Triangulation
    whose stats cover the whole cloud (``stats.tiles`` lists each tile's)."""
    t0 = time.perf_counter()
    workers = workers or os.cpu_count() or 1
    seconds = {}
    tiling = survey_file(path, o, memory, tiles, workers)
    sv, cols, rows = tiling.survey, tiling.cols, tiling.rows
    nx, ny = len(cols) - 1, len(rows) - 1
    seconds["survey"] = time.perf_counter() - t0
    if progress:
        progress("tiles", tiles=(nx, ny), points=tiling.points)
    folder = tempfile.mkdtemp(prefix="scanmesh-tiles-", dir=folder)
    try:
        t = time.perf_counter()
        names = bucket(path, tiling, folder)
        seconds["bucket"] = time.perf_counter() - t
        t = time.perf_counter()
        client, cluster = _client(scheduler, workers, processes)
        try:
            results = _mesh_parts(client, names, sv, o, cols, rows)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        seconds["mesh"] = time.perf_counter() - t
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    t = time.perf_counter()
    result = merge(results, tiling, o, seconds)
    seconds["merge"] = time.perf_counter() - t
    result.stats.stage_seconds = dict(seconds)
    result.stats.seconds = time.perf_counter() - t0
    return result


def _mesh_parts(client, names, sv, o, cols, rows):
    nx, ny = len(cols) - 1, len(rows) - 1
    w = SEAM_STRIP_CELLS
    nsx, nsy = len(sv.gx) - 1, len(sv.gy) - 1
    none = np.empty((0, 3))
    vfut = [
        client.submit(
            mesh_strip,
            names.vertical[k - 1],
            sv,
            o,
            max(0, cols[k] - w),
            min(nsx, cols[k] + w),
            0,
            cols[k],
            none,
            pure=False,
        )
        for k in range(1, nx)
    ]
    vseam = client.gather(vfut)
    hfut = []
    for k in range(1, ny):
        y = sv.gy[rows[k]]
        pins = [s[s[:, 1] == y] for s in vseam if len(s)]
        pins = np.concatenate(pins) if pins else none
        hfut.append(
            client.submit(
                mesh_strip,
                names.horizontal[k - 1],
                sv,
                o,
                max(0, rows[k] - w),
                min(nsy, rows[k] + w),
                1,
                rows[k],
                pins,
                pure=False,
            )
        )
    hseam = client.gather(hfut)
    tfut = []
    for b in range(ny):
        for a in range(nx):
            ix, iy = (cols[a], cols[a + 1]), (rows[b], rows[b + 1])
            x0, x1, y0, y1 = sv.gx[ix[0]], sv.gx[ix[1]], sv.gy[iy[0]], sv.gy[iy[1]]
            lines = (x0 if a > 0 else NAN, x1 if a < nx - 1 else NAN, y0 if b > 0 else NAN, y1 if b < ny - 1 else NAN)
            xyz = []
            if a > 0:
                xyz.append(_on_line(vseam[a - 1], 0, y0, y1))
            if a < nx - 1:
                xyz.append(_on_line(vseam[a], 0, y0, y1))
            if b > 0:
                xyz.append(_on_line(hseam[b - 1], 1, x0, x1))
            if b < ny - 1:
                xyz.append(_on_line(hseam[b], 1, x0, x1))
            xyz = np.unique(np.concatenate(xyz), axis=0) if xyz else none
            tfut.append(client.submit(mesh_tile, names.tiles[b][a], sv, o, ix, iy, lines, xyz, pure=False))
    return client.gather(tfut)


def merge(results, tiling, o, seconds):
    """Step 5: one Triangulation of the tiles, the equal vertices welded (in sorted order: the same
    input gives the same bytes)."""
    parts = [r for r in results if r is not None]
    if not parts:
        raise InputError("no tile holds 3 points off one line: nothing to triangulate")
    verts = np.concatenate([r.vertices for r in parts])
    offset = np.cumsum([0] + [len(r.vertices) for r in parts])
    tris = np.concatenate([r.triangles + offset[i] for i, r in enumerate(parts)])
    vertices, inverse = np.unique(verts, axis=0, return_inverse=True)
    triangles = inverse.reshape(-1)[tris]
    st = [r.stats for r in parts]
    s = dataclasses.replace(st[0])
    s.points = tiling.points
    s.points_dropped_nonfinite = tiling.dropped
    for name in (
        "points_covered",
        "quality_filtered",
        "unreachable_triangles",
        "unreachable_points",
        "non_height_field_points",
        "outlier_points",
        "named_points_removed",
        "pinned_points",
        "collapsed_edges",
        "flipped_edges",
        "height_moves",
        "regular_triangles",
        "splits_refused",
    ):
        setattr(s, name, int(sum(getattr(x, name) for x in st)))
    for name in ("error", "ratio_height_max", "unreachable_max_error", "named_max_error", "noise_rms"):
        setattr(s, name, float(max(getattr(x, name) for x in st)))
    s.supported_precision = float(max(x.supported_precision for x in st))
    s.precision_below_noise = any(x.precision_below_noise for x in st)
    s.triangle_cap_reached = any(x.triangle_cap_reached for x in st)
    s.points_uncovered = s.points - s.points_covered
    s.covered_fraction = s.points_covered / s.points
    s.triangles, s.vertices = len(triangles), len(vertices)
    s.precision_met = bool(
        all(x.error <= x.precision for x in st) and s.covered_fraction >= stats_mod.MIN_COVERED_FRACTION
    )
    s.splits = {k: int(sum(x.splits.get(k, 0) for x in st)) for k in st[0].splits}
    s.rounds = []
    s.bbox_min = [float(v) for v in tiling.survey.frame.pmin]
    s.bbox_max = [float(v) for v in tiling.survey.frame.pmax]
    s.point_spacing = tiling.survey.spacing
    s.holes_opened = s.gaps_meshed = s.gap_widest = s.trimmed_triangles = None
    s.parameters = dict(st[0].parameters, nseg=[len(tiling.survey.gx) - 1, len(tiling.survey.gy) - 1])
    s.tiles = [
        dict(tile=i, points=x.points, triangles=x.triangles, error=x.error, seconds=round(x.seconds, 3))
        for i, x in enumerate(st)
    ]
    return Triangulation(vertices, triangles.reshape(-1, 3), s)


def tiled_options(**kw):
    """Options for triangulate_tiled from triangulate's keywords (the rest at their defaults)."""
    base = dict(
        precision=0.05,
        cells=None,
        nseg=None,
        seg_length=None,
        area_min=0.05,
        percent_subd=0.30,
        ratio_height=10.0,
        origin=None,
        regular=False,
        method="ours",
        min_hole=None,
        remove_non_height_field=False,
        remove_outliers=False,
    )
    unknown = set(kw) - set(base)
    if unknown:
        raise ParameterError(f"a tiled run does not take {', '.join(sorted(unknown))}")
    base.update(kw)
    if base["method"] != "ours":
        raise ParameterError("--tiles meshes with our method only (the paper's has no seams to keep)")
    return Options(**base)
