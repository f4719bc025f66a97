"""How many cores the compiled kernels' parallel loops use (OpenMP threads): ``cores()``, and
``use_cores(n)`` for a worker that shares the machine (tiles/run.py). Uncompiled, one. And
``one_blas_thread()``, BLAS's own threads held to one while a run meshes."""

import threading
from contextlib import contextmanager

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


_blas = {"runs": 0}  # the runs inside one_blas_thread now
_blas_lock = threading.Lock()


@contextmanager
def one_blas_thread():
    """BLAS (the OpenBLAS under numpy and SciPy) on one thread while the block runs, as it was
    after. The least-squares solves' dot products and SuperLU's dense steps are too small to gain
    from a second thread, and the threads BLAS wakes for them take the cores from the kernels'
    own loops; on one thread a dot product also sums in the same order on any machine
    (docs/decisions.md). OpenBLAS's pool is the process's, and only the thread that set its size
    may set it again (threadpoolctl's rule), so runs at once in threads (a threaded tiled run) leave
    it to the first: the others run under its limit while it lasts."""
    from threadpoolctl import threadpool_limits

    with _blas_lock:
        first = _blas["runs"] == 0
        _blas["runs"] += 1
    try:
        if first:
            with threadpool_limits(limits=1, user_api="blas"):
                yield
        else:
            yield
    finally:
        with _blas_lock:
            _blas["runs"] -= 1
