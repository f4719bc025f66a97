"""How many cores the compiled kernels' parallel loops use (OpenMP threads): ``cores()``, and
``use_cores(n)`` for a worker that shares the machine (tiles/run.py). Uncompiled, one."""

import cython

if cython.compiled:
    from cython.cimports import openmp


def cores():
    """The threads a parallel loop of the kernels runs on."""
    if not cython.compiled:
        return 1
    return openmp.omp_get_max_threads()


def use_cores(n):
    """Run the kernels' parallel loops on n threads (this thread's setting, as OMP_NUM_THREADS)."""
    if cython.compiled:
        openmp.omp_set_num_threads(max(1, int(n)))
