"""Stage: condition. Make a real scan a height field along +Z before the cells.

Each step returns the kept points and how many it removed, so the CLI can
report every one.  Only non-finite rows are dropped by default (in
``pipeline.triangulate``); the rest are asked for.
"""

import numpy as np

from .errors import ParameterError

# --up: the rotation taking the named axis to +Z (right-handed, det +1)
UP_AXES = {
    "+z": lambda p: p,
    "-z": lambda p: np.column_stack([p[:, 0], -p[:, 1], -p[:, 2]]),
    "+y": lambda p: np.column_stack([p[:, 0], -p[:, 2], p[:, 1]]),
    "-y": lambda p: np.column_stack([p[:, 0], p[:, 2], -p[:, 1]]),
    "+x": lambda p: np.column_stack([-p[:, 2], p[:, 1], p[:, 0]]),
    "-x": lambda p: np.column_stack([p[:, 2], p[:, 1], -p[:, 0]]),
}

# statistical outlier filter (as PDAL's filters.outlier, method statistical)
OUTLIER_NEIGHBOURS = 8
OUTLIER_MULTIPLIER = 2.0

# --top-surface: XY cells this many mean point spacings wide; a point is kept
# when it lies within TOP_TOLERANCE_CELLS cell widths below its cell's highest
# point (slopes up to atan(2), 63 degrees, keep all their points)
TOP_CELL_SPACINGS = 3.0  # ~9 points a cell: a cell with no point of the top surface is rare (e^-9)
TOP_TOLERANCE_CELLS = 2.0


def to_up(points, up):
    """Rotate the cloud so the tool axis ``up`` ("+z", "-z", "+y", ...) becomes +Z."""
    key = str(up).lower().replace(" ", "")
    if key in ("z", "x", "y"):
        key = "+" + key
    if key not in UP_AXES:
        raise ParameterError(f"--up must be one of {', '.join(UP_AXES)}, got {up!r}")
    return np.ascontiguousarray(UP_AXES[key](np.asarray(points, dtype=np.float64)))


def drop_nonfinite(points):
    keep = np.isfinite(points).all(axis=1)
    return points[keep], int((~keep).sum())


def collapse_duplicates(points):
    """Keep one of each exactly repeated (x, y, z), in first-seen order."""
    _, first = np.unique(points, axis=0, return_index=True)
    first.sort()
    return points[first], int(len(points) - len(first))


def remove_outliers(points, k=OUTLIER_NEIGHBOURS, multiplier=OUTLIER_MULTIPLIER):
    """Drop points whose mean distance to their k nearest neighbours exceeds
    the mean of that over the cloud by ``multiplier`` standard deviations."""
    from scipy.spatial import cKDTree

    if len(points) <= k:
        return points, 0
    d, _ = cKDTree(points).query(points, k=k + 1, workers=-1)
    mean = d[:, 1:].mean(axis=1)
    keep = mean <= mean.mean() + multiplier * mean.std()
    return points[keep], int((~keep).sum())


def top_surface(points):
    """Keep the points seen from +Z: drop vertical walls and undercuts.

    Points are bucketed in XY cells of TOP_CELL_SPACINGS mean spacings; a
    point is hidden when it lies more than TOP_TOLERANCE_CELLS cell widths
    below the highest point of its cell.
    """
    xy = points[:, :2]
    lo = xy.min(axis=0)
    ext = np.maximum(xy.max(axis=0) - lo, 1e-300)
    spacing = np.sqrt(ext[0] * ext[1] / len(points))
    cell = TOP_CELL_SPACINGS * spacing
    nx = int(np.ceil(ext[0] / cell)) + 1
    ij = np.floor((xy - lo) / cell).astype(np.int64)
    key = ij[:, 1] * nx + ij[:, 0]
    order = np.argsort(key, kind="stable")
    k = key[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    top = np.maximum.reduceat(points[order, 2], starts)
    cell_top = np.repeat(top, np.diff(np.r_[starts, len(k)]))
    keep = np.empty(len(points), bool)
    keep[order] = points[order, 2] >= cell_top - TOP_TOLERANCE_CELLS * cell
    return points[keep], int((~keep).sum())
