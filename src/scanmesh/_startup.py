"""Start-up: numpy's test and Fortran-wrapper packages loaded only when used.

SciPy 1.17 clones numpy's namespace for its array API (``from numpy import *``), which imports
``numpy.f2py`` and ``numpy.testing`` whole: about 0.17 s of every command, for modules no
command of ours calls. Registered first as lazy modules (the standard library's
``importlib.util.LazyLoader``), each loads on its first attribute access, so a user's or a
library's ``numpy.testing.assert_allclose`` still works. ``numpy.ma`` is not deferred: our
own percentiles load it anyway, and a lazy module's first load is not safe across threads
(docs/decisions.md)."""

import importlib.util
import sys

DEFERRED = ("numpy.f2py", "numpy.testing")


def defer_numpy_extras():
    if "scipy" in sys.modules:  # too late: its clone has loaded them
        return
    import numpy

    for name in DEFERRED:
        if name in sys.modules:
            continue
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        setattr(numpy, name.rpartition(".")[2], module)


defer_numpy_extras()
