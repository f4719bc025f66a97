"""The modules Cython compiles from their Python source when scanmesh is installed (setup.py
reads KERNELS from here), and the import-time word when they are not built or are older than
their source: uncompiled, the kernels run as plain Python, hundreds of times slower."""

import os
import sys

KERNELS = (
    "core/views",
    "core/predicates",
    "core/mesh",
    "stages/fit",
    "stages/lsq",
    "stages/moves/base",
    "stages/moves/split",
    "stages/moves/insert",
    "stages/moves/flip",
    "stages/subdivide",
    "stages/pins",
    "stages/refine",
    "stages/trim",
    "stages/quality",
    "stages/optimise/stars",
    "stages/optimise/outline",
    "stages/optimise/coarsen",
    "stages/optimise/flip",
    "stages/optimise/heights",
    "core/threads",
    "stages/cells",
    "stages/grid",
    "io/text_parse",
    "io/las",
    "referee/locate",
    "referee/validity",
    "referee/coverage",
    "tiles/stream",
    "tiles/plan",
    "tiles/bucket",
    "tools/render",
)


def unbuilt(here=None):
    """The kernel modules with no compiled extension next to their source, or one older than it."""
    import importlib.machinery

    here = here or os.path.dirname(os.path.abspath(__file__))
    out = []
    for name in KERNELS:
        src = os.path.join(here, *name.split("/")) + ".py"
        built = [src[:-3] + s for s in importlib.machinery.EXTENSION_SUFFIXES if os.path.exists(src[:-3] + s)]
        try:
            stale = bool(built) and os.path.getmtime(src) > os.path.getmtime(built[0]) + 1.0
        except OSError:
            stale = False
        if not built or stale:
            out.append(name)
    return out


def warn_if_unbuilt():
    """One line on stderr when a kernel runs uncompiled or from an old build (an edit not rebuilt)."""
    missing = unbuilt()
    if missing and not os.environ.get("SCANMESH_PURE_PYTHON"):
        print(
            f"scanmesh: {len(missing)} kernel module(s) not built or older than their source "
            f"({', '.join(missing[:3])}{'...' if len(missing) > 3 else ''}): run `pip install .` "
            "(SCANMESH_PURE_PYTHON=1 runs them as plain Python, slowly, without this word)",
            file=sys.stderr,
        )
