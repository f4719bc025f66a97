"""Golden numbers on a small fixture, and byte-identical reruns."""

import hashlib

import numpy as np
import pytest

import scanmesh
from scanmesh.samples import sample


@pytest.fixture(scope="module")
def first_200k():
    return sample("first", 200000, seed=0)


def test_golden_first_200k(first_200k):
    r = scanmesh.triangulate(first_200k, precision=0.05, nseg=(5, 5))
    s = r.stats
    assert (s["triangles"], s["vertices"]) == GOLDEN["triangles_vertices"]
    assert s["error"] == pytest.approx(GOLDEN["error"], abs=1e-12)
    assert s["points_covered"] == GOLDEN["points_covered"]


def test_rerun_is_byte_identical(first_200k, tmp_path):
    a, b = tmp_path / "a.stl", tmp_path / "b.stl"
    scanmesh.triangulate(first_200k, precision=0.02, nseg=(5, 5)).to_stl(a)
    scanmesh.triangulate(first_200k.copy(), precision=0.02, nseg=(5, 5)).to_stl(b)
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()


def test_input_array_is_not_modified(first_200k):
    before = first_200k.copy()
    scanmesh.triangulate(first_200k, precision=0.05, nseg=(5, 5))
    assert np.array_equal(before, first_200k)


# measured on this fixture; a change here means the method changed: say why in the commit
GOLDEN = dict(triangles_vertices=(2325, 1208), error=0.049423941984207964, points_covered=200000)
