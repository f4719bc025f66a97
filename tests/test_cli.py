"""The command line: the main job, its JSON, and one clear refusal per bad input."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from scanmesh.cli import main
from scanmesh.tools.samples import sample, write_cloud

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "examples", "first-100k.xyz")


@pytest.fixture(scope="module")
def cloud_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("c") / "first.npy"
    write_cloud(path, sample("first", 60000, seed=1))
    return path


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_triangulate_writes_stl_and_metrics(cloud_file, tmp_path, capsys):
    stl, js = tmp_path / "o.stl", tmp_path / "m.json"
    code, out, err = run(
        ["triangulate", cloud_file, "-o", stl, "--precision", "0.2", "--nseg", "9x4", "--json", js], capsys
    )
    assert code == 0, err
    m = json.loads(js.read_text())
    for key in (
        "points",
        "points_covered",
        "triangles",
        "vertices",
        "error",
        "precision",
        "ratio_height_max",
        "unreachable_triangles",
        "seconds",
        "stage_seconds",
        "parameters",
        "origin",
    ):
        assert key in m
    for stage in ("read", "cells", "grid", "fit", "subdivide", "quality", "write"):
        assert stage in m["stage_seconds"]
    assert m["parameters"]["nseg"] == [9, 4]
    assert m["parameters"]["area_min"] == 0.05 and m["parameters"]["percent_subd"] == 0.3
    data = stl.read_bytes()
    assert not data[:80].lower().startswith(b"solid")
    assert b"mm" in data[:80]
    n = int(np.frombuffer(data, "<u4", 1, 80)[0])
    assert n == m["triangles"] and len(data) == 84 + 50 * n
    rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), n, 84)
    assert (rec["n"][:, 2] > 0).all()
    assert "Error (mm)" in out
    # the referee measures the same error and count from the file
    code, out, err = run(["check", stl, cloud_file, "--precision", "0.2", "--json", tmp_path / "c.json"], capsys)
    c = json.loads((tmp_path / "c.json").read_text())
    assert c["max_error"] == pytest.approx(m["error"], abs=1e-9)
    assert c["triangles"] == m["triangles"]
    assert code == (0 if m["error"] <= 0.2 else 1)


def test_ascii_stl(cloud_file, tmp_path, capsys):
    stl = tmp_path / "a.stl"
    code, _, err = run(
        ["triangulate", cloud_file, "-o", stl, "--precision", "0.5", "--nseg", "4x2", "--ascii", "--quiet"], capsys
    )
    assert code == 0, err
    text = stl.read_text()
    assert text.startswith("solid") and text.rstrip().endswith("endsolid scanmesh")
    assert text.count("facet normal") == text.count("endfacet") > 0


def test_text_formats_read_alike(tmp_path):
    from scanmesh.io.load import read_cloud

    pts = sample("first", 500, seed=2)
    (tmp_path / "a.xyz").write_text("\n".join("%.6f %.6f %.6f" % tuple(p) for p in pts))
    (tmp_path / "b.csv").write_text("x,y,z,intensity\n" + "\n".join("%.6f,%.6f,%.6f,7" % tuple(p) for p in pts))
    (tmp_path / "c.txt").write_text("# scan\n" + "\n".join("%.6f\t%.6f\t%.6f" % tuple(p) for p in pts))
    write_cloud(tmp_path / "d.ply", pts)
    write_cloud(tmp_path / "e.npy", pts)
    ref = np.round(pts, 6)
    for name in ("a.xyz", "b.csv", "c.txt", "d.ply", "e.npy"):
        got = read_cloud(tmp_path / name)
        assert np.allclose(got, ref, atol=1e-6), name


def test_las_and_laz_roundtrip(tmp_path):
    import laspy

    from scanmesh.io.load import read_cloud

    pts = sample("first", 1000, seed=3)
    for ext in ("las", "laz"):
        hdr = laspy.LasHeader(point_format=3, version="1.2")
        hdr.scales = [0.0001] * 3
        hdr.offsets = [0, 0, 0]
        las = laspy.LasData(hdr)
        las.x, las.y, las.z = pts.T
        las.write(tmp_path / f"p.{ext}")
        assert np.allclose(read_cloud(tmp_path / f"p.{ext}"), pts, atol=1e-4)


def test_nan_rows_are_dropped_and_counted(tmp_path, capsys):
    pts = sample("first", 20000, seed=4)
    pts[::100, 2] = np.nan
    write_cloud(tmp_path / "n.npy", pts)
    code, _, err = run(
        [
            "triangulate",
            tmp_path / "n.npy",
            "-o",
            tmp_path / "n.stl",
            "--precision",
            "0.5",
            "--json",
            tmp_path / "n.json",
            "--quiet",
        ],
        capsys,
    )
    assert code == 0, err
    m = json.loads((tmp_path / "n.json").read_text())
    assert m["points_dropped_nonfinite"] == 200 and m["points"] == 19800


def test_utm_sized_coordinates_keep_precision(tmp_path, capsys):
    pts = sample("first", 60000, seed=5)
    base = dict(precision=0.05, nseg=(9, 4))
    import scanmesh

    r0 = scanmesh.triangulate(pts, **base)
    shifted = pts + [500000.0, 5400000.0, 300.0]
    r1 = scanmesh.triangulate(shifted, **base)
    assert r1.stats.origin != [0.0, 0.0, 0.0]
    assert r1.stats.error == pytest.approx(r0.stats.error, abs=2e-4)
    write_cloud(tmp_path / "u.npy", shifted)
    r1.to_stl(tmp_path / "u.stl")
    code, _, err = run(
        ["check", tmp_path / "u.stl", tmp_path / "u.npy", "--json", tmp_path / "u.json", "--quiet"], capsys
    )
    c = json.loads((tmp_path / "u.json").read_text())
    assert c["max_error"] == pytest.approx(r1.stats.error, abs=1e-6)


BAD_TEXT = {
    "empty.xyz": b"",
    "header.csv": b"x,y,z\n",
    "garbage.xyz": b"hello world\nthis is not\na point cloud\n",
    "junk.xyz": bytes(range(256)) * 4,
    "two.xyz": b"0 0 0\n1 1 1\n",
    "line.xyz": b"0 0 0\n1 1 1\n2 2 2\n3 3 5\n",
    "same.xyz": b"1 1 0\n1 1 1\n1 1 2\n",
    "unknown.bin": bytes(range(200, 256)) * 20,
    "trunc.ply": b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty double x\n"
    b"property double y\nproperty double z\nend_header\n" + b"\0" * 100,
    "trunc.las": b"LASF" + b"\0" * 50,
}


@pytest.mark.parametrize("name", sorted(BAD_TEXT))
def test_bad_input_is_refused_in_one_line(name, tmp_path, capsys):
    src = tmp_path / name
    src.write_bytes(BAD_TEXT[name])
    out = tmp_path / "out.stl"
    code, _, err = run(["triangulate", src, "-o", out, "--quiet"], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".scanmesh-")]


@pytest.mark.parametrize(
    "extra",
    [
        ["--precision", "0"],
        ["--precision", "-1"],
        ["--nseg", "0x5"],
        ["--nseg", "200000x200000"],
        ["--percent-subd", "1.5"],
        ["--percent-subd", "0"],
        ["--cells", "0x3"],
        ["--seg-length", "-2"],
        ["--origin", "1,2"],
    ],
)
def test_absurd_parameters_are_refused(extra, cloud_file, tmp_path, capsys):
    out = tmp_path / "o.stl"
    code, _, err = run(["triangulate", cloud_file, "-o", out, "--quiet", *extra], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_huge_nseg_says_how_much_memory(cloud_file, tmp_path, capsys):
    code, _, err = run(["triangulate", cloud_file, "-o", tmp_path / "o.stl", "--nseg", "200000x200000"], capsys)
    assert code == 2 and "GiB" in err


def test_output_paths_are_checked(cloud_file, tmp_path, capsys):
    code, _, err = run(["triangulate", cloud_file, "-o", cloud_file, "--quiet"], capsys)
    assert code == 2 and "input" in err
    code, _, err = run(["triangulate", cloud_file, "-o", tmp_path / "missing" / "o.stl", "--quiet"], capsys)
    assert code == 2 and "does not exist" in err
    code, _, err = run(["triangulate", tmp_path / "nope.xyz", "-o", tmp_path / "o.stl", "--quiet"], capsys)
    assert code == 2 and "no such file" in err


def test_real_command_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.xyz"
    bad.write_text("not numbers at all\nreally\n")
    p = subprocess.run(
        [sys.executable, "-m", "scanmesh.cli", "triangulate", str(bad), "-o", str(tmp_path / "o.stl")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert p.stderr.startswith("scanmesh triangulate: ") and "Traceback" not in p.stderr


def test_bundled_example_meets_its_precision(tmp_path, capsys):
    code, _, err = run(
        [
            "triangulate",
            EXAMPLE,
            "-o",
            tmp_path / "e.stl",
            "--precision",
            "0.1",
            "--json",
            tmp_path / "e.json",
            "--quiet",
        ],
        capsys,
    )
    assert code == 0, err
    m = json.loads((tmp_path / "e.json").read_text())
    assert m["precision_met"] and m["covered_fraction"] > 0.999


def test_unwritable_report_folder_is_refused_before_work(cloud_file, tmp_path, capsys):
    out = tmp_path / "o.stl"
    code, _, err = run(
        ["triangulate", cloud_file, "-o", out, "--report", tmp_path / "no" / "such" / "dir", "--quiet"], capsys
    )
    assert code == 2 and "--report" in err and not out.exists()


def test_exit_status_says_met_missed_or_refused(tmp_path, capsys):
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 20, (20000, 2))
    cloud = np.column_stack([xy, 0.1 * xy[:, 0]])
    good = tmp_path / "good.npy"
    np.save(good, cloud)
    spikes = np.column_stack([rng.uniform(2, 18, (3, 2)), np.full(3, 900.0)])
    spiky = tmp_path / "spiky.npy"
    np.save(spiky, np.vstack([cloud, spikes]))
    stl, js = tmp_path / "o.stl", tmp_path / "o.json"
    # 0: met
    code, _, err = run(["triangulate", good, "-o", stl, "--precision", "0.01", "--quiet"], capsys)
    assert code == 0 and err == ""
    # 1: the mesh is written, one line says why (and which option drops the culprits)
    code, _, err = run(["triangulate", spiky, "-o", stl, "--precision", "0.01", "--quiet", "--json", js], capsys)
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and "--remove-outliers" in lines[0] and "900" in lines[0]
    assert stl.exists() and json.loads(js.read_text())["outlier_points"] == 3
    # ... and the option does drop them
    code, _, err = run(["triangulate", spiky, "-o", stl, "--precision", "0.01", "--quiet", "--remove-outliers"], capsys)
    assert code == 0, err
    # 2: refused, nothing written
    stl.unlink()
    code, _, err = run(["triangulate", good, "-o", stl, "--precision", "-1"], capsys)
    assert code == 2 and not stl.exists()


def test_noise_warning_comes_before_meshing(tmp_path, capsys):
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 20, (8000, 2))
    cloud = np.column_stack([xy, 0.1 * xy[:, 0] + rng.normal(0, 0.05, len(xy))])
    path = tmp_path / "noisy.npy"
    np.save(path, cloud)
    code, out, err = run(["triangulate", path, "-o", tmp_path / "o.stl", "--precision", "0.1"], capsys)
    assert code == 0, err  # met all the same, by pins (about 5% of the points beyond 0.1 of the surface)
    assert "below the noise" in err and "supports about" in err


def test_paper_method_is_selectable_and_reported(cloud_file, tmp_path, capsys):
    js = tmp_path / "p.json"
    code, _, err = run(
        [
            "triangulate",
            cloud_file,
            "-o",
            tmp_path / "p.stl",
            "--precision",
            "0.2",
            "--nseg",
            "9x4",
            "--method",
            "paper",
            "--json",
            js,
            "--quiet",
        ],
        capsys,
    )
    m = json.loads(js.read_text())
    assert m["method"] == "paper" and m["parameters"]["method"] == "paper" and m["pinned_points"] == 0
    assert m["vertex_rule"] in ("z_max", "z_min", "z_avg")
    assert code == (0 if m["precision_met"] else 1)


def test_check_reports_holes(tmp_path, capsys):
    rng = np.random.default_rng(5)
    xy = rng.uniform(0, 40, (60000, 2))
    xy = xy[np.hypot(xy[:, 0] - 20, xy[:, 1] - 20) > 6]
    path = tmp_path / "holed.npy"
    np.save(path, np.column_stack([xy, 0.05 * xy[:, 1]]))
    stl, cj = tmp_path / "h.stl", tmp_path / "c.json"
    assert run(["triangulate", path, "-o", stl, "--precision", "0.01", "--quiet"], capsys)[0] == 0
    code, out, _ = run(["check", stl, path, "--precision", "0.01", "--json", cj], capsys)
    c = json.loads(cj.read_text())
    # one hole, 12 mm across in the data; the category cuts leave rim triangles reaching into it
    assert code == 0 and c["holes"] == 1 and 4 < c["hole_narrowest"] < 12.5 and "Holes" in out


def test_stl_header_says_the_clouds_unit(tmp_path, capsys):
    path = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "autzen-trim", "autzen_trim.laz")
    if not os.path.exists(path):
        pytest.skip("autzen not present")
    stl = tmp_path / "a.stl"
    run(["triangulate", path, "-o", stl, "--precision", "2", "--classes", "2", "--quiet"], capsys)
    head = stl.read_bytes()[:80]
    assert head.startswith(b"scanmesh STL, units ft.") and b"origin" in head
    code, _, _ = run(["check", stl, path, "--precision", "2", "--classes", "2", "--quiet"], capsys)
    assert code == 0  # the origin still reads back
