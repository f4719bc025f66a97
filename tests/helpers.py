"""Shared test helpers: clouds with known layouts and the referee's verdict."""

import numpy as np
import pytest

from scanmesh.referee.check import check_mesh


def referee(result, cloud, precision=None):
    """Measure a Triangulation against its cloud with the independent checker."""
    return check_mesh(result.facets(), cloud, precision=precision)


def square_with_triangle_layout(lower_points, n_upper=4000, seed=0):
    """A 10 x 10 square whose upper grid triangle (1x1 grid) is densely sampled.

    ``lower_points`` fills the lower triangle (0,0)-(10,0)-(10,10).  z is a
    gentle paraboloid, so the 1x1 grid misses a 0.01 mm precision and the
    subdivision runs.
    """
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 10, (n_upper * 3, 2))
    upper = u[u[:, 1] > u[:, 0]][:n_upper]
    xy = np.vstack([upper, lower_points, [[0, 0], [10, 10], [0, 10]]])
    return np.column_stack([xy, 0.002 * ((xy - 5.0) ** 2).sum(axis=1)])


def lower_triangle_points(n, seed=1):
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 10, (n * 3, 2))
    return u[u[:, 1] < u[:, 0]][:n]


def needs(module, extra):
    """Skip unless the optional dependency is installed, naming the extra that brings it (the test extra has all)."""
    return pytest.importorskip(module, reason=f"needs the {extra} extra: pip install 'scanmesh[{extra}]'")


def untouched(files):
    """Whether every file of {path: bytes} still holds its bytes."""
    return all(p.read_bytes() == b for p, b in files.items())


def one_line(capsys, says):
    """stderr is one line, and it says ``says``."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err, err


def start_tiled_run(tmp_path, **popen):
    """A 2x2 tiled triangulate of 400,000 points of `first` at 0.0005 in a child process (long enough
    to be stopped while its workers mesh), stderr a text pipe, SIGINT at its default; ``popen``:
    Popen's other keywords."""
    import signal
    import subprocess
    import sys

    import numpy as np

    from scanmesh.tools.samples import sample

    np.save(tmp_path / "c.npy", sample("first", 400000, seed=0))
    code = "import sys; from scanmesh.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl")]
    # a background job (a CI script's, a shell's `&`) starts with SIGINT ignored, and Python keeps it
    # so: the child takes the default back, as a terminal's job has it
    return subprocess.Popen(
        [*argv, "--precision", "0.0005", "--tiles", "2x2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        **popen,
    )


def wait_until_meshing(pid, cpu=5.0, timeout=120.0):
    """Wait until a process of ``pid``'s descendants (a tiled run's workers) has spent ``cpu`` seconds
    of CPU: more than a worker's start-up takes, so it is meshing, which it does only once the run
    has its cluster (while the cluster starts, the run ignores SIGINT, so that its workers are born
    ignoring it). CPU time, not wall time: a loaded machine only slows both down."""
    import os
    import time

    tick = os.sysconf("SC_CLK_TCK")
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stats = {}
        for entry in filter(str.isdigit, os.listdir("/proc")):
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                continue  # not a process, or gone
            stats[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
        kids, todo = [], [pid]
        while todo:
            p = todo.pop()
            found = [q for q, (parent, _) in stats.items() if parent == p]
            kids += found
            todo += found
        if any(stats[k][1] >= cpu for k in kids):
            return True
        time.sleep(0.2)
    return False
