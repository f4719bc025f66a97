"""PLY by plyfile: clouds read (ASCII or binary), meshes written (binary little-endian, double
coordinates in the cloud's own frame, the unit in a comment)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .outputs import atomic_write


def read_ply(path):
    import plyfile

    try:
        ply = plyfile.PlyData.read(path)
        vert = ply["vertex"]
        pts = np.column_stack([np.asarray(vert[c], dtype=np.float64) for c in ("x", "y", "z")])
    except KeyError:
        raise InputError(f"{path}: PLY file has no vertex element with x, y, z") from None
    except Exception as exc:  # plyfile raises several types for truncated/garbled files
        raise InputError(f"{path}: unreadable PLY file ({exc})") from None
    return pts


def write_ply_mesh(path, vertices, triangles, header):
    """Write vertices (V, 3) as doubles and triangles (T, 3) as a binary little-endian PLY mesh."""
    import plyfile

    vert = np.empty(len(vertices), [("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    vert["x"], vert["y"], vert["z"] = vertices[:, 0], vertices[:, 1], vertices[:, 2]
    face = np.empty(len(triangles), [("vertex_indices", "<u4", (3,))])
    face["vertex_indices"] = triangles
    ply = plyfile.PlyData(
        [
            plyfile.PlyElement.describe(vert, "vertex"),
            plyfile.PlyElement.describe(face, "face", len_types={"vertex_indices": "u1"}),
        ],
        text=False,
        byte_order="<",
        comments=[header],
    )
    atomic_write(path, ply.write)
