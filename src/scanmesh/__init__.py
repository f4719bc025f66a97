"""scanmesh: dense scanned point clouds to light, verified STL for 3-axis CNC.

>>> import numpy as np, scanmesh
>>> rng = np.random.default_rng(0)
>>> xy = rng.uniform(0, 10, (2000, 2))
>>> result = scanmesh.triangulate(np.c_[xy, 0.1 * xy[:, 0]], precision=0.01, nseg=(2, 2))
>>> result.stats.error <= 0.01, result.stats.covered_fraction
(True, 1.0)
>>> len(result.triangles) <= 8  # a plane: the 2x2 grid's 8, fewer once coarsened
True
"""

import hashlib as _hashlib
import os as _os


def _numba_cache_guard():
    """Drop numba's cached kernels when any source file of the package changed.

    numba checks only the source file of a kernel itself, so a kernel keeps a
    stale compiled copy of a constant (tolerances.py) or of a kernel it calls
    from another module.  One hash over the package's sources, kept beside
    the cache, catches every such change; a read-only install is left alone.
    """
    here = _os.path.dirname(_os.path.abspath(__file__))
    cache = _os.path.join(here, "__pycache__")
    digest = _hashlib.sha256()
    for name in sorted(f for f in _os.listdir(here) if f.endswith(".py")):
        with open(_os.path.join(here, name), "rb") as fh:
            digest.update(name.encode() + fh.read())
    stamp = _os.path.join(cache, "numba-sources.sha256")
    try:
        with open(stamp) as fh:
            if fh.read() == digest.hexdigest():
                return
    except OSError:
        pass
    try:
        _os.makedirs(cache, exist_ok=True)
        for name in _os.listdir(cache):
            if name.endswith((".nbi", ".nbc")):
                _os.remove(_os.path.join(cache, name))
        with open(stamp, "w") as fh:
            fh.write(digest.hexdigest())
    except OSError:
        pass


_numba_cache_guard()

from .errors import InputError, ParameterError, ScanmeshError  # noqa: E402
from .pipeline import Triangulation, triangulate  # noqa: E402

__all__ = ["triangulate", "Triangulation", "ScanmeshError", "InputError", "ParameterError"]
__version__ = "0.1.0"
