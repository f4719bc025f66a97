"""PCD clouds (ASCII, binary, binary_compressed) by pypcd4."""

from __future__ import annotations

import numpy as np

from ..errors import InputError, require_extra


def read_pcd(path):
    PointCloud = require_extra("pypcd4", "pcd", "reading PCD").PointCloud

    try:
        pc = PointCloud.from_path(path)
        if not all(f in pc.fields for f in ("x", "y", "z")):
            raise InputError(f"{path}: PCD file has no x, y, z fields (it has {', '.join(pc.fields)})")
        pts = np.asarray(pc.numpy(("x", "y", "z")), dtype=np.float64)
    except InputError:
        raise
    except Exception as exc:  # pypcd4 raises several types for truncated/garbled files
        raise InputError(f"{path}: unreadable PCD file ({type(exc).__name__}: {exc})") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{path}: unreadable PCD file (bad point layout)")
    return pts
