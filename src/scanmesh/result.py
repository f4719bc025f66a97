"""What a run returns: the mesh as arrays, its figures, and its files (every format, surface or solid)."""

from __future__ import annotations

import os

import numpy as np

from . import stats


class Triangulation:
    """Result of :func:`triangulate`.

    Attributes
    ----------
    vertices : (V, 3) float64 array
        Vertex coordinates as written to the STL (float32-exact values,
        relative to ``stats.origin``).
    triangles : (T, 3) int64 array
        Vertex indices of each facet, counter-clockwise seen from +Z.
    removed_points : (R, 3) float64 array
        The points refinement named and left out of the error on request
        (``remove_non_height_field``, ``remove_outliers``), and those the
        conditioning took out (``top_surface``: hidden and same-XY;
        ``outlier_filter``), in the cloud's frame turned to +Z: what
        ``scanmesh check --exclude`` leaves out.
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
        self.removed_points = np.empty((0, 3))  # the named points left out on request (check --exclude)

    def facets(self) -> np.ndarray:
        """(T, 3, 3) float64 facet corners in the cloud's frame (the origin added back)."""
        return self.vertices[self.triangles] + np.asarray(self.stats.origin, dtype=np.float64)

    def to_stl(self, path: str | os.PathLike, ascii: bool = False, units: str | None = None) -> None:
        """Write the STL; ``units`` is the cloud's unit for the header (default mm)."""
        self.write(path, "stl", ascii=ascii, units=units)

    def write(
        self,
        path: str | os.PathLike,
        fmt: str | None = None,
        *,
        ascii: bool = False,
        units: str | None = None,
        solid: bool = False,
        base_z: float | None = None,
        base_thickness: float | None = None,
        print_size: tuple | str | None = None,
        z_scale: float | None = None,
    ) -> dict:
        """Write the mesh in ``fmt`` (default: from the extension: .stl .obj .ply .glb .3mf .xml), the
        top surface or, with ``solid``, the closed solid over a flat base (tools/solid). ``units`` is
        the cloud's unit (default mm). ``print_size`` ("150", "150x100" or (w, d) in millimetres) and
        ``z_scale`` (a vertical exaggeration, before the base) write it at print size in a local frame
        (tools/printed). Returns what was written: format, unit, the solid's and the print's figures."""
        from .io.conventions import facing_up, unit_label
        from .io.writers import output_format, write_mesh
        from .tools import printed

        s = self.stats
        fmt = output_format(path, fmt, ascii, solid)
        sized = print_size is not None or z_scale is not None
        print_size = printed.parse_print_size(print_size) if isinstance(print_size, str) else print_size
        printed.check_z_scale(z_scale)
        note = "precision %g, error %.4g" % (s.precision, s.error)
        written = dict(format=fmt, units=unit_label(units), solid=None, printed=None)
        vertices, triangles, origin = self.vertices, facing_up(self.vertices, self.triangles), s.origin
        if sized:
            vertices, origin = printed.exaggerated(vertices, origin, z_scale), (0.0, 0.0, 0.0)
        body = None
        if solid:
            from .tools import solid as closing

            z = closing.base_height(vertices, s.point_spacing, base_z, base_thickness, origin[2])
            body = closing.close(vertices, triangles, z)
            vertices, triangles = body.vertices, body.triangles
            note += ", solid"
        if sized:
            bottom = body.base_z if body is not None else float(vertices[:, 2].min())
            vertices, written["printed"] = printed.on_the_bed(vertices, units, print_size, z_scale, bottom)
            vertices = vertices.astype(np.float32).astype(np.float64)
            units, written["units"] = "mm", "mm"
            note += ", printed: 1 mm is %.6g %s" % (
                written["printed"]["ground_units_per_mm"],
                written["printed"]["ground_unit"],
            )
            if body is not None:
                body = body._replace(vertices=vertices, base_z=0.0, volume=closing.volume(vertices, triangles))
        if body is not None:
            written["solid"] = closing.figures(body, origin)
        write_mesh(path, fmt, vertices, triangles, origin, units=units, note=note, ascii=ascii, up=not solid)
        return written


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
