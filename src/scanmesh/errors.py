"""One base exception for every expected failure (bad input, bad parameters), and optional imports."""

import importlib


class ScanmeshError(Exception):
    """An error a user can act on; the CLI prints it as one line and exits 2."""


class InputError(ScanmeshError):
    """The input file or array cannot be used."""


class NothingToMesh(InputError):
    """No triangle of the start grid holds points to fit (a tiled run skips such a part)."""


class ParameterError(ScanmeshError):
    """A parameter is outside its meaningful range."""


class BeyondFloat32(ParameterError):
    """The precision is finer than float32 vertices can hold over the cloud (a budget's search stops there)."""


class BelowNoise(ParameterError):
    """The precision is so far below the data's noise that the mesh would keep most points as
    vertices (refused unless asked for; a budget's search stops there)."""


class MissingExtra(ScanmeshError):
    """An optional dependency is not installed."""


def require_extra(module, extra, what):
    """Import an optional dependency, or refuse in one line naming the extra that installs it.

    The extras are pyproject.toml's: e57 (pye57), pcd (pypcd4), raster
    (tifffile, Pillow), pictures (matplotlib), toolpath (opencamlib) and
    tiles (dask[distributed]);
    "all" has every one.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        top = module.split(".")[0]
        raise MissingExtra(f"{what} needs {top}: pip install 'scanmesh[{extra}]' (or 'scanmesh[all]')") from None
