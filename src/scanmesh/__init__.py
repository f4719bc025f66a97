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

import importlib as _importlib
import sys as _sys

from . import _startup  # noqa: F401  first: numpy's test packages deferred before scipy is imported
from ._kernels import warn_if_unbuilt as _warn_if_unbuilt
from .api import Triangulation, triangulate
from .errors import InputError, ParameterError, ScanmeshError
from .options import Options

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

_warn_if_unbuilt()
