"""Analytic cases with known answers."""

import numpy as np
import pytest

import scanmesh
from conftest import plane_cloud
from helpers import lower_triangle_points, referee, square_with_triangle_layout


def test_plane_is_met_by_the_initial_grid_without_splits():
    cloud = plane_cloud()
    # the only error left is the float32 rounding of the written vertices
    r = scanmesh.triangulate(cloud, precision=1e-5, nseg=(4, 2))
    assert r.stats["error"] < 2e-6
    assert sum(r.stats["splits"].values()) == 0
    assert r.stats["triangles"] == 2 * 4 * 2
    assert r.stats["vertices"] == 5 * 3
    assert r.stats["covered_fraction"] == 1.0


def test_grid_counts_match_table_3_case_1():
    # 2x2 rectangles give 8 triangles and 9 vertices
    r = scanmesh.triangulate(plane_cloud(), precision=1.0, nseg=(2, 2), regular=True)
    assert (r.stats["triangles"], r.stats["vertices"]) == (8, 9)


def paraboloid(n, seed=0, curvature=0.02):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-10, 10, (n, 2))
    return np.column_stack([xy, curvature * (xy**2).sum(axis=1)])


@pytest.mark.parametrize("precision", [0.05, 0.01, 0.005])
def test_paraboloid_meets_each_precision(precision):
    cloud = paraboloid(60000)
    r = scanmesh.triangulate(cloud, precision=precision, nseg=(4, 4))
    rep = referee(r, cloud, precision)
    assert rep["passed"], rep
    assert rep["max_error"] == pytest.approx(r.stats["error"], abs=1e-9)
    assert r.stats["unreachable_triangles"] == 0


def test_paraboloid_needs_more_triangles_for_tighter_precision():
    # linear interpolation error of c|x|^2 scales with h^2: a 4x tighter
    # precision needs about 4x the triangles (between 2x and 8x here)
    cloud = paraboloid(60000)
    n1 = scanmesh.triangulate(cloud, precision=0.02, nseg=(4, 4)).stats["triangles"]
    n2 = scanmesh.triangulate(cloud, precision=0.005, nseg=(4, 4)).stats["triangles"]
    assert 2.0 * n1 < n2 < 8.0 * n1


def _splits(cloud, **kw):
    r = scanmesh.triangulate(cloud, precision=0.01, nseg=(1, 1), area_min=0.05, **kw)
    rep = referee(r, cloud)
    assert rep["valid"], rep
    return r, rep


def test_points_near_one_vertex_give_category_1():
    rng = np.random.default_rng(3)
    ang = rng.uniform(np.pi / 2, np.pi, 3000)  # inside the lower triangle near (10, 0)
    rad = 2.0 * np.sqrt(rng.uniform(0, 1, 3000))
    near = np.column_stack([10 + rad * np.cos(ang), rad * np.sin(ang)])
    near = near[near[:, 1] < near[:, 0]]
    r, rep = _splits(square_with_triangle_layout(near))
    assert r.stats["splits"]["cat1_corner_kept"] >= 1
    # the empty rest of the lower triangle is not bridged over
    assert rep["overreach_fraction"] < 0.1


def test_empty_corner_gives_category_2():
    pts = lower_triangle_points(6000)
    pts = pts[np.hypot(pts[:, 0] - 10, pts[:, 1]) > 4.0]
    r, rep = _splits(square_with_triangle_layout(pts))
    assert r.stats["splits"]["cat2_corner_cut"] >= 1


def test_empty_side_gives_category_3():
    pts = lower_triangle_points(6000)
    pts = pts[np.hypot(pts[:, 0] - 5, pts[:, 1]) > 3.8]  # gap at the middle of the bottom side (threshold 3)
    r, rep = _splits(square_with_triangle_layout(pts))
    assert r.stats["splits"]["cat3_midpoint"] >= 1


def test_points_far_from_every_vertex_give_category_4():
    rng = np.random.default_rng(4)
    blob = np.array([20 / 3, 10 / 3]) + rng.uniform(-1.0, 1.0, (3000, 2))
    blob = blob[blob[:, 1] < blob[:, 0]]
    r, rep = _splits(square_with_triangle_layout(blob))
    assert r.stats["splits"]["cat4_far_corner_cut"] >= 1


def test_precision_below_point_spacing_is_reported_not_looped():
    # noise of 0.05 mm cannot be met at 0.001 mm: the run ends and says where
    rng = np.random.default_rng(5)
    cloud = plane_cloud(5000)
    cloud[:, 2] += rng.normal(0, 0.05, len(cloud))
    r = scanmesh.triangulate(cloud, precision=0.001, nseg=(2, 2))
    s = r.stats
    assert not s["precision_met"]
    assert s["unreachable_triangles"] > 0
    assert s["unreachable_max_error"] == pytest.approx(s["error"])
    assert s["covered_fraction"] > 0.99
    assert referee(r, cloud)["valid"]
