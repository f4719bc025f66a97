"""Issue 42, the red team's fourth round: each defect as it was found, and a variant of it."""

import json

import numpy as np
import pytest

from helpers import one_line, untouched
from scanmesh.cli import main
from scanmesh.io.meshes import open_mesh
from scanmesh.io.writers import origin_text, write_mesh
from scanmesh.survey import check_origin, choose_origin


# 2. the STL's origin fits its 80-byte header whole, or is refused
@pytest.mark.parametrize("fmt", ["stl", "obj", "ply", "3mf", "glb"])
def test_2_an_origin_with_an_exponent_reads_back_exactly(tmp_path, fmt):
    origin = (1.5337298800000001e-11, -2.5e-12, 1.5337e-11)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1e-12]], float)
    path = tmp_path / f"m.{fmt}"
    write_mesh(path, fmt, v, np.array([[0, 1, 2]]), origin)
    assert open_mesh(path).origin == origin


def test_2_a_long_origin_is_refused_for_stl_before_any_work(job, capsys):
    d, files = job
    origin = "0.12345678901234567,0.12345678901234568,0.12345678901234569"
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--origin", origin]) == 2
    one_line(capsys, "does not fit an STL's 80-byte header")
    assert untouched(files)


def test_2_an_origin_chosen_at_the_centre_is_short_and_holds_the_precision():
    lo, hi = (10.0, 20.0, 1.53372988e-11), (10.5, 20.5, 1.53372989e-11)  # a tiny relief, a tinier precision
    origin = choose_origin(lo, hi, 1e-19)
    assert origin_text(origin) == "10.25,20.25,1.534e-11"
    check_origin(lo, hi, origin, 1e-19)  # raises when float32 relative to it cannot hold the precision


# 5. --top-surface's removed points are in the .removed.npy: check --exclude passes without it
def test_5_the_removed_file_holds_what_top_surface_took_out(job):
    d, _ = job
    cloud = np.loadtxt(d / "cl.xyz")
    hidden = cloud[::50] - [0, 0, 1.0]  # under the surface: a second layer the tool cannot see
    np.savetxt(d / "two.xyz", np.vstack([cloud, hidden]))
    js = d / "t.json"
    argv = ["triangulate", str(d / "two.xyz"), "-o", str(d / "t.stl"), "--json", str(js), "--top-surface", "--quiet"]
    assert main(argv) == 0
    removed = np.load(d / "t.removed.npy")
    taken = json.loads(js.read_text())["points_removed"]
    assert len(removed) == taken["hidden"] + taken.get("same_xy", 0) + taken["named_by_mesher"] >= len(hidden)
    precision = str(json.loads(js.read_text())["precision"])
    check = ["check", str(d / "t.stl"), str(d / "two.xyz"), "--precision", precision, "--quiet"]
    assert main(check) == 1  # the hidden layer is 1 below the top
    assert main([*check, "--exclude", str(d / "t.removed.npy")]) == 0


# 6. a base so deep its walls are slivers is refused, in one line, nothing written
@pytest.mark.parametrize("option", [["--base-thickness", "1e38"], ["--base-z", "-1e30"]])
def test_6_an_absurd_base_is_refused(job, option, capsys):
    d, files = job
    argv = ["triangulate", str(d / "cl.xyz"), "-o", str(d / "s.stl"), "--solid", "--quiet", *option]
    assert main(argv) == 2
    one_line(capsys, "the walls would be slivers")
    assert not (d / "s.stl").exists() and untouched(files)


def test_6_a_deep_but_sane_base_checks(job):
    d, _ = job
    argv = ["triangulate", str(d / "cl.xyz"), "-o", str(d / "s.stl"), "--solid", "--base-thickness", "100", "--quiet"]
    assert main(argv) == 0
    assert main(["check", str(d / "s.stl"), str(d / "cl.xyz"), "--solid", "--quiet"]) == 0


# 7. toolpath's G-code is millimetres (G21) whatever the mesh's unit: a mesh in feet is scaled
def test_7_a_mesh_in_feet_is_cut_in_millimetres(tmp_path):
    pytest.importorskip("opencamlib")
    from scanmesh.io.meshes import mesh_with_origin
    from scanmesh.tools.gcode import parse_gcode

    x, y = np.meshgrid(np.linspace(0, 0.2, 9), np.linspace(0, 0.1, 5))
    v = np.c_[x.ravel(), y.ravel(), 0.01 * np.sin(10 * x.ravel())]
    from scipy.spatial import Delaunay

    tri = Delaunay(v[:, :2]).simplices
    write_mesh(tmp_path / "ft.stl", "stl", v, tri, (0.0, 0.0, 0.0), units="foot")
    assert (
        main(
            [
                "toolpath",
                str(tmp_path / "ft.stl"),
                "-o",
                str(tmp_path / "p.nc"),
                "--json",
                str(tmp_path / "p.json"),
                "--quiet",
            ]
        )
        == 0
    )
    text = (tmp_path / "p.nc").read_text()
    assert "G21" in text and "G20" not in text
    moves = parse_gcode(text)
    cuts = np.array([m[1:] for m in moves if m[0] == "G1"], float)
    facets, _ = mesh_with_origin(tmp_path / "ft.stl")
    span_mm = 304.8 * (facets[..., 0].max() - facets[..., 0].min())
    assert cuts[:, 0].max() - cuts[:, 0].min() == pytest.approx(span_mm, rel=0.05)
    js = json.loads((tmp_path / "p.json").read_text())
    assert js["unit"] == "mm" and js["mesh_unit"] == "ft"
