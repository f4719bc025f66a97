"""Stage: condition. Make a real scan a height field along +Z before the cells.

Each step returns the kept points and how many it removed, so every one is
reported.  ``apply`` runs the steps the options ask for (only non-finite rows
go by default); ``name_points`` is refinement's test of the points no height
field can hold.
"""

from __future__ import annotations

import numpy as np

from ..core.tolerances import (
    MAX_HEIGHT_FIELD_SLOPE,
    OUTLIER_MULTIPLIER,
    OUTLIER_NEIGHBOURS,
    OUTLIER_PRECISIONS,
    OUTLIER_RELIEF,
    OUTLIER_SIGMAS,
    TOP_CELL_SPACINGS,
    TOP_TOLERANCE_CELLS,
)
from ..io.axes import to_up


def apply(cloud, o, nonfinite=None, gone=None):
    """The conditioning the options ``o`` ask for, in order: the tool axis to +Z, non-finite rows out
    (unless the caller already dropped them: ``nonfinite``, how many), repeated points, statistical
    outliers, the points hidden from the tool axis and the lower of each same-XY pair (with a
    precision known). Returns (cloud, points removed per step); ``gone``, a list, receives the rows
    the last three took out (in the +Z frame: what ``check --exclude`` leaves out)."""
    removed = {}
    cloud = to_up(cloud, o.up)
    if nonfinite is None:
        cloud, removed["nonfinite"] = drop_nonfinite(cloud)
    else:
        removed["nonfinite"] = nonfinite
    if o.dedupe:
        cloud, removed["duplicates"] = collapse_duplicates(cloud)
    steps = [("outliers", keep_inliers)] if o.outlier_filter else []
    if o.top_surface:
        steps.append(("hidden", keep_top_surface))
        if o.precision is not None:
            steps.append(("same_xy", lambda c: keep_higher_xy(c, o.precision)))
    for name, keep_of in steps:
        keep = keep_of(cloud)
        removed[name] = int((~keep).sum())
        if gone is not None and removed[name]:
            gone.append(cloud[~keep])
        cloud = cloud[keep] if removed[name] else cloud
    return cloud, removed


def drop_nonfinite(points):
    """The rows with finite x, y, z, and how many went (the cloud itself, uncopied, when all are)."""
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(points.sum()):  # one cheap pass: a mask and a copy of the cloud only when needed
            return points, 0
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
    keep = keep_inliers(points, k, multiplier)
    return points[keep], int((~keep).sum())


def keep_inliers(points, k=OUTLIER_NEIGHBOURS, multiplier=OUTLIER_MULTIPLIER):
    from scipy.spatial import cKDTree

    if len(points) <= k:
        return np.ones(len(points), bool)
    d, _ = cKDTree(points).query(points, k=k + 1, workers=-1)
    mean = d[:, 1:].mean(axis=1)
    return mean <= mean.mean() + multiplier * mean.std()


def top_surface(points):
    """Keep the points seen from +Z: drop vertical walls and undercuts.

    Points are bucketed in XY cells of TOP_CELL_SPACINGS mean spacings; a
    point is hidden when it lies more than TOP_TOLERANCE_CELLS cell widths
    below the highest point of its cell.
    """
    keep = keep_top_surface(points)
    return points[keep], int((~keep).sum())


def keep_top_surface(points):
    xy = points[:, :2]
    lo = xy.min(axis=0)
    ext = xy.max(axis=0) - lo
    # points on one line in XY (or at one XY) have no area: space them along the line instead
    spacing = max(np.sqrt(ext[0] * ext[1] / len(points)), max(ext[0], ext[1]) / len(points))
    if not spacing > 0:  # one XY position: the top point is the top surface
        return points[:, 2] == points[:, 2].max()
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
    return keep


def drop_same_xy(points, precision):
    """Drop the lower point of every pair at (nearly) the same XY whose z differ by more than 2 * precision
    (and by more than MAX_HEIGHT_FIELD_SLOPE times their XY distance, unless they are closer than the
    mesher's resolution: the same rule as ``name_points``).

    No height field holds both within the precision (a wall, an overhang,
    coordinates rounded to float32); seen from the tool axis the upper one is
    the surface.  "Nearly" is SAME_XY_SPACINGS mean point spacings (over the
    XY bounding box), the mesher's own test.  ``--top-surface`` runs this
    after ``top_surface`` when a precision is known, in triangulate and
    check alike, so both read the same cloud.
    """
    keep = keep_higher_xy(points, precision)
    return points[keep], int((~keep).sum())


def keep_higher_xy(points, precision):
    from scipy.spatial import cKDTree

    from ..core.tolerances import AREA_FLOOR_REL, PIN_SNAP_FLOORS, SAME_XY_SPACINGS

    if len(points) < 2:
        return np.ones(len(points), bool)
    ext = points[:, :2].max(axis=0) - points[:, :2].min(axis=0)
    r = SAME_XY_SPACINGS * np.sqrt(max(ext[0] * ext[1], 0.0) / len(points))
    r_pin = PIN_SNAP_FLOORS * np.sqrt(AREA_FLOOR_REL * max(ext[0] * ext[1], 0.0))  # the mesher's resolution
    r = max(r, r_pin)
    pairs = cKDTree(points[:, :2]).query_pairs(r, output_type="ndarray") if r > 0 else np.empty((0, 2), int)
    exact = _same_xy_groups(points)
    pairs = np.concatenate([pairs.reshape(-1, 2), exact]) if len(exact) else pairs.reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    dz = np.abs(points[i, 2] - points[j, 2])
    d = np.hypot(*(points[i, :2] - points[j, :2]).T)
    far = (dz > 2.0 * precision) & ((dz > MAX_HEIGHT_FIELD_SLOPE * d) | (d <= r_pin))
    lower = np.where(points[i, 2] < points[j, 2], i, j)[far]
    keep = np.ones(len(points), bool)
    keep[lower] = False
    return keep


def _same_xy_groups(points):
    """Pairs (each point, the highest point of its exact-XY group) where a group has several points."""
    order = np.lexsort((points[:, 2], points[:, 1], points[:, 0]))
    xy = points[order, :2]
    new = np.r_[True, (xy[1:] != xy[:-1]).any(axis=1)]
    group = np.cumsum(new) - 1
    last = np.r_[np.flatnonzero(new)[1:] - 1, len(order) - 1]  # the highest z of each group (sorted by z last)
    top = order[last[group]]
    mine = order != top
    return np.column_stack([order[mine], top[mine]])


# what name_points says of a point
KEPT, NON_HEIGHT_FIELD, OUTLIER = 0, 1, 2


def name_points(cand, cand_index, local, local_index, precision, r_same_xy, r_pin, k, relief):
    """Which candidate points no height field within ``precision`` can hold.

    ``cand`` (C, 3) are the points refinement would pin next (rows
    ``cand_index`` of the mesh's points), ``local`` (L, 3) the points around
    them (rows ``local_index``).  A candidate is

    - NON_HEIGHT_FIELD when another point lies more than twice the precision
      away in z, within ``r_same_xy`` in XY and steeper than
      MAX_HEIGHT_FIELD_SLOPE from it (a wall, an overhang, rounded
      coordinates), or within ``r_pin`` (closer than two vertices may be):
      no surface z = f(x, y) of ours passes within the precision of both;
    - OUTLIER when it lies far off the plane of its ``k`` nearest neighbours:
      more than OUTLIER_SIGMAS times their own scatter about that plane and
      more than OUTLIER_PRECISIONS precisions and more than OUTLIER_RELIEF of
      the cloud's ``relief`` (its z range): a spike no scan of a surface makes;
    - KEPT otherwise.

    Returns (kind, pin_z): the int8 codes, and the height to pin a kept
    candidate at: the middle of the z range of the points within ``r_pin``
    (closer than any two vertices may be, so one vertex serves them all),
    its own z when it is alone there.
    """
    from .near import nearest

    kind = np.zeros(len(cand), np.int8)
    pin_z = cand[:, 2].copy()
    if len(cand) == 0 or len(local) < 2:
        return kind, pin_z
    kk = min(k + 1, len(local))
    dist, nbr = nearest(local[:, 0], local[:, 1], cand[:, 0], cand[:, 1], kk)
    other = local_index[nbr] != cand_index[:, None]
    dz = np.abs(local[nbr, 2] - cand[:, 2:3])
    same = other & (dist <= r_same_xy)
    apart = dz > 2.0 * precision
    # a wall, or a pair closer than one vertex can resolve (r_pin), whatever its slope
    wall = (same & apart & (dz > MAX_HEIGHT_FIELD_SLOPE * dist)) | (other & (dist <= r_pin) & apart)
    kind[wall.any(axis=1)] = NON_HEIGHT_FIELD
    # pooled: data points only (local_index >= 0; pinned vertices come in as -1 - v)
    zs = np.where(other & (dist <= r_pin) & (local_index[nbr] >= 0), local[nbr, 2], cand[:, 2:3])
    pin_z = 0.5 * (zs.min(axis=1) + zs.max(axis=1))
    if kk >= 5:
        spike = _spikes(cand, local, nbr, other, precision, relief)
        kind[spike & (kind == KEPT)] = OUTLIER
    return kind, pin_z


def _spikes(cand, local, nbr, other, precision, relief):
    """Which candidates lie far off the least-squares plane of their neighbours ``nbr`` (the candidate
    itself left out: ``other``), in coordinates centred on the candidate."""
    w = other.astype(np.float64)
    dx = local[nbr, 0] - cand[:, 0:1]
    dy = local[nbr, 1] - cand[:, 1:2]
    z = local[nbr, 2] - cand[:, 2:3]
    basis = np.stack([np.ones_like(dx), dx, dy], axis=2) * w[:, :, None]
    ata = np.einsum("nki,nkj->nij", basis, basis) + 1e-12 * np.eye(3)
    atb = np.einsum("nki,nk->ni", basis, z * w)
    ok = np.linalg.cond(ata) < 1e12
    coef = np.zeros((len(cand), 3))
    coef[ok] = np.linalg.solve(ata[ok], atb[ok][:, :, None])[:, :, 0]
    resid = (z - np.einsum("nki,ni->nk", basis, coef)) * w
    dof = np.maximum(w.sum(axis=1) - 3.0, 1.0)
    scatter = np.sqrt((resid**2).sum(axis=1) / dof)
    off = np.abs(coef[:, 0])  # the candidate sits at (0, 0): its offset from the plane
    # ... and beyond all of them in z by as much: a spike stands out of its neighbours (the plane
    # of a sparse cloud's few neighbours can miss a peak or a point between them by far)
    zn = np.where(other, z, np.nan)
    beyond = np.fmax(-np.nanmax(zn, axis=1), np.nanmin(zn, axis=1))  # z is relative to the candidate
    return (
        ok
        & (off > OUTLIER_SIGMAS * scatter)
        & (np.fmin(off, beyond) > OUTLIER_PRECISIONS * precision)
        & (np.fmin(off, beyond) > OUTLIER_RELIEF * relief)
    )
