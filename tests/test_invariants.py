"""Invariants on random clouds, trimmed domains with holes included."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import scanmesh
from helpers import referee


def random_surface(seed, n, holes):
    rng = np.random.default_rng(seed)
    sx, sy = rng.uniform(10, 40), rng.uniform(10, 40)
    xy = rng.uniform(0, 1, (n, 2)) * [sx, sy]
    k = rng.uniform(0.5, 3.0, (3, 2)) * 2 * np.pi / [sx, sy]
    amp = rng.uniform(0.2, 2.0, 3)
    z = sum(a * np.sin(xy @ kk + p) for a, kk, p in zip(amp, k, rng.uniform(0, 6, 3), strict=False))
    keep = np.ones(n, bool)
    for _ in range(holes):
        c = rng.uniform(0.2, 0.8, 2) * [sx, sy]
        keep &= np.hypot(*(xy - c).T) > rng.uniform(0.05, 0.15) * min(sx, sy)
    return np.column_stack([xy, z])[keep]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10**6),
    n=st.integers(3000, 30000),
    holes=st.integers(0, 3),
    precision=st.sampled_from([0.2, 0.05, 0.02]),
    nseg=st.integers(1, 12),
)
def test_random_clouds_give_valid_meshes_within_precision(seed, n, holes, precision, nseg):
    cloud = random_surface(seed, n, holes)
    r = scanmesh.triangulate(cloud, precision=precision, nseg=(nseg, nseg))
    rep = referee(r, cloud, precision)
    s = r.stats
    # the referee agrees with the mesher's own report
    assert rep["triangles"] == s.triangles
    assert abs(rep["max_error"] - s.error) < 1e-9
    assert rep["points_covered"] >= s.points_covered - 10
    # a height field: conforming, no overlap, all normals up, nothing degenerate
    assert rep["t_junctions"] == 0
    assert rep["overlaps"] == 0
    assert rep["non_manifold_edges"] == 0
    assert rep["downward_facets"] == 0
    assert rep["degenerate_facets"] == 0
    # error <= precision on covered points, except where reported unreachable
    if s.unreachable_triangles == 0:
        assert rep["max_error"] <= precision
    else:
        assert s.unreachable_max_error >= rep["max_error"] - 1e-9
    # uncovered points are only those of filtered triangles, and are counted
    assert s.points_covered + s.points_uncovered == s.points == len(cloud)
    assert s.covered_fraction > 0.9
