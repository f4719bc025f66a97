"""Golden numbers on a small fixture, and byte-identical reruns."""

import hashlib
import os

import numpy as np
import pytest

import scanmesh
from scanmesh.tools.samples import sample


@pytest.fixture(scope="module")
def first_200k():
    return sample("first", 200000, seed=0)


@pytest.mark.parametrize("method", ["ours", "paper"])
def test_golden_first_200k(first_200k, method):
    r = scanmesh.triangulate(first_200k, precision=0.05, nseg=(5, 5), method=method)
    s = r.stats
    g = GOLDEN[method]
    assert (s.triangles, s.vertices) == g["triangles_vertices"]
    # numpy and scipy are not pinned: the error may move in its last digits, the counts may not
    assert s.error == pytest.approx(g["error"], rel=1e-9)
    assert s.points_covered == g["points_covered"]


def test_rerun_is_byte_identical(first_200k, tmp_path):
    a, b = tmp_path / "a.stl", tmp_path / "b.stl"
    scanmesh.triangulate(first_200k, precision=0.02, nseg=(5, 5)).to_stl(a)
    scanmesh.triangulate(first_200k.copy(), precision=0.02, nseg=(5, 5)).to_stl(b)
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()


def test_input_array_is_not_modified(first_200k):
    before = first_200k.copy()
    scanmesh.triangulate(first_200k, precision=0.05, nseg=(5, 5))
    assert np.array_equal(before, first_200k)


# measured on this fixture; a change here means the method changed: say why in the commit.
# The paper's method misses 0.05 here (200 k points are 70x sparser than its clouds: planes of a few
# points extrapolate), which is what it does as published.
GOLDEN = {
    # 1189 -> 1185 when coarsening took stars of up to 20,000 points (was 2,000); 1185 -> 1101 with
    # flips, minimax heights and collapses along the outline (and the grid's points in input order);
    # unchanged by reflex merges (this rectangle's outline has no reflex corner); 1101 -> 1089 when
    # coarsening took its vertices in the order of the least bound of the error their collapse leaves;
    # 1089 -> 1083 with the two-sided guarantee (every vertex held within the precision of the data's
    # surface: a vertex least squares put off it is clamped, and the grid's corners follow)
    "ours": dict(triangles_vertices=(1083, 578), error=0.048264617275357136, points_covered=200000),
    "paper": dict(triangles_vertices=(2686, 1436), error=0.12046368263015328, points_covered=199997),
}


def _seen_per_stage(monkeypatch, look):
    """pipeline.STAGES wrapped so each stage records (its name, look()) as it starts."""
    from scanmesh import pipeline

    seen = []
    stages = [(n, t, lambda s, f=f, n=n: (seen.append((n, look())), f(s))[1]) for n, t, f in pipeline.STAGES]
    monkeypatch.setattr(pipeline, "STAGES", stages)
    return seen


def test_blas_runs_on_one_thread_while_a_run_meshes_and_as_before_after(first_200k, monkeypatch):
    # the least-squares solves' dot products on one BLAS thread on any machine; the caller's setting back
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    looks = _seen_per_stage(monkeypatch, blas_threads)
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        scanmesh.triangulate(first_200k[::20], precision=0.05)
        after = blas_threads()
    seen = [threads for _, threads in looks]
    assert before and set(before.values()) == {2}  # numpy's and SciPy's OpenBLAS, as the caller set them
    assert seen and set(seen[0].values()) == {1}
    assert after == before


@pytest.mark.parametrize("first_ends", ["last", "first"])
def test_runs_at_once_in_threads_run_under_the_first_ones_blas_limit(first_ends):
    import threading

    from threadpoolctl import threadpool_info

    from scanmesh.core.threads import one_blas_thread

    def blas_threads():
        return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

    before = blas_threads()
    if before == {1}:
        pytest.skip("BLAS runs one thread here already")
    first_in, second_in, first_out, second_out = (threading.Event() for _ in range(4))
    seen = {}

    def first():
        with one_blas_thread():
            first_in.set()
            second_in.wait(5)
            if first_ends == "last":
                second_out.wait(5)
        first_out.set()

    def second():
        first_in.wait(5)
        with one_blas_thread():
            seen["second in"] = blas_threads()
            second_in.set()
            if first_ends == "first":
                first_out.wait(5)
                seen["second, the first gone"] = blas_threads()  # the first's limit lifted
        second_out.set()

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert seen["second in"] == {1}
    assert seen.get("second, the first gone", before) == before
    assert blas_threads() == before  # whichever ends last: as before, none left on one thread


def _cores_seen_per_stage(monkeypatch):
    """pipeline.STAGES wrapped so each stage records the kernels' thread count as it starts."""
    from scanmesh.core.threads import cores

    return _seen_per_stage(monkeypatch, cores)


def test_a_run_takes_only_the_cores_other_programs_leave_free_and_gives_them_back(first_200k, monkeypatch):
    from scanmesh.core import threads

    if threads.cores() < 2:
        pytest.skip("the kernels run on one thread here")
    before = threads.cores()
    seen = _cores_seen_per_stage(monkeypatch)
    monkeypatch.setattr(threads, "others_running", lambda: os.cpu_count() - 1)  # every other core busy
    scanmesh.triangulate(first_200k[::20], precision=0.05)
    assert seen and {c for _, c in seen} == {1}
    assert threads.cores() == before
    seen.clear()
    monkeypatch.setattr(threads, "others_running", lambda: 0)  # an idle machine: the caller's setting
    scanmesh.triangulate(first_200k[::20], precision=0.05)
    assert {c for _, c in seen} == {before}
    assert threads.cores() == before


def test_a_passing_look_at_a_busy_core_does_not_take_a_core_away(first_200k, monkeypatch):
    # the run queue at one instant: the kernel's own work shows in it for a few milliseconds (often
    # as a command starts), and a long first step (reading a large file) would run on one core for it;
    # a first sight of another program is looked at again, and only a second sight takes a core
    from scanmesh.core import threads

    if threads.cores() < 2:
        pytest.skip("the kernels run on one thread here")
    before = threads.cores()
    seen = _cores_seen_per_stage(monkeypatch)
    looks = []
    monkeypatch.setattr(threads, "others_running", lambda: looks.append(1) or (os.cpu_count() - 1) * (len(looks) == 1))
    scanmesh.triangulate(first_200k[::20], precision=0.05)
    assert len(looks) >= 2 and {c for _, c in seen} == {before}


def test_another_programs_busy_thread_is_seen_and_ours_are_not():
    import subprocess
    import sys
    import threading
    import time

    from scanmesh.core import threads

    if threads.others_running() is None:
        pytest.skip("no Linux run queue here")
    # on a machine other programs keep busy (a benchmark beside the suite) one more thread cannot be
    # told from their own comings and goings: it failed so, busy and idle both at 2
    if min(threads.others_running() for _ in range(20)) > 0:
        pytest.skip("other programs are running: no idle moment to compare with")
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        busy = [threads.others_running() for _ in range(20)]
    finally:
        hog.kill()
        hog.wait()
    time.sleep(0.3)
    idle = [threads.others_running() for _ in range(20)]
    assert max(busy) >= 1  # the busy loop is seen ...
    assert min(idle) < max(busy)  # ... and gone once it ends
    assert str(threading.get_native_id()) in threads._running_threads()  # this thread, reading, is ours


def test_output_is_the_same_when_the_free_cores_change_during_a_run(first_200k, monkeypatch):
    # the cores looked at before every stage, round and coarsening batch, busy and free by turns
    from scanmesh.core import threads

    if threads.cores() < 2:
        pytest.skip("the kernels run on one thread here")
    cloud = first_200k[::4]
    plain = scanmesh.triangulate(cloud, precision=0.02)
    looks = []
    monkeypatch.setattr(threads, "FREE_CORES_EVERY", 0.0)
    monkeypatch.setattr(threads, "FREE_CORES_CONFIRM", 0.0)
    # busy for two looks, free for two, ...: each first sight of the busy core is confirmed by the next look
    busy = os.cpu_count() - 1
    monkeypatch.setattr(threads, "others_running", lambda: looks.append(1) or busy * ((len(looks) - 1) // 2 % 2))
    seen = _cores_seen_per_stage(monkeypatch)
    turned = scanmesh.triangulate(cloud, precision=0.02)
    assert len(looks) > 50 and len({c for _, c in seen}) == 2
    assert np.array_equal(turned.vertices, plain.vertices) and np.array_equal(turned.triangles, plain.triangles)


def test_output_does_not_depend_on_the_number_of_threads(first_200k, tmp_path):
    import subprocess
    import sys

    cloud = tmp_path / "c.npy"
    np.save(cloud, first_200k[::4])
    digests = []
    for threads in ("1", "2"):
        out = tmp_path / f"t{threads}.stl"
        env = dict(os.environ, OMP_NUM_THREADS=threads)
        cmd = [sys.executable, "-m", "scanmesh.cli", "triangulate", str(cloud), "-o", str(out), "--precision", "0.02"]
        subprocess.run(cmd + ["--quiet"], check=True, env=env)
        digests.append(hashlib.sha256(out.read_bytes()).digest())
    assert digests[0] == digests[1]
