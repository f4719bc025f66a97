"""`scanmesh toolpath`: G-code a machinist can trust, checked against OpenCAMLib's own drop-cutter."""

import json
import math

import numpy as np
import pytest

import scanmesh
from helpers import needs
from scanmesh.cli import main
from scanmesh.referee.check import check_mesh
from scanmesh.referee.locate import locate
from scanmesh.tools import gcode
from scanmesh.tools import toolpath as tp
from scanmesh.tools.samples import sample, write_cloud

needs("opencamlib", "toolpath")


@pytest.fixture(scope="module")
def small_job(tmp_path_factory):
    """1,000 points -> STL -> G-code through the commands, as a user runs them."""
    d = tmp_path_factory.mktemp("job")
    cloud = sample("first", 1000, seed=5)[:, :3] * [0.3, 0.3, 0.3]  # a 27 x 12 x 4 mm part
    write_cloud(d / "c.npy", cloud)
    assert main(["triangulate", str(d / "c.npy"), "-o", str(d / "m.stl"), "--precision", "0.05", "--quiet"]) == 0
    argv = ["toolpath", str(d / "m.stl"), "-o", str(d / "p.nc"), "--json", str(d / "p.json"), "--quiet"]
    assert main(argv + ["--stepover", "0.5", "--step-down", "1"]) == 0
    return d, json.loads((d / "p.json").read_text())


def test_end_to_end_gcode_parses_back_finite_above_the_surface_with_rapids_at_safe_z(small_job):
    d, fig = small_job
    text = (d / "p.nc").read_text()
    assert text.startswith("(scanmesh toolpath: tool ball:3 mm") and "G21" in text and text.rstrip().endswith("M2")
    moves = gcode.parse_gcode(text)
    xyz = np.array([m[1:] for m in moves], dtype=float)
    started = ~np.isnan(xyz).any(axis=1)  # the first move sets Z only
    assert np.isfinite(xyz[started]).all() and started[1:].all()
    safe = fig["safe_z"]
    kinds = np.array([m[0] for m in moves])
    assert np.allclose(xyz[kinds == "G0", 2], safe)  # every rapid ends at the safe Z ...
    for i in np.flatnonzero(kinds == "G0")[1:]:  # ... and starts there, or is the retract to it
        assert xyz[i - 1, 2] == pytest.approx(safe) or xyz[i, :2] == pytest.approx(xyz[i - 1, :2])
    # Z never below the drop-cutter surface (OpenCAMLib's BatchDropCutter on the same mesh), less 4 decimals
    from scanmesh.io.meshes import mesh_with_origin

    facets, _, _ = mesh_with_origin(d / "m.stl", with_normals=True)
    surface = tp.Surface(facets, tp.parse_tool("ball:3"))
    cut = np.flatnonzero(kinds == "G1")
    floor = surface.drop_points(xyz[cut, :2])
    assert (xyz[cut, 2] >= floor - 1e-9).all(), (xyz[cut, 2] - floor).min()  # at every cutter location
    mid = 0.5 * (xyz[cut] + xyz[cut - 1])  # and along each move, within the adaptive sampling's own error
    assert (mid[:, 2] >= surface.drop_points(mid[:, :2]) - 0.02).all()
    assert fig["cutter_locations"] > 100 and fig["machining_minutes"] > 0
    total = fig["cut_length"] + fig["plunge_length"] + fig["rapid_length"]
    assert fig["path_length"] == pytest.approx(total)


def test_roughing_clears_levels_down_to_the_allowance_and_no_lower(small_job):
    d, fig = small_job
    from scanmesh.io.meshes import mesh_with_origin

    facets, _, _ = mesh_with_origin(d / "m.stl", with_normals=True)
    opts = tp.Options(tool=tp.parse_tool("flat:4"), stepover=0.5, step_down=0.8, allowance=0.4)
    surface = tp.Surface(facets, opts.tool)
    passes = tp.roughing(surface, opts, stock=float(surface.hi[2]) + 1.0)
    pts = np.vstack(passes)
    floor = surface.drop_points(pts[:, :2])
    assert (pts[:, 2] >= floor + 0.4 - 1e-9).all()  # never into the allowance
    stock = float(surface.hi[2]) + 1.0
    assert pts[:, 2].max() < stock  # never above the stock: every move removes material or reaches it
    on_level = np.isclose((stock - pts[:, 2]) / 0.8, np.round((stock - pts[:, 2]) / 0.8), atol=1e-9)
    assert len(np.unique(np.round(pts[on_level, 2], 6))) >= 3  # several levels, each one step-down apart


def _supported(result, xy, radius):
    """Whether the cutter's whole footprint at xy lies over the mesh (no outline, no hole under it)."""
    ok = np.ones(len(xy), bool)
    for r in (0.0, 0.5 * radius, radius):
        for a in np.linspace(0, 2 * np.pi, 16 if r else 1, endpoint=False):
            q = np.column_stack([xy[:, 0] + r * np.cos(a), xy[:, 1] + r * np.sin(a), np.zeros(len(xy))])
            ok &= locate(result.vertices, result.triangles, q)[0] >= 0
    return ok


def _mesh_gap(a, b, lo, hi, step=0.05):
    """The largest vertical distance between two meshes over a fine XY grid and both meshes' vertices."""
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    q = np.vstack([np.column_stack([gx.ravel(), gy.ravel()]), a.vertices[:, :2], b.vertices[:, :2]])
    q = np.column_stack([q, np.zeros(len(q))])
    oa, ea = locate(a.vertices, a.triangles, q)
    ob, eb = locate(b.vertices, b.triangles, q)
    both = (oa >= 0) & (ob >= 0)
    return float(np.abs(ea[both] - eb[both]).max())


@pytest.mark.parametrize("name", ["first", "second"])
def test_finishing_path_on_our_mesh_follows_the_dense_reference(name):
    """The gouge bound: the ball path on our light mesh, against the path on the fine regular grid."""
    cloud = sample(name, 100000, seed=0)
    precision = 0.05
    ours = scanmesh.triangulate(cloud, precision=precision, nseg=(20, 10))
    ref = scanmesh.triangulate(cloud, precision=precision, nseg=(240, 108), regular=True)
    ref_error = check_mesh(ref.facets(), cloud)["max_error"]
    assert len(ours.triangles) < len(ref.triangles) / 20
    tool = tp.parse_tool("ball:3")
    s_ours, s_ref = tp.Surface(ours.facets(), tool), tp.Surface(ref.facets(), tool)
    worst, compared = 0.0, 0
    for y in np.linspace(s_ours.lo[1], s_ours.hi[1], 9):
        a = s_ours.drop_line((s_ours.lo[0], y), (s_ours.hi[0], y), 0.2, adaptive=False)
        b = s_ref.drop_line((s_ours.lo[0], y), (s_ours.hi[0], y), 0.2, adaptive=False)
        assert np.allclose(a[:, :2], b[:, :2])  # point by point along the same line
        ok = _supported(ours, a[:, :2], 1.5) & _supported(ref, a[:, :2], 1.5)
        compared += int(ok.sum())
        if ok.any():
            worst = max(worst, float(np.abs(a[ok, 2] - b[ok, 2]).max()))
    assert compared > 1000
    gap = _mesh_gap(ours, ref, s_ours.lo, s_ours.hi)
    # the drop-cutter adds nothing: the paths are as close as the meshes are ...
    assert worst <= gap * 1.01 + 1e-6
    # ... and the meshes are within the precision plus the reference's error at the points, plus what two
    # meshes that both honour the points can differ between them (measured 0.09 x precision on `first`)
    assert worst <= precision + ref_error + 0.2 * precision, (worst, ref_error, gap)


def test_adaptive_path_is_within_its_sampling_of_the_fine_drop_cutter():
    cloud = sample("first", 50000, seed=1)
    r = scanmesh.triangulate(cloud, precision=0.05, nseg=(20, 10))
    s = tp.Surface(r.facets(), tp.parse_tool("ball:3"))
    y = 0.5 * (s.lo[1] + s.hi[1])
    coarse = s.drop_line((s.lo[0], y), (s.hi[0], y), 0.5)  # adaptive: refines where the path bends
    fine = s.drop_line((s.lo[0], y), (s.hi[0], y), 0.01, adaptive=False)
    interp = np.interp(fine[:, 0], coarse[:, 0], coarse[:, 2])
    assert len(coarse) < len(fine) / 5
    assert np.abs(interp - fine[:, 2]).max() < 0.05  # the linear moves between cutter locations


@pytest.mark.parametrize(
    "dialect, first, last", [("linuxcnc", "(scanmesh", "M2"), ("grbl", "(scanmesh", "M2"), ("fanuc", "%", "%")]
)
def test_dialects(small_job, dialect, first, last):
    d, _ = small_job
    out = d / f"{dialect}.nc"
    assert main(["toolpath", str(d / "m.stl"), "-o", str(out), "--dialect", dialect, "--no-roughing", "--quiet"]) == 0
    lines = out.read_text().splitlines()
    assert lines[0].startswith(first) and lines[-1] == last
    if dialect == "fanuc":
        assert lines[1] == "O0001" and "T1 M06" in lines and lines[2] == lines[2].upper()
    if dialect == "grbl":
        assert not any(w in lines for w in ("G64 P0.005", "T1 M06"))  # grbl rejects path blending and tool change
    assert all("(" not in ln[1:-1] for ln in lines if ln.startswith("("))  # one flat comment


def test_waterline_loops_are_closed_and_at_their_levels(small_job):
    d, _ = small_job
    from scanmesh.io.meshes import mesh_with_origin

    facets, _, _ = mesh_with_origin(d / "m.stl", with_normals=True)
    s = tp.Surface(facets, tp.parse_tool("ball:2"))
    opts = tp.Options(tool=tp.parse_tool("ball:2"), strategy="waterline", step_down=1.0, sampling=0.2)
    loops = tp.finishing(s, opts)
    assert loops
    levels = tp.waterline_levels(s, 1.0)
    for loop in loops:
        assert np.allclose(loop[0], loop[-1])
        assert min(abs(loop[0, 2] - z) for z in levels) < 1e-9


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--tool", "ball"], "--tool must be"),
        (["--tool", "bull:6:4"], "corner radius"),
        (["--tool", "drill:3"], "--tool must be"),
        (["--stepover", "0"], "--stepover must be a positive"),
        (["--stepover", "nan"], "--stepover must be a positive"),
        (["--stepover", "9"], "wider than the tool"),
        (["--feed", "-5"], "--feed must be a positive"),
        (["--strategy", "spiral"], "--strategy must be one of"),
        (["--dialect", "heidenhain"], "--dialect must be one of"),
        (["--stock", "0"], "below the mesh top"),
        (["--safe-z", "1"], "must be above the stock top"),
    ],
)
def test_bad_parameters_are_refused_in_one_line(small_job, extra, says, capsys):
    d, _ = small_job
    out = d / "bad.nc"
    assert main(["toolpath", str(d / "m.stl"), "-o", str(out), "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err and not out.exists()


def test_outputs_may_not_be_the_input_or_each_other(small_job, capsys):
    d, _ = small_job
    stl = str(d / "m.stl")
    before = (d / "m.stl").read_bytes()
    assert main(["toolpath", stl, "-o", stl, "--quiet"]) == 2
    assert main(["toolpath", stl, "-o", str(d / "x.nc"), "--json", str(d / "x.nc"), "--quiet"]) == 2
    assert (d / "m.stl").read_bytes() == before and not (d / "x.nc").exists()


def test_preview_draws_the_path(small_job):
    d, _ = small_job
    needs("matplotlib", "pictures")
    png = d / "v.png"
    assert main(["toolpath", str(d / "m.stl"), "-o", str(d / "v.nc"), "--preview", str(png), "--quiet"]) == 0
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB")).astype(float) / 255
    red = (img[..., 0] > 0.6) & (img[..., 1] < 0.4) & (img[..., 2] < 0.4)
    assert red.mean() > 0.01  # the finishing lines are drawn


def test_time_estimate_is_length_over_feed():
    passes = [np.array([[0.0, 0.0, 1.0], [10.0, 0.0, 1.0]]), np.array([[0.0, 1.0, 2.0], [10.0, 1.0, 2.0]])]
    opts = tp.Options(tool=tp.parse_tool("ball:3"), feed=100.0, plunge_feed=10.0, rapid=1000.0, spindle=0)
    prog = gcode.gcode(passes, opts, safe_z=5.0, header="test")
    assert prog.cut_length == pytest.approx(20.0)
    assert prog.plunge_length == pytest.approx(4.0 + 3.0)  # 5 -> 1 and 5 -> 2
    assert prog.rapid_length == pytest.approx(4.0 + math.hypot(10.0, 1.0) + 3.0)  # retract, across, retract
    want = 20.0 / 100 + 7.0 / 10 + prog.rapid_length / 1000
    assert prog.minutes == pytest.approx(want)
    assert " M3" not in prog.text  # spindle 0: no spindle word


def test_a_local_origin_is_stated_in_the_program(tmp_path, capsys):
    cloud = sample("first", 3000, seed=2) * [0.2, 0.2, 0.2] + [500000.0, 4000000.0, 100.0]  # UTM-sized
    write_cloud(tmp_path / "u.npy", cloud)
    assert main(["triangulate", str(tmp_path / "u.npy"), "-o", str(tmp_path / "u.stl"), "--precision", "0.05"]) == 0
    out = tmp_path / "u.nc"
    assert (
        main(["toolpath", str(tmp_path / "u.stl"), "-o", str(out), "--no-roughing", "--stepover", "1", "--quiet"]) == 0
    )
    head = out.read_text().splitlines()[0]
    assert "coordinates relative to origin 500000,4000000,100" in head
    xyz = np.array([m[1:] for m in gcode.parse_gcode(out.read_text())][1:], dtype=float)
    assert np.abs(xyz[:, :2]).max() < 100  # the program runs in the STL's local frame


@pytest.mark.parametrize("ext", ["glb", "3mf", "xml"])
def test_toolpath_reads_every_format_we_write_and_cuts_the_same_path(small_job, ext, tmp_path):
    d, fig = small_job
    r = scanmesh.triangulate(np.load(d / "c.npy"), precision=0.05)
    r.write(tmp_path / f"m.{ext}")
    argv = ["toolpath", str(tmp_path / f"m.{ext}"), "-o", str(tmp_path / "p.nc"), "--json", str(tmp_path / "p.json")]
    assert main(argv + ["--quiet", "--stepover", "0.5", "--step-down", "1"]) == 0
    got = json.loads((tmp_path / "p.json").read_text())
    assert got["facets"] == fig["facets"]
    assert (got["finishing_passes"], got["roughing_passes"]) == (fig["finishing_passes"], fig["roughing_passes"])
    assert got["stock"] == pytest.approx(fig["stock"], abs=1e-4)  # float32 glTF in metres, scaled back
    assert got["cut_length"] == pytest.approx(fig["cut_length"], rel=1e-3)
