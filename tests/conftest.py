"""Shared fixtures of the suite."""

import numpy as np
import pytest


def plane_cloud(n=20000, seed=0, size=(40.0, 20.0)):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, size[0], n)
    y = rng.uniform(0, size[1], n)
    return np.column_stack([x, y, 0.3 * x - 0.2 * y + 5.0])


@pytest.fixture
def job(tmp_path):
    """A cloud, a mesh made from it, and their bytes, to prove nothing was touched."""
    from scanmesh.cli import main
    from scanmesh.tools.samples import sample, write_cloud

    write_cloud(tmp_path / "cl.xyz", sample("first", 3000, seed=4) * [0.2, 0.2, 0.2])
    assert main(["triangulate", str(tmp_path / "cl.xyz"), "-o", str(tmp_path / "m.stl"), "--quiet"]) == 0
    return tmp_path, {p: p.read_bytes() for p in (tmp_path / "cl.xyz", tmp_path / "m.stl")}
