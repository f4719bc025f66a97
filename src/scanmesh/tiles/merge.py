"""Step 5 of a tiled run: the tiles' vertices welded where they are equal (the seams' are, bit for
bit), their figures summed into one Stats."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..api import Triangulation
from ..core import tolerances
from ..errors import InputError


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
        "vertices_over",  # a seam vertex is measured by both its tiles
        "vertices_measured",
        "vertices_outside",
        "vertices_clamped",
        "guard_pins",
    ):
        setattr(s, name, int(sum(getattr(x, name) for x in st)))
    for name in (
        "error",
        "ratio_height_max",
        "unreachable_max_error",
        "named_max_error",
        "noise_rms",
        "max_vertex_error",
        "vertex_outside_excess",
    ):
        setattr(s, name, float(max(getattr(x, name) for x in st)))
    s.supported_precision = float(max(x.supported_precision for x in st))
    s.precision_below_noise = any(x.precision_below_noise for x in st)
    s.triangle_cap_reached = any(x.triangle_cap_reached for x in st)
    s.points_uncovered = s.points - s.points_covered
    s.covered_fraction = s.points_covered / s.points
    s.triangles, s.vertices = len(triangles), len(vertices)
    s.precision_met = bool(
        all(x.error <= x.precision and x.vertices_over == 0 for x in st)
        and s.covered_fraction >= tolerances.MIN_COVERED_FRACTION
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
