"""The process around a command: SIGTERM as Ctrl-C, numpy's huge pages off, the peak memory."""

import os
import signal

import numpy as np


def peak_memory_mb():
    """Peak resident memory of this process so far, in MiB.

    VmHWM belongs to this program's own address space; ru_maxrss would carry
    over the parent's peak through fork and exec.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def no_hugepages():
    """Ask numpy not to madvise huge pages for its arrays, unless NUMPY_MADVISE_HUGEPAGE says otherwise.

    A command touches a few times the cloud's size of fresh memory once; where the kernel compacts
    memory for each huge page that costs more than the pages gain (docs/decisions.md)."""
    toggle = getattr(getattr(np, "_core", np).multiarray, "_set_madvise_hugepage", None)
    if toggle is not None and "NUMPY_MADVISE_HUGEPAGE" not in os.environ:
        toggle(False)


def terminated(signum, frame):
    raise KeyboardInterrupt


def on_sigterm(handler):
    """Install a SIGTERM handler (main thread only, where signals are delivered); returns the old one."""
    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, TypeError):  # not the main thread, or no previous Python handler to restore
        return None
