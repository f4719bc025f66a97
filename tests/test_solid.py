"""``--solid``: a watertight, outward 2-manifold over a flat base that holds only the outline's
vertices, walls of exactly two triangles per boundary edge, proven by programs that are not ours:
admesh, manifold3d and PrusaSlicer, on every cloud of ../shared/data and on ``second`` (holes and a
trimmed outline). Analytic cases have known volumes; pinch vertices stay manifold."""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from helpers import needs
from scanmesh.cli import main
from scanmesh.io.meshes import open_mesh
from scanmesh.referee.solid import solid_figures
from scanmesh.tools.samples import sample
from scanmesh.tools.solid import boundary_edges, close

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")

# name: (cloud, precision, options); the real clouds at their reference precisions, in their units
CLOUDS = {
    "second": (None, 0.05, []),
    "autzen": ("autzen-trim/autzen_trim.laz", 0.5, ["--classes", "2"]),
    "hexbin": ("pdal-hexbin-crop/hexbin-crop.las", 0.25, ["--classes", "2"]),
    # its ground class keeps a point 100 m above its neighbours: a needle no slicer prints cleanly
    "isprs": ("isprs-samp11/samp11-utm-ground.pcd", 0.5, ["--top-surface", "--remove-outliers"]),
    "fuji": ("fuji-terrain-rgb/fuji.png", 30.0, ["--pixel-size", "30"]),
    "mug": ("pcl-mug-stereo/table_scene_mug_stereo_textured.pcd", 0.005, ["--up=-z", "--top-surface"]),
}


def _grid(n, z=lambda x, y: 0 * x + 1.0, hole=None):
    """An n x n grid of unit squares on [0, n]^2, two triangles each (a square ``hole`` of cells left out)."""
    xs, ys = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="xy")
    v = np.column_stack([xs.ravel(), ys.ravel(), z(xs.ravel(), ys.ravel())])
    t = []
    for j in range(n):
        for i in range(n):
            if hole and hole[0] <= i < hole[1] and hole[0] <= j < hole[1]:
                continue
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i
            t += [[a, b, c], [a, c, d]]
    return v, np.array(t)


def test_a_flat_square_closes_into_its_box():
    v, t = _grid(1)
    body = close(v, t, 0.0)
    assert (body.top, body.walls, body.base) == (2, 8, 2)  # 4 boundary edges, two wall triangles each
    assert body.volume == pytest.approx(1.0, rel=1e-15)
    assert len(body.vertices) == 8  # the base holds the four corners' copies, nothing else
    f = solid_figures(body.vertices[body.triangles])
    assert f["closed"] and f["manifold"] and f["outward"] and f["degenerate_facets_3d"] == 0


def test_a_slanted_plane_over_a_square_with_a_hole_has_the_volume_of_its_prism():
    # z = 2 + x / 10 on [0, 4]^2 less the cell square [1, 3]^2: the base holds two loops, 16 vertices
    v, t = _grid(4, z=lambda x, y: 2 + x / 10, hole=(1, 3))
    body = close(v, t, 0.0)
    edges = boundary_edges(t)
    assert len(edges) == 16 + 8 and body.walls == 2 * len(edges)
    # the prism's volume: area times the mean height over it (the hole is centred, so 2.2 in both)
    assert body.volume == pytest.approx((16 - 4) * 2.2, rel=1e-12)
    base = body.triangles[body.top + body.walls :]
    assert set(np.unique(base)) == set(len(v) + np.arange(len(np.unique(edges))))  # only loop copies
    f = solid_figures(body.vertices[body.triangles])
    assert f["closed"] and f["manifold"] and f["outward"]


def test_two_squares_touching_at_a_corner_stay_a_manifold():
    # a pinch vertex: the outline passes (1, 1) twice; its walls would share one vertical edge four ways
    v = np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1], [2, 1, 1], [2, 2, 1], [1, 2, 1]], float)
    t = np.array([[0, 1, 2], [0, 2, 3], [2, 4, 5], [2, 5, 6]])
    body = close(v, t, 0.0)
    f = solid_figures(body.vertices[body.triangles])
    assert f["closed"] and f["manifold"] and f["outward"]
    # the copy moved 1e-4 of the longest side (sqrt 2) into its square: a sliver of about that area goes
    assert body.volume == pytest.approx(2.0, abs=2e-4) and body.volume < 2.0
    assert len(body.vertices) == 2 * (7 + 1)  # the pinch vertex split in two, each with its base copy
    manifold3d = needs("manifold3d", "test")
    m = manifold3d.Manifold(
        manifold3d.Mesh64(vert_properties=body.vertices, tri_verts=body.triangles.astype(np.uint64))
    )
    assert m.status() == manifold3d.Error.NoError and m.volume() == pytest.approx(body.volume, rel=1e-9)


def test_the_referee_finds_an_open_or_inward_mesh_is_no_solid():
    v, t = _grid(2)
    body = close(v, t, 0.0)
    opened = solid_figures(body.vertices[body.triangles[:-1]])
    assert not opened["closed"] and not opened["manifold"]
    inward = solid_figures(body.vertices[body.triangles[:, ::-1]])
    assert inward["closed"] and inward["manifold"] and not inward["outward"] and inward["volume"] < 0


@pytest.fixture(scope="module")
def solids(tmp_path_factory):
    """name -> (solid STL, its JSON, cloud path, precision, options), made on first use."""
    made = {}
    folder = tmp_path_factory.mktemp("solids")

    def get(name):
        if name not in made:
            rel, precision, opts = CLOUDS[name]
            if rel is None:
                cloud = str(folder / f"{name}.npy")
                np.save(cloud, sample(name, 50000))
            else:
                cloud = os.path.join(DATA, rel)
                if not os.path.exists(cloud):
                    pytest.skip(f"{cloud} not present")
            stl, js = folder / f"{name}.stl", folder / f"{name}.json"
            argv = ["triangulate", cloud, "-o", stl, "--solid", "--precision", precision, "--json", js, "--quiet"]
            assert main([str(a) for a in argv + opts]) == 0
            made[name] = (stl, json.loads(js.read_text()), cloud, precision, opts)
        return made[name]

    return get


@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_the_solid_passes_check_solid_and_its_top_meets_the_precision(solids, name, tmp_path):
    stl, meta, cloud, precision, opts = solids(name)
    cj = tmp_path / "c.json"
    argv = ["check", stl, cloud, "--solid", "--precision", precision, "--json", cj, "--quiet", *opts]
    assert main([str(a) for a in argv]) == 0
    c = json.loads(cj.read_text())
    assert c["passed"] and c["max_error"] <= precision
    assert c["solid"]["closed"] and c["solid"]["manifold"] and c["solid"]["outward"]
    assert c["solid"]["volume"] == pytest.approx(meta["solid"]["volume"], rel=1e-9)
    assert c["solid"]["top_facets"] == meta["triangles"] == meta["solid"]["top_triangles"]


@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_walls_are_two_per_boundary_edge_and_the_base_only_on_the_loops(solids, name):
    stl, meta, *_ = solids(name)
    m = open_mesh(stl)
    f = m.facets
    cross = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    top, walls, base = f[cross[:, 2] > 0], f[cross[:, 2] == 0], f[cross[:, 2] < 0]
    assert len(top) == meta["triangles"] and len(walls) == meta["solid"]["wall_triangles"]
    assert len(base) == meta["solid"]["base_triangles"]
    from scanmesh.referee.check import weld

    tv, tt = weld(top)
    loop_xy = {tuple(p) for p in tv[np.unique(boundary_edges(tt))][:, :2].tolist()}
    assert len(walls) == 2 * len(boundary_edges(tt))
    assert np.all(base[:, :, 2] == base[0, 0, 2])  # flat
    base_xy = {tuple(p) for p in base.reshape(-1, 3)[:, :2].tolist()}
    assert base_xy <= loop_xy  # no base vertex off a boundary loop (not a grid)


def _admesh(path):
    # admesh prints the 80-byte header past its end (no terminator in the file): bytes, decoded leniently
    out = subprocess.run(["admesh", str(path)], capture_output=True, timeout=300).stdout.decode("ascii", "replace")
    number = lambda label: float(re.search(re.escape(label) + r"\s*:\s*(-?[\d.]+)", out).group(1))  # noqa: E731
    return out, number


@pytest.mark.skipif(shutil.which("admesh") is None, reason="admesh (Debian package) is not installed")
@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_admesh_finds_no_open_edge_degenerate_facet_or_repair(solids, name):
    stl, meta, *_ = solids(name)
    out, number = _admesh(stl)
    assert number("Total disconnected facets") == 0, out
    for label in ("Degenerate facets", "Edges fixed", "Facets removed", "Facets added", "Facets reversed"):
        assert number(label) == 0, (label, out)
    assert number("Backwards edges") == 0 and number("Normals fixed") == 0, out
    assert number("Volume") > 0
    assert number("Volume") == pytest.approx(meta["solid"]["volume"], rel=1e-4)  # admesh sums in float32


@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_manifold3d_builds_the_solid_with_our_volume(solids, name):
    manifold3d = needs("manifold3d", "test")
    stl, meta, *_ = solids(name)
    m = open_mesh(stl)
    from scanmesh.referee.check import weld

    v, t = weld(m.facets)
    solid = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=v, tri_verts=t.astype(np.uint64)))
    assert solid.status() == manifold3d.Error.NoError
    assert solid.volume() == pytest.approx(meta["solid"]["volume"], rel=1e-6)


@pytest.mark.skipif(shutil.which("prusa-slicer") is None, reason="prusa-slicer (Debian package) is not installed")
@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_prusaslicer_finds_it_manifold_and_slices_it_without_repair(solids, name, tmp_path):
    stl, *_ = solids(name)
    run = dict(capture_output=True, text=True, timeout=600)
    info = subprocess.run(["prusa-slicer", "--info", str(stl)], **run)
    assert "manifold = yes" in info.stdout, info.stdout + info.stderr
    gcode = tmp_path / "s.gcode"
    # scaled onto the printer's bed (a terrain in metres is kilometres wide): placed there, not
    # arranged (PrusaSlicer arranges before it scales, and a 15 km part fits no bed)
    place = ["--scale-to-fit", "60,60,20", "--align-xy", "20,20", "--dont-arrange"]  # small: quick to slice
    sliced = subprocess.run(["prusa-slicer", "--export-gcode", *place, str(stl), "-o", str(gcode)], **run)
    said = sliced.stdout + sliced.stderr
    assert sliced.returncode == 0, said
    assert "repair" not in said.lower() and "error" not in said.lower(), said
    assert gcode.stat().st_size > 0 and "G1" in gcode.read_text()


def test_a_tiled_run_writes_a_solid_that_check_solid_passes(tmp_path):
    pytest.importorskip("distributed")
    np.save(tmp_path / "c.npy", sample("second", 60000, seed=2))
    out = tmp_path / "t.3mf"
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(out), "--solid", "--tiles", "2x2", "--quiet"]
    assert main(argv) == 0
    assert main(["check", str(out), str(tmp_path / "c.npy"), "--solid", "--precision", "0.05", "--quiet"]) == 0


def test_check_without_solid_on_a_solid_says_to_use_solid(solids, capsys):
    stl, meta, cloud, precision, opts = solids("second")
    capsys.readouterr()
    assert main(["check", str(stl), cloud, "--precision", str(precision)]) == 1  # walls are no height field
    assert "--solid" in capsys.readouterr().out
