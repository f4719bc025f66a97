"""Analytic cases with known answers."""

import numpy as np
import pytest

import scanmesh
from conftest import plane_cloud
from helpers import lower_triangle_points, referee, square_with_triangle_layout


@pytest.mark.parametrize("method", ["paper", "ours"])
def test_plane_is_met_by_the_initial_grid_without_splits(method):
    cloud = plane_cloud(4000)  # sparse enough that a vertex star holds under COARSEN_MAX_POINTS points
    r = scanmesh.triangulate(cloud, precision=1e-5, nseg=(4, 2), method=method)
    if method == "paper":  # the only error left is the float32 rounding of the written vertices
        assert r.stats.error < 2e-6
    else:  # ours holds the padded grid's corners within their points' z range (the two-sided rule)
        assert r.stats.error <= 1e-5 and r.stats.vertices_over == 0
    assert r.stats.covered_fraction == 1.0
    if method == "paper":
        assert sum(r.stats.splits.values()) == 0
        assert (r.stats.triangles, r.stats.vertices) == (2 * 4 * 2, 5 * 3)
    else:
        # coarsening merges the grid's interior vertices away; the padded outline's corners may not
        # extrapolate the plane past their points' z range (the two-sided rule): refinement's last
        # rounds box them there and split the corner triangles that then miss, and the guard pins
        # what is left; nothing else is split
        assert r.stats.collapsed_edges > 0
        assert sum(r.stats.splits.values()) + r.stats.guard_pins <= 12


def test_grid_counts_match_table_3_case_1():
    # 2x2 rectangles give 8 triangles and 9 vertices
    r = scanmesh.triangulate(plane_cloud(), precision=1.0, nseg=(2, 2), regular=True)
    assert (r.stats.triangles, r.stats.vertices) == (8, 9)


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
    assert rep["max_error"] == pytest.approx(r.stats.error, abs=1e-9)
    assert r.stats.unreachable_triangles == 0


def test_paraboloid_needs_more_triangles_for_tighter_precision():
    # linear interpolation error of c|x|^2 scales with h^2: a 4x tighter
    # precision needs about 4x the triangles (between 2x and 8x here)
    cloud = paraboloid(60000)
    n1 = scanmesh.triangulate(cloud, precision=0.02, nseg=(4, 4)).stats.triangles
    n2 = scanmesh.triangulate(cloud, precision=0.005, nseg=(4, 4)).stats.triangles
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
    assert r.stats.splits["cat1_corner_kept"] >= 1
    # the empty rest of the lower triangle is not bridged over
    assert rep["overreach_fraction"] < 0.1


def test_empty_corner_gives_category_2():
    pts = lower_triangle_points(6000)
    pts = pts[np.hypot(pts[:, 0] - 10, pts[:, 1]) > 4.0]
    r, rep = _splits(square_with_triangle_layout(pts))
    assert r.stats.splits["cat2_corner_cut"] >= 1


def test_empty_side_gives_category_3():
    pts = lower_triangle_points(6000)
    pts = pts[np.hypot(pts[:, 0] - 5, pts[:, 1]) > 3.8]  # gap at the middle of the bottom side (threshold 3)
    r, rep = _splits(square_with_triangle_layout(pts))
    assert r.stats.splits["cat3_midpoint"] >= 1


def test_points_far_from_every_vertex_give_category_4():
    rng = np.random.default_rng(4)
    blob = np.array([20 / 3, 10 / 3]) + rng.uniform(-1.0, 1.0, (3000, 2))
    blob = blob[blob[:, 1] < blob[:, 0]]
    r, rep = _splits(square_with_triangle_layout(blob))
    assert r.stats.splits["cat4_far_corner_cut"] >= 1


def test_precision_below_the_noise_is_still_met_and_said():
    # noise of 0.05 mm at 0.001 mm, asked for with below_noise: the run says so before meshing and
    # goes on to meet it (by pins; without below_noise it is refused, tests/test_red_team.py)
    rng = np.random.default_rng(5)
    cloud = plane_cloud(5000)
    cloud[:, 2] += rng.normal(0, 0.05, len(cloud))
    seen = {}
    r = scanmesh.triangulate(
        cloud,
        precision=0.001,
        nseg=(2, 2),
        below_noise=True,
        progress=lambda stage, **kw: seen.setdefault(stage, kw),
    )
    s = r.stats
    assert seen["noise"]["supported_precision"] > 0.001  # said before meshing
    assert s.precision_below_noise
    assert s.precision_met and s.pinned_points > 0.5 * len(cloud)
    rep = referee(r, cloud, 0.001)
    assert rep["passed"] and rep["covered_fraction"] == 1.0, rep


def bumpy(n, seed):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 50, (n, 2))
    z = 3 * np.sin(xy[:, 0] / 4) * np.cos(xy[:, 1] / 5) + 0.5 * np.sin(xy[:, 0] + xy[:, 1])
    return np.column_stack([xy, z])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sparse_bumpy_cloud_at_a_tight_precision_meets_it_everywhere(seed):
    # 2,000 points, features a few points wide: most triangles end with 0-2 points
    cloud = bumpy(2000, seed)
    r = scanmesh.triangulate(cloud, precision=0.001)
    rep = referee(r, cloud, 0.001)
    assert rep["passed"], rep
    assert rep["covered_fraction"] == 1.0
    assert r.stats.unreachable_triangles == 0 and r.stats.precision_met


def test_full_raster_is_covered_and_met():
    # a lattice (every child of a lattice triangle gets 1-2 collinear points: the paper's method stalls)
    y, x = np.mgrid[0:60, 0:80]
    z = np.round(20 * np.sin(x / 9.0) * np.cos(y / 7.0))  # integer heights, flat terraces included
    cloud = np.column_stack([x.ravel() + 0.5, y.ravel() + 0.5, z.ravel()]).astype(float)
    r = scanmesh.triangulate(cloud, precision=0.5)
    rep = referee(r, cloud, 0.5)
    assert rep["passed"] and rep["covered_fraction"] == 1.0 and rep["holes"] == 0, rep
    paper = scanmesh.triangulate(cloud, precision=0.5, method="paper").stats
    assert not paper.precision_met  # the published termination cannot get there


def test_pinholes_stay_meshed_and_real_holes_open():
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 40, (60000, 2))
    spacing = np.sqrt(40 * 40 / 60000)
    keep = np.hypot(xy[:, 0] - 12, xy[:, 1] - 20) > 5.0  # a real hole, 10 mm across
    keep &= np.hypot(xy[:, 0] - 30, xy[:, 1] - 20) > 2 * spacing  # a sampling gap, 4 spacings across
    cloud = np.column_stack([xy[keep], 0.05 * xy[keep, 0] + 0.02 * np.sin(xy[keep, 1])])
    r = scanmesh.triangulate(cloud, precision=0.01)
    rep = referee(r, cloud, 0.01)
    assert rep["passed"], rep
    # the real hole, and only it (4 area / perimeter of its jagged polygon reads below its 10 mm)
    assert rep["holes"] == 1 and rep["hole_narrowest"] > 6.0
    assert r.stats.holes_opened == 1
