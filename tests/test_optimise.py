"""The optimise stage's passes, each on its own against a NumPy reference, and --max-triangles."""

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import cKDTree

import naive
import scanmesh
from helpers import referee
from scanmesh import methods, pipeline
from scanmesh.core import tolerances
from scanmesh.core.layout import FILTERED
from scanmesh.core.tolerances import CORE_POINTS
from scanmesh.referee import locate
from scanmesh.stages import optimise
from scanmesh.stages.fit import triangle_error
from scanmesh.stages.optimise import coarsen as coarsening
from scanmesh.stages.optimise import collapse, heights, stars
from scanmesh.stages.optimise import flip as flipping
from scanmesh.tools.samples import sample


def _refined(seed=3, n=6000, precision=0.02, nseg=(6, 5)):
    """A mesh as refinement leaves it (our method, no optimise), its heights and parameters."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 20, (n, 2))
    cloud = np.column_stack([xy, 0.02 * (xy[:, 0] - 8) ** 2 - 0.03 * (xy[:, 1] - 9) ** 2 + 0.3 * np.sin(xy[:, 0])])
    cloud[:, 2] += rng.normal(0, 0.002, n)
    s = pipeline.run(cloud, 0, scanmesh.Options(precision=precision, nseg=nseg), until="subdivide")
    return s.mesh, s.heights.vz.copy(), s.prm


def _live_arrays(mesh, vz):
    live = mesh.live()
    vxyz = np.column_stack([mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], vz[: mesh.nv]])
    return vxyz, mesh.tv[live].astype(np.int64), live


def _area2(xy):
    """Twice the signed area of a (3, 2) triangle."""
    return float(naive.orient(xy[0], xy[1], xy[2][None, :])[0])


def _points_of(mesh, t):
    s, n = mesh.ts[t], mesh.tc[t]
    return np.column_stack([mesh.px[s : s + n], mesh.py[s : s + n], mesh.pz[s : s + n]])


def _assert_consistent(mesh):
    """Conforming neighbours, counter-clockwise triangles, and every point inside its own triangle."""
    live = mesh.live()
    tv, tn = mesh.tv, mesh.tn
    for t in live:
        for k in range(3):
            s = tn[t, k]
            if s >= 0:
                a, b = tv[t, k], tv[t, (k + 1) % 3]
                j = [i for i in range(3) if tv[s, i] == b and tv[s, (i + 1) % 3] == a]
                assert len(j) == 1 and tn[s, j[0]] == t
        xy = np.column_stack([mesh.vx[tv[t]], mesh.vy[tv[t]]])
        assert _area2(xy) > 0
        p = _points_of(mesh, t)
        if len(p):
            w = naive.barycentric(xy, p[:, :2])
            assert (w >= -1e-9).all()


def _max_error(mesh, vz):
    vxyz, tri, live = _live_arrays(mesh, vz)
    pts = np.concatenate([_points_of(mesh, t) for t in live])
    return naive.c0_error(vxyz, tri, pts), len(pts)


def _interior_stars(mesh):
    """(v, its star's triangles) for every interior vertex of the live mesh."""
    vt = np.full(mesh.nv, -1, np.int64)
    live = mesh.live()
    vt[mesh.tv[live].ravel()] = np.repeat(live, 3)
    star = np.empty(64, np.int64)
    for v in range(mesh.nv):
        if vt[v] < 0:
            continue
        ns = stars.closed_star(mesh.arrays(), vt[v], v, star)
        if ns >= 3:
            yield v, star[:ns].copy()


def test_incidence_lists_each_vertexs_live_triangles_in_triangle_order():
    # the counting sort of the corners against the stable argsort it replaced (whose order the
    # height pass visits a star in), with triangles filtered out of the mesh
    mesh, _, _ = _refined()
    mesh.tflag[: mesh.nt : 7] |= FILTERED
    live = mesh.live()
    corners = mesh.tv[live].ravel().astype(np.int64)
    ptr, tris = stars.incidence(mesh)
    assert np.array_equal(ptr, np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=mesh.nv))]))
    assert np.array_equal(tris, np.repeat(live, 3)[np.argsort(corners, kind="stable")])


def test_collapse_error_equals_a_brute_force_recomputation():
    mesh, vz, prm = _refined()
    checked = 0
    for v, tris in _interior_stars(mesh):
        ns = len(tris)
        pts = np.concatenate([_points_of(mesh, t) for t in tris])
        if len(pts) == 0:
            continue
        for u in {int(x) for t in tris for x in mesh.tv[t] if x != v}:
            got = collapse.collapse_error(mesh.arrays(), vz, tris, ns, v, u, np.inf, prm.area_floor)
            new = np.array([[u if x == v else x for x in mesh.tv[t]] for t in tris if u not in mesh.tv[t]])
            vxy = np.column_stack([mesh.vx, mesh.vy])
            ok = all(_area2(vxy[tri]) > 0 for tri in new)
            if not ok:
                assert got == np.inf  # a collapse that turns a triangle over is refused
                continue
            if np.isfinite(got):
                vxyz = np.column_stack([mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], vz[: mesh.nv]])
                assert got == pytest.approx(naive.c0_error(vxyz, new, pts), abs=1e-12)
                checked += 1
        if checked > 60:
            break
    assert checked > 20


def test_best_candidate_is_the_first_of_least_error_and_owners_hold_their_points():
    """best_candidate (bounds first, scans in bound order) picks what trying every neighbour in
    order picks: the first of least error within the precision; its owners put each of the star's
    points in a new triangle that holds it."""
    mesh, vz, prm = _refined()
    M = mesh.arrays()
    chosen = refused = 0
    for v, tris in _interior_stars(mesh):
        ns = len(tris)
        cand = np.array([mesh.tv[t][(list(mesh.tv[t]).index(v) + 1) % 3] for t in tris], np.int64)
        for precision in (prm.precision, 0.5 * prm.precision):
            p = prm._replace(precision=precision)
            errs = [collapse.collapse_error(M, vz, tris, ns, v, u, np.inf, p.area_floor) for u in cand]
            ok = [q for q, e in enumerate(errs) if e <= precision]
            own, spare = np.full(4096, -1, np.int8), np.full(4096, -1, np.int8)
            u, owner = collapse.best_candidate(M, vz, tris, ns, v, cand, ns, p, np.empty(64), own, spare)
            if not ok:
                assert u == -1
                refused += 1
                continue
            first = min(ok, key=lambda q: (errs[q], q))
            assert u == cand[first]
            chosen += 1
            vxy = np.column_stack([mesh.vx, mesh.vy])
            pts = np.concatenate([_points_of(mesh, t) for t in tris])
            for i, q in enumerate(owner[: len(pts)]):
                tri = [u if x == v else x for x in mesh.tv[tris[q]]]
                assert u not in mesh.tv[tris[q]]  # a kept triangle
                assert (naive.barycentric(vxy[tri], pts[i : i + 1, :2]) >= -1e-9).all()
        if chosen > 40 and refused > 5:
            break
    assert chosen > 40 and refused > 5


def test_flip_error_equals_a_brute_force_recomputation_and_never_rises():
    mesh, vz, prm = _refined(seed=5)
    before, n = _max_error(mesh, vz)
    vxyz = np.column_stack([mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], vz[: mesh.nv]])
    checked = 0
    for t in mesh.live()[:80]:
        for k in range(3):
            s = mesh.tn[t, k]
            if s < 0 or mesh.tflag[s] & FILTERED:
                continue
            a, b, c = (int(mesh.tv[t, (k + j) % 3]) for j in range(3))
            d = int([x for x in mesh.tv[s] if x not in (a, b)][0])
            if _area2(vxyz[[c, a, d], :2]) <= 0 or _area2(vxyz[[d, b, c], :2]) <= 0:
                continue  # not convex: the kernel never asks
            pts = np.concatenate([_points_of(mesh, t), _points_of(mesh, s)])
            if len(pts) == 0:
                continue
            got = flipping._pair_error(
                mesh.arrays(), vz, a, b, c, d, mesh.ts[t], mesh.tc[t], mesh.ts[s], mesh.tc[s], np.inf
            )
            assert got == pytest.approx(naive.c0_error(vxyz, np.array([[c, a, d], [d, b, c]]), pts), abs=1e-12)
            checked += 1
    assert checked > 20
    flips = flipping.flip(mesh, vz, prm)
    after, n_after = _max_error(mesh, vz)
    assert flips > 0 and n_after == n  # no point lost or doubled
    assert after <= before + 1e-12
    _assert_consistent(mesh)


def test_worst_first_puts_the_worst_points_first_and_returns_the_triangles_error():
    mesh, vz, _ = _refined(seed=4, n=20000, nseg=(3, 3))  # some triangles hold many points, some few
    vxyz = np.column_stack([mesh.vx[: mesh.nv], mesh.vy[: mesh.nv], vz[: mesh.nv]])
    many = few = 0
    for t in mesh.live():
        before = _points_of(mesh, t)
        got = stars.worst_first(mesh.arrays(), vz, t)
        after = _points_of(mesh, t)
        assert sorted(map(tuple, after)) == sorted(map(tuple, before))  # reordered in place, nothing else
        if len(after) <= CORE_POINTS:
            assert got == -1.0 and np.array_equal(after, before)  # nothing measured, nothing moved
            few += 1
            continue
        assert got == triangle_error(mesh.arrays(), vz, t)  # the number flip keeps, to the bit
        corners = vxyz[mesh.tv[t]]
        r = np.abs(after[:, 2] - naive.barycentric(corners[:, :2], after[:, :2]) @ corners[:, 2])
        assert r[:CORE_POINTS].min() >= np.sort(r)[-CORE_POINTS] - 1e-12  # the CORE_POINTS worst lead
        many += 1
    assert many > 3 and few > 3


@pytest.mark.parametrize("rising", [False, True])
def test_worst_first_moves_the_points_as_a_second_scan_would(rising):
    """The order worst_first leaves is the two-scan order, point for point: the CORE_POINTS-th
    largest error found first, then every point at or above it swapped forward in range order
    (what the reference meshes' bytes were made with). ``rising``: each range sorted by rising
    error first, so more points pass the running threshold than it keeps (its second scan)."""
    from scanmesh.core.predicates import facet_plane

    mesh, vz, _ = _refined(seed=4, n=30000, precision=0.3, nseg=(3, 3))  # ranges of 17 to 840 points
    checked = 0
    for t in mesh.live():
        s, n = int(mesh.ts[t]), int(mesh.tc[t])
        if n <= CORE_POINTS:
            continue
        a, b, c = (int(v) for v in mesh.tv[t])
        x, y = mesh.vx, mesh.vy
        p0, p1, p2 = facet_plane(x[a], y[a], vz[a], x[b], y[b], vz[b], x[c], y[c], vz[c])
        pts = np.column_stack([mesh.px[s : s + n], mesh.py[s : s + n], mesh.pz[s : s + n]])
        e = np.abs(pts[:, 2] - (p0 * pts[:, 0] + p1 * pts[:, 1] + p2))
        if rising:
            up = np.argsort(e, kind="stable")
            pts, e = pts[up], e[up]
            mesh.px[s : s + n], mesh.py[s : s + n], mesh.pz[s : s + n] = pts.T
        threshold = np.sort(e)[-CORE_POINTS]
        idx, lo = np.arange(n), 0
        for i in range(n):  # each place still holds its own point when it is reached
            if e[i] >= threshold:
                idx[lo], idx[i] = idx[i], idx[lo]
                lo += 1
        stars.worst_first(mesh.arrays(), vz, t)
        got = np.column_stack([mesh.px[s : s + n], mesh.py[s : s + n], mesh.pz[s : s + n]])
        assert np.array_equal(got, pts[idx])
        checked += n > tolerances.WORST_CANDIDATES
    assert checked >= 10


@pytest.mark.parametrize("seed", range(6))
def test_minimax_height_matches_a_linear_program(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 400))
    ww = rng.uniform(0, 1, n)
    ww[: n // 10] = 0.0  # points on the far side, where the vertex has no weight
    aa = rng.normal(0, 1, n) + 3.0 * ww
    # minimise t subject to  aa - ww h <= t  and  ww h - aa <= t
    a_ub = np.block([[-ww[:, None], -np.ones((n, 1))], [ww[:, None], -np.ones((n, 1))]])
    lp = linprog([0, 1], A_ub=a_ub, b_ub=np.concatenate([-aa, aa]), bounds=[(None, None), (0, None)])
    h, f = heights.minimax_height(aa.copy(), ww.copy(), n, 0.0, 1e-9, 200)
    assert f == pytest.approx(np.abs(aa - ww * h).max(), abs=1e-12)  # the error it reports is the error at h
    assert f <= lp.fun + 1e-8


def test_height_moves_never_break_the_bound_and_lower_each_star():
    mesh, vz, prm = _refined(seed=7)
    before_vz = vz.copy()
    before, _ = _max_error(mesh, vz)
    vxyz0, tri, live = _live_arrays(mesh, before_vz)
    stars.worst_first_all(mesh.arrays(), vz)
    moved = heights.fit_heights(mesh, vz, prm)
    assert moved > 0
    after, _ = _max_error(mesh, vz)
    assert after <= prm.precision and after <= before + 1e-12
    # every height the STL will hold: float32 at the output shift
    z32 = (vz[: mesh.nv] + prm.zshift).astype(np.float32).astype(np.float64) - prm.zshift
    assert np.array_equal(z32[tri.ravel()], vz[: mesh.nv][tri.ravel()])
    # a Gauss-Seidel sweep: a star's error may rise after its own move when a neighbour moves later,
    # but never above the precision
    vxyz1 = vxyz0.copy()
    vxyz1[:, 2] = vz[: mesh.nv]
    for t in live[:50]:
        p = _points_of(mesh, t)
        if len(p):
            assert naive.c0_error(vxyz1, tri[live == t], p) <= prm.precision


def test_collapses_keep_every_point_once_in_its_own_triangles_range():
    """After coarsening, the live triangles' ranges are disjoint and before the end, they hold every
    point once, each inside its triangle: the points a collapse moves go back into the ranges it
    frees where they fit and after the end otherwise (both happen here)."""
    from scanmesh.core.layout import C_PEND, DIRTY

    mesh, vz, prm = _refined(seed=5, n=20000, precision=0.05, nseg=(8, 8))
    mesh.tflag[: mesh.nt] &= np.uint8(0xFF ^ DIRTY)  # a collapse marks the triangles it rewrites
    live = mesh.live()
    before = np.sort(np.concatenate([_points_of(mesh, t) for t in live]).view("f8,f8,f8"), axis=0)
    end0 = int(mesh.ctr[C_PEND])
    assert coarsening.coarsen(mesh, vz, prm) > 0
    live = mesh.live()
    ts, tc = mesh.ts[live], mesh.tc[live]
    order = np.argsort(ts, kind="stable")
    starts, ends = ts[order], ts[order] + tc[order]
    assert (starts[1:] >= ends[:-1]).all() and ends.max() <= mesh.ctr[C_PEND]  # disjoint, before the end
    moved = ((mesh.tflag[live] & DIRTY) != 0) & (tc > 0)
    assert (ts[moved] >= end0).any() and (ts[moved] < end0).any()  # after the end, and back in place
    after = np.sort(np.concatenate([_points_of(mesh, t) for t in live]).view("f8,f8,f8"), axis=0)
    assert np.array_equal(after, before)
    _assert_consistent(mesh)


def test_coarsen_flip_heights_keep_the_referees_view():
    rng = np.random.default_rng(21)
    xy = rng.uniform(0, 30, (20000, 2))
    xy = xy[np.hypot(xy[:, 0] - 15, xy[:, 1] - 15) > 5]  # a hole
    cloud = np.column_stack([xy, np.sin(xy[:, 0] / 4) * np.cos(xy[:, 1] / 5) + 0.001 * rng.normal(size=len(xy))])
    r = scanmesh.triangulate(cloud, precision=0.01, nseg=(8, 8))
    s = r.stats
    assert s.collapsed_edges > 0 and s.flipped_edges > 0 and s.height_moves > 0
    rep = referee(r, cloud, 0.01)
    assert rep["passed"] and rep["max_error"] <= 0.01 and rep["triangles"] == s.triangles
    assert abs(rep["max_error"] - s.error) < 1e-9


def test_each_pass_can_be_left_out():
    mesh, vz, prm = _refined(seed=9)
    m2, vz2, _ = _refined(seed=9)
    got = optimise.optimise(mesh, vz, prm, passes=("coarsen",))
    assert got[0] > 0 and got[1:] == (0, 0)
    got = optimise.optimise(m2, vz2, prm, passes=("flip", "heights"))
    assert got[0] == 0 and got[1] > 0 and got[2] > 0


def test_optimised_mesh_is_lighter_and_independent_of_the_start_grid():
    # Table 3's four start grids on `first` (200 k points): within 15% of each other (before the
    # optimise stage removed vertices the 100x50 grid was a floor of 10,000 triangles)
    pts = sample("first", 200000, seed=0)
    counts = [scanmesh.triangulate(pts, 0.01, nseg=ns).stats.triangles for ns in [(2, 2), (5, 5), (20, 10), (100, 50)]]
    paper = scanmesh.triangulate(pts, 0.01, nseg=(20, 10), method="paper").stats.triangles
    assert max(counts) <= 1.15 * min(counts), counts
    assert max(counts) < 0.6 * paper


def test_max_triangles_gives_the_finest_mesh_within_the_budget():
    rng = np.random.default_rng(6)
    xy = rng.uniform(0, 20, (20000, 2))
    cloud = np.column_stack([xy, np.sin(xy[:, 0] / 3) + 0.02 * xy[:, 1] ** 2])
    r = scanmesh.triangulate(cloud, None, max_triangles=400)
    s = r.stats
    assert s.triangles <= 400 and s.max_triangles == 400 and s.budget_runs > 1 and s.precision_met
    assert referee(r, cloud, s.precision)["passed"]
    # much finer than what it found does not fit (the count is not monotone in the precision: the
    # search brackets it to 5%, a 1.5x finer mesh needs clearly more triangles)
    finer = scanmesh.triangulate(cloud, s.precision / 1.5)
    assert finer.stats.triangles > 400
    # a precision asked for: met within the budget when it fits; reported as not met when it cannot be
    loose = scanmesh.triangulate(cloud, 0.3, max_triangles=400)
    assert loose.stats.precision_met and loose.stats.precision == 0.3 and loose.stats.budget_runs == 1
    tight = scanmesh.triangulate(cloud, 0.001, max_triangles=400)
    assert not tight.stats.precision_met and tight.stats.triangles <= 400 and tight.stats.error > 0.001


def test_max_triangles_is_checked():
    cloud = np.random.default_rng(0).uniform(0, 1, (100, 3))
    for bad in (1, 0, -5, 2.5, 2**40):
        with pytest.raises(scanmesh.ParameterError):
            scanmesh.triangulate(cloud, 0.1, max_triangles=bad)
    with pytest.raises(scanmesh.ParameterError):
        scanmesh.triangulate(cloud, None)


def test_fit_heights_leaves_unmet_stars_alone():
    mesh, vz, prm = _refined(seed=11)
    live = mesh.live()
    t = live[np.argmax(mesh.tc[live])]
    s = mesh.ts[t]
    mesh.pz[s] += 10 * prm.precision  # a point no height meets (an outlier, named by refinement)
    corners = mesh.tv[t].copy()
    before = vz[corners].copy()
    stars.worst_first_all(mesh.arrays(), vz)
    heights.fit_heights(mesh, vz, prm)
    assert np.array_equal(vz[corners], before)  # the outlier does not pull the surface to it


def test_cli_max_triangles_exit_status_and_json(tmp_path):
    import json

    from scanmesh.cli import main

    rng = np.random.default_rng(2)
    xy = rng.uniform(0, 20, (20000, 2))
    cloud = tmp_path / "c.npy"
    np.save(cloud, np.column_stack([xy, np.sin(xy[:, 0] / 3) + 0.02 * xy[:, 1] ** 2]))
    out, js = tmp_path / "o.stl", tmp_path / "o.json"
    argv = ["triangulate", str(cloud), "-o", str(out), "--max-triangles", "300", "--json", str(js), "--quiet"]
    assert main(argv) == 0
    d = json.loads(js.read_text())
    assert d["triangles"] <= 300 and d["max_triangles"] == 300 and d["precision_met"]
    assert d["error"] <= d["precision"]
    # the budget cannot hold 0.001: written, exit 1
    argv = ["triangulate", str(cloud), "-o", str(out), "--max-triangles", "300", "--precision", "0.001", "--quiet"]
    assert main(argv) == 1 and out.exists()
    assert main(["triangulate", str(cloud), "-o", str(out), "--max-triangles", "1", "--quiet"]) == 2


def test_outline_merges_keep_holes_notches_and_never_overlap(monkeypatch):
    # a round part with two round holes and a 3 mm notch open to the outside
    rng = np.random.default_rng(8)
    xy = rng.uniform(0, 60, (80000, 2))
    keep = (np.hypot(xy[:, 0] - 18, xy[:, 1] - 30) > 6) & (np.hypot(xy[:, 0] - 42, xy[:, 1] - 30) > 6)
    keep &= np.hypot(xy[:, 0] - 30, xy[:, 1] - 30) < 29
    keep &= ~((np.abs(xy[:, 0] - 30) < 1.5) & (xy[:, 1] < 12))
    xy = xy[keep]
    cloud = np.column_stack([xy, np.sin(xy[:, 0] / 9) + 0.01 * xy[:, 1]])
    g = np.stack(np.meshgrid(np.linspace(28.6, 31.4, 30), np.linspace(3, 11.5, 60)), -1).reshape(-1, 2)
    notch = np.column_stack([g, np.zeros(len(g))])
    counts = []
    for ns in [(6, 6), (60, 60)]:
        r = scanmesh.triangulate(cloud, 0.05, nseg=ns)
        rep = referee(r, cloud, 0.05)
        assert rep["passed"] and rep["overlaps"] == 0 and rep["t_junctions"] == 0
        assert rep["holes"] == 2 and rep["covered_fraction"] == 1.0
        counts.append(r.stats.triangles)
    # on the fine start the notch is resolved, and reflex merges leave it open: they move the outline
    # out by at most EAR_HEIGHT_REL closeness floors (~2.1 mm here) in all, so 29% of the notch is
    # covered without them (trimming's cells), 41% with them, and its centre line stays open but for
    # the rounded end (y 10.7-12)
    owner, _ = locate.locate(r.vertices + r.stats.origin, r.triangles, notch)
    assert (owner >= 0).mean() < 0.45
    centre = np.column_stack([np.full(100, 30.0), np.linspace(0.0, 9.5, 100), np.zeros(100)])
    assert (locate.locate(r.vertices + r.stats.origin, r.triangles, centre)[0] < 0).all()
    assert max(counts) <= 1.3 * min(counts), counts
    # the ears' heights add up (Mesh.overhang): merge after merge, the mesh grows at most
    # EAR_HEIGHT_REL closeness floors past trimming's outline (here 1.2 mm; 2.3 mm, over the bound,
    # when each ear is bounded on its own)
    monkeypatch.setitem(methods.METHODS, "ours", dataclasses.replace(methods.METHODS["ours"], optimise=()))
    r0 = scanmesh.triangulate(cloud, 0.05, nseg=(60, 60))
    step = 0.05
    g = np.stack(np.meshgrid(np.arange(0, 60, step), np.arange(0, 60, step)), -1).reshape(-1, 2)
    g = np.column_stack([g, np.zeros(len(g))])
    covered = locate.locate(r.vertices + r.stats.origin, r.triangles, g)[0] >= 0
    covered0 = locate.locate(r0.vertices + r0.stats.origin, r0.triangles, g)[0] >= 0
    grown = covered & ~covered0
    assert grown.sum() > 1000  # the merges did grow the mesh over ears
    out = cKDTree(g[covered0, :2]).query(g[grown, :2])[0].max()
    floor = 0.5 * r.stats.min_hole  # the closeness floor: half a min-hole by default
    assert out <= tolerances.EAR_HEIGHT_REL * floor + step, (out, floor)


def test_the_optimise_stage_does_not_depend_on_when_the_points_are_compacted(monkeypatch):
    """Collapses and flips move points to the end of the point arrays, compacted when the room
    runs out; a pass that ran out goes on where it stopped, so a tight room (many compactions)
    gives the same mesh as a roomy one."""
    from scanmesh.core.layout import C_PEND
    from scanmesh.core.mesh import Mesh

    compactions = []
    ensure = Mesh.ensure_points

    def counting(mesh, extra):  # a compaction packs the points: the end of the used room comes down
        before = int(mesh.ctr[C_PEND])
        ensure(mesh, extra)
        if mesh.ctr[C_PEND] < before:
            compactions.append(1)

    monkeypatch.setattr(Mesh, "ensure_points", counting)
    monkeypatch.setattr(coarsening, "COARSEN_MAX_POINTS", 1000)  # the room a pass asks for
    out = []
    for room in (None, 1005):  # a room just above what a pass asks for: many compactions
        mesh, vz, prm = _refined()
        if room is not None:
            mesh.ensure_points(len(mesh.px) - int(mesh.tc[: mesh.nt].sum()))  # packs the points at the front
            end = int(mesh.ctr[C_PEND]) + room
            mesh.px, mesh.py, mesh.pz = mesh.px[:end].copy(), mesh.py[:end].copy(), mesh.pz[:end].copy()
        del compactions[:]
        done = optimise.optimise(mesh, vz, prm)
        out.append((len(compactions), done, mesh.tv[mesh.live()].copy(), vz[: mesh.nv].copy()))
    (n_roomy, done_a, tv_a, vz_a), (n_tight, done_b, tv_b, vz_b) = out
    assert n_tight >= 8 * max(n_roomy, 1)
    assert done_a == done_b and np.array_equal(tv_a, tv_b) and np.array_equal(vz_a, vz_b)


def test_collapses_worked_out_ahead_on_the_cores_give_the_serial_pass(monkeypatch):
    """think_ahead's answers are used only where no earlier collapse of the batch touched the star:
    any batch size (1, a few, one batch larger than the pass, where most answers go stale) gives
    the mesh of the serial pass that works every collapse out in turn (as on one thread)."""
    answered = []
    think = coarsening.think_ahead

    def counting(M, vz, prm, vt, order, marks, u, off, owner, *bounds):
        think(M, vz, prm, vt, order, marks, u, off, owner, *bounds)
        answered.append(int((u[: len(order)] >= 0).sum()))  # collapses it found

    monkeypatch.setattr(coarsening, "think_ahead", counting)
    out = {}
    for batch in ("serial", 1, 7, 4096):
        monkeypatch.setattr(coarsening, "_use_cores", lambda on=batch != "serial": on)
        if batch != "serial":
            monkeypatch.setattr(coarsening, "COARSEN_BATCH", batch)
        mesh, vz, prm = _refined(n=20000, nseg=(10, 8))
        made = coarsening.coarsen(mesh, vz, prm)
        out[batch] = (made, mesh.tv[mesh.live()].copy(), mesh.ts[mesh.live()].copy())
    made, tv, ts = out["serial"]
    assert made > 100 and sum(answered) > made  # the batched runs found their collapses ahead
    for batch in (1, 7, 4096):
        assert out[batch][0] == made and np.array_equal(out[batch][1], tv) and np.array_equal(out[batch][2], ts)
