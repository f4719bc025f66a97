"""How many cores the compiled kernels' parallel loops use (OpenMP threads): ``cores()``, and
``use_cores(n)`` for a worker that shares the machine (tiles/run.py). Uncompiled, one.
``free_cores()`` around a run, with ``adapt()`` between its steps: the loops on the cores no other
program is using. And ``one_blas_thread()``, BLAS's own threads held to one while a run meshes."""

import os
import threading
import time
from contextlib import contextmanager

import cython

from .tolerances import FREE_CORES_CONFIRM, FREE_CORES_EVERY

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


_run = threading.local()  # this thread's run inside free_cores(): its own setting, when to look next


@contextmanager
def free_cores():
    """The block (a run) with its parallel loops on at most as many threads as the cores other
    programs leave free, looked at again by each ``adapt()``; this thread's setting as before after.

    A loop's threads all wait at its end for the slowest, and a thread that has to share a core
    with another program waits for it a scheduler tick or more (4 ms here) on every loop: with
    one core busy, the README example took 0.58-0.73 s on two threads and 0.43-0.48 s on one
    (docs/decisions.md). The results do not depend on the thread count, so neither do the bytes."""
    if getattr(_run, "wanted", None) is not None:  # a run inside a command: the command's looks go on
        adapt()
        yield
        return
    wanted = cores()
    _run.wanted, _run.next, _run.others = wanted, 0.0, 0
    try:
        adapt()
        yield
    finally:
        use_cores(wanted)
        _run.wanted = None


def adapt():
    """Between a run's steps (stages, rounds, batches): its loops on min(its setting, the cores
    no other program is running on) threads, at least one; a look costs about 0.3 ms and is
    taken at most every FREE_CORES_EVERY seconds. Outside ``free_cores()``, nothing.

    The run queue is one instant's: the kernel's own passing work (a process that just ended
    freeing its memory, mostly at a command's start) shows in it for a few milliseconds, and a
    step as long as reading a large file would run on one core for it. So a look that sees other
    programs where the last one saw none looks again FREE_CORES_CONFIRM later and takes the
    fewer of the two (docs/decisions.md)."""
    wanted = getattr(_run, "wanted", None)
    if wanted is None or wanted <= 1:
        return
    now = time.monotonic()
    if now < _run.next:
        return
    others = others_running()
    if others and not _run.others:
        time.sleep(FREE_CORES_CONFIRM)
        again = others_running()
        others = None if again is None else min(others, again)
    _run.next = time.monotonic() + FREE_CORES_EVERY
    if others is not None:
        _run.others = others
        use_cores(max(1, min(wanted, (os.cpu_count() or 1) - others)))


def others_running():
    """How many threads of other programs are running or waiting for a core now (Linux's run
    queue, /proc/loadavg, less this process's own running threads), or None where it cannot be
    read. The machine's count: in a container it includes the host's other programs. Our own
    threads are read before and after the queue, so a worker that goes to sleep meanwhile is
    not taken for another program."""
    try:
        before = _running_threads()
        with open("/proc/loadavg") as fh:
            running = int(fh.read().split()[3].split("/")[0])
        own = len(before | _running_threads())
    except (OSError, ValueError, IndexError):
        return None
    return max(0, running - own)


def _running_threads():
    """The ids of this process's threads that are running or ready to (state R)."""
    out = set()
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as fh:
                stat = fh.read()
        except OSError:  # the thread ended meanwhile
            continue
        if stat[stat.rindex(")") + 2] == "R":
            out.add(tid)
    return out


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
