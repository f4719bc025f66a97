"""Kernels against their plain NumPy twins (tests/naive.py) on small inputs."""

import numpy as np
import pytest

import naive
import scanmesh
from scanmesh.core import layout, predicates, tolerances
from scanmesh.core.layout import FILTERED, FIT_OK, N_STAT, ST_NEAR_S, ST_ZMAX, ST_ZMIN
from scanmesh.core.mesh import Mesh
from scanmesh.stages import fit, lsq, lsq_solve, lsq_system
from scanmesh.stages.moves import base as moves
from scanmesh.stages.moves import flip


def test_fit_range_is_least_squares():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 1, 200), rng.uniform(0, 1, 200)
    z = 0.3 * x - 0.7 * y + 2 + rng.normal(0, 0.01, 200)
    plane, stat = np.zeros(3), np.zeros(N_STAT)
    st, err = fit.fit_range(x, y, z, 0, 200, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, plane, stat)
    ref = naive.plane_fit(x, y, z)
    assert st == FIT_OK and np.allclose(plane, ref, atol=1e-10)
    assert err == pytest.approx(np.abs(z - (ref[0] * x + ref[1] * y + ref[2])).max(), abs=1e-10)
    assert stat[ST_NEAR_S] == pytest.approx(np.hypot(x, y).min())
    assert (stat[ST_ZMIN], stat[ST_ZMAX]) == (z.min(), z.max())


def test_partition_matches_boolean_masks():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (500, 3))
    px, py, pz = (p[:, k].copy() for k in range(3))
    l1, l2 = np.array([0.0, -1, 0.2, 1]), np.array([-1.0, 0.1, 1, -0.3])
    c0, c1 = moves.partition(px, py, pz, 0, 500, l1, l2, True)
    r0 = naive.orient(l1[:2], l1[2:], p) >= 0
    r1 = ~r0 & (naive.orient(l2[:2], l2[2:], p) >= 0)
    assert (c0, c1) == (r0.sum(), r1.sum())
    got = np.column_stack([px, py, pz])
    for part, mask in ((got[:c0], r0), (got[c0 : c0 + c1], r1), (got[c0 + c1 :], ~r0 & ~r1)):
        assert sorted(map(tuple, part)) == sorted(map(tuple, p[mask]))


def test_star_partition_gives_each_point_one_wedge():
    rng = np.random.default_rng(2)
    a, b, c, m = np.array([0.0, 0]), np.array([4.0, 0]), np.array([1.0, 3]), np.array([1.5, 1.0])
    lam = rng.dirichlet([1, 1, 1], 400)
    q = lam @ np.array([a, b, c])
    q = np.vstack([q, [m, a, b, c, 0.5 * (a + m)]])  # points on the rays and at the corners too
    px, py, pz = q[:, 0].copy(), q[:, 1].copy(), np.arange(len(q), dtype=float)
    c0, c1 = moves.partition_star(px, py, pz, 0, len(q), *m, *a, *b, *c)
    parts = [(0, c0, (a, b, m)), (c0, c0 + c1, (b, c, m)), (c0 + c1, len(q), (c, a, m))]
    assert sum(hi - lo for lo, hi, _ in parts) == len(q)
    for lo, hi, tri in parts:
        pts = np.column_stack([px[lo:hi], py[lo:hi]])
        for u, v in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            assert (naive.orient(u, v, pts) >= -1e-12).all()  # inside (or on) its own child


def test_incircle_matches_the_circumcircle():
    rng = np.random.default_rng(3)
    for _ in range(200):
        t = rng.uniform(0, 1, (3, 2))
        if naive.orient(t[0], t[1], t[2:3])[0] < 0:
            t = t[::-1]
        d = rng.uniform(-0.5, 1.5, 2)
        ax, ay, bx, by, cx, cy = t.ravel()
        # circumcentre
        den = 2 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
        ux = ((ax**2 + ay**2) * (by - cy) + (bx**2 + by**2) * (cy - ay) + (cx**2 + cy**2) * (ay - by)) / den
        uy = ((ax**2 + ay**2) * (cx - bx) + (bx**2 + by**2) * (ax - cx) + (cx**2 + cy**2) * (bx - ax)) / den
        inside = np.hypot(d[0] - ux, d[1] - uy) < np.hypot(ax - ux, ay - uy)
        assert (predicates.incircle(ax, ay, bx, by, cx, cy, *d) > 0) == inside


def test_lsq_heights_match_a_dense_least_squares():
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 6, (3000, 2))
    z = np.sin(xy[:, 0]) + 0.3 * xy[:, 1] ** 2
    cloud = np.column_stack([xy, z])
    r = scanmesh.triangulate(cloud, precision=10.0, nseg=(3, 2), regular=True)
    v, tri = r.vertices, r.triangles
    ref = naive.mesh_heights_lsq(v[:, :2], tri, cloud)
    assert np.allclose(v[:, 2], ref, atol=1e-5)  # float32 output, hinge prior of weight 1e-6
    assert r.stats.error == pytest.approx(naive.c0_error(v, tri, cloud), abs=1e-6)


def test_lsq_heights_keep_pins_and_solve_the_rest():
    rng = np.random.default_rng(5)
    xy = rng.uniform(0, 1, (400, 2))
    px, py = xy[:, 0].copy(), xy[:, 1].copy()
    pz = 2 * px - py + 0.1 * np.sin(6 * px)
    mesh = Mesh(px, py, pz, vcap=16, tcap=16)
    mesh.vx[:4], mesh.vy[:4] = [0, 1, 1, 0], [0, 0, 1, 1]
    mesh.tv[:2] = [[0, 1, 2], [0, 2, 3]]
    mesh.tn[:2] = [[-1, -1, 1], [0, -1, -1]]
    lower = px > py
    order = np.argsort(~lower, kind="stable")
    mesh.px[:], mesh.py[:], mesh.pz[:] = px[order], py[order], pz[order]
    mesh.ts[:2], mesh.tc[:2] = [0, lower.sum()], [lower.sum(), (~lower).sum()]
    mesh.ctr[0], mesh.ctr[1] = 4, 2
    mesh.vpin[1] = 5.0
    z = lsq.lsq_heights(mesh, 0.0)
    pts = np.column_stack([mesh.px, mesh.py, mesh.pz])
    ref = naive.mesh_heights_lsq(
        np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), np.array([[0, 1, 2], [0, 2, 3]]), pts, pinned={1: 5.0}
    )
    # the pin sits 3 above the data's plane, so the hinge prior (weight 1e-6) pulls its neighbours ~1e-5
    assert z[1] == 5.0 and np.allclose(z, ref, atol=1e-4)


def test_c0_errors_match_a_python_loop():
    rng = np.random.default_rng(6)
    cloud = np.column_stack([rng.uniform(0, 10, (4000, 2)), rng.normal(0, 1, 4000)])
    r = scanmesh.triangulate(cloud, precision=10.0, nseg=(4, 3), regular=True)
    assert r.stats.error == pytest.approx(naive.c0_error(r.vertices, r.triangles, cloud), abs=1e-6)


def test_compaction_keeps_every_triangles_points():
    rng = np.random.default_rng(7)
    n = 1000
    p = rng.uniform(0, 1, (n + 200, 3))
    mesh = Mesh(p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy(), vcap=8, tcap=8, used=n + 200)
    # three triangles with ranges scattered through the arrays, dead slots between them
    mesh.ctr[1] = 3
    mesh.ts[:3], mesh.tc[:3] = [900, 100, 500], [50, 300, 200]
    before = [set(map(tuple, p[s : s + c])) for s, c in zip(mesh.ts[:3], mesh.tc[:3], strict=False)]
    cap = len(mesh.px)
    mesh.ensure_points(2000 - 550)  # 550 live + 1450 do not fit in 1200: the arrays grow
    after = [
        set(zip(mesh.px[s : s + c], mesh.py[s : s + c], mesh.pz[s : s + c], strict=False))
        for s, c in zip(mesh.ts[:3], mesh.tc[:3], strict=False)
    ]
    assert before == after and int(mesh.ctr[11]) == 550 and len(mesh.px) > cap
    cap = len(mesh.px)
    mesh.ctr[11] = cap  # the rest used up (dead): compacted in place this time
    mesh.ensure_points(100)
    again = [
        set(zip(mesh.px[s : s + c], mesh.py[s : s + c], mesh.pz[s : s + c], strict=False))
        for s, c in zip(mesh.ts[:3], mesh.tc[:3], strict=False)
    ]
    assert again == before and len(mesh.px) == cap and int(mesh.ctr[11]) == 550


@pytest.mark.parametrize("source", ["scratch", "room"])
def test_settle_gives_each_triangle_its_new_points_in_free_space(source):
    """mesh.settle from separate arrays (a coarsening commit) and from the point arrays' own room
    (a flip): each triangle ends up holding exactly its new points, in order, in one range that
    was free (its old ranges, merged where they touch, or the room), and nothing else moves."""
    from scanmesh.core.mesh import settle

    rng = np.random.default_rng(11)
    cap, end = 1000, 600
    px, py, pz = (rng.uniform(0, 1, cap) for _ in range(3))
    keep = np.concatenate([px[:600], py[:600], pz[:600]])
    # four old ranges: 100-140 and 140-200 touch (one free block of 100), 300-330, 450-520
    s0 = np.array([100, 140, 300, 450])
    c0 = np.array([40, 60, 30, 70])
    count = np.array([60, 30, 75, 35])  # 200 points: two share the merged block, one its own, one the room
    tris = np.array([5, 2, 7, 0])
    new = rng.uniform(2, 3, (3, count.sum()))  # apart from every other value
    if source == "room":
        px[end : end + count.sum()], py[end : end + count.sum()], pz[end : end + count.sum()] = new
        src = px[end:], py[end:], pz[end:]
    else:
        src = new[0].copy(), new[1].copy(), new[2].copy()
    ts, tc = np.zeros(8, np.int64), np.zeros(8, np.int64)
    got_end = settle(px, py, pz, ts, tc, tris, 4, s0, c0, count, end, *src)
    assert got_end == end + 75  # only the 75 find no free block that holds them
    free = np.zeros(cap, bool)
    for s, c in zip(s0, c0, strict=True):
        free[s : s + c] = True
    free[end:] = True
    taken = np.zeros(cap, bool)
    at = np.concatenate([[0], np.cumsum(count)])
    for q, t in enumerate(tris):
        assert tc[t] == count[q]
        r = slice(ts[t], ts[t] + tc[t])
        assert free[r].all() and not taken[r].any()
        taken[r] = True
        for a, b in zip((px, py, pz), new, strict=True):
            assert np.array_equal(a[r], b[at[q] : at[q + 1]])
    outside = np.tile(~free[:600], 3)  # the other triangles' points stay put
    assert np.array_equal(np.concatenate([px[:600], py[:600], pz[:600]])[outside], keep[outside])


def _grid_mesh(cloud, nseg, method="paper"):
    from scanmesh import survey
    from scanmesh.stages import grid

    fr = survey.frame(cloud, 0.05, None)
    mesh = grid.initial_mesh(cloud, fr, *survey.start_lines(fr, *nseg, 0.0))
    return mesh, fr


def test_assign_points_matches_the_ownership_rule():
    rng = np.random.default_rng(8)
    cloud = np.column_stack([rng.uniform(0, 30, (5000, 2)), rng.normal(0, 1, 5000)])
    cloud[:50, :2] = np.round(cloud[:50, :2] / 6.0) * 6.0  # points on grid lines and corners too
    mesh, fr = _grid_mesh(cloud, (5, 4))
    nt = mesh.nt
    owner = np.repeat(np.arange(nt), mesh.tc[:nt])
    got = np.column_stack([mesh.px, mesh.py])[: mesh.tc[:nt].sum()]
    gx = np.unique(mesh.vx[: mesh.nv])
    gy = np.unique(mesh.vy[: mesh.nv])
    assert mesh.tc[:nt].sum() == len(cloud)
    assert np.array_equal(naive.grid_owner(got[:, 0], got[:, 1], gx, gy), owner)


def test_filter_poor_matches_a_python_loop():
    from scanmesh.core.layout import FILTERED
    from scanmesh.stages import quality

    rng = np.random.default_rng(9)
    xy = rng.uniform(0, 20, (3000, 2))
    xy = xy[np.hypot(xy[:, 0] - 10, xy[:, 1] - 10) > 4]  # a hole: boundary triangles inside
    cloud = np.column_stack([xy, np.where(xy[:, 0] > 10, 2.0, 0.0) + 0.01 * xy[:, 1]])  # a step
    mesh, fr = _grid_mesh(cloud, (6, 6))
    nt = mesh.nt
    fit.fit_mesh(mesh, True)
    h = fit.unify(mesh, float(fr.shift[2]), layout.PAPER_RULES, np.inf)
    before = (mesh.tflag[:nt] & FILTERED) != 0
    ref = naive.filter_poor(
        mesh.tv[:nt], mesh.tn[:nt], before, h.vz, mesh.tstat[:nt, ST_ZMIN], mesh.tstat[:nt, ST_ZMAX], 1.5, 1e-9
    )
    removed, _ = quality.filter_poor(mesh.arrays(), h.vz, 1.5, 1e-9)
    after = (mesh.tflag[:nt] & FILTERED) != 0
    assert removed > 0  # the step and the hole leave poor boundary triangles: the test is not vacuous
    assert removed == int(ref.sum() - before.sum()) and np.array_equal(after, ref)


def test_patch_noise_matches_a_quadratic_lstsq_per_patch():
    from scanmesh.stages.cells import Cells, patch_noise

    rng = np.random.default_rng(11)
    xy = rng.uniform(0, 8, (3000, 2))
    z = 0.3 * xy[:, 0] ** 2 - 0.2 * xy[:, 0] * xy[:, 1] + rng.normal(0, 0.01, 3000)
    cloud = np.column_stack([xy, z])
    centre = np.zeros(3)
    cel = Cells(cloud[:, 0], cloud[:, 1], centre, np.zeros(2), np.full(2, 8.0), 4, 4)
    out = np.empty(5)
    n = patch_noise(cloud[:, 0], cloud[:, 1], cloud[:, 2], centre, cel.start, cel.pts, 4, 4, 2, 1, 10**6, 10, out)
    assert n == 4  # 2 x 2 patches of 2 x 2 cells, every point used (cap above the patch size)
    for patch in range(4):
        pi, pj = patch % 2, patch // 2
        inside = (xy[:, 0] // 4 == pi) & (xy[:, 1] // 4 == pj)
        assert out[patch] == pytest.approx(naive.quadratic_rms(*cloud[inside].T), rel=1e-8)


def test_locate_matches_barycentric_search():
    from scanmesh.referee.locate import locate

    rng = np.random.default_rng(12)
    xy = rng.uniform(0, 10, (4000, 2))
    cloud = np.column_stack([xy, 0.05 * xy[:, 0] * xy[:, 1]])
    r = scanmesh.triangulate(cloud, precision=0.05, nseg=(3, 3))
    pts = np.column_stack([rng.uniform(-1, 11, (400, 2)), rng.normal(0, 0.3, 400)])  # some outside the mesh
    owner, err = locate(r.vertices, r.triangles, pts)
    want_owner, want_err = naive.locate(r.vertices, r.triangles, pts)
    assert np.array_equal(owner >= 0, want_owner >= 0) and (owner < 0).any()
    inside = owner >= 0
    assert np.allclose(err[inside], want_err[inside], atol=1e-9)


def test_local_normal_equations_match_barycentric_blocks():
    rng = np.random.default_rng(13)
    cloud = np.column_stack([rng.uniform(0, 12, (2000, 2)), rng.normal(0, 1, 2000)])
    mesh, fr = _grid_mesh(cloud, (3, 2))
    fit.fit_mesh(mesh, False)
    nt = mesh.nt
    tris = np.arange(nt)
    m = np.empty((nt, 6))
    rr = np.empty((nt, 3))
    lsq.local_normal_equations(mesh.arrays(), tris, m, rr)
    vxy = np.column_stack([mesh.vx[: mesh.nv], mesh.vy[: mesh.nv]])
    pts = np.column_stack([mesh.px, mesh.py, mesh.pz])
    want_m, want_r = naive.barycentric_blocks(
        vxy, mesh.tv[:nt], [pts[mesh.ts[t] : mesh.ts[t] + mesh.tc[t]] for t in range(nt)]
    )
    iu = np.triu_indices(3)
    assert np.allclose(m, want_m[:, iu[0], iu[1]], atol=1e-9)
    assert np.allclose(rr, want_r, atol=1e-9)


def test_coarsening_keeps_every_point_within_the_precision():
    rng = np.random.default_rng(14)
    xy = rng.uniform(0, 20, (5000, 2))
    cloud = np.column_stack([xy, 0.02 * xy[:, 0] ** 2 + 0.1 * np.sin(xy[:, 1])])
    r = scanmesh.triangulate(cloud, precision=0.01, nseg=(12, 12))
    assert r.stats.collapsed_edges > 0
    assert naive.c0_error(r.vertices, r.triangles, cloud) <= 0.01


@pytest.mark.parametrize("rule", [layout.Z_MAX, layout.Z_MIN, layout.Z_AVG])
def test_paper_vertex_heights_match_the_incident_planes(rule):
    rng = np.random.default_rng(15)
    xy = rng.uniform(0, 12, (3000, 2))
    cloud = np.column_stack([xy, np.sin(xy[:, 0]) + 0.1 * xy[:, 1] ** 2])
    mesh, fr = _grid_mesh(cloud, (4, 3))
    fit.fit_mesh(mesh, True)
    nt, nv = mesh.nt, mesh.nv
    out = np.empty(nv)
    zshift = float(fr.shift[2])
    fit.vertex_heights(mesh.arrays(), rule, zshift, np.inf, out)
    live = (mesh.tflag[:nt] & FILTERED) == 0
    vxy = np.column_stack([mesh.vx[:nv], mesh.vy[:nv]])
    want = naive.paper_vertex_heights(mesh.tv[:nt][live], mesh.tplane[:nt][live], vxy, rule)
    snapped = (want + zshift).astype(np.float32).astype(np.float64) - zshift  # the STL's float32 heights
    seen = np.isfinite(want)
    assert seen.sum() > 0.9 * nv and (out[:nv][~seen] == 0).all()
    assert np.allclose(out[:nv][seen], snapped[seen], atol=1e-12)


def test_empty_regions_match_graph_components():
    from scanmesh.stages.trim import empty_regions

    rng = np.random.default_rng(16)
    cloud = np.column_stack([rng.uniform(0, 10, (500, 2)), np.zeros(500)])
    mesh, _ = _grid_mesh(cloud, (12, 9))
    nt = mesh.nt
    empty = rng.random(nt) < 0.45
    label, count = empty_regions(nt, mesh.tn, empty)
    want = naive.regions(mesh.tn[:nt], empty)
    assert count == len(np.unique(want[empty]))
    # the same partition, whatever the label numbers
    pairs = np.unique(np.column_stack([label[empty], want[empty]]), axis=0)
    assert len(pairs) == count == len(np.unique(pairs[:, 0])) == len(np.unique(pairs[:, 1]))
    assert (label[~empty] == -1).all()


def test_unsliver_flips_a_sliver_into_two_fatter_triangles():
    from scanmesh.core.layout import MADE, REFUSED
    from scanmesh.core.views import PARAMS, Params

    rng = np.random.default_rng(9)
    # t = (a, b, c): a sliver 0.05 high over a 10 long side; s = (b, a, d) below it
    a, b, c, d = (0.0, 0.0), (10.0, 0.0), (5.0, 0.05), (5.0, -5.0)
    up = np.column_stack([rng.uniform(1, 9, 300), rng.uniform(0, 0.005, 300)])
    up = up[naive.orient(np.array(a), np.array(c), up) <= 0]  # inside t: right of a -> c ...
    up = up[naive.orient(np.array(c), np.array(b), up) <= 0]  # ... and of c -> b
    down = np.column_stack([rng.uniform(3, 7, 400), rng.uniform(-4, -0.01, 400)])
    down = down[
        (naive.orient(np.array(b), np.array(d), down) <= 0) & (naive.orient(np.array(d), np.array(a), down) <= 0)
    ]
    xy = np.vstack([up, down])
    z = 0.1 * xy[:, 0] + xy[:, 1] ** 2
    n = len(xy)
    room = np.zeros(n)  # the flip copies the pair's points past the used part
    mesh = Mesh(np.r_[xy[:, 0], room], np.r_[xy[:, 1], room], np.r_[z, room], vcap=8, tcap=8, used=n)
    mesh.vx[:4], mesh.vy[:4] = [a[0], b[0], c[0], d[0]], [a[1], b[1], c[1], d[1]]
    mesh.tv[:2] = [[0, 1, 2], [1, 0, 3]]
    mesh.tn[:2] = [[1, -1, -1], [0, -1, -1]]
    mesh.ts[:2], mesh.tc[:2] = [0, len(up)], [len(up), len(down)]
    mesh.ctr[0], mesh.ctr[1] = 4, 2
    prm = Params(**dict(zip(PARAMS, (1e-3, 0.05, 0.3, 1e-9, 0.0, 0.0, 0.0, 1e9, 0.0, 0.0, 1.0, 0.0), strict=False)))
    assert flip.unsliver(mesh.arrays(), prm, 0) == MADE
    assert {tuple(mesh.tv[0]), tuple(mesh.tv[1])} == {(2, 0, 3), (3, 1, 2)}  # the diagonal is now c-d
    got = 0
    for t in range(2):  # every point inside its new triangle, each fitted again
        v = mesh.tv[t]
        s, k = mesh.ts[t], mesh.tc[t]
        q = np.column_stack([mesh.px[s : s + k], mesh.py[s : s + k]])
        for i in range(3):
            p0 = np.array([mesh.vx[v[i]], mesh.vy[v[i]]])
            p1 = np.array([mesh.vx[v[(i + 1) % 3]], mesh.vy[v[(i + 1) % 3]]])
            assert (naive.orient(p0, p1, q) >= -1e-12).all()
        got += k
        assert mesh.terr[t] >= 0
    assert got == n
    # flipping back would make a sliver again: refused
    assert flip.unsliver(mesh.arrays(), prm, 0) == REFUSED and flip.unsliver(mesh.arrays(), prm, 1) == REFUSED


def test_the_height_solve_keeps_its_factor_sparse(monkeypatch):
    """A sparse cloud under a fine grid: most heights come from the hinge prior alone. The LU of
    that SPD system must keep the symmetric order (diagonal pivots): SuperLU's default partial
    pivoting filled it 124-fold (2.4 s a solve for 1,393 points)."""
    import scipy.sparse.linalg

    systems = []
    solve = lsq.solve_spd
    monkeypatch.setattr(lsq, "solve_spd", lambda mat, rhs, guess=None: systems.append(mat) or solve(mat, rhs, guess))
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 89, (1400, 2)) * [1, 40 / 89]
    cloud = np.column_stack([xy, np.sin(xy[:, 0] / 9) + 0.1 * xy[:, 1]])
    scanmesh.triangulate(cloud, precision=0.005, nseg=(100, 50), regular=True)
    mat = systems[0].scipy().tocsc()
    assert mat.shape[0] > 5000
    lu = scipy.sparse.linalg.splu(mat, permc_spec=tolerances.LU_ORDER, options=tolerances.LU_OPTIONS)
    assert lu.L.nnz + lu.U.nnz < 20 * mat.nnz
    x = lu.solve(np.ones(mat.shape[0]))
    assert np.allclose(mat @ x, 1.0, atol=1e-8)


def test_our_conjugate_gradients_are_scipys_to_the_bit(monkeypatch):
    """cg_jacobi against SciPy's cg with the same Jacobi preconditioner, on the systems a run's
    later rounds solve (from their guesses): the same heights to the bit, converged or not."""
    import scipy.sparse.linalg

    systems = []
    solve = lsq.solve_spd
    monkeypatch.setattr(
        lsq, "solve_spd", lambda mat, rhs, guess=None: systems.append((mat, rhs, guess)) or solve(mat, rhs, guess)
    )
    rng = np.random.default_rng(5)
    xy = rng.uniform(0, 89, (20_000, 2)) * [1, 40 / 89]
    cloud = np.column_stack([xy, np.sin(xy[:, 0] / 9) * np.cos(xy[:, 1] / 7) + 0.01 * rng.standard_normal(20_000)])
    scanmesh.triangulate(cloud, precision=0.02)
    guessed = [s for s in systems if s[2] is not None]
    assert len(guessed) >= 5
    for ours, rhs, guess in guessed[:: max(1, len(guessed) // 12)]:
        mat = ours.scipy()
        inv = 1.0 / mat.diagonal()
        pre = scipy.sparse.linalg.LinearOperator(mat.shape, matvec=lambda v, inv=inv: inv * v, dtype=np.float64)
        for maxiter in (tolerances.LSQ_CG_MAXITER, 3):
            want, info = scipy.sparse.linalg.cg(mat, rhs, x0=guess, rtol=tolerances.LSQ_CG_RTOL, maxiter=maxiter, M=pre)
            x = np.array(guess, dtype=np.float64)
            ok = lsq_solve.cg_jacobi(
                mat.indptr.astype(np.int64), mat.indices.astype(np.int64), mat.data, inv, rhs, x,
                tolerances.LSQ_CG_RTOL, maxiter,
            )  # fmt: skip
            assert ok == (info == 0)
            assert np.array_equal(x, want)


def test_our_csr_reads_its_diagonal_and_columns_as_scipy_does():
    # the CSR the solves hand around without SciPy: its diagonal and its compressed columns (what
    # SuperLU factors) the same arrays as SciPy's csr_matrix gives, bit for bit, square or not
    import scipy.sparse

    rng = np.random.default_rng(8)
    for shape, density in (((40, 40), 0.2), ((30, 55), 0.1), ((60, 25), 0.3), ((7, 7), 0.0)):
        want = scipy.sparse.random(*shape, density=density, format="csr", random_state=rng)
        want.data = rng.normal(size=want.nnz) * 10.0 ** rng.integers(-9, 9, size=want.nnz)
        want.sort_indices()
        ours = lsq_system.CSR(want.data, want.indices, want.indptr, shape)
        assert np.array_equal(ours.diagonal().view(np.int64), want.diagonal().view(np.int64))
        data, rows, colptr = ours.tocsc()
        csc = want.tocsc()
        assert np.array_equal(colptr, csc.indptr) and np.array_equal(rows, csc.indices)
        assert np.array_equal(data.view(np.int64), csc.data.view(np.int64))


def test_our_superlu_call_is_scipys_splu_to_the_bit(monkeypatch):
    """lsq_solve.splu calls SciPy's compiled SuperLU, loaded from its file alone, as splu calls it: on
    the whole-mesh systems a run factors, the same heights as SciPy's own splu, to the bit."""
    import scipy.sparse.linalg

    systems = []
    factor = lsq_solve.splu
    monkeypatch.setattr(lsq_solve, "splu", lambda mat: systems.append(mat) or factor(mat))
    rng = np.random.default_rng(6)
    xy = rng.uniform(0, 89, (20_000, 2)) * [1, 40 / 89]
    cloud = np.column_stack([xy, np.sin(xy[:, 0] / 9) * np.cos(xy[:, 1] / 7) + 0.01 * rng.standard_normal(20_000)])
    scanmesh.triangulate(cloud, precision=0.02)
    assert systems
    for mat in systems[:3]:
        rhs = rng.normal(size=mat.shape[0])
        want = scipy.sparse.linalg.splu(
            mat.scipy().tocsc(), permc_spec=tolerances.LU_ORDER, options=tolerances.LU_OPTIONS
        )
        assert np.array_equal(factor(mat).solve(rhs).view(np.int64), want.solve(rhs).view(np.int64))

    class OtherSciPy:  # a SciPy whose compiled module takes other arguments: its public splu instead
        def gstrf(self, *args, **kwargs):
            raise TypeError("gstrf() got an unexpected keyword argument")

    monkeypatch.setattr(lsq_solve, "superlu", OtherSciPy)
    rhs = rng.normal(size=systems[0].shape[0])
    want = scipy.sparse.linalg.splu(
        systems[0].scipy().tocsc(), permc_spec=tolerances.LU_ORDER, options=tolerances.LU_OPTIONS
    )
    assert np.array_equal(factor(systems[0]).solve(rhs).view(np.int64), want.solve(rhs).view(np.int64))


def test_a_run_imports_no_scipy_sparse():
    # the reason for lsq_solve.superlu and lsq_system.CSR: scipy.sparse and its package cost about
    # 0.15 s of every command; a run that needs neither a k-d tree nor SciPy's algebra loads none
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, scanmesh\n"
        "xy = np.random.default_rng(1).uniform(0, 50, (5000, 2))\n"
        "scanmesh.triangulate(np.column_stack([xy, np.sin(xy[:, 0] / 7)]), precision=0.01)\n"
        "print(sorted(m for m in sys.modules if m.startswith('scipy')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == str([lsq_solve.SUPERLU])


def test_hinge_rows_are_the_coo_of_their_entries_to_the_bit():
    # the kernel's CSR against SciPy's conversion of the NumPy COO: the same arrays, bit for bit,
    # and the same hinge product (the heights' reference bytes rest on it)
    import scipy.sparse

    from scanmesh import pipeline
    from scanmesh.core.layout import FILTERED
    from scanmesh.options import Options
    from scanmesh.tools.samples import sample

    s = pipeline.run(sample("first", 20000, seed=2), 0, Options(precision=0.005), until="subdivide")
    mesh = s.mesh
    nt, nv = mesh.nt, mesh.nv
    live = (mesh.tflag[:nt] & FILTERED) == 0
    region, renum, n_loc = _region(mesh, live, 0.2, 0)
    for tris, renum_of, n in ((np.flatnonzero(live), None, None), (region, renum, n_loc)):  # whole, local
        args = (mesh.tv[:nt], mesh.tn[:nt], tris, live, mesh.vx[:nv], mesh.vy[:nv], renum_of, n)
        got = lsq_system.hinge_rows(*args)
        r, c, v, shape = naive.hinge_coo(*args)
        want = scipy.sparse.coo_matrix((v, (r, c)), shape=shape).tocsr()
        assert got.shape == want.shape
        assert np.array_equal(got.indptr, want.indptr) and np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data.view(np.int64), want.data.view(np.int64))
        g, w = got.scipy().T @ got.scipy(), want.T @ want
        assert np.array_equal(g.data.view(np.int64), w.data.view(np.int64)) and np.array_equal(g.indices, w.indices)


def _region(mesh, live, share, seed):
    """A local solve's pieces: some live triangles, their vertices renumbered as _local_heights does."""
    nt, nv = mesh.nt, mesh.nv
    tris = np.sort(np.random.default_rng(seed).choice(np.flatnonzero(live), max(1, int(share * nt)), replace=False))
    used = np.zeros(nv, bool)
    used[mesh.tv[tris].ravel()] = True
    used[mesh.tv[mesh.tn[tris][mesh.tn[tris] >= 0]].ravel()] = True
    loc = np.flatnonzero(used)
    renum = np.zeros(nv, np.int64)
    renum[loc] = np.arange(len(loc))
    return tris, renum, len(loc)


@pytest.mark.parametrize("part_rows", [4096, 300, 1])  # the free rows in one part, in several, one a part
def test_the_local_system_is_scipys_to_the_bit(part_rows, monkeypatch):
    # the normal matrix without its COO (std::sort's order replayed), and the free rows of
    # D + eps H'H + diag without SciPy's sparse algebra, in parts on the cores: every value, index
    # and right side the same
    monkeypatch.setattr(lsq_system, "FREE_ROWS_PART", part_rows)
    monkeypatch.setattr(lsq_system, "cores", lambda: 3)  # more parts than this machine's cores
    from scanmesh import pipeline
    from scanmesh.core.layout import FILTERED
    from scanmesh.options import Options
    from scanmesh.tools.samples import sample

    s = pipeline.run(sample("first", 20000, seed=2), 0, Options(precision=0.005), until="subdivide")
    mesh = s.mesh
    nt, nv = mesh.nt, mesh.nv
    live = (mesh.tflag[:nt] & FILTERED) == 0
    rng = np.random.default_rng(1)
    for share, seed in ((1.0, 0), (0.2, 1), (0.02, 2)):
        tris, renum, n = _region(mesh, live, share, seed)
        mat, rhs, tri = lsq._data_equations(mesh, tris, renum, n)
        m = np.zeros((len(tris), 6))
        lsq.local_normal_equations(mesh.arrays(), tris, m, np.zeros((len(tris), 3)))
        want = lsq_system.coo_normal(renum[mesh.tv[tris].astype(np.int64)], m, n)
        assert np.array_equal(mat.indptr, want.indptr) and np.array_equal(mat.indices, want.indices)
        assert np.array_equal(mat.data.view(np.int64), want.data.view(np.int64))
        hinge = lsq_system.hinge_rows(mesh.tv[:nt], mesh.tn[:nt], tris, live, mesh.vx[:nv], mesh.vy[:nv], renum, n)
        dg = np.where(rng.random(n) < 0.9, 1e-12, 1.0)
        fixed = rng.random(n) < 0.3
        free, kept = np.flatnonzero(~fixed), np.flatnonzero(fixed)
        zk = rng.normal(size=len(kept))
        got_m, got_r = lsq_system.free_system(mat, hinge, 2.5e-3, dg, rhs, free, kept, zk)
        want_m, want_r = lsq_system.scipy_free_system(mat, hinge, 2.5e-3, dg, rhs, free, kept, zk)
        assert np.array_equal(got_m.indptr, want_m.indptr) and np.array_equal(got_m.indices, want_m.indices)
        assert np.array_equal(got_m.data.view(np.int64), want_m.data.view(np.int64))
        assert np.array_equal(got_r.view(np.int64), want_r.view(np.int64))


@pytest.mark.parametrize("asked", ["some rows", "one sorted row", "none"])
def test_the_normal_matrix_makes_the_rows_asked_for_as_the_whole_one_makes_them(asked):
    # a local solve asks for its free rows only: each one as in the whole matrix, the others empty;
    # asked only for rows that come out sorted (SciPy would still sort the rest), it makes them all
    rng = np.random.default_rng(3)
    n, nt = 60, 200
    tris = [rng.choice(np.arange(1, n), 3, replace=False) for _ in range(nt - 1)]
    at = np.ascontiguousarray(np.array([[0, 1, 2], *tris], np.int64))  # row 0: 0, 1, 2 as filled
    m = rng.normal(size=(nt, 6)) * 10.0 ** rng.integers(-8, 8, size=(nt, 1))
    whole = lsq_system.coo_normal(at, m, n)
    rows = {"some rows": rng.random(n) < 0.4, "one sorted row": np.arange(n) == 0, "none": np.zeros(n, bool)}[asked]
    indptr = np.zeros(n + 1, np.int64)
    indices = np.empty(9 * nt, np.int64)
    data = np.empty(9 * nt)
    assert lsq_system.normal_csr(at, m, indptr, indices, data, rows)
    made = rows if asked == "some rows" else np.ones(n, bool)
    got, sizes = np.diff(indptr), np.diff(whole.indptr)
    assert np.array_equal(got[made], sizes[made]) and not got[~made].any()
    for i in np.flatnonzero(made):
        a, b = whole.indptr[i], whole.indptr[i + 1]
        assert np.array_equal(indices[indptr[i] : indptr[i + 1]], whole.indices[a:b])
        assert np.array_equal(data[indptr[i] : indptr[i + 1]].view(np.int64), whole.data[a:b].view(np.int64))


@pytest.mark.parametrize("fan", [5, 17, 60, 400])
def test_the_normal_matrix_replays_std_sort_on_long_rows(fan):
    # a vertex in ``fan`` triangles makes a row of 3 fan entries: one insertion sort, then one,
    # two and many introsort partitions; ties (its diagonal) summed in std::sort's order
    rng = np.random.default_rng(fan)
    ring = rng.permutation(np.arange(1, fan + 2))
    at = np.ascontiguousarray(np.c_[np.zeros(fan, np.int64), ring[:-1], ring[1:]].astype(np.int64))
    m = rng.normal(size=(fan, 6)) * 10.0 ** rng.integers(-8, 8, size=(fan, 1))
    n = fan + 2
    indptr = np.zeros(n + 1, np.int64)
    indices = np.empty(9 * fan, np.int64)
    data = np.empty(9 * fan)
    assert lsq_system.normal_csr(at, m, indptr, indices, data)
    want = lsq_system.coo_normal(at, m, n)
    nnz = int(indptr[n])
    assert np.array_equal(indptr, want.indptr) and np.array_equal(indices[:nnz], want.indices)
    assert np.array_equal(data[:nnz].view(np.int64), want.data.view(np.int64))


def _clouds():
    rng = np.random.default_rng(5)
    grid = np.stack(np.meshgrid(np.arange(120.0), np.arange(80.0)), -1).reshape(-1, 2) * 30 + 1e5
    clumps = np.vstack([rng.normal(0, 0.01, (3000, 2)), rng.normal(50, 1, (200, 2))])
    t = np.linspace(0, 1, 2000)
    return {
        "random": rng.uniform(0, 100, (20000, 2)),
        "raster (ties)": grid,
        "a line": np.column_stack([t, 2 * t]),
        "clumps far apart": clumps,
        "piled on one XY": np.repeat(rng.uniform(0, 1, (30, 2)), 40, axis=0),
        "one place": np.zeros((20, 2)),
    }


@pytest.mark.parametrize("name", list(_clouds()))
def test_nearest_gives_the_k_d_trees_distances_to_the_bit(name):
    from scipy.spatial import cKDTree

    from scanmesh.stages.near import nearest

    pts = _clouds()[name]
    rng = np.random.default_rng(6)
    q = np.vstack([pts[rng.choice(len(pts), min(500, len(pts)), replace=False)], pts[:3] + 1e3])
    dist, nbr = nearest(pts[:, 0], pts[:, 1], q[:, 0], q[:, 1], 13)
    ref_d, ref_i = cKDTree(pts).query(q, k=13)
    assert np.array_equal(dist, ref_d)  # the same distances, nearest first
    # each index is a point at its distance (ties may come in another order, as the tree's own)
    assert np.array_equal(np.sqrt(((pts[nbr] - q[:, None, :]) ** 2).sum(axis=2)), dist)
    assert all(len(set(row)) == 13 for row in nbr)
    if name == "random":  # no ties: the same points in the same order
        assert np.array_equal(nbr, ref_i)


def test_each_rounds_guess_looks_only_where_the_new_vertices_are(monkeypatch):
    """refine's start heights from the triangles around what changed are those of the whole mesh."""
    from scanmesh.stages import refine
    from scanmesh.tools.samples import sample

    rounds = []

    def both(mesh, vz, tris=None, **kw):
        if tris is None:  # the guard's repair, not a round's guess
            return lsq.extend_heights(mesh, vz, **kw)
        local = lsq.extend_heights(mesh, vz, tris)
        whole = lsq.extend_heights(mesh, vz)
        rounds.append((len(tris), mesh.nt, np.array_equal(local, whole)))
        return local

    monkeypatch.setattr(refine, "extend_heights", both)
    scanmesh.triangulate(sample("mask", 30000, seed=3), precision=0.05)
    assert len(rounds) > 5 and all(same for _, _, same in rounds)
    assert any(n < nt for n, nt, _ in rounds)  # some rounds looked at part of the mesh


def test_the_local_solves_region_is_its_triangles_and_their_neighbours_vertices(monkeypatch):
    """lsq._region (one kernel pass) against the same vertices found with NumPy, each round."""
    from scanmesh.tools.samples import sample

    solve = lsq._local_heights
    checked = []

    def compare(mesh, zshift, tris, held, guess, live_mask):
        tv, tn = mesh.tv[: mesh.nt], mesh.tn[: mesh.nt]
        sides = tn[tris].ravel()
        want = np.unique(np.concatenate([tv[tris].ravel(), tv[sides[sides >= 0]].ravel()]))
        renum, loc = np.zeros(mesh.nv, np.int64), np.empty(mesh.nv, np.int64)
        n = lsq._region(mesh.arrays(), tris, renum, loc)
        checked.append(np.array_equal(loc[:n], want) and np.array_equal(renum[want], np.arange(len(want))))
        return solve(mesh, zshift, tris, held, guess, live_mask)

    monkeypatch.setattr(lsq, "_local_heights", compare)
    scanmesh.triangulate(sample("mask", 30000, seed=3), precision=0.05)
    assert len(checked) > 5 and all(checked)


def test_the_kept_normal_blocks_are_the_blocks_made_again(monkeypatch):
    """Each round's kept normal blocks (the triangles the round did not change) against each block
    made again from its points: the same bits, and most of them kept, not made again."""
    from scanmesh.core.layout import FILTERED
    from scanmesh.tools.samples import sample

    equations = lsq._data_equations
    checked = []

    def compare(mesh, tris, *args, **kwargs):
        kept = mesh.blocks
        fresh_m, fresh_r = np.zeros((len(tris), 6)), np.zeros((len(tris), 3))
        lsq.local_normal_equations(mesh.arrays(), tris, fresh_m, fresh_r)
        if kept is not None:
            kept.fit(mesh.nt)
            live = (mesh.tflag[tris] & FILTERED) == 0
            key = np.c_[mesh.tv[tris], mesh.ts[tris], mesh.tc[tris]]
            reused = kept.ok[tris].astype(bool) & live & (kept.key[tris] == key).all(axis=1)  # what it reuses
            got_m, got_r = kept.m[tris].copy(), kept.r[tris].copy()
            checked.append(
                (
                    int(reused.sum()),
                    np.array_equal(got_m[reused].view(np.int64), fresh_m[reused].view(np.int64))
                    and np.array_equal(got_r[reused].view(np.int64), fresh_r[reused].view(np.int64)),
                )
            )
        return equations(mesh, tris, *args, **kwargs)

    monkeypatch.setattr(lsq, "_data_equations", compare)
    scanmesh.triangulate(sample("mask", 30000, seed=3), precision=0.05)
    assert len(checked) > 5 and all(same for _, same in checked)
    assert sum(n for n, _ in checked[2:]) > 0  # later rounds used kept blocks
