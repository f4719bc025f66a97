"""The seams of a tiled run (tiles/): the lines a part's mesh must keep, the vertices pinned on them
before refinement, and a strip's answer (its vertices on its seam line)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .core.tolerances import SEAM_SEAT_SPLITS
from .errors import InputError
from .stages.moves.base import on_seam_lines, scratch
from .stages.moves.split import pin_on_outline


class Seams(NamedTuple):
    """A part of a tiled run (tiles/): its seam lines (centred x0, x1, y0, y1; NaN where none),
    the vertices pinned before refinement (centred x, y, z), and ``lock``: a tile, whose seams
    were decided before it (no vertex is added on them), or a seam's own strip (False), which
    decides its seam: no triangle crosses the line and the vertices on it are its answer."""

    lines: tuple
    xyz: np.ndarray
    lock: bool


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
