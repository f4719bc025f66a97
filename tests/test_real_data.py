"""Real scans from ../shared/data: triangulate, then verify with the referee.

Skipped cleanly when the folder is absent.  Precisions are the ones each
data set can support (its units: feet, metres); the point is that the run
ends, the mesh is a valid height field, and the referee agrees with the
mesher's report.
"""

import os

import numpy as np
import pytest

import scanmesh
from scanmesh import condition
from scanmesh.check import check_mesh
from scanmesh.read import load

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")

CASES = {
    # name: (file, load options, conditioning, up, precision, expected units)
    "autzen-ground": ("autzen-trim/autzen_trim.laz", dict(classes=[2]), (), "+z", 1.0, "foot"),
    "autzen-last-returns": ("autzen-trim/autzen_trim.laz", dict(returns="last"), ("top",), "+z", 2.0, "foot"),
    "hexbin": ("pdal-hexbin-crop/hexbin-crop.las", dict(classes=[2]), (), "+z", 1.0, "metre"),
    "isprs-ground": ("isprs-samp11/samp11-utm-ground.pcd", {}, ("dedupe",), "+z", 1.0, None),
    "isprs-full": ("isprs-samp11/samp11-utm.pcd", {}, ("dedupe", "outliers", "top"), "+z", 2.0, None),
    "fuji": ("fuji-terrain-rgb/fuji.png", dict(pixel_size=30.0), (), "+z", 10.0, None),
    "mug": ("pcl-mug-stereo/table_scene_mug_stereo_textured.pcd", {}, ("top",), "-z", 0.005, None),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_real_scan_is_triangulated_and_verified(name):
    path, opts, steps, up, precision, units = CASES[name]
    path = os.path.join(DATA, path)
    if not os.path.exists(path):
        pytest.skip(f"{path} not present")
    pts, meta = load(path, **opts)
    assert meta["units"] == units
    pts = condition.to_up(pts, up)
    pts, nonfinite = condition.drop_nonfinite(pts)
    if "dedupe" in steps:
        pts, _ = condition.collapse_duplicates(pts)
    if "outliers" in steps:
        pts, _ = condition.remove_outliers(pts)
    if "top" in steps:
        pts, _ = condition.top_surface(pts)
    r = scanmesh.triangulate(pts, precision=precision)
    s = r.stats
    c = check_mesh(r.vertices[r.triangles] + np.asarray(s["origin"]), pts, precision=precision)
    assert c["valid"], c
    assert c["triangles"] == s["triangles"]
    assert abs(c["max_error"] - s["error"]) < 1e-6 * max(1.0, s["error"])
    assert c["points_covered"] >= s["points_covered"] - 10
    assert s["covered_fraction"] > 0.9
    if not s["precision_met"]:
        # honest about where and by how much
        assert s["unreachable_triangles"] > 0 and s["unreachable_max_error"] >= s["error"] - 1e-9
        assert s["supported_precision"] > 0


def test_mug_has_nans_counted():
    path = os.path.join(DATA, "pcl-mug-stereo/table_scene_mug_stereo_textured.pcd")
    if not os.path.exists(path):
        pytest.skip("mug not present")
    pts, _ = load(path)
    kept, dropped = condition.drop_nonfinite(pts)
    assert dropped == 97920 and len(kept) == 307200 - 97920
