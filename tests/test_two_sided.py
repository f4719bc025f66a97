"""The two-sided guarantee: every covered point within the precision of the mesh, and every mesh
vertex within the precision of the data's own surface (a cloud's Delaunay interpolant, a raster's
bilinear one), measured by SciPy apart from the mesher (tests/surface_reference.py) and by
``scanmesh check``; no island of one or two triangles hanging on by a vertex."""

import json

import numpy as np
import pytest

import scanmesh
import surface_reference as ref
from scanmesh.cli import main
from scanmesh.referee.check import check_mesh, weld


def both_sides(result, cloud, precision, raster=None):
    """(points over, vertices over inside the domain, vertices over outside it, islands) of a result,
    by SciPy and matplotlib alone."""
    facets = result.facets()
    verts, tri = weld(facets)
    if raster is None:
        gap = ref.cloud_gap(verts, cloud)
    else:
        gap = ref.raster_gap(verts, *raster)
    zmax = float(np.abs(verts[:, 2]).max())
    star = ref.star_range_gap(verts, tri, cloud, ~np.isfinite(gap), result.stats.origin)
    points = check_mesh(facets, cloud, precision)["points_over_precision"]
    return (
        points,
        int(ref.over(gap, precision, zmax).sum()),
        int(ref.over(star, precision, zmax).sum()),
        ref.islands(tri)[0],
    )


def write_asc(path, z, cell=1.0):
    """An ESRI ASCII grid of z (row 0 the north row)."""
    ny, nx = z.shape
    head = f"ncols {nx}\nnrows {ny}\nxllcorner 0\nyllcorner 0\ncellsize {cell}\nNODATA_value -9999\n"
    path.write_text(head + "\n".join(" ".join(f"{v:.6f}" for v in row) for row in z) + "\n")


def test_a_raster_with_one_tall_pixel_holds_every_vertex_to_the_bilinear_surface(tmp_path):
    # a smooth dome and one pixel 8 above it: least squares alone floats the split vertices around it
    jj, ii = np.mgrid[0:60, 0:60].astype(float)
    z = 20 * np.exp(-((ii - 30) ** 2 + (jj - 30) ** 2) / 400.0)
    z[22, 37] += 8.0
    write_asc(tmp_path / "d.asc", z)
    out, js, cj = tmp_path / "m.stl", tmp_path / "m.json", tmp_path / "c.json"
    argv = ["triangulate", str(tmp_path / "d.asc"), "-o", str(out), "--precision", "0.2", "--json", str(js), "--quiet"]
    assert main(argv) == 0
    assert main(["check", str(out), str(tmp_path / "d.asc"), "--precision", "0.2", "--json", str(cj), "--quiet"]) == 0
    c, t = json.loads(cj.read_text()), json.loads(js.read_text())
    assert c["data_surface"].startswith("bilinear") and c["vertices_over"] == 0 and t["vertices_over"] == 0
    # SciPy's RegularGridInterpolator on the same pixel centres finds the same
    r = scanmesh.triangulate(_asc_cloud(z), precision=0.2, raster=(1.0, 1.0))
    grid = (z, 0.5, 0.5, 1.0, 1.0)  # row 0 the north row (the top), centres at i + 0.5
    points, inside, outside, islands = both_sides(r, _asc_cloud(z), 0.2, raster=grid)
    assert points == inside == outside == islands == 0


def _asc_cloud(z):
    ny, nx = z.shape
    jj, ii = np.mgrid[0:ny, 0:nx]
    return np.column_stack([ii.ravel() + 0.5, (ny - 1 - jj.ravel()) + 0.5, z.ravel()])


def test_the_tall_pixel_shows_the_old_spikes_without_the_guarantee():
    # the same raster through the paper's method: its vertex side is measured and reported, not held
    jj, ii = np.mgrid[0:60, 0:60].astype(float)
    z = 20 * np.exp(-((ii - 30) ** 2 + (jj - 30) ** 2) / 400.0)
    z[22, 37] += 8.0
    r = scanmesh.triangulate(_asc_cloud(z), precision=0.2, raster=(1.0, 1.0), method="paper", nseg=(6, 6))
    assert r.stats.max_vertex_error > 0.2 and r.stats.vertices_over > 0 and not r.stats.precision_met


def test_a_gap_narrower_than_min_hole_stays_meshed_and_its_vertices_stay_with_their_points():
    # a steep ramp with a gap 6 spacings wide across it: no data inside, meshed (narrower than --min-hole),
    # and a vertex there may not fly off where no point holds it
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 40, (6000, 2))
    xy = xy[np.abs(np.hypot(xy[:, 0] - 20, xy[:, 1] - 20) - 0) > 1.5]  # a round gap, about 6 spacings wide
    cloud = np.column_stack([xy, 3.0 * xy[:, 0] + 4 * np.sin(xy[:, 1] / 3)])
    r = scanmesh.triangulate(cloud, precision=0.05)
    assert r.stats.holes_opened == 0 and r.stats.gaps_meshed >= 1
    assert r.stats.precision_met and r.stats.vertices_over == 0
    points, inside, outside, islands = both_sides(r, cloud, 0.05)
    assert points == inside == outside == islands == 0


def test_split_vertices_between_samples_on_a_steep_slope_stay_on_the_data():
    # sparse samples of steep ridges: the midpoint of a long side lies between samples, where least
    # squares alone puts it wherever the points of its triangles pull it
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 60, (1500, 2))
    cloud = np.column_stack([xy, 12 * np.abs(np.sin(xy[:, 0] / 5)) + 8 * np.cos(xy[:, 1] / 4)])
    r = scanmesh.triangulate(cloud, precision=0.1)
    assert r.stats.precision_met and r.stats.vertices_over == 0
    points, inside, outside, islands = both_sides(r, cloud, 0.1)
    assert points == inside == outside == islands == 0
    c = check_mesh(r.facets(), cloud, 0.1)
    assert c["passed"] and c["vertices_over"] == 0 and c["max_vertex_error"] <= 0.1 + 1e-6


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_clouds_meet_both_sides(seed):
    # invariants on random clouds: both sides, one referee and the other, and no island
    rng = np.random.default_rng(seed)
    n = int(rng.integers(300, 4000))
    xy = rng.uniform(0, rng.uniform(5, 50), (n, 2))
    a, b = rng.uniform(0.1, 2.0, 2)
    cloud = np.column_stack([xy, a * np.sin(xy[:, 0] / (1 + 3 * b)) + b * np.cos(xy[:, 1] / (1 + 2 * a))])
    precision = float(rng.choice([0.01, 0.05, 0.2]))
    r = scanmesh.triangulate(cloud, precision=precision)
    assert r.stats.precision_met
    points, inside, outside, islands = both_sides(r, cloud, precision)
    assert points == inside == outside == islands == 0
    assert check_mesh(r.facets(), cloud, precision)["passed"]


def test_check_fails_a_mesh_with_a_vertex_no_point_holds():
    # a flat cloud and a grid mesh over it, one vertex 5 up in the middle of four empty triangles
    g = np.linspace(0, 4, 5)
    gx, gy = np.meshgrid(g, g)
    verts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(25)])
    verts[12, 2] = 5.0  # (2, 2)
    tri = []
    for j in range(4):
        for i in range(4):
            a, b, c, d = j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i + 1, (j + 1) * 5 + i
            tri += [[a, b, c], [a, c, d]]
    facets = verts[np.array(tri)]
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 4, (3000, 2))
    xy = xy[(np.abs(xy[:, 0] - 2) > 1.05) | (np.abs(xy[:, 1] - 2) > 1.05)]  # no point under its triangles
    cloud = np.column_stack([xy, np.zeros(len(xy))])
    c = check_mesh(facets, cloud, precision=0.1)
    assert c["max_error"] < 1e-12 and c["points_over_precision"] == 0  # the one-sided referee saw nothing
    assert not c["passed"] and c["vertices_over"] >= 1
    assert c["max_vertex_error"] == pytest.approx(5.0) or c["vertex_outside_excess"] == pytest.approx(5.0)
    flat = facets.copy()
    flat[..., 2] = 0.0
    assert check_mesh(flat, cloud, precision=0.1)["passed"]


def test_check_fails_a_raster_mesh_with_a_spike_between_pixels(tmp_path):
    jj, ii = np.mgrid[0:20, 0:20].astype(float)
    write_asc(tmp_path / "d.asc", 0.1 * ii)
    r = scanmesh.triangulate(_asc_cloud(0.1 * ii), precision=0.05, raster=(1.0, 1.0))
    r.to_stl(tmp_path / "good.stl", units="metre")  # an ESRI grid is metres
    assert main(["check", str(tmp_path / "good.stl"), str(tmp_path / "d.asc"), "--precision", "0.05", "--quiet"]) == 0
    v, t = weld(r.facets())
    v[np.argmin(np.hypot(v[:, 0] - 10, v[:, 1] - 10)), 2] += 1.0  # one vertex a metre up
    from scanmesh.io.stl import write_stl

    write_stl(tmp_path / "bad.stl", v, t, units="metre")
    cj = tmp_path / "c.json"
    code = main(["check", str(tmp_path / "bad.stl"), str(tmp_path / "d.asc"), "--precision", "0.05", "--json", str(cj)])
    c = json.loads(cj.read_text())
    assert code == 1 and c["vertices_over"] >= 1


def test_no_island_hangs_on_by_a_vertex_beyond_a_notch():
    # a few points beyond a narrow empty notch: their triangles join the rest by a side, not a corner
    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 30, (5000, 2))
    xy = xy[~((xy[:, 0] > 14) & (xy[:, 0] < 16) & (xy[:, 1] > 20))]  # a notch from the top edge
    xy = np.vstack([xy, [[15.0, 29.5], [15.2, 29.0]]])  # two points in it, near the edge
    cloud = np.column_stack([xy, 0.05 * xy[:, 0] + 0.02 * xy[:, 1] ** 1.5])
    r = scanmesh.triangulate(cloud, precision=0.01)
    verts, tri = weld(r.facets())
    assert ref.islands(tri)[0] == 0
    assert r.stats.covered_fraction == 1.0 and r.stats.precision_met


def test_the_paper_method_keeps_its_mesh_and_reports_its_vertex_side():
    from scanmesh.tools.samples import sample

    cloud = sample("first", 200000, seed=0)
    r = scanmesh.triangulate(cloud, precision=0.05, nseg=(5, 5), method="paper")
    s = r.stats
    assert (s.triangles, s.vertices) == (2686, 1436)  # test_golden's: the paper's mesh, as published
    assert s.vertices_measured > 0 and s.vertices_over > 0  # its vertex side, measured honestly
    assert s.vertices_clamped == 0 and s.guard_pins == 0  # ... and not held


def _holes_on_a_wall():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 100, (200000, 2))
    for cx, cy in ((30, 50), (70, 50)):
        xy = xy[np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) > 9]
    return np.column_stack([xy, 0.002 * (xy[:, 0] - 50) ** 2 + 1.5 * np.sin(xy[:, 1] / 6)])


def test_vertices_outside_a_steep_rim_are_fitted_in_their_range_by_refinement(monkeypatch):
    """A coarse grid's corners in two holes on a curved wall: least squares extrapolates them past
    their points' z range. Refinement's last rounds box them in that range and go on (splits, pins,
    heights), so the guard has nothing left to pin; left to the guard alone, its pins (heights held)
    were the only repair (the paper's mask at 0.05: 22,434 of them, 5x the triangles)."""
    from scanmesh.stages import refine

    cloud = _holes_on_a_wall()
    r = scanmesh.triangulate(cloud, precision=0.01, nseg=(10, 10))
    assert both_sides(r, cloud, 0.01) == (0, 0, 0, 0)
    assert r.stats.guard_pins == 0
    monkeypatch.setattr(refine, "BOX_OUTSIDE_ROUNDS", 0)
    late = scanmesh.triangulate(cloud, precision=0.01, nseg=(10, 10))
    assert late.stats.guard_pins > 10 and late.stats.triangles > r.stats.triangles


def test_a_lone_pinned_triangle_wider_than_min_hole_is_joined_not_left_an_island():
    """`sample second` 200 k at 0.05: trimming left one triangle (one pinned point at its corner,
    3.1 wide against a min-hole of 2.5) touching the rest at a vertex; a piece of one or two
    triangles is joined however wide it is."""
    from scanmesh.samples import sample

    cloud = sample("second", 200000, seed=0)
    r = scanmesh.triangulate(cloud, precision=0.05)
    assert both_sides(r, cloud, 0.05) == (0, 0, 0, 0)
    assert check_mesh(r.facets(), cloud, 0.05)["vertices_over"] == 0


def test_a_point_four_float32_steps_beside_a_facet_is_the_facet_across_s_only():
    """The reference's 'on a side' is two float32 steps of the facet's own corners: a point 4 steps
    (at x about 72) beyond the side of the only facet of a vertex outside the domain is not that
    facet's, as check finds, however far from the origin the mesh's other vertices lie."""
    verts = np.array([[70.0, 70.0, 0.0], [74.0, 70.0, 0.0], [72.0, 74.0, 0.0], [72.0, 66.0, 5.0], [178.0, 0, 0]])
    tri = np.array([[0, 1, 2], [1, 0, 3]])
    step = 2.0**-17  # float32's at 72
    pts = np.array([[72.0, 70.0 - 4 * step, 5.0], [72.0, 67.0, 0.0]])  # in facet 1, 4 steps from facet 0's side
    lo, _ = ref.facet_ranges(verts, tri, pts, reach=2 * 2.0**-23 * 178.0)  # the whole mesh's step
    assert lo[0] == 5.0
    outside = np.array([False, False, True, False, False])
    assert ref.star_range_gap(verts, tri, pts, outside)[2] == 0.0  # facet 0 holds none: facet 1's range [0, 5]
    pts[0, 1] = 70.0 - step  # one step beside: on the side, in both
    assert ref.star_range_gap(verts, tri, pts, outside)[2] == 5.0


def test_the_surface_buckets_are_a_stable_sort_by_bucket_on_any_thread_count():
    from scanmesh.core.threads import cores
    from scanmesh.stages.surface.buckets import cloud_index

    rng = np.random.default_rng(5)
    cloud = np.column_stack([rng.uniform(-50, 50, (300000, 2)), rng.normal(size=300000)])
    lo, hi = np.array([-40.0, -45.0]), np.array([40.0, 45.0])  # points beyond go to the edge's buckets
    ix = cloud_index(cloud, np.zeros(3), lo, hi, 0.2)
    bx = np.clip(np.floor((cloud[:, 0] - ix.x0) / ix.h), 0, ix.nx - 1).astype(np.int64)
    by = np.clip(np.floor((cloud[:, 1] - ix.y0) / ix.h), 0, ix.ny - 1).astype(np.int64)
    bucket = by * ix.nx + bx
    assert np.array_equal(ix.items, np.argsort(bucket, kind="stable"))
    assert np.array_equal(ix.start, np.r_[0, np.cumsum(np.bincount(bucket, minlength=ix.nx * ix.ny))])
    assert cores() >= 1
