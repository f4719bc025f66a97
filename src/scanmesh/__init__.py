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
import importlib as _importlib
import os as _os
import sys as _sys


def _numba_cache_guard(here=None):
    """Drop numba's cached kernels when any source file of the package changed.

    numba checks only the source file of a kernel itself, so a kernel keeps a
    stale compiled copy of a constant (tolerances.py) or of a kernel it calls
    from another module.  One hash over the package's sources (every folder),
    kept beside the cache, catches every such change; a read-only install is
    left alone.
    """
    here = here or _os.path.dirname(_os.path.abspath(__file__))
    digest = _hashlib.sha256()
    caches = []
    for folder, dirs, files in sorted(_os.walk(here)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        caches.append(_os.path.join(folder, "__pycache__"))
        for name in sorted(f for f in files if f.endswith(".py")):
            with open(_os.path.join(folder, name), "rb") as fh:
                digest.update(_os.path.relpath(_os.path.join(folder, name), here).encode() + fh.read())
    stamp = _os.path.join(here, "__pycache__", "numba-sources.sha256")
    try:
        with open(stamp) as fh:
            if fh.read() == digest.hexdigest():
                return
    except OSError:
        pass
    try:
        for cache in caches:
            if _os.path.isdir(cache):
                for name in _os.listdir(cache):
                    if name.endswith((".nbi", ".nbc")):
                        _os.remove(_os.path.join(cache, name))
        _os.makedirs(_os.path.dirname(stamp), exist_ok=True)
        with open(stamp, "w") as fh:
            fh.write(digest.hexdigest())
    except OSError:
        pass


_numba_cache_guard()

from .api import Triangulation, triangulate  # noqa: E402
from .errors import InputError, ParameterError, ScanmeshError  # noqa: E402
from .options import Options  # noqa: E402

# the modules users import by their old flat names: scanmesh.check, scanmesh.read_mesh, ...
_MOVED = {
    "check": "referee.check",
    "read_mesh": "io.meshes",
    "read": "io.load",
    "write": "io.stl",
    "samples": "tools.samples",
    "render": "tools.render",
    "report": "tools.report",
    "toolpath": "tools.toolpath",
}


class _MovedFinder:
    """``import scanmesh.check`` (and the rest of _MOVED) gives the module at its new place."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        short = name.rpartition(".")[2]
        if not name.startswith(__name__ + ".") or name.count(".") != 1 or short not in _MOVED:
            return None
        from importlib.machinery import ModuleSpec

        return ModuleSpec(name, _MovedFinder, origin=_MOVED[short])

    @staticmethod
    def create_module(spec):
        return _importlib.import_module(f"{__name__}.{spec.origin}")

    @staticmethod
    def exec_module(module):
        pass


_sys.meta_path.append(_MovedFinder)


def __getattr__(name):
    """``scanmesh.check.check_mesh`` without importing scanmesh.check first."""
    if name in _MOVED:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["triangulate", "Triangulation", "Options", "ScanmeshError", "InputError", "ParameterError"]
__version__ = "0.1.0"
