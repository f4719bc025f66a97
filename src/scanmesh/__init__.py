"""scanmesh: dense scanned point clouds to light, verified STL for 3-axis CNC.

>>> import numpy as np, scanmesh
>>> rng = np.random.default_rng(0)
>>> xy = rng.uniform(0, 10, (2000, 2))
>>> result = scanmesh.triangulate(np.c_[xy, 0.1 * xy[:, 0]], precision=0.01, nseg=(2, 2))
>>> result.stats["error"] <= 0.01, result.stats["covered_fraction"]
(True, 1.0)
>>> len(result.triangles) <= 8  # a plane: the 2x2 grid's 8, fewer once coarsened
True
"""

from .errors import InputError, ParameterError, ScanmeshError
from .pipeline import Triangulation, triangulate

__all__ = ["triangulate", "Triangulation", "ScanmeshError", "InputError", "ParameterError"]
__version__ = "0.1.0"
