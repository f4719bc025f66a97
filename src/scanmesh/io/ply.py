"""PLY clouds (ASCII or binary) by plyfile."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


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
