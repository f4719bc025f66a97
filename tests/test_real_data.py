"""Real scans from ../shared/data: the precision is met, as the referee measures it.

Skipped cleanly when the folder is absent.  Each case runs the command a user
would (`scanmesh triangulate`, then `scanmesh check` on the written STL with
the same options) at the precision of the issue's table, in the cloud's own
units (feet for autzen, metres for the rest).
"""

import json
import os

import pytest

from helpers import needs
from scanmesh.cli import main
from scanmesh.io.load import load

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")

EXTRA = {".pcd": ("pypcd4", "pcd"), ".png": ("PIL.Image", "raster")}  # the format's extra, if any

CASES = {
    # name: (file, precision, options for both commands)
    "autzen-ground": ("autzen-trim/autzen_trim.laz", 0.5, ["--classes", "2"]),
    "hexbin-ground": ("pdal-hexbin-crop/hexbin-crop.las", 0.25, ["--classes", "2"]),
    "isprs-ground": ("isprs-samp11/samp11-utm-ground.pcd", 0.5, ["--top-surface"]),
    "fuji-30m": ("fuji-terrain-rgb/fuji.png", 5.0, ["--pixel-size", "30"]),
    "mug": ("pcl-mug-stereo/table_scene_mug_stereo_textured.pcd", 0.005, ["--up=-z", "--top-surface"]),
}


def _run(argv):
    return main([str(a) for a in argv])


@pytest.mark.parametrize("name", sorted(CASES))
def test_real_scan_meets_its_precision(name, tmp_path, capsys):
    rel, precision, opts = CASES[name]
    path = os.path.join(DATA, rel)
    if not os.path.exists(path):
        pytest.skip(f"{path} not present")
    if os.path.splitext(path)[1] in EXTRA:
        needs(*EXTRA[os.path.splitext(path)[1]])
    stl, tj, cj = tmp_path / "m.stl", tmp_path / "t.json", tmp_path / "c.json"
    code = _run(["triangulate", path, "-o", stl, "--precision", precision, "--json", tj, "--quiet", *opts])
    t = json.loads(tj.read_text())
    assert code == 0, capsys.readouterr().err
    assert _run(["check", stl, path, "--precision", precision, "--json", cj, "--quiet", *opts]) == 0
    c = json.loads(cj.read_text())
    assert c["passed"] and c["max_error"] <= precision
    assert c["covered_fraction"] >= 0.999
    assert c["hole_narrowest"] is None or c["hole_narrowest"] >= t["min_hole"] * (1 - 1e-6)
    assert c["triangles"] == t["triangles"]


def test_isprs_ground_names_its_float32_twins_without_top_surface(tmp_path, capsys):
    # northing stored as float32 (0.5 m steps): 38 XY positions hold points more than 1 m apart in z
    path = os.path.join(DATA, CASES["isprs-ground"][0])
    if not os.path.exists(path):
        pytest.skip(f"{path} not present")
    tj = tmp_path / "t.json"
    code = _run(["triangulate", path, "-o", tmp_path / "m.stl", "--precision", 0.5, "--json", tj, "--quiet"])
    t = json.loads(tj.read_text())
    assert code == 1
    assert "--top-surface" in capsys.readouterr().err
    assert t["non_height_field_points"] >= 38
    assert t["error"] == pytest.approx(t["named_max_error"])  # only they miss


def test_mug_has_nans_counted():
    path = os.path.join(DATA, CASES["mug"][0])
    if not os.path.exists(path):
        pytest.skip("mug not present")
    pts, _ = load(path)
    from scanmesh.stages import condition

    kept, dropped = condition.drop_nonfinite(pts)
    assert dropped == 97920 and len(kept) == 307200 - 97920
