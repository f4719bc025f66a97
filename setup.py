"""The compiled kernels: every module of scanmesh that holds kernels is compiled by Cython from its
Python source (pure Python mode: the same file runs uncompiled, slowly, for coverage and debugging).
``pip install .`` builds them; the list is KERNELS."""

import ast
import os

from Cython.Build import cythonize
from setuptools import Extension, setup


def _kernel_list():
    """KERNELS of src/scanmesh/_kernels.py, read without importing the package."""
    tree = ast.parse(open(os.path.join("src", "scanmesh", "_kernels.py")).read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "KERNELS":
            return list(ast.literal_eval(node.value))
    raise RuntimeError("no KERNELS in src/scanmesh/_kernels.py")


KERNELS = _kernel_list()

# no fast-math and no fused multiply-add: the error bound and the output bytes are the product
FLAGS = dict(
    extra_compile_args=["-O2", "-fopenmp", "-ffp-contract=off", "-fno-fast-math"], extra_link_args=["-fopenmp"]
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
    exts = [
        Extension("scanmesh." + k.replace("/", "."), [os.path.join("src", "scanmesh", k + ".py")], **FLAGS)
        for k in KERNELS
    ]
    exts.append(Extension(SHARED, [os.path.join("src", "scanmesh", "_cyutility.c")], **FLAGS))
    return cythonize(
        exts, compiler_directives=DIRECTIVES, shared_utility_qualified_name=SHARED, nthreads=os.cpu_count() or 1
    )


setup(ext_modules=extensions())
