"""The Python API: ``triangulate`` (a cloud and options in, a ``Triangulation`` out)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .budget import within_budget
from .errors import InputError
from .options import DEFAULTS, Options, Pair
from .pipeline import run
from .result import Triangulation
from .stages import condition


def as_cloud(points):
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


def triangulate(
    points: ArrayLike,
    precision: float | None = DEFAULTS.precision,
    *,
    cells: Pair | None = DEFAULTS.cells,
    nseg: Pair | None = DEFAULTS.nseg,
    seg_length: float | Pair | None = DEFAULTS.seg_length,
    area_min: float = DEFAULTS.area_min,
    percent_subd: float = DEFAULTS.percent_subd,
    ratio_height: float = DEFAULTS.ratio_height,
    origin: tuple[float, float, float] | None = DEFAULTS.origin,
    regular: bool = DEFAULTS.regular,
    method: str = DEFAULTS.method,
    min_hole: float | None = DEFAULTS.min_hole,
    remove_non_height_field: bool = DEFAULTS.remove_non_height_field,
    remove_outliers: bool = DEFAULTS.remove_outliers,
    max_triangles: int | None = DEFAULTS.max_triangles,
    below_noise: bool = DEFAULTS.below_noise,
    up: str = DEFAULTS.up,
    dedupe: bool = DEFAULTS.dedupe,
    outlier_filter: bool = DEFAULTS.outlier_filter,
    top_surface: bool = DEFAULTS.top_surface,
    raster: tuple[float, float] | None = DEFAULTS.raster,
    progress: Callable[..., None] | None = None,
) -> Triangulation:
    """Triangulate a height-field point cloud so every covered point is within ``precision``.

    ``points`` is an (N, 3) array (x, y, z), Z the tool axis unless ``up``
    says otherwise; non-finite rows are dropped and counted.  ``precision``
    is the largest allowed vertical distance between a covered point and the
    mesh.  The keywords are the fields of :class:`scanmesh.Options` (its
    docstring says what each does); ``progress`` is called as
    ``progress(stage, **info)``, stage "noise" before meshing with
    ``supported_precision``.
    """
    o = Options(
        precision=None if precision is None else float(precision),
        cells=cells,
        nseg=nseg,
        seg_length=seg_length,
        area_min=area_min,
        percent_subd=percent_subd,
        ratio_height=ratio_height,
        origin=origin,
        regular=regular,
        method=method,
        min_hole=min_hole,
        max_triangles=max_triangles,
        below_noise=below_noise,
        remove_non_height_field=remove_non_height_field,
        remove_outliers=remove_outliers,
        up=up,
        dedupe=dedupe,
        outlier_filter=outlier_filter,
        top_surface=top_surface,
        raster=raster,
    )
    return triangulate_with(points, o.check(), progress)


def triangulate_with(points: ArrayLike, o: Options, progress=None) -> Triangulation:
    """``triangulate`` with its options as one checked Options: conditioning, then one run (or the
    runs of a triangle budget's search)."""
    t0 = time.perf_counter()
    cloud, dropped = as_cloud(points)
    gone = []
    cloud, removed = condition.apply(cloud, o, nonfinite=dropped, gone=gone)
    if len(cloud) < 3:
        raise InputError(f"need at least 3 usable points, got {len(cloud)} after conditioning")
    seconds = time.perf_counter() - t0
    if o.max_triangles is None:
        result = run(cloud, dropped, o, progress)
    else:
        result = within_budget(cloud, dropped, o.meshing(), o.precision, int(o.max_triangles), progress)
    st = result.stats
    st.stage_seconds = {"condition": seconds, **st.stage_seconds}
    st.seconds += seconds
    st.points_removed = dict(removed, named_by_mesher=st.named_points_removed)
    if gone:  # the conditioning's rows too: check --exclude leaves out every point the mesh skipped
        result.removed_points = np.concatenate([result.removed_points, *gone])
    return result
