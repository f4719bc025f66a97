"""What a run returns: the mesh as arrays, its figures, and its STL."""

from __future__ import annotations

import os

import numpy as np

from . import stats
from .io.stl import write_stl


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
