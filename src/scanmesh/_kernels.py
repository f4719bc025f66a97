"""The modules Cython compiles from their Python source when scanmesh is installed (setup.py
reads KERNELS from here), and the import-time word when one is not built, or was built from
another version of its source: uncompiled, the kernels run as plain Python, hundreds of times
slower."""

import os
import sys

KERNELS = (
    "core/views",
    "core/predicates",
    "core/mesh",
    "stages/surface/raster",
    "stages/surface/buckets",
    "stages/surface/cloud",
    "stages/fit",
    "stages/lsq",
    "stages/lsq_solve",
    "stages/std_sort",
    "stages/lsq_system",
    "stages/moves/base",
    "stages/moves/split",
    "stages/moves/insert",
    "stages/moves/flip",
    "stages/subdivide",
    "stages/pins",
    "stages/refine",
    "stages/trim",
    "stages/quality",
    "stages/guard",
    "stages/optimise/stars",
    "stages/optimise/outline",
    "stages/optimise/collapse",
    "stages/optimise/coarsen",
    "stages/optimise/flip",
    "stages/optimise/heights",
    "core/threads",
    "stages/cells",
    "stages/near",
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
    """The kernel modules with no compiled extension next to their source, or whose source is not
    the one they were built from (its SHA-256 in ``_built.json``, written by the build)."""
    import hashlib
    import importlib.machinery
    import json

    here = here or os.path.dirname(os.path.abspath(__file__))
    try:
        with open(os.path.join(here, "_built.json")) as fh:
            built_from = json.load(fh)
    except (OSError, ValueError):
        built_from = {}
    out = []
    for name in KERNELS:
        src = os.path.join(here, *name.split("/")) + ".py"
        built = any(os.path.exists(src[:-3] + s) for s in importlib.machinery.EXTENSION_SUFFIXES)
        try:
            with open(src, "rb") as fh:
                same = hashlib.sha256(fh.read()).hexdigest() == built_from.get(name)
        except OSError:
            same = built  # an install without sources: nothing to compare
        if not (built and same):
            out.append(name)
    return out


def warn_if_unbuilt():
    """One line on stderr when a kernel runs uncompiled or from an old build (an edit not rebuilt)."""
    missing = unbuilt()
    if missing and not os.environ.get("SCANMESH_PURE_PYTHON"):
        print(
            f"scanmesh: {len(missing)} kernel module(s) not built, or changed since they were built "
            f"({', '.join(missing[:3])}{'...' if len(missing) > 3 else ''}): run `pip install .` "
            "(SCANMESH_PURE_PYTHON=1 runs them as plain Python, slowly, without this word)",
            file=sys.stderr,
        )
