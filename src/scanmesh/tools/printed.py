"""A mesh at print size (--print-size, --z-scale): a vertical exaggeration, then a local frame a
slicer takes as it is: XY centred on 0, the base (or the lowest vertex) at z = 0, millimetres."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..io.conventions import METRES, unit_label


def parse_print_size(text):
    """'150' (the longer side) or '150x100' (both, the aspect kept) in millimetres -> (w, d or None)."""
    if text is None:
        return None
    parts = str(text).lower().split("x")
    try:
        sizes = [float(p) for p in parts]
    except ValueError:
        sizes = []
    if len(sizes) not in (1, 2) or not all(math.isfinite(v) and 0 < v <= 1e5 for v in sizes):
        raise ParameterError(f"--print-size must be W or WxD in millimetres (up to 100 m), got {text!r}")
    return (sizes[0], sizes[1] if len(sizes) == 2 else None)


def check_z_scale(z_scale):
    if z_scale is not None and not (math.isfinite(z_scale) and 0 < z_scale <= 1e4):
        raise ParameterError(f"--z-scale must be a positive factor (up to 10,000), got {z_scale}")


def exaggerated(vertices, origin, z_scale):
    """The vertices in the cloud's frame (origin added back), z stretched by ``z_scale`` above the
    lowest vertex."""
    v = np.asarray(vertices, np.float64) + np.asarray(origin, np.float64)
    if z_scale is not None:
        low = v[:, 2].min()
        v[:, 2] = low + (v[:, 2] - low) * z_scale
    return v


def on_the_bed(vertices, units, print_size, z_scale, bottom):
    """(vertices in millimetres, XY centred, ``bottom`` (the base, or the lowest vertex) at z = 0;
    the figures the JSON and summary give: ground units per millimetre, the size, the z scale)."""
    xy = vertices[:, :2]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    mm = METRES.get(unit_label(units), 1.0) / METRES["mm"]  # millimetres per ground unit, life size
    if print_size is not None:
        w, d = print_size
        ex, ey = hi - lo
        mm = w / max(ex, ey) if d is None else min(w / ex, d / ey)
    out = np.empty_like(vertices)
    out[:, :2] = (xy - 0.5 * (lo + hi)) * mm
    out[:, 2] = (vertices[:, 2] - bottom) * mm
    size = out.max(axis=0) - out.min(axis=0)
    figures = dict(
        ground_units_per_mm=1.0 / mm,
        ground_unit=unit_label(units),
        size_mm=[float(c) for c in size],
        z_scale=1.0 if z_scale is None else float(z_scale),
    )
    return out, figures
