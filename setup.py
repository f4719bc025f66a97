"""The compiled kernels: every module of scanmesh that holds kernels is compiled by Cython from its
Python source (pure Python mode: the same file runs uncompiled, slowly, for coverage and debugging).
``pip install .`` builds them; the list is KERNELS."""

import ast
import hashlib
import json
import os

from Cython.Build import cythonize
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


def _kernel_list():
    """KERNELS of src/scanmesh/_kernels.py, read without importing the package."""
    tree = ast.parse(open(os.path.join("src", "scanmesh", "_kernels.py")).read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "KERNELS":
            return list(ast.literal_eval(node.value))
    raise RuntimeError("no KERNELS in src/scanmesh/_kernels.py")


KERNELS = _kernel_list()

# no fast-math and no fused multiply-add: the error bound and the output bytes are the product; no
# debug information (a third of the compile time)
FLAGS = dict(
    extra_compile_args=["-O2", "-g0", "-fopenmp", "-ffp-contract=off", "-fno-fast-math"],
    extra_link_args=["-fopenmp"],
)
DIRECTIVES = dict(
    language_level=3,
    boundscheck=False,
    wraparound=False,
    initializedcheck=False,
    cdivision=True,
    embedsignature=False,
    infer_types=True,
)
SHARED = "scanmesh._cyutility"  # the memoryview code every module needs, compiled once


def extensions():
    path = {k: os.path.join("src", "scanmesh", k + ".py") for k in KERNELS}
    largest = sorted(KERNELS, key=lambda k: -os.path.getsize(path[k]))
    exts = [Extension("scanmesh." + k.replace("/", "."), [path[k]], **FLAGS) for k in largest]
    exts.append(Extension(SHARED, [os.path.join("src", "scanmesh", "_cyutility.c")], **FLAGS))
    return cythonize(
        exts, compiler_directives=DIRECTIVES, shared_utility_qualified_name=SHARED, nthreads=os.cpu_count() or 1
    )


class BuildKernels(build_ext):
    """build_ext, then the SHA-256 of each kernel's source beside the extensions (``_built.json``):
    the import names a kernel whose source has changed since (scanmesh/_kernels.py)."""

    def run(self):
        super().run()
        folder = os.path.dirname(self.get_ext_fullpath(SHARED))
        sums = {}
        for k in KERNELS:
            with open(os.path.join("src", "scanmesh", k + ".py"), "rb") as fh:
                sums[k] = hashlib.sha256(fh.read()).hexdigest()
        with open(os.path.join(folder, "_built.json"), "w") as fh:
            json.dump(sums, fh, indent=0, sort_keys=True)


# the extensions compiled on every core, the largest first (setuptools hands them out in order)
setup(
    ext_modules=extensions(),
    cmdclass={"build_ext": BuildKernels},
    options={"build_ext": {"parallel": os.cpu_count() or 1}},
)
