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
    # coarsening took its vertices in the order of the least bound of the error their collapse leaves
    "ours": dict(triangles_vertices=(1089, 581), error=0.04806007766479681, points_covered=200000),
    "paper": dict(triangles_vertices=(2686, 1436), error=0.12046368263015328, points_covered=199997),
}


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
