"""Pictures and the offline HTML report, the report checked in a real headless browser."""

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import scanmesh
from helpers import needs
from scanmesh.cli import main
from scanmesh.tools.render import render, shaded_view
from scanmesh.tools.report import write_report
from scanmesh.tools.samples import sample, write_cloud

needs("matplotlib", "pictures")
needs("PIL.Image", "raster")


@pytest.fixture(scope="module")
def second():
    cloud = sample("second", 150000, seed=3)
    return cloud, scanmesh.triangulate(cloud, precision=0.2, nseg=(20, 10))


def test_shaded_view_shows_the_surface_and_its_holes(second):
    cloud, r = second
    img = shaded_view(r.vertices, r.triangles, 400, 300, azimuth=0, elevation=90)  # straight from above
    surface = (img[..., :3] < 0.99).any(axis=2)
    assert 0.3 < surface.mean() < 0.95
    assert img[..., :3][surface].std() > 0.02  # shading varies: relief is visible
    # the disc hole of `second` (centre 55, 42 of 178 x 80) is background
    col = int(round(0.04 * 400 + 55 / 178 * 0.92 * 400))
    row = int(round(300 - (0.04 * 300 + 42 / 80 * 0.92 * 400 * 80 / 178)))
    assert not surface[row - 2 : row + 3, col - 2 : col + 3].any()


@pytest.fixture
def saved_figures(monkeypatch):
    """The matplotlib figures render saves, kept for their labels."""
    from matplotlib.figure import Figure

    figures = []
    save = Figure.savefig

    def keep(self, *args, **kw):
        figures.append(self)
        return save(self, *args, **kw)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def _png(path):
    from PIL import Image

    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(path).convert("RGB")).astype(float) / 255


def test_render_draws_four_panels_in_the_clouds_unit(second, tmp_path, saved_figures):
    cloud, r = second
    render(r.vertices, r.triangles, tmp_path / "v.png", cloud=cloud, precision=0.2, unit="ft")
    img = _png(tmp_path / "v.png")
    assert img.shape[0] > 0.7 * img.shape[1]  # two rows: views above, error map and histogram below
    lower = img[img.shape[0] // 2 :]
    assert (lower < 0.9).any(axis=2).mean() > 0.1  # the error map and the histogram are drawn
    fig = saved_figures[-1]
    assert fig.axes[3].get_xlabel() == "|vertical error| (ft)"
    assert fig.axes[1].get_title() == f"{len(r.triangles):,} triangles, {len(r.vertices):,} vertices"
    render(r.vertices, r.triangles, tmp_path / "w.png")
    assert _png(tmp_path / "w.png").shape[0] < 0.6 * img.shape[0]  # no cloud: one row


def test_render_command_takes_the_unit_from_the_stl_header(second, tmp_path, capsys, saved_figures):
    cloud, r = second
    r.to_stl(tmp_path / "m.stl", units="foot")
    write_cloud(tmp_path / "c.npy", cloud)
    args = ["render", str(tmp_path / "m.stl"), "--cloud", str(tmp_path / "c.npy"), "-o", str(tmp_path / "p.png")]
    assert main(args + ["--precision", "0.2"]) == 0
    assert _png(tmp_path / "p.png").shape[1] > 1000
    assert saved_figures[-1].axes[3].get_xlabel() == "|vertical error| (ft)"


def _browser():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def _chrome(args, tmp_path):
    base = [
        _browser(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--disable-quic",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--enable-logging=stderr",
        "--v=0",
    ]
    return subprocess.run(base + args, capture_output=True, text=True, timeout=120)


def test_report_is_self_contained_and_renders_in_a_browser(second, tmp_path):
    cloud, r = second
    page = write_report(str(tmp_path / "rep"), r, cloud, name="second")
    text = open(page, encoding="utf-8").read()
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:)?//", text)  # nothing fetched from anywhere
    assert "Number of triangles and vertices" in text and "data:image/png;base64," in text
    if _browser() is None:
        pytest.skip("no headless browser here (.ci/run installs Debian's chromium)")
    url = "file://" + os.path.abspath(page)
    dom = _chrome(["--dump-dom", "--virtual-time-budget=10000", url], tmp_path)
    title = re.search(r"<title>(.*?)</title>", dom.stdout)
    assert title and title.group(1) == "scanmesh report: rendered", (title and title.group(1), dom.stderr[-2000:])
    assert "Uncaught" not in dom.stderr
    shot = tmp_path / "shot.png"
    _chrome([f"--screenshot={shot}", "--window-size=960,600", "--virtual-time-budget=10000", url + "#view"], tmp_path)
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB")).astype(float) / 255
    drawn = (img < 0.97).any(axis=2).mean()
    assert drawn > 0.05 and img.std() > 0.05, (drawn, img.std())


def test_triangulate_report_option(tmp_path, capsys):
    write_cloud(tmp_path / "c.npy", sample("first", 30000, seed=1))
    assert (
        main(
            [
                "triangulate",
                str(tmp_path / "c.npy"),
                "-o",
                str(tmp_path / "o.stl"),
                "--precision",
                "0.3",
                "--report",
                str(tmp_path / "rep"),
                "--quiet",
            ]
        )
        == 0
    )
    text = (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
    assert "Error (mm)" in text and "precision 0.3: met" in text
    assert _png(tmp_path / "rep" / "view.png").shape[1] > 1000


@pytest.mark.parametrize("ext", ["obj", "ply", "glb", "3mf", "xml"])
def test_render_reads_every_format_we_write_with_its_unit(second, tmp_path, capsys, saved_figures, ext):
    cloud, r = second
    r.write(tmp_path / f"m.{ext}", units="foot", solid=ext == "glb")
    write_cloud(tmp_path / "c.npy", cloud)
    args = ["render", str(tmp_path / f"m.{ext}"), "--cloud", str(tmp_path / "c.npy"), "-o", str(tmp_path / "p.png")]
    assert main(args + ["--precision", "0.2"]) == 0
    assert saved_figures[-1].axes[3].get_xlabel() == "|vertical error| (ft)"
