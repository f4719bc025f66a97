"""`scanmesh check` on meshes built by hand, each fault with its exact figure."""

import numpy as np
import pytest

from scanmesh.cli import main
from scanmesh.io.meshes import read_mesh
from scanmesh.io.stl import write_stl
from scanmesh.referee.check import check_mesh


def grid_facets(n=4, size=4.0, z=lambda x, y: 0.0 * x):
    """An n x n grid of the square [0, size]^2, two CCW facets per cell."""
    g = np.linspace(0, size, n + 1)
    out = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = (g[i], g[j]), (g[i + 1], g[j]), (g[i + 1], g[j + 1]), (g[i], g[j + 1])
            out += [[a, b, c], [a, c, d]]
    f = np.array(out, dtype=np.float64)
    return np.concatenate([f, z(f[..., 0], f[..., 1])[..., None]], axis=2)


def cloud_on(fn, n=20000, size=4.0, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, size, (n, 2))
    return np.column_stack([xy, fn(xy[:, 0], xy[:, 1])])


def plane(x, y):
    return 0.2 * x - 0.1 * y + 1.0


def test_good_mesh_passes():
    # 0.01: the grid's corners lie a little beyond the random points, so the plane there is a little
    # beyond their points' z range (the vertex side's rule outside the data)
    r = check_mesh(grid_facets(z=plane), cloud_on(plane), precision=0.01)
    assert r["passed"] and r["valid"]
    assert r["max_error"] < 1e-12
    assert (r["triangles"], r["vertices"], r["boundary_edges"]) == (32, 25, 16)
    assert r["covered_fraction"] == 1.0
    assert r["overlaps"] == r["t_junctions"] == r["non_manifold_edges"] == 0
    assert r["overreach_fraction"] == 0.0


def test_known_maximum_error_and_worst_point():
    cloud = cloud_on(plane)
    cloud[123, 2] += 0.3
    cloud[456, 2] -= 0.1
    r = check_mesh(grid_facets(z=plane), cloud, precision=0.2)
    assert r["max_error"] == pytest.approx(0.3, abs=1e-12)
    assert r["worst_point"] == pytest.approx(list(cloud[123]))
    assert r["worst_point_signed_error"] == pytest.approx(0.3)
    assert r["points_over_precision"] == 1
    assert not r["passed"] and r["valid"]
    rms = np.sqrt((0.3**2 + 0.1**2) / len(cloud))
    assert r["rms_error"] == pytest.approx(rms, rel=1e-9)


def test_points_outside_are_not_covered():
    cloud = np.vstack([cloud_on(plane, 1000), [[10.0, 10.0, 0.0], [-1.0, 2.0, 0.0]]])
    r = check_mesh(grid_facets(z=plane), cloud)
    assert r["points_covered"] == 1000 and r["points"] == 1002


def test_t_junction_is_found():
    f = np.array(
        [
            [[0, 0, 0], [2, 0, 0], [0, 2, 0]],
            [[2, 0, 0], [2, 2, 0], [1, 1, 0]],  # (1, 1) lies inside the first facet's side
            [[1, 1, 0], [2, 2, 0], [0, 2, 0]],
        ],
        dtype=float,
    )
    r = check_mesh(f, cloud_on(lambda x, y: 0 * x, 100, 2.0))
    assert r["t_junctions"] == 1
    assert r["overlaps"] == 0 and not r["valid"]


def test_overlap_is_found():
    f = grid_facets(2, 2.0)
    f = np.concatenate([f, [[[0.5, 0.5, 0], [1.5, 0.5, 0], [0.5, 1.5, 0]]]])
    r = check_mesh(f, cloud_on(lambda x, y: 0 * x, 100, 2.0))
    # both facets of cell (0,0) and the facet of cells (1,0) and (0,1) that
    # borders the diagonal; the other facet of each it touches at a corner only
    assert r["overlaps"] == 4
    assert not r["valid"]


def test_flipped_facet_and_bad_normal():
    f = grid_facets(2, 2.0)
    f[3] = f[3][::-1]
    normals = np.tile([0.0, 0.0, 1.0], (len(f), 1))
    normals[5] = [0.0, 0.0, -1.0]
    r = check_mesh(f, cloud_on(lambda x, y: 0 * x, 100, 2.0), normals=normals)
    assert r["downward_facets"] == 1
    # facet 3 (flipped, normal stored up) and facet 5 (stored down) disagree
    assert r["normals_disagree"] == 2
    assert not r["valid"]


def test_degenerate_and_non_manifold():
    f = grid_facets(2, 2.0)
    extra = [
        [[0, 0, 0], [1, 0, 0], [1, 0, 0.5]],  # zero XY area
        [[0, 0, 0], [1, 0, 0], [0.5, -1, 0]],
        [[0, 0, 0], [1, 0, 0], [0.5, -2, 0]],
    ]
    r = check_mesh(np.concatenate([f, extra]), cloud_on(lambda x, y: 0 * x, 100, 2.0))
    assert r["degenerate_facets"] == 1
    assert r["non_manifold_edges"] == 1  # edge (0,0)-(1,0) has four facets
    assert not r["valid"]


def test_bridged_hole_is_overreach():
    cloud = cloud_on(plane, 200000, 4.0, seed=2)
    hole = np.hypot(cloud[:, 0] - 2, cloud[:, 1] - 2) < 1.0
    r = check_mesh(grid_facets(z=plane), cloud[~hole])
    assert r["overreach_fraction"] == pytest.approx(np.pi / 16, abs=0.02)


def test_stl_files_roundtrip(tmp_path):
    f = grid_facets(z=plane)
    verts, idx = np.unique(f.reshape(-1, 3), axis=0, return_inverse=True)
    for ascii in (False, True):
        path = tmp_path / f"m{int(ascii)}.stl"
        write_stl(path, verts, idx.reshape(-1, 3), ascii=ascii)
        facets, normals, _ = read_mesh(path)
        assert facets.shape == (32, 3, 3)
        assert np.allclose(normals[:, 2], np.full(32, 1 / np.sqrt(1 + 0.2**2 + 0.1**2)), atol=1e-6)


@pytest.mark.parametrize(
    "content",
    [
        b"",
        b"solid x\nfacet normal 0 0 1\n outer loop\n vertex 0 0 0\n",
        b"\x00\x01garbage" * 20,
        b"ply\nformat ascii 1.0\nelement vertex 3\n",
    ],
)
def test_unreadable_mesh_exits_2(content, tmp_path, capsys):
    mesh = tmp_path / "m.stl"
    mesh.write_bytes(content)
    cloud = tmp_path / "c.xyz"
    cloud.write_text("0 0 0\n1 0 0\n0 1 0\n")
    assert main(["check", str(mesh), str(cloud)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1


def test_truncated_binary_stl_exits_2(tmp_path, capsys):
    f = grid_facets(z=plane)
    verts, idx = np.unique(f.reshape(-1, 3), axis=0, return_inverse=True)
    write_stl(tmp_path / "m.stl", verts, idx.reshape(-1, 3))
    data = (tmp_path / "m.stl").read_bytes()
    (tmp_path / "t.stl").write_bytes(data[:-20])
    (tmp_path / "c.xyz").write_text("0 0 0\n1 0 0\n0 1 0\n")
    assert main(["check", str(tmp_path / "t.stl"), str(tmp_path / "c.xyz")]) == 2


def test_exit_1_when_over_precision(tmp_path, capsys):
    f = grid_facets(z=plane)
    verts, idx = np.unique(f.reshape(-1, 3), axis=0, return_inverse=True)
    write_stl(tmp_path / "m.stl", verts, idx.reshape(-1, 3))
    cloud = cloud_on(plane, 500)
    cloud[0, 2] += 1.0
    np.save(tmp_path / "c.npy", cloud)
    assert main(["check", str(tmp_path / "m.stl"), str(tmp_path / "c.npy"), "--precision", "0.5", "--quiet"]) == 1
    assert main(["check", str(tmp_path / "m.stl"), str(tmp_path / "c.npy"), "--precision", "1.5", "--quiet"]) == 0


@pytest.mark.parametrize("cells", [(97, 61), (400, 23), (64, 64)])
def test_overreach_cells_are_the_centres_that_locate_finds(cells):
    """_overreach marks the grid cells whose centre lies in a facet by testing each facet's box:
    the same cells as locating every centre, on a trimmed mesh with a hole and centres on edges."""
    import scanmesh
    from scanmesh.referee.coverage import centres_in_mesh
    from scanmesh.referee.locate import facet_index, facet_table, locate

    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 20, (20000, 2))
    xy = xy[(np.hypot(xy[:, 0] - 10, xy[:, 1] - 10) < 9.5) & (np.hypot(xy[:, 0] - 7, xy[:, 1] - 9) > 2.5)]
    r = scanmesh.triangulate(np.column_stack([xy, np.sin(xy[:, 0] / 3)]), 0.02, nseg=(16, 16))
    meshes = [(r.vertices, r.triangles), (grid_facets(8, 8.0).reshape(-1, 3), np.arange(128 * 3).reshape(-1, 3))]
    for v, tri in meshes:
        v = v - 0.5 * (v.min(axis=0) + v.max(axis=0))
        vx, vy = np.ascontiguousarray(v[:, 0]), np.ascontiguousarray(v[:, 1])
        nx, ny = cells
        w = max(np.ptp(vx) / nx, np.ptp(vy) / ny) * (1 + 1e-12)
        gx, gy = np.meshgrid(vx.min() + (np.arange(nx) + 0.5) * w, vy.min() + (np.arange(ny) + 0.5) * w)
        grid = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
        found = locate(v, tri, grid, np.zeros(3), facet_index(vx, vy, tri))[0] >= 0
        marked = np.zeros(nx * ny, np.bool_)
        centres_in_mesh(facet_table(vx, vy, tri), vx.min(), vy.min(), w, nx, ny, marked)
        assert 0 < found.sum() < len(found) or tri.shape[0] == 128
        assert (marked == found).all()


def test_error_summary_matches_numpy():
    """The referee's one-pass summary of the errors: numpy's count, first argmax (ties included),
    maximum, sum of squares and count over the precision, uncovered points (err 0) included."""
    from scanmesh.referee.coverage import error_summary

    rng = np.random.default_rng(21)
    err = np.round(rng.normal(0, 1, 100_003), 1)  # many ties, the largest too
    owner = np.where(rng.random(len(err)) < 0.1, -1, 1)
    err[owner < 0] = 0.0
    covered, worst, top, sq, over = error_summary(owner, err, 0.5)
    assert covered == (owner >= 0).sum() and worst == np.argmax(np.abs(err)) and top == np.abs(err).max()
    assert sq == pytest.approx(np.dot(err, err), rel=1e-12) and over == (np.abs(err) > 0.5).sum()


def test_the_referees_box_pairs_are_every_point_in_every_box():
    """box_pairs (the referee's grid join, in place of a k-d tree) against a brute force: boxes of
    every size, infinite sides, empty and NaN boxes, points stacked on one place."""
    from scanmesh.referee.surface import box_pairs

    rng = np.random.default_rng(3)
    q = np.vstack([rng.uniform(0, 90, (5000, 2)), np.full((40, 2), 12.5)])
    c = rng.uniform(-10, 100, (300, 2))
    half = rng.choice([0.01, 1.0, 3.0, 40.0], (300, 1))
    lo, hi = c - half, c + half
    lo[:5, 0], hi[5:10, 1] = -np.inf, np.inf  # open on one side: every point that way
    lo[10:15], hi[10:15] = hi[10:15], lo[10:15]  # empty
    lo[15, 0] = np.nan
    b, p = box_pairs(lo, hi, q)
    want = set()
    for i in range(len(lo)):
        hit = (q[:, 0] >= lo[i, 0]) & (q[:, 0] <= hi[i, 0]) & (q[:, 1] >= lo[i, 1]) & (q[:, 1] <= hi[i, 1])
        want |= {(i, j) for j in np.flatnonzero(hit)}
    assert len(b) == len(want) and set(zip(b.tolist(), p.tolist(), strict=True)) == want
    assert all(i not in set(b.tolist()) for i in range(10, 16))


def test_the_referees_close_pairs_are_scipys_query_pairs_sorted():
    from scipy.spatial import cKDTree

    from scanmesh.referee.surface import close_pairs

    rng = np.random.default_rng(4)
    xy = np.vstack([rng.uniform(0, 50, (3000, 2)), rng.uniform(0, 1e-6, (20, 2))])
    for r in (1e-7, 0.3, 2.0):
        assert close_pairs(xy, r) == sorted(cKDTree(xy).query_pairs(r))
