"""Conditioning filters on constructed clouds with known answers, and --up."""

import numpy as np
import pytest

from scanmesh.errors import ParameterError
from scanmesh.stages import condition


def plane(n=20000, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 20, (n, 2))
    return np.column_stack([xy, 0.1 * xy[:, 0]])


def test_outliers_are_removed():
    p = plane()
    rng = np.random.default_rng(1)
    bad = np.column_stack([rng.uniform(0, 20, (12, 2)), rng.uniform(30, 60, 12)])
    cloud = np.vstack([p, bad])
    kept, removed = condition.remove_outliers(cloud)
    assert not np.isin(bad[:, 2], kept[:, 2]).any()  # every outlier is gone
    assert removed - 12 < 0.05 * len(p)  # and few of the surface points


def test_top_surface_drops_walls_and_undercuts():
    rng = np.random.default_rng(2)
    top = np.column_stack([rng.uniform(0, 20, (20000, 2)), np.zeros(20000)])
    top[top[:, 0] > 10, 2] = 5.0  # a 5 mm step at x = 10 ...
    wall = np.column_stack([np.full(400, 10.0), rng.uniform(0, 20, 400), rng.uniform(0, 5, 400)])  # ... its wall
    under = np.column_stack([rng.uniform(2, 8, (500, 2)), np.full(500, -3.0)])  # points under the top
    cloud = np.vstack([top, wall, under])
    kept, removed = condition.top_surface(cloud)
    # the spacing is ~0.14 mm, cells 0.41 mm, tolerance 0.83 mm below each cell's top
    assert not (kept[:, 2] == -3.0).any()
    low_wall = wall[wall[:, 2] < 5.0 - 0.85]
    assert removed >= 500 + len(low_wall)
    assert len(kept) >= len(top)  # the visible surface stays whole


def test_duplicates_collapse():
    p = plane(1000)
    cloud = np.vstack([p, p[:100], p[:10]])
    kept, removed = condition.collapse_duplicates(cloud)
    assert removed == 110 and np.array_equal(kept, p)


@pytest.mark.parametrize(
    "up,axis,sign", [("+z", 2, 1), ("-z", 2, -1), ("+y", 1, 1), ("-y", 1, -1), ("+x", 0, 1), ("-x", 0, -1)]
)
def test_up_axis_becomes_plus_z(up, axis, sign):
    p = np.random.default_rng(3).normal(size=(50, 3))
    q = condition.to_up(p, up)
    assert np.allclose(q[:, 2], sign * p[:, axis])
    # a rotation: lengths and handedness kept
    assert np.allclose(np.linalg.norm(q, axis=1), np.linalg.norm(p, axis=1))
    m = np.linalg.lstsq(p, q, rcond=None)[0]
    assert np.isclose(np.linalg.det(m), 1.0)


def test_bad_up_is_refused():
    with pytest.raises(ParameterError):
        condition.to_up(np.zeros((3, 3)), "up")


def test_noise_estimate_is_noise_not_shape():
    import scanmesh
    from scanmesh.tools.samples import sample

    rng = np.random.default_rng(4)
    p = plane(40000)
    p[:, 2] += rng.normal(0, 0.05, len(p))
    s = scanmesh.triangulate(p, precision=0.1, nseg=(4, 4)).stats
    assert s.noise_rms == pytest.approx(0.05, rel=0.3)
    assert 0.15 <= s.supported_precision <= 0.4 and s.precision_below_noise
    # a noise-free curved surface: shape is not noise
    clean = scanmesh.triangulate(sample("first", 200000, seed=0), precision=0.05, nseg=(5, 5)).stats
    assert clean.supported_precision < 0.002 and not clean.precision_below_noise


def test_same_xy_pairs_are_named_and_removed_on_request():
    import scanmesh

    p = plane(20000)
    rng = np.random.default_rng(8)
    twins = p[rng.choice(len(p), 30, replace=False)].copy()
    twins[:, 2] += 1.0  # a point at the very XY of another, 1 mm above: no height field holds both at 0.01
    cloud = np.vstack([p, twins])
    s = scanmesh.triangulate(cloud, precision=0.01, nseg=(4, 4)).stats
    assert s.non_height_field_points >= 30 - 2 and not s.precision_met
    assert s.error >= 0.98  # kept in the error: they were not removed
    s = scanmesh.triangulate(cloud, precision=0.01, nseg=(4, 4), remove_non_height_field=True).stats
    assert s.precision_met and s.named_points_removed == s.non_height_field_points
    kept, removed = condition.drop_same_xy(cloud, 0.01)
    # the lower twin of each pair goes (and a neighbour or two under a raised twin), every raised twin stays
    assert 30 <= removed <= 36 and np.isin(twins[:, 2], kept[:, 2]).all()


def test_gross_outliers_are_named_not_pinned():
    import scanmesh

    p = plane(20000)
    rng = np.random.default_rng(9)
    spikes = np.column_stack([rng.uniform(2, 18, (5, 2)), np.full(5, 500.0)])
    cloud = np.vstack([p, spikes])
    s = scanmesh.triangulate(cloud, precision=0.01, nseg=(4, 4)).stats
    assert s.outlier_points == 5 and not s.precision_met
    assert any(abs(w[2] - 500.0) < 1e-9 for w in s.named_worst)
    s = scanmesh.triangulate(cloud, precision=0.01, nseg=(4, 4), remove_outliers=True).stats
    assert s.precision_met and s.named_points_removed == 5
