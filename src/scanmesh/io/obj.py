"""Wavefront OBJ meshes: shared vertices in the cloud's own coordinates (17 significant digits, so
the float64 values come back exactly), triangles by 1-based index, the unit in the first comment."""

from __future__ import annotations

import numpy as np

from .outputs import atomic_write


def write_obj(path, vertices, triangles, header):
    """Write vertices (V, 3) and triangles (T, 3) as an OBJ file; ``header`` goes in the first comment."""

    def write(fh):
        fh.write(f"# {header}\n".encode("ascii", "replace"))
        np.savetxt(fh, vertices, fmt="v %.17g %.17g %.17g")
        np.savetxt(fh, triangles + 1, fmt="f %d %d %d")

    atomic_write(path, write)
