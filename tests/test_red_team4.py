"""Issue 42, the red team's fourth round: each defect as it was found, and a variant of it."""

import json
import os
import re
import shutil

import numpy as np
import pytest

from helpers import one_line, untouched
from scanmesh.cli import main
from scanmesh.io.meshes import open_mesh
from scanmesh.io.writers import origin_text, write_mesh
from scanmesh.survey import check_origin, choose_origin
from scanmesh.tools.samples import sample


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


# 4. check reads a glb or 3MF where the file places it: node transforms, build transforms, units
@pytest.fixture
def placed(tmp_path):
    from scanmesh.api import triangulate

    cloud = sample("second", 4000, seed=2) * 0.2
    np.save(tmp_path / "c.npy", cloud)
    r = triangulate(cloud, precision=0.05)
    for ext in ("glb", "3mf"):
        r.write(tmp_path / f"m.{ext}")
    return tmp_path


def _check(d, mesh):
    return main(["check", str(d / mesh), str(d / "c.npy"), "--precision", "0.05", "--quiet"])


@pytest.mark.parametrize(
    "edit", [dict(translation=[0.01, 0.0, 0.0]), dict(scale=[1000.0, 1000.0, 1000.0]), dict(zero=True)]
)
def test_4_a_glb_node_moved_is_checked_where_it_now_is(placed, edit):
    import pygltflib as g

    assert _check(placed, "m.glb") == 0
    gltf = g.GLTF2().load_binary(str(placed / "m.glb"))
    node = gltf.nodes[0]
    if edit.get("zero"):
        node.translation = [0.0, 0.0, 0.0]
        gltf.asset.extras["scanmesh"]["origin"] = [1.0, 2.0, 3.0]  # the origin said, not where the node puts it
    if "translation" in edit:
        node.translation = [a + b for a, b in zip(node.translation or [0, 0, 0], edit["translation"], strict=True)]
    if "scale" in edit:
        node.scale = edit["scale"]
    gltf.save_binary(str(placed / "moved.glb"))
    assert _check(placed, "moved.glb") == 1


def _rewrite_model(src, dst, change):
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            zout.writestr(item, change(data.decode()).encode() if item.filename.endswith(".model") else data)


@pytest.mark.parametrize(
    "change",
    [
        lambda t: t.replace('<item objectid="1"', '<item transform="1 0 0 0 1 0 0 0 1 10 0 0" objectid="1"'),
        lambda t: t.replace('unit="millimeter"', 'unit="meter"'),
    ],
    ids=["build transform", "unit"],
)
def test_4_a_3mf_placed_or_scaled_is_checked_as_it_says(placed, change):
    assert _check(placed, "m.3mf") == 0
    _rewrite_model(placed / "m.3mf", placed / "moved.3mf", change)
    assert _check(placed, "moved.3mf") == 1


# 8, 11. a glb that is not triangles, a strided one, and malformed extras: read right, or refused in a line
def test_8_a_glb_of_points_is_refused_and_a_strided_one_read(placed, capsys):
    import pygltflib as g

    gltf = g.GLTF2().load_binary(str(placed / "m.glb"))
    gltf.meshes[0].primitives[0].mode = g.POINTS
    gltf.save_binary(str(placed / "points.glb"))
    assert _check(placed, "points.glb") == 2
    one_line(capsys, "not triangles")


@pytest.mark.parametrize("extras", [{"metres_per_unit": "x"}, {"origin": "abc"}, "a string"])
def test_11_glb_extras_that_are_not_numbers_are_refused(placed, extras, capsys):
    import pygltflib as g

    gltf = g.GLTF2().load_binary(str(placed / "m.glb"))
    if isinstance(extras, dict):
        gltf.asset.extras["scanmesh"].update(extras)
    else:
        gltf.asset.extras["scanmesh"] = extras
    gltf.save_binary(str(placed / "bad.glb"))
    assert _check(placed, "bad.glb") == 2
    one_line(capsys, "extras")


@pytest.mark.parametrize(
    "change",
    [
        lambda t: t.replace('<vertex x="', '<vertex q="', 1),
        lambda t: t.replace('<vertex x="', '<vertex x="abc', 1),
        lambda t: t.replace('<triangle v1="', '<triangle v1="1.5', 1).replace('v1="1.5', 'v1="1.5" w="', 1),
        lambda t: t.replace('<triangle v1="', '<triangle q="', 1),
    ],
    ids=["vertex missing x", "vertex not a number", "float index", "triangle missing v1"],
)
def test_11_a_malformed_3mf_is_refused_in_one_line(placed, change, capsys):
    _rewrite_model(placed / "m.3mf", placed / "bad.3mf", change)
    assert _check(placed, "bad.3mf") == 2
    one_line(capsys, "bad.3mf")


def test_11_a_landxml_face_of_two_points_is_refused(placed, capsys):
    from scanmesh.api import triangulate

    r = triangulate(np.load(placed / "c.npy"), precision=0.05)
    r.write(placed / "m.xml")
    text = (placed / "m.xml").read_text()
    at = text.index("<F>") + 3
    end = text.index("</F>", at)
    (placed / "bad.xml").write_text(text[:at] + " ".join(text[at:end].split()[:2]) + text[end:])
    assert _check(placed, "bad.xml") == 2
    one_line(capsys, "malformed")


# 8, 11, 14. ESRI grids: whole counts, finite corners, a BOM, any key order, CR line ends
_GRID = "ncols 4\nnrows 3\nxllcorner 10\nyllcorner 20\ncellsize 2\n" + "1 2 3 4\n5 6 7 8\n9 10 11 12\n"


@pytest.mark.parametrize(
    "text, says",
    [
        (_GRID.replace("ncols 4", "ncols 4.7"), "ncols must be a whole number"),
        (_GRID.replace("nrows 3", "nrows nan"), "nrows must be a whole number"),
        (_GRID.replace("nrows 3", "nrows inf"), "nrows must be a whole number"),
        (_GRID.replace("nrows 3", "nrows 1e300"), "cells is more than"),
        (_GRID.replace("xllcorner 10", "xllcorner nan"), "xllcorner must be a finite number"),
    ],
)
def test_14_a_bad_esri_header_is_named(tmp_path, text, says, capsys):
    (tmp_path / "g.asc").write_text(text)
    assert main(["triangulate", str(tmp_path / "g.asc"), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, says)
    assert len(capsys.readouterr().err) < 300


@pytest.mark.parametrize(
    "raw",
    [
        b"\xef\xbb\xbf" + _GRID.encode(),
        ("nrows 3\nncols 4\ncellsize 2\nyllcorner 20\nxllcorner 10\n" + _GRID.split("cellsize 2\n")[1]).encode(),
        _GRID.replace("\n", "\r").encode(),
    ],
    ids=["BOM", "reordered", "CR only"],
)
def test_14_an_esri_grid_with_a_bom_reordered_or_cr_lines_reads(tmp_path, raw):
    from scanmesh.io.load import load

    (tmp_path / "g.asc").write_bytes(raw)
    pts, meta = load(str(tmp_path / "g.asc"))
    assert len(pts) == 12 and meta["raster_shape"] == [3, 4]
    assert pts[:, 0].min() == 11.0 and pts[:, 2].max() == 12.0


# 13. a PLY promising more than it holds, a 3MF zip bomb, stacked facets: refused or measured quickly
def test_13_a_ply_claiming_a_billion_faces_is_refused_at_once(tmp_path, capsys):
    head = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    head += b"property float z\nelement face 1000000000\nproperty list uchar int vertex_indices\nend_header\n"
    (tmp_path / "bomb.ply").write_bytes(head + np.zeros(9, "<f4").tobytes() + b"\x03" + np.zeros(3, "<i4").tobytes())
    np.savetxt(tmp_path / "c.xyz", np.random.default_rng(0).random((50, 3)))
    assert main(["check", str(tmp_path / "bomb.ply"), str(tmp_path / "c.xyz")]) == 2
    one_line(capsys, "promises")


def test_8_a_ply_cloud_with_more_rows_than_its_header_is_refused(tmp_path, capsys):
    rows = "\n".join("%d %d %d" % (i, i % 7, i % 3) for i in range(400))
    head = "ply\nformat ascii 1.0\nelement vertex 100\n" + "".join(f"property float {c}\n" for c in "xyz")
    head += "end_header\n"
    (tmp_path / "c.ply").write_text(head + rows + "\n")
    assert main(["triangulate", str(tmp_path / "c.ply"), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, "promises 100 rows, the file holds 400")


def test_13_a_3mf_zip_bomb_is_refused_before_it_is_unpacked(tmp_path, capsys):
    import zipfile

    with zipfile.ZipFile(tmp_path / "bomb.3mf", "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("3D/3dmodel.model", "w", force_zip64=True) as fh:
            block = b" " * (1 << 20)
            for _ in range(600):  # 600 MB of spaces pack to well under 1 MB
                fh.write(block)
    np.savetxt(tmp_path / "c.xyz", np.random.default_rng(0).random((50, 3)))
    assert main(["check", str(tmp_path / "bomb.3mf"), str(tmp_path / "c.xyz")]) == 2
    one_line(capsys, "more than a 3MF mesh we read may be")


def test_13_check_of_stacked_identical_facets_is_quick_and_counts_their_overlaps(tmp_path):
    from scanmesh.io.stl import write_stl

    n = 3000  # took 103 s (N^3), now about 2 s
    write_stl(tmp_path / "s.stl", np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]] * n), np.arange(3 * n).reshape(-1, 3))
    np.savetxt(tmp_path / "c.xyz", np.random.default_rng(0).random((100, 3)) * [0.3, 0.3, 0])
    assert main(["check", str(tmp_path / "s.stl"), str(tmp_path / "c.xyz"), "--json", str(tmp_path / "c.json")]) == 1
    report = json.loads((tmp_path / "c.json").read_text())
    assert report["overlaps"] == n * (n - 1) // 2 and not report["valid"]


# 8. a format named by --format that the file's extension contradicts
def test_8_a_glb_named_stl_is_refused(job, capsys):
    d, files = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "x.stl"), "--format", "glb"]) == 2
    one_line(capsys, "its extension says stl, --format says glb")
    assert not (d / "x.stl").exists() and untouched(files)


# 8. GeoTIFFs where they say they are: a tiepoint, degrees, not imagery, one image; SRTM names
def _geotiff(path, z, scale, tie=None, geographic=False, pages=1):
    tifffile = pytest.importorskip("tifffile")
    tags = [(33550, "d", 3, (scale, scale, 0.0), False)]
    if tie is not None:
        tags.append((33922, "d", 6, (0.0, 0.0, 0.0, tie[0], tie[1], 0.0), False))
    model = 2 if geographic else 1
    tags.append((34735, "H", 8, (1, 1, 0, 1, 1024, 0, 1, model), False))
    with tifffile.TiffWriter(path) as tw:
        for _ in range(pages):
            tw.write(z, extratags=tags)


def _ramp(ny=40, nx=50):
    jj, ii = np.mgrid[0:ny, 0:nx]
    return (0.3 * ii + 0.1 * jj + np.sin(ii / 5.0)).astype(np.float32)


def test_8_a_geotiff_tiepoint_places_the_raster(tmp_path):
    from scanmesh.io.load import load

    _geotiff(tmp_path / "utm.tif", _ramp(), 2.0, tie=(500000.0, 4100000.0))
    pts, meta = load(str(tmp_path / "utm.tif"))
    assert pts[:, 0].min() == 500001.0 and pts[:, 1].max() == 4099999.0  # pixel centres under the tiepoint
    assert main(["triangulate", str(tmp_path / "utm.tif"), "-o", str(tmp_path / "m.stl"), "--precision", "0.1"]) == 0
    assert main(["check", str(tmp_path / "m.stl"), str(tmp_path / "utm.tif"), "--precision", "0.1", "--quiet"]) == 0


def test_8_a_geotiff_in_degrees_is_meshed_in_metres(tmp_path):
    from scanmesh.io.load import load

    deg = 3.0 / 3600.0
    _geotiff(tmp_path / "deg.tif", _ramp(), deg, tie=(138.0, 36.0), geographic=True)
    pts, meta = load(str(tmp_path / "deg.tif"))
    assert meta["units"] == "metre" and meta["pixel_size"][1] == pytest.approx(92.6, rel=1e-3)
    assert meta["pixel_size"][0] == pytest.approx(92.6 * np.cos(np.radians(36.0 - 20 * deg)), rel=2e-3)


def test_8_a_shared_geotiff_in_degrees_is_metres_not_a_block():
    from scanmesh.io.load import load

    path = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "pysheds-dem", "dem.tif")
    if not os.path.exists(path):
        pytest.skip("../shared/data is not here")
    pts, meta = load(path)
    extent = pts[:, :2].max(axis=0) - pts[:, :2].min(axis=0)
    assert meta["units"] == "metre" and 25_000 < extent[0] < 32_000 and 30_000 < extent[1] < 36_000


def test_8_three_bands_and_two_pages_are_refused(tmp_path, capsys):
    rgb = np.zeros((20, 30, 3), np.uint8)
    _geotiff(tmp_path / "rgb.tif", rgb, 1.0)
    assert main(["triangulate", str(tmp_path / "rgb.tif"), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, "--dem-encoding terrain-rgb")
    _geotiff(tmp_path / "two.tif", _ramp(), 1.0, pages=2)
    assert main(["triangulate", str(tmp_path / "two.tif"), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, "holds 2 images")


@pytest.mark.parametrize(
    "name, says",
    [
        ("N91E000.hgt", "not on the globe"),
        ("N99E999.hgt", "not on the globe"),
        ("tile.hgt", "rename it, or give --pixel-size"),
    ],
)
def test_8_an_srtm_tile_off_the_globe_or_unnamed_is_refused(tmp_path, name, says, capsys):
    np.zeros((1201, 1201), ">i2").tofile(tmp_path / name)
    assert main(["triangulate", str(tmp_path / name), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, says)


# 14. messages that say what is wrong
@pytest.mark.parametrize(
    "name, raw, says",
    [
        ("l1.csv", b"x,y,z\n\xe9l\xe9v,2,3\n", "is not UTF-8 text (Latin-1 or Windows-1252?)"),
        ("dc.csv", b"x;y;z\n1,5;2,5;3,5\n2,5;1,5;3,0\n3,5;4,5;1,0\n", "decimal commas"),
        ("dc.xyz", b"1,5 2,5 3,5\n2,5 1,5 3,0\n3,5 4,5 1,0\n", "decimal commas"),
    ],
)
def test_14_text_clouds_say_what_they_are(tmp_path, name, raw, says, capsys):
    (tmp_path / name).write_bytes(raw)
    assert main(["triangulate", str(tmp_path / name), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, says)


def test_14_tiny_cells_at_utm_coordinates_are_named_as_such(tmp_path, capsys):
    rng = np.random.default_rng(0)
    xy = rng.random((20000, 2)) * 1e-6 * np.sqrt(20000) + [500000, 4100000]
    np.save(tmp_path / "u.npy", np.c_[xy, rng.random(20000)])
    assert main(["triangulate", str(tmp_path / "u.npy"), "-o", str(tmp_path / "m.stl"), "--precision", "0.1"]) == 2
    one_line(capsys, "too little for their size")


def test_14_too_little_memory_for_tiles_says_how_much(tmp_path, capsys):
    pytest.importorskip("distributed")
    np.save(tmp_path / "p.npy", np.random.default_rng(0).random((20000, 3)))
    argv = [
        "triangulate",
        str(tmp_path / "p.npy"),
        "-o",
        str(tmp_path / "m.stl"),
        "--tiles",
        "2x2",
        "--memory",
        "300MB",
    ]
    assert main(argv) == 2
    one_line(capsys, "give at least")


def test_14_a_file_where_a_folder_should_be_is_named(job, capsys):
    d, files = job
    (d / "c.npy").write_bytes(b"")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "c.npy" / "m.stl")]) == 2
    one_line(capsys, "c.npy is a file, not a folder")


@pytest.mark.parametrize("scale", [0.0, float("nan")])
def test_14_las_scale_factors_zero_or_nan_are_named(tmp_path, scale, capsys):
    laspy = pytest.importorskip("laspy")
    las = laspy.create(point_format=0, file_version="1.2")
    rng = np.random.default_rng(1)
    las.x, las.y, las.z = rng.random(100) * 10, rng.random(100) * 10, rng.random(100)
    las.write(tmp_path / "c.las")
    raw = bytearray((tmp_path / "c.las").read_bytes())
    raw[131:139] = np.float64(scale).tobytes()  # the x scale factor of a LAS 1.2 header
    (tmp_path / "c.las").write_bytes(bytes(raw))
    assert main(["triangulate", str(tmp_path / "c.las"), "-o", str(tmp_path / "m.stl")]) == 2
    one_line(capsys, "scale factors")


def test_14_a_3mf_summary_names_its_own_origin(tmp_path, capsys):
    cloud = sample("second", 3000, seed=1) * 0.2 + [500000.0, 4100000.0, 100.0]
    np.save(tmp_path / "c.npy", cloud)
    assert main(["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "m.3mf"), "--precision", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "3MF origin" in out and "STL origin" not in out


# 3. the 3MF of hexbin's ground at 0.05 holds the mesh's float32 vertices: check passes it as the STL
def test_3_hexbin_ground_at_0_05_as_3mf_passes_check(tmp_path):
    path = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "pdal-hexbin-crop", "hexbin-crop.las")
    if not os.path.exists(path):
        pytest.skip("../shared/data is not here")
    pytest.importorskip("laspy")
    base = ["--precision", "0.05", "--classes", "2", "--quiet"]
    assert main(["triangulate", path, "-o", str(tmp_path / "m.3mf"), *base]) == 0
    assert main(["check", str(tmp_path / "m.3mf"), path, *base]) == 0


# issue 41: LandXML carries its outline and holes; --solid with LandXML is refused
def test_landxml_boundaries_are_the_outline_and_one_void_per_hole(tmp_path):
    from xml.etree import ElementTree

    from scanmesh.api import triangulate
    from scanmesh.referee.check import check_files

    cloud = sample("second", 20000, seed=3)
    r = triangulate(cloud, precision=0.05)
    r.write(tmp_path / "m.xml")
    r.write(tmp_path / "m.stl")
    holes = check_files(tmp_path / "m.stl", cloud)["holes"]
    root = ElementTree.parse(tmp_path / "m.xml").getroot()
    ns = {"l": "http://www.landxml.org/schema/LandXML-1.2"}
    kinds = [b.get("bndType") for b in root.iterfind(".//l:Surface/l:SourceData/l:Boundaries/l:Boundary", ns)]
    assert holes >= 1 and kinds.count("outer") == 1 and kinds.count("void") == holes
    outer = next(b for b in root.iterfind(".//l:Boundary", ns) if b.get("bndType") == "outer")
    ne = np.array(outer.find("l:PntList2D", ns).text.split(), float).reshape(-1, 2)
    assert np.array_equal(ne[0], ne[-1])  # closed, northing easting
    assert abs(ne[:, 1].min() - r.vertices[:, 0].min() - r.stats.origin[0]) < 1e-9


def test_a_solid_as_landxml_is_refused_before_any_work(job, capsys):
    d, files = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "s.xml"), "--solid"]) == 2
    one_line(capsys, "LandXML holds a TIN surface, not a solid")
    assert not (d / "s.xml").exists() and untouched(files)


# 12. Ctrl-C in a terminal reaches the whole process group: the workers too. One line, ours.
def test_12_sigint_to_the_process_group_of_a_tiled_run_says_one_line(tmp_path):
    import signal

    from helpers import start_tiled_run, wait_until_meshing

    pytest.importorskip("distributed")
    proc = start_tiled_run(tmp_path, start_new_session=True)  # its own process group, as a terminal's job
    first = proc.stderr.readline()  # the tiles are planned: the cluster is starting
    assert wait_until_meshing(proc.pid), first  # its workers meshing: the cluster is up
    os.killpg(proc.pid, signal.SIGINT)
    rest = proc.stderr.read()
    proc.wait(timeout=120)
    assert proc.returncode == 130, (first, rest)
    assert rest.splitlines() == ["scanmesh triangulate: interrupted"], rest
    assert not (tmp_path / "o.stl").exists()


# issue 41 #2: where the unit comes from: --units, the file, the format's convention
@pytest.mark.parametrize(
    "ext, extra, unit, source",
    [
        (".npy", [], "mm", "assumed: NPY is millimetres"),
        (".pcd", [], "m", "assumed: PCD is metres"),
        (".npy", ["--units", "ft"], "ft", "--units"),
        (".pcd", ["--units", "in"], "in", "--units"),
    ],
)
def test_41_the_unit_and_where_it_came_from(tmp_path, ext, extra, unit, source, capsys):
    cloud = sample("second", 3000, seed=1)
    if ext == ".npy":
        np.save(tmp_path / "c.npy", cloud)
    else:  # an ASCII PCD
        head = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        head += f"WIDTH {len(cloud)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(cloud)}\nDATA ascii\n"
        rows = "\n".join("%.9g %.9g %.9g" % tuple(p) for p in cloud.astype(np.float32))
        (tmp_path / "c.pcd").write_text(head + rows + "\n")
    js = tmp_path / "m.json"
    argv = ["triangulate", str(tmp_path / f"c{ext}"), "-o", str(tmp_path / "m.3mf"), "--json", str(js), *extra]
    assert main([*argv, "--precision", "0.05"]) == 0
    out = capsys.readouterr().out
    assert f"{unit} ({source})" in out
    assert json.loads(js.read_text())["units_source"] == source
    assert open_mesh(tmp_path / "m.3mf").unit == unit
    assert main(["check", str(tmp_path / "m.3mf"), str(tmp_path / f"c{ext}"), "--precision", "0.05", *extra]) == 0


def test_41_a_tiled_run_states_its_unit(tmp_path):
    pytest.importorskip("distributed")
    np.save(tmp_path / "c.npy", sample("second", 20000, seed=1))
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "m.stl"), "--tiles", "2x1", "--quiet"]
    assert main([*argv, "--units", "ft", "--precision", "0.05"]) == 0
    assert open_mesh(tmp_path / "m.stl").unit == "ft"


# issue 41 #6: a solid's glb shades each face with its own normal: split along the creases
def test_41_a_solid_glb_has_flat_walls_and_a_smooth_top(tmp_path):
    g = pytest.importorskip("pygltflib")
    from scanmesh.api import triangulate
    from scanmesh.io.glb import _accessor

    cloud = sample("second", 4000, seed=2) * 0.2
    np.save(tmp_path / "c.npy", cloud)
    r = triangulate(cloud, precision=0.05)
    r.write(tmp_path / "s.glb", solid=True)
    gltf = g.GLTF2().load_binary(str(tmp_path / "s.glb"))
    blob = gltf.binary_blob()
    prim = gltf.meshes[0].primitives[0]
    pos = _accessor(gltf, blob, prim.attributes.POSITION).reshape(-1, 3)
    nrm = _accessor(gltf, blob, prim.attributes.NORMAL).reshape(-1, 3)
    idx = _accessor(gltf, blob, prim.indices).reshape(-1, 3)
    f = pos[idx].astype(np.float64)
    face = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    face /= np.linalg.norm(face, axis=1)[:, None]
    up_axis = 1  # glTF is Y-up
    wall = np.abs(face[:, up_axis]) < 1e-6
    assert wall.any()
    for k in range(3):  # every wall corner's normal is its own facet's: horizontal, not smeared with the top
        assert np.allclose(nrm[idx[wall, k]], face[wall], atol=1e-5)
    check = ["check", str(tmp_path / "s.glb"), str(tmp_path / "c.npy"), "--solid", "--precision", "0.05"]
    assert main([*check, "--quiet"]) == 0  # the split vertices weld back: still closed and manifold


# issue 41: every .glb passes Khronos's glTF-Validator with no error and no warning
def _gltf_validator():
    import shutil
    import subprocess

    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node is not installed")
    root = subprocess.run(["npm", "root", "-g"], capture_output=True, text=True).stdout.strip()
    module = os.path.join(root, "gltf-validator")
    if not os.path.isdir(module):
        pytest.skip("the npm package gltf-validator is not installed")
    return module


def test_41_every_glb_passes_the_gltf_validator(tmp_path):
    import subprocess

    module = _gltf_validator()
    from scanmesh.api import triangulate

    cloud = sample("second", 4000, seed=2) * 0.2
    r = triangulate(cloud, precision=0.05)
    r.write(tmp_path / "surface.glb")
    r.write(tmp_path / "solid.glb", solid=True)
    triangulate(cloud + [500000.0, 4100000.0, 100.0], precision=0.05).write(tmp_path / "utm.glb", units="foot")
    files = sorted(str(p) for p in tmp_path.glob("*.glb"))
    script = os.path.join(os.path.dirname(__file__), "gltf_validate.js")
    out = subprocess.run(["node", script, *files], capture_output=True, text=True, env={**os.environ, "GV": module})
    reports = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(reports) == 3, out.stderr
    for rep in reports:
        assert rep["errors"] == 0 and rep["warnings"] == 0, rep


# issue 41 #1: a terrain or a part at print size slices as it is, 150 mm on its longer side
_SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")
_PRINTS = {
    "second": (None, ["--precision", "0.05"]),
    "fuji": ("fuji-terrain-rgb/fuji.png", ["--precision", "30", "--pixel-size", "30"]),
    "autzen": ("autzen-trim/autzen_trim.laz", ["--precision", "0.5", "--classes", "2"]),
}


@pytest.mark.skipif(shutil.which("prusa-slicer") is None, reason="prusa-slicer (Debian package) is not installed")
@pytest.mark.parametrize("name", sorted(_PRINTS))
@pytest.mark.parametrize("ext", [".stl", ".3mf"])
def test_41_a_print_size_solid_slices_with_no_other_option(tmp_path, name, ext):
    import subprocess

    rel, opts = _PRINTS[name]
    if rel is None:
        cloud = tmp_path / "c.npy"
        np.save(cloud, sample(name, 30000, seed=1))
    else:
        cloud = os.path.join(_SHARED, rel)
        if not os.path.exists(cloud):
            pytest.skip("../shared/data is not here")
    out, js = tmp_path / f"p{ext}", tmp_path / "p.json"
    argv = ["triangulate", str(cloud), "-o", str(out), "--solid", "--print-size", "150", "--json", str(js), "--quiet"]
    assert main([*argv, *opts]) == 0
    printed = json.loads(js.read_text())["printed"]
    assert max(printed["size_mm"][:2]) == pytest.approx(150.0, abs=1e-3)
    run = dict(capture_output=True, text=True, timeout=600)
    info = subprocess.run(["prusa-slicer", "--info", str(out)], **run).stdout
    assert "manifold = yes" in info
    size = [float(re.search(rf"size_{a} = ([\d.]+)", info).group(1)) for a in "xy"]
    assert max(size) == pytest.approx(150.0, abs=0.01)
    sliced = subprocess.run(["prusa-slicer", "--export-gcode", str(out), "-o", str(tmp_path / "p.gcode")], **run)
    said = sliced.stdout + sliced.stderr
    assert sliced.returncode == 0 and "repair" not in said.lower() and "error" not in said.lower(), said


def test_41_z_scale_stretches_the_relief_above_the_lowest_point(tmp_path):
    from scanmesh.api import triangulate

    cloud = sample("second", 5000, seed=1)
    r = triangulate(cloud, precision=0.05)
    a = r.write(tmp_path / "a.stl", print_size="100")
    b = r.write(tmp_path / "b.stl", print_size="100", z_scale=3.0)
    assert b["printed"]["size_mm"][2] == pytest.approx(3 * a["printed"]["size_mm"][2], rel=1e-6)
    fa, fb = open_mesh(tmp_path / "a.stl").facets, open_mesh(tmp_path / "b.stl").facets
    assert fa[..., 2].min() == 0.0 and fb[..., 2].min() == 0.0 and open_mesh(tmp_path / "b.stl").origin == (0, 0, 0)
    assert abs(fa[..., 0].min() + fa[..., 0].max()) < 1e-3  # centred


# 11. a 3MF whose description states a huge origin; a LandXML with a BOM or in UTF-16; a strided glb
@pytest.mark.parametrize("origin", ["1e308,0,0", "1e300,1e300,1e300"])
def test_11_a_huge_origin_in_a_3mf_is_refused(placed, origin, capsys):
    _rewrite_model(placed / "m.3mf", placed / "huge.3mf", lambda t: re.sub(r"origin [^;]*;", f"origin {origin};", t))
    assert _check(placed, "huge.3mf") == 2
    one_line(capsys, "huge.3mf: the mesh reaches")


@pytest.mark.parametrize("encoding", ["utf-8-sig", "utf-16"])
def test_14_a_landxml_with_a_bom_or_in_utf16_reads(placed, encoding):
    from scanmesh.api import triangulate

    triangulate(np.load(placed / "c.npy"), precision=0.05).write(placed / "m.xml")
    text = (placed / "m.xml").read_text(encoding="utf-8")
    (placed / "e.xml").write_bytes(
        text.replace('encoding="UTF-8"', f'encoding="{encoding.upper()[:6]}"').encode(encoding)
    )
    assert open_mesh(placed / "e.xml").facets.shape == open_mesh(placed / "m.xml").facets.shape


def test_8_a_glb_with_a_byte_stride_reads_the_same_facets(placed):
    import pygltflib as g

    gltf = g.GLTF2().load_binary(str(placed / "m.glb"))
    blob = gltf.binary_blob()
    pos_view = gltf.bufferViews[gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].bufferView]
    pos = np.frombuffer(blob, np.float32, pos_view.byteLength // 4, pos_view.byteOffset or 0).reshape(-1, 3)
    padded = np.zeros((len(pos), 4), np.float32)
    padded[:, :3] = pos  # 16 bytes a vertex: x, y, z and a pad
    new = padded.tobytes()
    start = len(blob)
    gltf.set_binary_blob(blob + new)
    gltf.buffers[0].byteLength = len(blob) + len(new)
    gltf.bufferViews.append(g.BufferView(buffer=0, byteOffset=start, byteLength=len(new), byteStride=16))
    gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].bufferView = len(gltf.bufferViews) - 1
    gltf.save_binary(str(placed / "strided.glb"))
    assert np.array_equal(open_mesh(placed / "strided.glb").facets, open_mesh(placed / "m.glb").facets)
