"""Issue 12's data-loss classes: no output of any command may destroy an input, another output or a special file."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from helpers import one_line, untouched
from scanmesh.cli import main
from scanmesh.tools.samples import sample, write_cloud


@pytest.mark.parametrize(
    "argv, says",
    [
        # class 1: every output of every command refuses to be an input
        (["check", "{m}", "{c}", "--json", "{c}"], "would overwrite the input"),
        (["check", "{m}", "{c}", "--json", "{m}"], "would overwrite the input"),
        (["render", "{m}", "--cloud", "{c}", "-o", "{c}"], "would overwrite the input"),
        (["triangulate", "{c}", "-o", "{m}", "--json", "{c}"], "would overwrite the input"),
        (["toolpath", "{m}", "-o", "{d}/p.nc", "--json", "{m}"], "would overwrite the input"),
        (["triangulate", "{c}", "-o", "{d}/link.stl"], "would overwrite the input"),  # a symlink to the cloud
        # class 3: outputs may not overwrite each other
        (["triangulate", "{c}", "-o", "{d}/s.stl", "--json", "{d}/s.stl"], "outputs must be different"),
        (["triangulate", "{c}", "-o", "{d}/s.stl", "--json", "{d}/rep/report.html", "--report", "{d}/rep"], "outputs"),
        (["toolpath", "{m}", "-o", "{d}/p.nc", "--preview", "{d}/p.nc"], "outputs must be different"),
    ],
)
def test_an_output_is_never_an_input_or_another_output(job, argv, says, capsys):
    d, files = job
    os.symlink(d / "cl.xyz", d / "link.stl")
    fill = dict(m=d / "m.stl", c=d / "cl.xyz", d=d)
    assert main([a.format(**fill) for a in argv]) == 2
    one_line(capsys, says)
    assert untouched(files) and not (d / "s.stl").exists() and not (d / "p.nc").exists()


def test_a_report_folder_holding_an_input_is_refused(job, capsys):
    d, files = job
    (d / "rep").mkdir()
    write_cloud(d / "rep" / "view.png.xyz", sample("first", 100, seed=1))
    os.rename(d / "rep" / "view.png.xyz", d / "rep" / "view.png")  # a cloud (text) named like the picture
    before = (d / "rep" / "view.png").read_bytes()
    argv = ["triangulate", str(d / "rep" / "view.png"), "-o", str(d / "o.stl"), "--report", str(d / "rep")]
    assert main(argv) == 2
    one_line(capsys, "would overwrite the input")
    assert (d / "rep" / "view.png").read_bytes() == before and not (d / "o.stl").exists()


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_special_files_are_refused_and_stay_special(job, kind, capsys):
    d, files = job
    target = d / "special"
    if kind == "fifo":
        os.mkfifo(target)
    else:
        os.symlink("/dev/null", target)
    mode = os.stat(target).st_mode
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(target), "--quiet"]) == 2
    one_line(capsys, "not a regular file")
    assert os.stat(target).st_mode == mode and untouched(files)


def test_a_read_only_output_is_refused(job, capsys):
    d, files = job
    out = d / "ro.stl"
    out.write_bytes(b"keep me")
    os.chmod(out, 0o444)
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(out), "--quiet"]) == 2
    one_line(capsys, "read-only")
    assert out.read_bytes() == b"keep me"


def test_a_symlinked_output_is_followed_and_the_link_stays(job):
    d, _ = job
    (d / "real.stl").write_bytes(b"old")
    os.symlink(d / "real.stl", d / "alias.stl")
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(d / "alias.stl"), "--quiet"]) == 0
    assert os.path.islink(d / "alias.stl") and (d / "real.stl").read_bytes()[:13] == b"scanmesh STL,"


def test_outputs_land_together_or_not_at_all(job, monkeypatch, capsys):
    """Class 4: a full disk while the JSON is written keeps the old STL (and no temporary file is left)."""
    d, _ = job
    out, js = d / "o.stl", d / "o.json"
    out.write_bytes(b"previous mesh")
    import scanmesh.cli.triangulate as cli
    from scanmesh.io.outputs import atomic_write

    def full_disk(fh):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "write_json", lambda path, data: atomic_write(path, full_disk))
    assert main(["triangulate", str(d / "cl.xyz"), "-o", str(out), "--json", str(js), "--quiet"]) == 2
    one_line(capsys, "No space left on device")
    assert out.read_bytes() == b"previous mesh" and not js.exists()
    assert not [p for p in os.listdir(d) if p.startswith(".scanmesh-")]


def test_sigterm_is_handled_as_ctrl_c_and_leaves_no_temporary_file(tmp_path):
    write_cloud(tmp_path / "big.npy", sample("first", 400000, seed=0))
    out = tmp_path / "o.stl"
    out.write_bytes(b"previous mesh")
    code = "import sys; from scanmesh.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "triangulate", str(tmp_path / "big.npy"), "-o", str(out), "--quiet"]
    proc = subprocess.Popen(argv + ["--precision", "0.0005"], stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # reading and meshing by now
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and err.strip().endswith("interrupted"), (proc.returncode, err)
    assert out.read_bytes() == b"previous mesh"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".scanmesh-")]


def test_output_to_a_link_to_stdout_is_refused_when_stdout_is_a_pipe(job):
    d, files = job
    os.symlink("/proc/self/fd/1", d / "out.stl")
    code = "import sys; from scanmesh.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", code, "triangulate", str(d / "cl.xyz"), "-o", str(d / "out.stl"), "--quiet"]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "not a regular file" in done.stderr and done.stdout == ""
    assert os.path.islink(d / "out.stl") and untouched(files)


def _facets_stl(path, facets):
    from scanmesh.io.stl import STL_RECORD

    rec = np.zeros(len(facets), STL_RECORD)
    rec["v"] = facets
    rec["normal"] = [0, 0, 1]
    with open(path, "wb") as fh:
        fh.write(b"x" * 80 + np.uint32(len(facets)).tobytes() + rec.tobytes())


@pytest.mark.parametrize("case", ["shifted", "upside-down", "nan-vertex"])
def test_check_fails_a_mesh_that_misses_the_cloud_or_is_not_finite(job, case, capsys):
    """Class 7: 0% covered is a failure; NaN corners make the mesh invalid and the JSON stays JSON."""
    d, _ = job
    from scanmesh.io.meshes import read_mesh

    facets = read_mesh(d / "m.stl")[0]
    if case == "shifted":
        facets = facets + [1000.0, 0.0, 0.0]
    elif case == "upside-down":
        facets = facets * [1.0, -1.0, -1.0]  # a --up=-z mesh (turned about X) checked without --up
        facets = facets[:, ::-1]
    else:
        facets = facets.copy()
        facets[3, 1, 2] = np.nan
    _facets_stl(d / "bad.stl", facets)
    js = d / "bad.json"
    assert main(["check", str(d / "bad.stl"), str(d / "cl.xyz"), "--json", str(js), "--quiet"]) == 1
    text = js.read_text()
    assert "NaN" not in text and "Infinity" not in text
    rep = json.loads(text)
    assert not rep["passed"]
    if case == "nan-vertex":
        assert rep["nonfinite_facets"] == 1 and not rep["valid"]
    else:
        assert rep["covered_fraction"] < 0.5


def test_geotiff_nodata_is_not_terrain_and_an_anisotropic_scale_is_kept(tmp_path):
    """Class 9."""
    tifffile = pytest.importorskip("tifffile", reason="needs the raster extra")
    from scanmesh.io.load import load

    z = np.arange(12, dtype=np.float32).reshape(3, 4)
    z[1, 2] = -9999.0
    tags = [(33550, "d", 3, (0.5, 2.0, 0.0), False), (42113, "s", 0, "-9999", False)]
    tifffile.imwrite(tmp_path / "d.tif", z, extratags=tags)
    pts, meta = load(tmp_path / "d.tif")
    assert len(pts) == 11 and pts[:, 2].min() >= 0 and meta["nodata_pixels"] == 1
    assert meta["pixel_size"] == [0.5, 2.0]
    assert np.allclose(np.unique(pts[:, 0]), [0.25, 0.75, 1.25, 1.75]) and np.allclose(np.unique(pts[:, 1]), [1, 3, 5])


def test_a_negative_pixel_scale_names_the_file_not_the_option(tmp_path, capsys):
    """Class 15: the message blames what is wrong."""
    tifffile = pytest.importorskip("tifffile", reason="needs the raster extra")
    tifffile.imwrite(
        tmp_path / "n.tif", np.ones((4, 4), np.float32), extratags=[(33550, "d", 3, (-1.0, 1.0, 0), False)]
    )
    assert main(["triangulate", str(tmp_path / "n.tif"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "the GeoTIFF's pixel scale -1 x 1 is not positive; give --pixel-size")


@pytest.mark.parametrize("kind", ["png", "tif"])
def test_a_raster_beyond_the_pixel_budget_is_refused_before_decoding(tmp_path, kind, capsys, monkeypatch):
    """Class 12: the budget is checked from the header (a 9500 x 9500 PNG of 88 KB used to reach 10 GB)."""
    pytest.importorskip("PIL.Image", reason="needs the raster extra")
    tifffile = pytest.importorskip("tifffile", reason="needs the raster extra")
    from PIL import Image

    import scanmesh.io.raster as raster

    monkeypatch.setattr(raster, "RASTER_MAX_PIXELS", 10_000)  # the real budget is 60 M: same code, small file
    a = np.zeros((200, 100), np.uint8)
    if kind == "png":
        Image.fromarray(a).save(tmp_path / "big.png")
    else:
        tifffile.imwrite(tmp_path / "big.tif", a)
    decoded = []
    monkeypatch.setattr(Image.Image, "load", lambda self: decoded.append(1))
    assert main(["triangulate", str(tmp_path / f"big.{kind}"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "20,000 pixels is more than the 10,000")
    assert not decoded


@pytest.mark.parametrize(
    "extra",
    [
        ["--percent-subd", "7"],
        ["--precision", "-1"],
        ["--origin", "foo"],
        ["--nseg", "axb"],
        ["--up=w"],
        ["--cells", "0x5"],
        ["--seg-length", "-2"],
        ["--min-hole", "nan"],
        ["--classes", "a"],
        ["--pixel-size", "-1"],
        ["--area-min", "-1"],
    ],
)
def test_every_parameter_is_refused_before_the_cloud_is_read(tmp_path, extra, monkeypatch, capsys):
    """Class 14: a 50 M-line file used to be read (30 s, 2.8 GB) before the refusal."""
    import scanmesh.io.load as read

    np.savetxt(tmp_path / "c.xyz", np.random.default_rng(0).uniform(0, 10, (100, 3)))

    def not_now(*a, **k):
        raise AssertionError("the cloud was read before the parameters were checked")

    monkeypatch.setattr(read, "load", not_now)
    monkeypatch.setattr(read, "read_cloud", not_now)
    assert main(["triangulate", str(tmp_path / "c.xyz"), "-o", str(tmp_path / "o.stl"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "was read before" not in err


@pytest.mark.parametrize("case", ["complex", "transposed"])
def test_npy_arrays_a_cloud_cannot_be_are_refused_with_their_reason(tmp_path, case, capsys):
    """Classes 15 and 16: no ComplexWarning, no grid message for a (3, N) array."""
    a = np.random.default_rng(0).uniform(0, 10, (100, 3))
    np.save(tmp_path / "a.npy", a.astype(complex) if case == "complex" else a.T)
    assert main(["triangulate", str(tmp_path / "a.npy"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "complex" if case == "complex" else "points must be rows")


def test_one_line_on_stderr_for_a_cjk_file_name_with_pictures(tmp_path, capsys):
    """Class 16: matplotlib's missing-glyph warnings do not reach stderr."""
    pytest.importorskip("matplotlib", reason="needs the pictures extra")
    name = tmp_path / "表面.xyz"
    write_cloud(name, sample("first", 2000, seed=2) * [0.2, 0.2, 0.2])
    argv = ["triangulate", str(name), "-o", str(tmp_path / "o.stl"), "--quiet", "--report", str(tmp_path / "r")]
    assert main(argv) == 0
    assert capsys.readouterr().err == ""


def test_misleading_messages_say_what_is_wrong(tmp_path, capsys):
    """Class 15: a row at 1e30 is named as such; a long path keeps the reason; no filter is blamed unasked."""
    c = np.random.default_rng(0).uniform(0, 10, (2000, 3))
    c[5] = [1e30, 1e30, 0.0]
    np.savetxt(tmp_path / "far.xyz", c)
    assert main(["triangulate", str(tmp_path / "far.xyz"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "1 point(s) lie more than 2e+04 times the cloud's size away (e.g. 1e+30,1e+30,0)")
    deep = tmp_path / ("d" * 200)
    deep.mkdir()
    assert main(["triangulate", str(deep / "x.xyz"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "x.xyz: no such file")
    import laspy

    las = laspy.LasData(laspy.LasHeader(point_format=3, version="1.2"))
    las.write(tmp_path / "empty.las")
    assert main(["triangulate", str(tmp_path / "empty.las"), "-o", str(tmp_path / "o.stl")]) == 2
    err = capsys.readouterr().err
    assert "holds no points" in err and "filter" not in err


def test_three_points_make_a_mesh_whatever_the_grid(tmp_path, capsys):
    np.savetxt(tmp_path / "three.xyz", [[0, 0, 0], [1, 0, 0], [0, 1, 1]])
    for nseg in ("1x1", "4x4"):
        argv = ["triangulate", str(tmp_path / "three.xyz"), "-o", str(tmp_path / "o.stl"), "--nseg", nseg, "--quiet"]
        assert main(argv) == 0
        assert main(["check", str(tmp_path / "o.stl"), str(tmp_path / "three.xyz"), "--quiet"]) == 0


def test_one_far_point_does_not_make_a_good_mesh_invalid(job, capsys):
    """Class 17: check centres on the mesh; the far point is merely uncovered."""
    d, _ = job
    c = np.loadtxt(d / "cl.xyz")
    np.savetxt(d / "far.xyz", np.vstack([c, [1e30, 1e30, 0.0]]))
    js = d / "far.json"
    assert main(["check", str(d / "m.stl"), str(d / "far.xyz"), "--json", str(js), "--quiet"]) == 0
    rep = json.loads(js.read_text())
    assert rep["valid"] and rep["points_covered"] == len(c) and rep["overlaps"] == 0


def _flat_cases(tmp_path):
    rng = np.random.default_rng(7)
    xy = rng.uniform(0, 40, (20000, 2))
    bump = np.column_stack([xy, 3.0 * np.exp(-((xy - 20) ** 2).sum(axis=1) / 20.0)])
    bump[bump[:, 2] < 0.01, 2] = 0.0  # an exactly flat plate around the bump
    terraces = np.column_stack([xy, np.floor(xy[:, 0] / 8.0)])
    gx, gy = np.meshgrid(np.arange(60.0), np.arange(50.0))
    integer = np.column_stack([gx.ravel(), gy.ravel(), np.round(5 * np.sin(gx.ravel() / 9.0))])
    np.savetxt(tmp_path / "bump.xyz", bump)
    np.savetxt(tmp_path / "terraces.xyz", terraces)
    np.savetxt(tmp_path / "integer.xyz", integer)
    np.save(tmp_path / "int8.npy", integer.astype(np.int8))
    return {"bump": 0.12, "terraces": 0.05, "integer": 0.3, "int8": 0.3}


@pytest.mark.parametrize("name", ["bump", "terraces", "integer", "int8"])
def test_exactly_flat_and_quantised_areas_are_kept(tmp_path, name, capsys):
    """Class 5: flat areas were deleted by the T_height/P_height filter (17-79% covered, exit 0)."""
    precision = _flat_cases(tmp_path)[name]
    cloud = tmp_path / (f"{name}.npy" if name == "int8" else f"{name}.xyz")
    js = tmp_path / "t.json"
    argv = ["triangulate", str(cloud), "-o", str(tmp_path / "o.stl"), "--precision", str(precision)]
    assert main(argv + ["--json", str(js), "--quiet"]) == 0
    assert json.loads(js.read_text())["covered_fraction"] >= 0.999
    assert main(["check", str(tmp_path / "o.stl"), str(cloud), "--precision", str(precision), "--quiet"]) == 0
    # the paper's method still filters (that is the paper); its exit status says so
    code = main(argv + ["--method", "paper", "--json", str(js), "--quiet"])
    t = json.loads(js.read_text())
    assert code == (0 if t["precision_met"] else 1) and (t["covered_fraction"] >= 0.999 or code == 1)


@pytest.mark.parametrize("case", ["stray point 1 km away", "two islands 10 m apart"])
def test_the_grid_follows_the_points_not_the_box(tmp_path, case):
    """Class 8: one stray point took 4x the memory and 7x the time and blamed the sensor."""
    c = sample("first", 50000, seed=0)
    if case.startswith("stray"):
        cloud = np.vstack([c, [1e6, 20.0, 5.0]])
    else:
        cloud = np.vstack([c, c + [10000.0, 0.0, 0.0]])
    np.save(tmp_path / "c.npy", cloud)
    js = tmp_path / "t.json"
    argv = ["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--json", str(js), "--quiet"]
    assert main(argv) == 0
    t = json.loads(js.read_text())
    nsx, nsy = t["parameters"]["nseg"]
    assert nsx * nsy <= 0.04 * len(cloud) + 1  # not a grid of the empty box
    assert t["supported_precision"] < 0.01  # noise-free: the part's shape is not taken for noise
    checked = ["check", str(tmp_path / "o.stl"), str(tmp_path / "c.npy"), "--precision", "0.05", "--quiet"]
    assert main(checked) == 0


def test_the_memory_guard_counts_points_and_grid(monkeypatch, tmp_path, capsys):
    import scanmesh.survey as survey

    assert survey.peak_bytes(13_936_807, 5000) > 0.8 * 898 * 2**20  # the measured peak of that run
    monkeypatch.setattr(survey, "physical_memory", lambda: 300 * 2**20)
    np.save(tmp_path / "c.npy", sample("first", 2_000_000, seed=0))
    assert main(["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl")]) == 2
    one_line(capsys, "needs about 0.3 GiB, this machine has 0.3")


def test_an_empty_or_nearly_empty_mesh_is_not_met(job, capsys):
    """Class 6: --ratio-height 0.5 wrote 0 triangles and said met."""
    d, _ = job
    js = d / "r.json"
    argv = ["triangulate", str(d / "cl.xyz"), "-o", str(d / "r.stl"), "--method", "paper", "--ratio-height", "0.5"]
    code = main(argv + ["--json", str(js), "--quiet"])
    t = json.loads(js.read_text())
    assert (code == 0) == t["precision_met"]
    assert not t["precision_met"] or t["covered_fraction"] >= 0.999
    np.savetxt(d / "four.xyz", [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0.2]])
    assert main(["triangulate", str(d / "four.xyz"), "-o", str(d / "f.stl"), "--json", str(js), "--quiet"]) == 0
    t = json.loads(js.read_text())
    assert t["covered_fraction"] == 1.0 and t["error"] <= 0.05
    assert main(["check", str(d / "f.stl"), str(d / "four.xyz"), "--precision", "0.05", "--quiet"]) == 0


def test_a_csv_header_names_the_columns(tmp_path):
    """Class 10."""
    from scanmesh.io.load import read_cloud

    xyz = np.random.default_rng(3).uniform(0, 10, (50, 3))
    with open(tmp_path / "n.csv", "w") as fh:
        fh.write("z,intensity,x,y\n")
        for x, y, z in xyz:
            fh.write(f"{z},7,{x},{y}\n")
    assert np.allclose(read_cloud(tmp_path / "n.csv"), xyz)
    (tmp_path / "bad.csv").write_text("z,x,intensity\n1,2,3\n4,5,6\n7,8,9\n")
    with pytest.raises(Exception, match="names columns but not y"):
        read_cloud(tmp_path / "bad.csv")


def test_stdin_and_a_fifo_are_read_whole(job, tmp_path):
    """Class 11: sniffing the format lost the first 8 KB of a pipe; a FIFO hung."""
    d, _ = job
    code = "import sys; from scanmesh.cli import main; sys.exit(main(sys.argv[1:]))"
    out = tmp_path / "pipe.stl"
    with open(d / "cl.xyz", "rb") as fh:
        done = subprocess.run(
            [sys.executable, "-c", code, "triangulate", "-", "-o", str(out), "--quiet"],
            stdin=fh,
            capture_output=True,
            timeout=300,
        )
    assert done.returncode == 0, done.stderr
    assert main(["check", str(out), str(d / "cl.xyz"), "--precision", "0.05", "--quiet"]) == 0
    fifo = tmp_path / "f.xyz"
    os.mkfifo(fifo)
    writer = subprocess.Popen(["sh", "-c", f"cat '{d / 'cl.xyz'}' > '{fifo}'"])
    done = subprocess.run(
        [sys.executable, "-c", code, "triangulate", str(fifo), "-o", str(tmp_path / "fifo.stl"), "--quiet"],
        capture_output=True,
        timeout=300,
    )
    writer.wait(timeout=60)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "fifo.stl").read_bytes()[84:] == out.read_bytes()[84:]  # the same points, the same mesh


@pytest.mark.parametrize(
    "case, says",
    [
        ("check-folder", "is a folder"),
        ("render-folder", "is a folder"),
        ("obj-2d", "a vertex needs x, y and z"),
        ("render-empty", "the mesh has no facets"),
        ("report-is-output", "the same path as another input or output"),
        ("origin-1e999", "is not finite; give --origin"),
        ("sample-n", "-n must be a whole number"),
        ("sample-outliers", "--outliers must be a fraction"),
    ],
)
def test_former_tracebacks_areone_line(job, case, says, capsys):
    """Class 13."""
    d, _ = job
    c = str(d / "cl.xyz")
    (d / "two.obj").write_text("v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n")
    (d / "zero.stl").write_bytes(b"x" * 80 + np.uint32(0).tobytes())
    data = (d / "m.stl").read_bytes()
    (d / "far.stl").write_bytes(b"scanmesh STL, units mm. origin 1e999,0,0;".ljust(80) + data[80:])
    argv = {
        "check-folder": ["check", str(d), c],
        "render-folder": ["render", str(d), "-o", str(d / "v.png")],
        "obj-2d": ["check", str(d / "two.obj"), c],
        "render-empty": ["render", str(d / "zero.stl"), "-o", str(d / "v.png")],
        "report-is-output": ["triangulate", c, "-o", str(d / "r.stl"), "--report", str(d / "r.stl")],
        "origin-1e999": ["check", str(d / "far.stl"), c],
        "sample-n": ["sample", "first", "-n", "-5", "-o", str(d / "s.npy")],
        "sample-outliers": ["sample", "first", "-n", "100", "--outliers", "2", "-o", str(d / "s.npy")],
    }[case]
    if case == "render-folder" or case == "render-empty":
        pytest.importorskip("matplotlib", reason="needs the pictures extra")
    assert main(argv) == 2
    one_line(capsys, says)


def test_small_silent_handlings_are_right(job, capsys):
    """Class 17: BOM, upper-case ASCII STL, padded binary STL, interleaved negative OBJ indices."""
    from scanmesh.io.load import read_cloud
    from scanmesh.io.meshes import read_mesh

    d, _ = job
    (d / "bom.xyz").write_bytes(b"\xef\xbb\xbf1 2 3\n4 5 6\n7 8 10\n")
    assert read_cloud(d / "bom.xyz").tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 10]]
    upper = "SOLID X\nFACET NORMAL 0 0 1\nOUTER LOOP\nVERTEX 0 0 0\nVERTEX 1 0 0\nVERTEX 0 1 0\n"
    upper += "ENDLOOP\nENDFACET\nENDSOLID X\n"
    (d / "u.stl").write_text(upper)
    assert read_mesh(d / "u.stl")[0].tolist() == [[[0, 0, 0], [1, 0, 0], [0, 1, 0]]]
    (d / "pad.stl").write_bytes((d / "m.stl").read_bytes() + b"\0" * 17)
    assert np.array_equal(read_mesh(d / "pad.stl")[0], read_mesh(d / "m.stl")[0])
    (d / "neg.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -3 -1 -2\n")
    assert read_mesh(d / "neg.obj")[0][1].tolist() == [[1, 0, 0], [1, 1, 0], [0, 1, 0]]


def test_check_on_a_cloud_with_infinities_says_one_line_at_most(job, capsys):
    """Class 16: a RuntimeWarning reached stderr."""
    d, _ = job
    c = np.loadtxt(d / "cl.xyz")
    c[3] = [np.inf, 1.0, -np.inf]
    np.savetxt(d / "inf.xyz", c)
    assert main(["check", str(d / "m.stl"), str(d / "inf.xyz"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_an_8_bit_png_dem_is_met_or_says_why(tmp_path, capsys):
    """Class 15: an 8-bit PNG said "supported precision about 0" while missing by 1.79."""
    Image = pytest.importorskip("PIL.Image", reason="needs the raster extra")
    gx, gy = np.meshgrid(np.arange(150), np.arange(120))
    z = np.round(120 + 100 * np.sin(gx / 23.0) * np.cos(gy / 31.0)).astype(np.uint8)  # 1-unit steps
    Image.fromarray(z).save(tmp_path / "dem.png")
    js = tmp_path / "t.json"
    argv = ["triangulate", str(tmp_path / "dem.png"), "-o", str(tmp_path / "o.stl"), "--precision", "0.5"]
    assert main(argv + ["--json", str(js), "--quiet"]) == 0
    t = json.loads(js.read_text())
    assert t["covered_fraction"] >= 0.999 and t["error"] <= 0.5
    assert main(["check", str(tmp_path / "o.stl"), str(tmp_path / "dem.png"), "--precision", "0.5", "--quiet"]) == 0


def test_an_ascii_stl_carries_its_origin_and_unit(tmp_path, capsys):
    """Found while building toolpath: the ASCII STL dropped the header, so a UTM mesh checked 0% covered."""
    cloud = sample("first", 3000, seed=2) * [0.2, 0.2, 0.2] + [500000.0, 4000000.0, 100.0]
    write_cloud(tmp_path / "u.npy", cloud)
    argv = ["triangulate", str(tmp_path / "u.npy"), "-o", str(tmp_path / "u.stl"), "--ascii", "--quiet"]
    assert main(argv) == 0
    first = (tmp_path / "u.stl").read_text().splitlines()[0]
    assert first.startswith("solid scanmesh STL, units mm. origin 500000,4000000,100")
    assert main(["check", str(tmp_path / "u.stl"), str(tmp_path / "u.npy"), "--precision", "0.05", "--quiet"]) == 0
