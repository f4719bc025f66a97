"""Issue 28, the red team's third round: each defect as it was found, and a variant of it."""

import json
import os
import socket
import stat
import subprocess

import numpy as np
import pytest

from helpers import one_line, start_tiled_run, untouched, wait_until_meshing
from scanmesh.cli import main
from scanmesh.errors import InputError
from scanmesh.io import outputs
from scanmesh.tools.samples import sample


# 1. an output reached through another path to the input: a hard link, a bind mount
@pytest.mark.parametrize("command", ["triangulate", "check"])
def test_1_a_hard_link_to_the_input_is_refused_as_the_input(job, command, capsys):
    d, files = job
    os.link(d / "cl.xyz", d / "hard.stl")
    argv = {
        "triangulate": ["triangulate", str(d / "cl.xyz"), "-o", str(d / "hard.stl")],
        "check": ["check", str(d / "m.stl"), str(d / "cl.xyz"), "--json", str(d / "hard.stl")],
    }[command]
    assert main(argv) == 2
    one_line(capsys, "would overwrite the input")
    assert untouched(files)


def test_1_a_bind_mount_of_the_input_folder_is_refused(job, capsys):
    d, files = job
    (d / "b").mkdir()
    if subprocess.run(["mount", "--bind", str(d), str(d / "b")], capture_output=True).returncode != 0:
        pytest.skip("cannot bind-mount here (needs root)")
    try:
        assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "b" / "cl.xyz")]) == 2
        one_line(capsys, "would overwrite the input")
        assert untouched(files)
    finally:
        subprocess.run(["umount", str(d / "b")], check=True)


def test_1_two_outputs_that_are_one_file_by_a_hard_link_are_refused(job, capsys):
    d, files = job
    (d / "o.stl").write_text("old")
    os.link(d / "o.stl", d / "o.json")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "o.stl"), "--json", str(d / "o.json")]) == 2
    one_line(capsys, "outputs must be different files")


# 2. every output name checked before any work, and a failed rename undoes the ones before it
def test_2_an_output_name_too_long_is_refused_before_any_work(job, capsys):
    d, files = job
    (d / "o.stl").write_text("old")
    long_json = d / ("y" * 256 + ".json")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "o.stl"), "--json", str(long_json)]) == 2
    one_line(capsys, "long")  # "File name too long", or our own word where stat does not say it
    assert (d / "o.stl").read_text() == "old"


def test_2_a_rename_that_fails_puts_back_the_outputs_renamed_before_it(tmp_path, monkeypatch):
    a, b = tmp_path / "a.stl", tmp_path / "b.json"
    a.write_text("old a")
    b.write_text("old b")
    real_replace = os.replace

    def failing_second(src, dst):
        if os.fspath(dst) == str(b) and ".tmp" in os.fspath(src):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_second)
    with pytest.raises(outputs.ScanmeshError, match="No space left"):
        with outputs.staged_outputs():
            outputs.atomic_write(a, lambda fh: fh.write(b"new a"))
            outputs.atomic_write(b, lambda fh: fh.write(b"new b"))
    assert a.read_text() == "old a" and b.read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.stl", "b.json"]  # no temporary or backup left


# 3. a symlink loop is refused; a replaced output keeps its mode
def test_3_an_output_that_is_a_symlink_loop_is_refused(job, capsys):
    d, _ = job
    os.symlink(d / "loop.stl", d / "loop.stl")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "loop.stl")]) == 2
    one_line(capsys, "symlink loop")
    assert os.path.islink(d / "loop.stl")


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o755])
def test_3_a_replaced_output_keeps_its_mode(job, mode):
    d, _ = job
    os.chmod(d / "m.stl", mode)
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--quiet"]) == 0
    assert stat.S_IMODE(os.stat(d / "m.stl").st_mode) == mode


# 30. a name ending in a separator names a folder
@pytest.mark.parametrize("name", ["o.stl/", "sub/"])
def test_30_an_output_ending_in_a_separator_is_refused(job, name, capsys):
    d, _ = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d) + "/" + name]) == 2
    one_line(capsys, "names a folder")
    assert not (d / "o.stl").exists()


# 31. a killed run's temporary files are removed by the next run; a live run's are kept
def test_31_a_dead_runs_temporary_files_and_tile_folders_are_removed(job):
    d, _ = job
    host = socket.gethostname()
    dead = subprocess.run(["sh", "-c", "echo $$"], capture_output=True, text=True).stdout.strip()  # exited
    stale = d / f".scanmesh-{host}-{dead}-abcd1234.tmp"
    stale.write_bytes(b"x" * 1000)
    tiles = d / f"scanmesh-tiles-{host}-{dead}-k3j4"
    (tiles / "piece").mkdir(parents=True)
    live = d / f".scanmesh-{host}-{os.getpid()}-zzzz9999.tmp"  # ours, running: kept
    live.write_bytes(b"y")
    other = d / f".scanmesh-elsewhere-{dead}-abcd1234.tmp"  # another host's: not ours to judge
    other.write_bytes(b"z")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--quiet"]) == 0
    assert not stale.exists() and not tiles.exists()
    assert live.exists() and other.exists()


def test_json_still_lands_with_the_mesh(job):
    d, _ = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "n.stl"), "--json", str(d / "n.json"), "--quiet"]) == 0
    assert json.loads((d / "n.json").read_text())["triangles"] > 0
    assert np.isfinite(json.loads((d / "n.json").read_text())["error"])


def _mesh_file(path, facets, header=b"scanmesh STL, units mm. origin 0,0,0;"):
    """A binary STL of the given facets (float32) with this header."""
    facets = np.asarray(facets, np.float32)
    rec = np.zeros(len(facets), [("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = facets
    path.write_bytes(header.ljust(80, b" ")[:80] + np.uint32(len(facets)).tobytes() + rec.tobytes())
    return path


SQUARE = [[[0, 0, 0], [10, 0, 0], [10, 10, 1]], [[0, 0, 0], [10, 10, 1], [0, 10, 0]]]


# 4. a mesh with a NaN vertex is refused by render and toolpath (check measures it invalid)
@pytest.mark.parametrize("command", ["toolpath", "render"])
def test_4_a_non_finite_mesh_is_refused(tmp_path, command, capsys):
    bad = [SQUARE[0], [[0, 0, 0], [10, 10, np.nan], [0, 10, 0]]]
    m = _mesh_file(tmp_path / "nan.stl", bad)
    pytest.importorskip({"toolpath": "opencamlib", "render": "matplotlib"}[command])
    out = tmp_path / ("p.nc" if command == "toolpath" else "p.png")
    assert main([command, str(m), "-o", str(out)]) == 2
    one_line(capsys, "NaN or infinite corner")
    assert not out.exists()


def test_4_check_measures_a_non_finite_mesh_as_invalid(tmp_path, capsys):
    m = _mesh_file(tmp_path / "inf.stl", [SQUARE[0], [[0, 0, 0], [10, 10, np.inf], [0, 10, 0]]])
    np.save(tmp_path / "c.npy", np.array([[5, 2, 0.5], [2, 5, 0.2], [8, 9, 0.9]]))
    assert main(["check", str(m), str(tmp_path / "c.npy"), "--json", str(tmp_path / "c.json"), "--quiet"]) == 1
    c = json.loads((tmp_path / "c.json").read_text())
    assert c["nonfinite_facets"] == 1 and not c["valid"]


# 7. the automatic origin never costs precision: a tiny relief at a tinier precision
@pytest.mark.parametrize("offset", [0.0, 1000.0])
def test_7_a_tiny_relief_is_met_at_its_precision(offset):
    from scanmesh import triangulate

    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 1, (20000, 2))
    cloud = np.c_[xy + offset, 1e-7 * np.sin(6 * xy[:, 0]) + offset]
    r = triangulate(cloud, precision=1e-8)
    assert r.stats.precision_met and r.stats.covered_fraction == 1.0
    from scanmesh.referee.check import check_mesh

    assert check_mesh(r.facets(), cloud, precision=1e-8)["passed"]


# 10, 11, 12: absurd numbers get one line and exit 2, not a traceback
@pytest.mark.parametrize(
    "argv, says",
    [
        (["--origin", "1e9,1e9,0"], "too far from the cloud"),
        (["--origin", "1e308,1e308,0"], "too far from the cloud"),
        (["--origin", "0,0,1e9"], "too far from the cloud"),
        (["--cells", "99999999999999999999x2"], "at most"),
        (["--nseg", "2x99999999999999999999"], "at most"),
        (["--tiles", "2x2", "--memory", "1e400B"], "--memory must be a size"),
        (["--tiles", "2x2", "--memory", "infGB"], "--memory must be a size"),
        (["--tiles", "99999x99999"], "at most"),
    ],
)
def test_10_to_12_absurd_parameters_are_refused_inone_line(job, argv, says, capsys):
    d, files = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "o.stl"), *argv]) == 2
    one_line(capsys, says)
    assert not (d / "o.stl").exists()


# 15. a PLY face naming a vertex it does not have
def test_15_a_ply_face_past_its_vertices_isone_line(job, capsys):
    import plyfile

    d, _ = job
    vert = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [("x", "f8"), ("y", "f8"), ("z", "f8")])
    face = np.array([([0, 1, 7],)], [("vertex_indices", "i4", (3,))])
    plyfile.PlyData([plyfile.PlyElement.describe(vert, "vertex"), plyfile.PlyElement.describe(face, "face")]).write(
        str(d / "bad.ply")
    )
    assert main(["check", str(d / "bad.ply"), str(d / "cl.xyz")]) == 2
    one_line(capsys, "names a vertex it does not have")


# 16. render of a mesh with (near-)vertical facets, with a cloud
@pytest.mark.parametrize("lean", [0.0, 1e-9])
def test_16_render_draws_a_mesh_with_vertical_facets(tmp_path, lean, capsys):
    pytest.importorskip("matplotlib")
    wall = [[[10, 0, 0], [10 + lean, 10, 1], [10, 10, 50]]]
    m = _mesh_file(tmp_path / "w.stl", SQUARE + wall)
    np.save(tmp_path / "c.npy", np.array([[5, 2, 0.5], [2, 5, 0.2], [10, 5, 20], [10, 6, 30]]))
    assert main(["render", str(m), "--cloud", str(tmp_path / "c.npy"), "-o", str(tmp_path / "p.png")]) == 0


# 24. the toolpath's own defaults are not blamed on a flag the user did not give
def test_24_a_mesh_too_high_for_the_default_safe_height_says_so(tmp_path, capsys):
    pytest.importorskip("opencamlib")
    m = _mesh_file(tmp_path / "hi.stl", np.array(SQUARE) + [0, 0, 1e31])
    assert main(["toolpath", str(m), "-o", str(tmp_path / "p.nc")]) == 2
    err = capsys.readouterr().err
    assert "--safe-z" not in err and "--origin" in err


# 26. an STL header whose origin is not three finite numbers
@pytest.mark.parametrize("origin", [b"nan,0,0", b"inf,0,0", b"0,-inf,0", b"1e400,0,0", b"x,0,0"])
def test_26_a_header_origin_that_is_not_finite_is_refused(tmp_path, origin, capsys):
    m = _mesh_file(tmp_path / "o.stl", SQUARE, b"scanmesh STL, units mm. origin " + origin + b";")
    np.save(tmp_path / "c.npy", np.array([[5, 2, 0.5], [2, 5, 0.2]]))
    assert main(["check", str(m), str(tmp_path / "c.npy")]) == 2
    one_line(capsys, "--origin X,Y,Z")


# 27. a Latin-1 byte in a comment is a comment
@pytest.mark.parametrize("where", ["first", "later"])
def test_27_a_latin1_comment_is_read_past(tmp_path, where):
    from scanmesh.io.load import load

    rows = "".join(f"{x} {y} {x * y}\n" for x in range(5) for y in range(5)).encode()
    cut = rows.index(b"\n", 20) + 1  # after a whole row
    text = b"# caf\xe9\n" + rows if where == "first" else rows[:cut] + b"# r\xe9sum\xe9\n" + rows[cut:]
    (tmp_path / "c.xyz").write_bytes(text)
    assert len(load(str(tmp_path / "c.xyz"))[0]) == 25


# 29. render --precision must be positive; 31. render writes the format of its extension
@pytest.mark.parametrize("value", ["-1", "0", "nan"])
def test_29_render_refuses_a_precision_that_is_not_positive(tmp_path, value, capsys):
    m = _mesh_file(tmp_path / "m.stl", SQUARE)
    assert main(["render", str(m), "-o", str(tmp_path / "p.png"), "--precision", value]) == 2
    one_line(capsys, "--precision must be a positive number")


@pytest.mark.parametrize(
    "ext, magic", [("jpg", b"\xff\xd8\xff"), ("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")]
)
def test_31_render_writes_the_picture_format_of_its_extension(tmp_path, ext, magic):
    pytest.importorskip("matplotlib")
    m = _mesh_file(tmp_path / "m.stl", SQUARE)
    assert main(["render", str(m), "-o", str(tmp_path / f"p.{ext}")]) == 0
    assert (tmp_path / f"p.{ext}").read_bytes().startswith(magic)


def test_31_render_refuses_a_picture_format_it_cannot_write(tmp_path, capsys):
    m = _mesh_file(tmp_path / "m.stl", SQUARE)
    assert main(["render", str(m), "-o", str(tmp_path / "p.bmpx")]) == 2
    one_line(capsys, "use .png, .jpg, .svg or .pdf")


def test_31_scanmesh_has_a_version(capsys):
    import scanmesh

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.strip() == f"scanmesh {scanmesh.__version__}"


# 32. --up -z as well as --up=-z
@pytest.mark.parametrize("form", [["--up", "-z"], ["--up=-z"]])
def test_32_up_takes_a_minus_sign_either_way(job, form, tmp_path):
    d, _ = job
    js = tmp_path / "j.json"
    assert main(
        ["triangulate", str(d / "cl.xyz"), "-o", str(tmp_path / "o.stl"), "--quiet", "--json", str(js), *form]
    ) in (0, 1)
    assert json.loads(js.read_text())["parameters"]["up"] == "-z"


# 33. --help says what the tool does
def test_33_help_opens_with_what_the_tool_does(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "point cloud" in out.split("\n\n")[1] and "thin, timed" not in out


# the DEM formats people have: ESRI ASCII grids and SRTM tiles
def _esri(path, z, corner=True, nodata=-9999, cell=2.5, x0=1000.0, y0=5000.0):
    ny, nx = z.shape
    keys = ("xllcorner", "yllcorner") if corner else ("xllcenter", "yllcenter")
    head = f"ncols {nx}\nNROWS {ny}\n{keys[0]} {x0}\n{keys[1]} {y0}\ncellsize {cell}\n"
    head += f"NODATA_value {nodata}\n" if nodata is not None else ""
    path.write_text(head + "\n".join(" ".join("%.6f" % v for v in row) for row in z) + "\n")
    return path


@pytest.mark.parametrize("corner", [True, False])
def test_an_esri_grid_is_read_with_its_georeference_and_nodata_dropped(tmp_path, corner):
    from scanmesh.io.load import load

    z = np.arange(12.0).reshape(3, 4)
    z[1, 2] = -9999
    pts, meta = load(str(_esri(tmp_path / "g.asc", z, corner=corner)))
    assert meta["format"] == "esri-grid" and len(pts) == 11 and meta["nodata_pixels"] == 1
    first = 1000.0 + (1.25 if corner else 0.0)
    # the first row is the north one: z[0, 0] is the top-left cell's centre
    assert pts[0].tolist() == [first, 5000.0 + (1.25 if corner else 0.0) + 2 * 2.5, 0.0]
    assert np.isclose(pts[:, 0].max() - pts[:, 0].min(), 3 * 2.5)


def test_an_esri_grid_meshes_and_checks_within_its_precision(tmp_path):
    x, y = np.meshgrid(np.arange(60) * 2.5, np.arange(40) * 2.5)
    grid = _esri(tmp_path / "g.asc", 10 + 5 * np.exp(-((x - 75) ** 2 + (y - 50) ** 2) / 400))
    stl, js = tmp_path / "g.stl", tmp_path / "g.json"
    assert main(["triangulate", str(grid), "-o", str(stl), "--precision", "0.05", "--json", str(js), "--quiet"]) == 0
    assert main(["check", str(stl), str(grid), "--precision", "0.05", "--quiet"]) == 0
    assert json.loads(js.read_text())["georeference"]["cellsize"] == 2.5


@pytest.mark.parametrize(
    "text, says",
    [
        ("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5\n", "promises 3 x 2"),
        ("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\n1 2 3\n4 5 6\n", "has no cellsize"),
        ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n", "not a number"),
        ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize -1\n1 2\n", "cellsize must be positive"),
    ],
)
def test_a_broken_esri_grid_isone_line(tmp_path, text, says, capsys):
    (tmp_path / "g.asc").write_text(text)
    assert main(["triangulate", str(tmp_path / "g.asc"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, says)


@pytest.mark.parametrize("n", [1201, 3601])
def test_an_srtm_tile_is_read_in_metres_from_its_corner_voids_dropped(tmp_path, n):
    from scanmesh.io.load import load

    z = np.full((n, n), 100, ">i2")
    z[0, 0] = 250  # the north-west sample
    z[5, 5] = -32768
    z.tofile(tmp_path / "S12W077.hgt")
    pts, meta = load(str(tmp_path / "S12W077.hgt"))
    assert len(pts) == n * n - 1 and meta["units"] == "metre"
    assert meta["georeference"]["south_west_corner_lat_lon"] == [-12, -77]
    assert pts[0, 2] == 250 and pts[0, 0] == 0 and pts[0, 1] == pytest.approx(111_132.954)
    assert pts[:, 0].max() == pytest.approx(111_319.491 * np.cos(np.radians(-11.5)))


def test_an_hgt_of_the_wrong_size_isone_line(tmp_path, capsys):
    np.zeros(1000, ">i2").tofile(tmp_path / "N00E000.hgt")
    assert main(["triangulate", str(tmp_path / "N00E000.hgt"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "an SRTM .hgt tile is")


# check cannot know the points triangulate removed: --exclude the file it writes beside its JSON
def test_check_exclude_leaves_out_the_points_the_mesher_removed(tmp_path, capsys):
    from scanmesh import triangulate

    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 50, (30000, 2))
    cloud = np.vstack([np.c_[xy, 0.01 * xy[:, 0]], np.c_[rng.uniform(5, 45, (5, 2)), np.full(5, 30.0)]])
    np.save(tmp_path / "c.npy", cloud)
    r = triangulate(cloud, precision=0.01, remove_outliers=True)  # the mesher names the five spikes
    assert r.stats.precision_met and len(r.removed_points) == 5
    r.to_stl(tmp_path / "m.stl")
    np.save(tmp_path / "m.removed.npy", r.removed_points)
    base = ["check", str(tmp_path / "m.stl"), str(tmp_path / "c.npy"), "--precision", "0.01", "--quiet"]
    assert main(base) == 1  # the spikes are 30 above the plane
    assert main([*base, "--exclude", str(tmp_path / "m.removed.npy"), "--json", str(tmp_path / "c.json")]) == 0
    c = json.loads((tmp_path / "c.json").read_text())
    assert c["points_excluded"] == 5 and c["exclude_unmatched"] == 0 and c["points"] == 30000


def test_triangulate_writes_the_removed_points_beside_its_json(job):
    d, _ = job
    js = d / "t.json"
    argv = ["triangulate", str(d / "cl.xyz"), "-o", str(d / "t.stl"), "--json", str(js), "--top-surface", "--quiet"]
    assert main(argv) == 0
    removed = np.load(d / "t.removed.npy")
    taken = json.loads(js.read_text())["points_removed"]  # the mesher's named points and --top-surface's
    assert removed.shape == (taken["named_by_mesher"] + taken["hidden"] + taken.get("same_xy", 0), 3)
    assert (
        main(["check", str(d / "t.stl"), str(d / "cl.xyz"), "--top-surface", "--exclude", str(d / "t.removed.npy")])
        == 0
    )


def test_the_removed_points_file_may_not_overwrite_an_input(job, capsys):
    d, files = job
    (d / "t.removed.npy").write_bytes(b"")
    os.replace(d / "cl.xyz", d / "t.removed.npy")
    files = {d / "t.removed.npy": (d / "t.removed.npy").read_bytes()}
    argv = ["triangulate", str(d / "t.removed.npy"), "-o", str(d / "t.stl"), "--json", str(d / "t.json")]
    assert main([*argv, "--top-surface"]) == 2
    one_line(capsys, "would overwrite the input")
    assert untouched(files)


def test_a_broken_exclude_file_isone_line(job, capsys):
    d, _ = job
    np.save(d / "bad.npy", np.zeros((4, 2)))
    assert main(["check", str(d / "m.stl"), str(d / "cl.xyz"), "--exclude", str(d / "bad.npy")]) == 2
    one_line(capsys, "an exclude file holds (K, 3) float rows")


# 13. a scheduler nothing answers at is said at once
def test_13_a_scheduler_that_does_not_answer_is_refused_at_once(job, capsys):
    pytest.importorskip("distributed")
    import time

    d, _ = job
    t0 = time.perf_counter()
    argv = [
        "triangulate",
        str(d / "cl.xyz"),
        "-o",
        str(d / "o.stl"),
        "--tiles",
        "2x2",
        "--scheduler",
        "tcp://127.0.0.1:1",
    ]
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 10
    one_line(capsys, "no Dask scheduler answers at tcp://127.0.0.1:1")


# 14. a full disk while the tiles are bucketed
def test_14_a_full_disk_while_bucketing_is_one_line_and_keeps_the_old_output(job, monkeypatch, capsys):
    pytest.importorskip("distributed")
    import errno

    from scanmesh.tiles import run as tiled

    d, files = job

    def full(*_):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tiled, "bucket", full)
    assert (
        main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--tiles", "2x2", "--nseg", "16x8", "--quiet"])
        == 2
    )
    one_line(capsys, "No space left on device")
    assert untouched(files)
    assert not [p for p in os.listdir(d) if p.startswith("scanmesh-tiles-")]


# 17. SuperLU's own allocation failure is "out of memory"
def test_17_superlu_running_out_of_memory_is_out_of_memory(job, monkeypatch, capsys):
    from scanmesh.stages import lsq_solve

    d, files = job

    def no_memory(*_, **__):
        raise RuntimeError("Not enough memory to perform factorization.")

    monkeypatch.setattr(lsq_solve, "splu", no_memory)
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "m.stl"), "--precision", "0.005"]) == 2
    one_line(capsys, "out of memory")
    assert untouched(files)


# 19. an explicit grid with far more rectangles than points
@pytest.mark.parametrize("nseg", ["1x1000000", "2000x2000"])
def test_19_a_grid_of_empty_rectangles_is_refused(job, nseg, capsys):
    d, _ = job
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "o.stl"), "--nseg", nseg]) == 2
    err = capsys.readouterr().err.strip()
    # refused as empty, or first as too large for a small machine's memory
    assert len(err.splitlines()) == 1 and ("most would hold no point" in err or "GiB" in err), err


# 20. toolpath counts its cutter locations before it computes them
@pytest.mark.parametrize(
    "argv", [["--stepover", "1e-7"], ["--sampling", "1e-9"], ["--step-down", "1e-9", "--strategy", "waterline"]]
)
def test_20_a_toolpath_of_billions_of_locations_is_refused_up_front(job, argv, capsys):
    pytest.importorskip("opencamlib")
    import time

    d, _ = job
    t0 = time.perf_counter()
    assert main(["toolpath", str(d / "m.stl"), "-o", str(d / "p.nc"), *argv]) == 2
    assert time.perf_counter() - t0 < 10
    one_line(capsys, "cutter locations")


# 23. a long thin strip is a strip, not a line
@pytest.mark.parametrize("length", [1e6, 1e4])
def test_23_a_long_strip_is_meshed(length):
    from scanmesh import triangulate

    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0, length, 20000), rng.uniform(0, 1, 20000), np.zeros(20000)]
    assert triangulate(pts, precision=0.01).stats.precision_met


def test_23_points_on_a_slanted_line_are_stillone_line(capsys, tmp_path):
    t = np.linspace(0, 100, 500)
    np.save(tmp_path / "l.npy", np.c_[1000 + t, 2000 + 0.37 * t, t])
    assert main(["triangulate", str(tmp_path / "l.npy"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "all points lie on one line")


# 25. a LAS header claiming more points than the file holds
@pytest.mark.parametrize("ext", ["las", "laz"])
def test_25_a_header_claiming_too_many_points_says_so(tmp_path, ext, capsys):
    laspy = pytest.importorskip("laspy")
    las = laspy.create(point_format=3, file_version="1.2")
    xyz = sample("first", 3000, seed=2)
    las.x, las.y, las.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    las.write(tmp_path / f"p.{ext}")
    data = bytearray((tmp_path / f"p.{ext}").read_bytes())
    data[107:111] = np.uint32(10**9).tobytes()  # the legacy point count of a 1.2 header
    (tmp_path / f"p.{ext}").write_bytes(bytes(data))
    assert main(["triangulate", str(tmp_path / f"p.{ext}"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "the header claims 1,000,000,000 points")


# 28. the libraries' own lines stay off our stderr
def test_28_a_truncated_tiff_is_one_line_of_ours(tmp_path, capsys):
    tifffile = pytest.importorskip("tifffile")
    tifffile.imwrite(tmp_path / "t.tif", np.random.default_rng(0).random((200, 300)).astype(np.float32))
    data = (tmp_path / "t.tif").read_bytes()
    (tmp_path / "cut.tif").write_bytes(data[: len(data) // 2])
    assert main(["triangulate", str(tmp_path / "cut.tif"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "unreadable TIFF raster")


# 5. the triangle budget is a promise: met, or exit 1 with the smallest count reached
@pytest.mark.parametrize("budget", [2, 10, 30])
def test_5_a_budget_below_the_coarsest_mesh_exits_1_saying_the_smallest_count(tmp_path, budget, capsys):
    np.save(tmp_path / "c.npy", sample("first", 5000))
    js = tmp_path / "j.json"
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--max-triangles", str(budget)]
    assert main([*argv, "--json", str(js), "--quiet"]) == 1
    j = json.loads(js.read_text())
    assert j["budget_met"] is False and j["triangles"] > budget
    err = capsys.readouterr().err.strip()
    assert f"--max-triangles {budget:,} not met" in err and f"{j['triangles']:,} triangles" in err


def test_5_a_budget_that_can_be_met_is_met(tmp_path):
    np.save(tmp_path / "c.npy", sample("first", 5000))
    js = tmp_path / "j.json"
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--max-triangles", "200"]
    assert main([*argv, "--json", str(js), "--quiet"]) == 0
    j = json.loads(js.read_text())
    assert j["budget_met"] is True and j["triangles"] <= 200


def test_5_regular_with_a_budget_below_its_grid_says_the_grid_sets_it(tmp_path, capsys):
    np.save(tmp_path / "c.npy", sample("first", 5000))
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--max-triangles", "100"]
    assert main([*argv, "--regular", "--quiet"]) == 1
    assert "the regular grid has" in capsys.readouterr().err


# 6. a small cloud that is a height field is met
@pytest.mark.parametrize("n", [6, 10, 30, 100, 300])
def test_6_small_random_clouds_are_refined_to_the_precision(n):
    from scanmesh import triangulate
    from scanmesh.referee.check import check_mesh

    rng = np.random.default_rng(n)
    xy = rng.uniform(0, 10, (n, 2))
    cloud = np.c_[xy, np.sin(xy[:, 0]) * np.cos(xy[:, 1])]
    r = triangulate(cloud, precision=0.01)
    assert r.stats.precision_met and not r.stats.triangle_cap_reached
    assert check_mesh(r.facets(), cloud, precision=0.01)["passed"]


# 18. a flat raster is two triangles, in seconds (it was 618 s for 7000 x 8000 zeros)
@pytest.mark.parametrize("tilt", [(0.0, 0.0), (2.0, 3.0)])
def test_18_a_flat_or_tilted_raster_is_two_triangles(tmp_path, tilt):
    from PIL import Image

    jj, ii = np.mgrid[0:600, 0:500]
    Image.fromarray((100 + tilt[0] * ii + tilt[1] * jj).astype(np.uint16)).save(tmp_path / "flat.png")
    out = tmp_path / "o.stl"
    argv = ["triangulate", str(tmp_path / "flat.png"), "-o", str(out), "--precision", "0.1"]
    assert main([*argv, "--json", str(tmp_path / "o.json"), "--quiet"]) == 0
    stats = json.loads((tmp_path / "o.json").read_text())
    assert stats["triangles"] == 2 and stats["points"] == 300_000
    assert main(["check", str(out), str(tmp_path / "flat.png"), "--precision", "0.1", "--quiet"]) == 0


def test_18_a_plane_with_a_bump_or_a_hole_keeps_its_detail(tmp_path):
    from scanmesh import triangulate
    from scanmesh.referee.check import check_mesh

    jj, ii = np.mgrid[0:300, 0:300].astype(float)
    bump = np.c_[ii.ravel(), jj.ravel(), 0.01 * ii.ravel() + np.exp(-((ii - 150) ** 2 + (jj - 150) ** 2).ravel() / 50)]
    r = triangulate(bump, precision=0.05)
    assert r.stats.triangles > 2 and check_mesh(r.facets(), bump, precision=0.05)["passed"]
    hole = bump[((ii - 150) ** 2 + (jj - 150) ** 2 > 40**2).ravel()] * [1, 1, 0]
    r = triangulate(hole, precision=0.05)
    assert r.stats.holes_opened == 1 and check_mesh(r.facets(), hole, precision=0.05)["passed"]


def test_18_a_given_grid_is_kept_on_a_flat_cloud():
    from scanmesh import triangulate

    jj, ii = np.mgrid[0:100, 0:100].astype(float)
    flat = np.c_[ii.ravel(), jj.ravel(), np.zeros(ii.size)]
    assert triangulate(flat, precision=0.1).stats.regular_triangles == 2
    assert triangulate(flat, precision=0.1, nseg=(4, 4)).stats.regular_triangles == 32
    assert triangulate(flat, precision=0.1, method="paper").stats.regular_triangles > 2


# 21. white noise far below the precision: said and refused before meshing (minutes for a mesh of
# every point), made only when asked for
def _white_noise(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(0, 100, (n, 2)), rng.uniform(0, 1, n)]


@pytest.mark.parametrize("precision", [0.01, 0.03])
def test_21_white_noise_far_below_the_precision_is_refused_before_meshing(tmp_path, precision, capsys):
    np.save(tmp_path / "noise.npy", _white_noise(20000))
    argv = ["triangulate", str(tmp_path / "noise.npy"), "-o", str(tmp_path / "o.stl"), "--precision", str(precision)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "far below the noise" in err, err
    assert "supports about" in err and "--below-noise" in err
    assert not (tmp_path / "o.stl").exists()


def test_21_noise_asked_for_is_meshed_and_met(capsys):
    from scanmesh import triangulate
    from scanmesh.errors import BelowNoise
    from scanmesh.referee.check import check_mesh

    cloud = _white_noise(3000, seed=3)
    with pytest.raises(BelowNoise):
        triangulate(cloud, precision=0.05)
    r = triangulate(cloud, precision=0.05, below_noise=True)
    assert r.stats.precision_below_noise and r.stats.vertices > 0.5 * len(cloud)
    assert r.stats.precision_met and check_mesh(r.facets(), cloud, precision=0.05)["passed"]


def test_21_noise_a_little_above_the_precision_goes_on_with_a_word(tmp_path, capsys):
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 20, (8000, 2))
    np.save(tmp_path / "c.npy", np.c_[xy, 0.1 * xy[:, 0] + rng.normal(0, 0.05, len(xy))])
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--precision", "0.1"]
    assert main(argv) == 0
    assert "below the noise" in capsys.readouterr().err


def test_21_a_budget_search_stops_at_the_noise(tmp_path):
    np.save(tmp_path / "noise.npy", _white_noise(5000))
    out = tmp_path / "o.stl"
    argv = ["triangulate", str(tmp_path / "noise.npy"), "-o", str(out), "--max-triangles", "400", "--quiet"]
    assert main([*argv, "--json", str(tmp_path / "o.json")]) in (0, 1)
    assert json.loads((tmp_path / "o.json").read_text())["triangles"] <= 400


# 28. a tiled run stopped by a signal says one line of ours: no Dask task exception, no
# resource tracker's leaked-semaphore warning
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_28_a_tiled_run_stopped_by_a_signal_says_only_our_lines(tmp_path, sig):
    import signal

    pytest.importorskip("distributed")
    proc = start_tiled_run(tmp_path)
    first = proc.stderr.readline()  # the tiles are planned: the cluster starts now
    assert wait_until_meshing(proc.pid), first  # its workers meshing: the cluster is up
    proc.send_signal(getattr(signal, sig))
    rest = proc.stderr.read()
    proc.wait(timeout=120)
    assert proc.returncode == 130, (first, rest)
    assert "in 2x2 tiles" in first and rest.splitlines() == ["scanmesh triangulate: interrupted"], rest
    assert not (tmp_path / "o.stl").exists()


def test_28_a_local_cluster_that_dies_leaves_no_library_warning():
    import sys

    pytest.importorskip("distributed")
    # the workers' semaphores outlive a killed run: multiprocessing's resource tracker removes them
    # and, unless told not to, warns of each "leaked semaphore" on our stderr after we are gone; and
    # another run on this machine holds Dask's default port (8787): no "already in use" warning either
    import socket

    code = "import os\nfrom scanmesh.tiles.run import _client\nif __name__ == '__main__':\n"
    code += "    _client(None, 2, True)\n    os._exit(130)\n"
    with socket.socket() as held:
        try:
            held.bind(("127.0.0.1", 8787))
            held.listen()
        except OSError:
            pass  # held already (another cluster): the case itself
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 130 and done.stderr.strip() == "", done.stderr


def test_18_the_reported_7000_by_8000_zero_png_is_two_triangles(tmp_path):
    # the red team's 109 KB PNG (618 s and 6.5 GB before): now about 15 s, most of it reading 56 M pixels
    from PIL import Image

    Image.fromarray(np.zeros((8000, 7000), np.uint16)).save(tmp_path / "zeros.png")
    argv = ["triangulate", str(tmp_path / "zeros.png"), "-o", str(tmp_path / "o.stl"), "--precision", "0.1"]
    assert main([*argv, "--json", str(tmp_path / "o.json"), "--quiet"]) == 0
    stats = json.loads((tmp_path / "o.json").read_text())
    assert stats["triangles"] == 2 and stats["points"] == 56_000_000 and stats["error"] == 0.0


def test_21_the_reported_million_points_of_white_noise_are_refused_before_meshing(tmp_path, capsys):
    np.save(tmp_path / "noise.npy", _white_noise(1_000_000))
    argv = ["triangulate", str(tmp_path / "noise.npy"), "-o", str(tmp_path / "o.stl"), "--precision", "0.01"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "far below the noise" in err and "--below-noise" in err, err


@pytest.mark.parametrize(
    "option, says",
    [
        ("--base-z=-3.4028235677973366e+38", "--base-z"),
        ("--base-z=-1e39", "--base-z"),
        ("--base-thickness=1e39", "--base-thickness"),
    ],
)
@pytest.mark.parametrize("ext", ["glb", "stl"])
def test_a_base_past_32_bit_coordinates_is_refused_in_one_line(fuzz_cloud, option, says, ext, capsys):
    # found by the fuzz below: a base just past float32's range rounded to -inf in every output,
    # an STL of infinite coordinates written with exit 0, and glTF's JSON failing with a traceback
    out = fuzz_cloud / f"base.{ext}"
    out.unlink(missing_ok=True)
    assert main(["triangulate", str(fuzz_cloud / "c.npy"), "-o", str(out), "--solid", option, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{says} " in err and "32-bit coordinates" in err, err
    assert not out.exists()


# hypothesis over the new options and the new readers' headers: exit 0, 1 or 2, never a traceback
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_VALUES = st.one_of(
    st.sampled_from(["0", "-1", "nan", "inf", "1e999", "1e-300", "0.5", "3", "100", "abc", "", "1e9"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@pytest.fixture(scope="module")
def fuzz_cloud(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz28")
    np.save(d / "c.npy", sample("second", 3000, seed=5))
    return d


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.dictionaries(
        st.sampled_from(["--base-z", "--base-thickness", "--max-triangles", "--format"]), _VALUES, max_size=3
    ),
    st.sampled_from(["stl", "obj", "ply", "glb", "3mf", "xml", "gltf", ""]),
    st.booleans(),
    st.booleans(),
)
def test_fuzz_output_options(fuzz_cloud, options, ext, solid, ascii_):
    d = fuzz_cloud
    out = d / (f"o.{ext}" if ext else "o")
    argv = ["triangulate", str(d / "c.npy"), "-o", str(out), "--quiet", *(f"{k}={v}" for k, v in options.items())]
    argv += (["--solid"] if solid else []) + (["--ascii"] if ascii_ else [])
    out.unlink(missing_ok=True)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse refusing a value it cannot convert
        code = exc.code
    assert code in (0, 1, 2)
    assert out.exists() == (code != 2)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.sampled_from(["ncols", "nrows", "xllcorner", "yllcenter", "cellsize", "NODATA_value", "2", "-1", "0", "x"]),
        max_size=16,
    ),
    st.lists(st.sampled_from(["1", "2.5", "-9999", "nan", "x", "\n"]), max_size=12),
)
def test_fuzz_esri_grid_headers(tmp_path_factory, header, body):
    from scanmesh.io.load import load

    d = tmp_path_factory.mktemp("esri")
    words = ["ncols"] + header  # starts like a grid, so the grid reader is the one judged
    (d / "g.asc").write_text(" ".join(words[i] + ("\n" if i % 2 else " ") for i in range(len(words))) + " ".join(body))
    try:
        pts, _ = load(str(d / "g.asc"))
    except InputError:
        return
    assert pts.ndim == 2 and pts.shape[1] == 3


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["glb", "3mf", "xml", "ply", "obj"]), st.integers(0, 4000), st.binary(max_size=64))
def test_fuzz_damaged_mesh_files_of_every_format(fuzz_result, ext, cut, tail):
    good = fuzz_result[ext]
    path = fuzz_result["dir"] / f"bad.{ext}"
    path.write_bytes(good[: cut % (len(good) + 1)] + tail)
    from scanmesh.io.meshes import read_mesh

    try:
        facets, _, _ = read_mesh(path)
    except InputError:
        return
    assert facets.ndim == 3 and facets.shape[1:] == (3, 3)


@pytest.fixture(scope="module")
def fuzz_result(tmp_path_factory):
    from scanmesh import triangulate

    d = tmp_path_factory.mktemp("meshes28")
    r = triangulate(sample("first", 2000, seed=1), precision=0.5)
    out = {"dir": d}
    for ext in ("glb", "3mf", "xml", "ply", "obj"):
        r.write(d / f"m.{ext}")
        out[ext] = (d / f"m.{ext}").read_bytes()
    return out


# 8. a precision float32 cannot hold over the cloud's z span is said before meshing
def test_8_a_steep_plane_at_a_precision_float32_cannot_hold_is_refused_before_meshing(tmp_path, capsys):
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (20000, 2))
    np.save(tmp_path / "s.npy", np.c_[xy, 1000 * xy[:, 0]])
    argv = ["triangulate", str(tmp_path / "s.npy"), "-o", str(tmp_path / "o.stl")]
    assert main([*argv, "--precision", "0.001"]) == 2
    one_line(capsys, "finer than float32")
    assert not (tmp_path / "o.stl").exists()
    # where float32 holds it, it is met, and the referee agrees
    assert main([*argv, "--precision", "0.01", "--quiet"]) == 0
    assert main(["check", str(tmp_path / "o.stl"), str(tmp_path / "s.npy"), "--precision", "0.01", "--quiet"]) == 0


def test_8_a_budget_search_stops_at_what_float32_holds(tmp_path):
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (20000, 2))
    np.save(tmp_path / "s.npy", np.c_[xy, 1000 * xy[:, 0]])
    argv = ["triangulate", str(tmp_path / "s.npy"), "-o", str(tmp_path / "o.stl"), "--max-triangles", "500"]
    assert main([*argv, "--quiet"]) in (0, 1)


# 22. one stray point far away is named as what it is, not as walls in the part
@pytest.mark.parametrize("k, code", [(1e4, 0), (9e4, 2), (2e6, 2)])
def test_22_a_stray_point_far_away_is_named_or_harmless(tmp_path, k, code, capsys):
    p = sample("first", 20000, seed=1)
    size = np.ptp(p[:, :2], axis=0).max()
    np.save(tmp_path / "s.npy", np.vstack([p, [[p[:, 0].mean() + k * size, p[:, 1].mean(), p[:, 2].mean()]]]))
    assert main(["triangulate", str(tmp_path / "s.npy"), "-o", str(tmp_path / "o.stl"), "--quiet"]) == code
    if code == 2:
        one_line(capsys, "1 point(s) lie more than")
    else:
        assert capsys.readouterr().err == ""


# 9. a cliff on a seam, tiled as untiled (random and grid clouds)
@pytest.mark.parametrize("grid", [False, True])
@pytest.mark.parametrize("tiles", ["2x2", "2x1"])
def test_9_a_cliff_on_a_tile_seam_meets_the_precision(tmp_path, grid, tiles):
    pytest.importorskip("distributed")
    if grid:
        g = np.linspace(0, 100, 245)
        x, y = (a.ravel() for a in np.meshgrid(g, g))
    else:
        x, y = np.random.default_rng(0).uniform(0, 100, (2, 60000))
    np.save(tmp_path / "c.npy", np.c_[x, y, np.where(x < 50, 0.0, 10.0)])
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--tiles", tiles, "--quiet"]
    assert main(argv) == 0
    assert main(["check", str(tmp_path / "o.stl"), str(tmp_path / "c.npy"), "--precision", "0.05", "--quiet"]) == 0
