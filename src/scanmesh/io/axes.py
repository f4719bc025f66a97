"""The tool axis of a cloud (``--up``): which of its axes becomes +Z, by a rotation (det +1).

A reading concern shared by the mesher's conditioning and the referee, so both
see the cloud the same way.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError

# --up: the rotation taking the named axis to +Z (right-handed, det +1)
UP_AXES = {
    "+z": lambda p: p,
    "-z": lambda p: np.column_stack([p[:, 0], -p[:, 1], -p[:, 2]]),
    "+y": lambda p: np.column_stack([p[:, 0], -p[:, 2], p[:, 1]]),
    "-y": lambda p: np.column_stack([p[:, 0], p[:, 2], -p[:, 1]]),
    "+x": lambda p: np.column_stack([-p[:, 2], p[:, 1], p[:, 0]]),
    "-x": lambda p: np.column_stack([p[:, 2], p[:, 1], -p[:, 0]]),
}


def up_axis(up):
    """The key of UP_AXES that ``up`` names ("+z", "-z", "+y", ...), or a refusal."""
    key = str(up).lower().replace(" ", "")
    if key in ("z", "x", "y"):
        key = "+" + key
    if key not in UP_AXES:
        raise ParameterError(f"--up must be one of {', '.join(UP_AXES)}, got {up!r}")
    return key


def to_up(points, up):
    """Rotate the cloud so the tool axis ``up`` ("+z", "-z", "+y", ...) becomes +Z."""
    return np.ascontiguousarray(UP_AXES[up_axis(up)](np.asarray(points, dtype=np.float64)))
