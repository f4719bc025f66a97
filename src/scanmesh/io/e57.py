"""E57 clouds by pye57: every scan with its pose."""

from __future__ import annotations

import numpy as np

from ..errors import InputError, require_extra


def read_e57(path):
    pye57 = require_extra("pye57", "e57", "reading E57")

    try:
        e57 = pye57.E57(path)
        parts = []
        for i in range(e57.scan_count):
            scan = e57.read_scan(i, ignore_missing_fields=True, transform=True)
            parts.append(np.column_stack([scan["cartesianX"], scan["cartesianY"], scan["cartesianZ"]]))
        pts = np.concatenate(parts).astype(np.float64) if parts else np.empty((0, 3))
    except Exception as exc:  # libE57 raises its own exception types
        raise InputError(f"{path}: unreadable E57 file ({exc})") from None
    return pts
