"""Readers: formats, refusals, and fuzzing (no input may crash or hang them)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import needs
from scanmesh.cli import main
from scanmesh.errors import InputError
from scanmesh.io.load import load, read_cloud
from scanmesh.tools.samples import sample, write_cloud


def test_pcd_ascii_binary_and_compressed(tmp_path):
    pypcd4 = needs("pypcd4", "pcd")
    Encoding, PointCloud = pypcd4.Encoding, pypcd4.PointCloud

    pts = sample("first", 800, seed=5).astype(np.float32)
    for enc in (Encoding.ASCII, Encoding.BINARY, Encoding.BINARY_COMPRESSED):
        pc = PointCloud.from_xyz_points(pts)
        path = tmp_path / f"p-{enc.value}.pcd"
        pc.save(path, encoding=enc)
        got = read_cloud(path)
        assert np.allclose(got, pts, atol=1e-4), enc


def test_e57(tmp_path):
    pye57 = needs("pye57", "e57")

    pts = sample("first", 500, seed=6)
    e = pye57.E57(str(tmp_path / "p.e57"), mode="w")
    e.write_scan_raw({"cartesianX": pts[:, 0], "cartesianY": pts[:, 1], "cartesianZ": pts[:, 2]})
    e.close()
    assert np.allclose(read_cloud(tmp_path / "p.e57"), pts)


@pytest.mark.parametrize("ext", ["las", "laz"])
def test_las_read_in_chunks_equals_a_whole_read(ext, tmp_path, monkeypatch):
    """LAS/LAZ are read chunk by chunk into one array: the same rows, bit for bit, as laspy's whole
    read, with the class and return filters applied chunk by chunk, and the same counts."""
    import laspy

    from scanmesh.io import las as read_las

    rng = np.random.default_rng(7)
    pts = sample("first", 2500, seed=6)
    hdr = laspy.LasHeader(point_format=3, version="1.2")
    hdr.scales, hdr.offsets = [0.0001] * 3, [10.0, -5.0, 0.0]
    las = laspy.LasData(hdr)
    las.x, las.y, las.z = pts.T
    las.classification = rng.choice([1, 2, 9], len(pts))
    las.number_of_returns = rng.integers(1, 4, len(pts))
    las.return_number = np.minimum(rng.integers(1, 4, len(pts)), las.number_of_returns)
    las.write(tmp_path / f"p.{ext}")
    whole = laspy.read(tmp_path / f"p.{ext}")
    xyz = np.column_stack([whole.x, whole.y, whole.z])
    monkeypatch.setattr(read_las, "LAS_CHUNK_POINTS", 333)  # 8 chunks, the last one short
    for classes, returns, keep in [
        (None, "all", np.ones(len(pts), bool)),
        ({2, 9}, "all", np.isin(whole.classification, [2, 9])),
        (None, "first", np.asarray(whole.return_number) == 1),
        ({2}, "last", (np.asarray(whole.classification) == 2) & (whole.return_number == whole.number_of_returns)),
    ]:
        meta = {}
        got = read_las.read_las(tmp_path / f"p.{ext}", classes, returns, meta)
        assert got.dtype == np.float64 and got.flags.c_contiguous
        assert np.array_equal(got, xyz[keep]), (classes, returns)
        assert meta["points_in_file"] == len(pts) and meta["points_filtered_out"] == int((~keep).sum())


def test_grey_png_and_geotiff(tmp_path):
    tifffile = needs("tifffile", "raster")
    Image = needs("PIL.Image", "raster")

    z = (np.arange(12 * 10).reshape(12, 10) % 251).astype(np.uint8)
    Image.fromarray(z).save(tmp_path / "g.png")
    pts, meta = load(tmp_path / "g.png", pixel_size=2.0)
    assert meta["dem_encoding"] == "grey" and len(pts) == 120
    # row 0 is the top of the image: the largest y
    assert pts[0, 1] == pytest.approx((12 - 0.5) * 2.0) and pts[0, 2] == z[0, 0]
    z16 = (np.arange(8 * 9).reshape(8, 9) * 300).astype(np.uint16)
    tifffile.imwrite(tmp_path / "g.tif", z16, extratags=[(33550, "d", 3, (0.5, 0.5, 0.0), False)])
    pts, meta = load(tmp_path / "g.tif")
    assert meta["pixel_size"] == [0.5, 0.5] and pts[:, 2].max() == z16.max()


def test_terrain_rgb_decoding(tmp_path):
    Image = needs("PIL.Image", "raster")

    h = np.array([[0.0, 100.0], [3776.2, -10.0]])
    code = np.round((h + 10000.0) * 10).astype(np.int64)
    rgb = np.stack([code // 65536, (code // 256) % 256, code % 256], axis=-1).astype(np.uint8)
    Image.fromarray(rgb, "RGB").save(tmp_path / "t.png")
    pts, meta = load(tmp_path / "t.png")
    assert meta["dem_encoding"] == "terrain-rgb"
    assert np.allclose(np.sort(pts[:, 2]), np.sort(h.ravel()), atol=1e-6)


REFUSE = {
    "trunc.laz": lambda: b"LASF" + b"\0" * 300,
    "trunc.pcd": lambda: (
        b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        b"WIDTH 100\nHEIGHT 1\nPOINTS 100\nDATA binary\n" + b"\0" * 40
    ),
    "bad.e57": lambda: b"ASTM-E57" + b"\0" * 100,
    "bad.png": lambda: b"\x89PNG\r\n\x1a\n" + b"\0" * 50,
}


@pytest.mark.parametrize("name", sorted(REFUSE))
def test_damaged_files_are_refused(name, tmp_path, capsys):
    src = tmp_path / name
    src.write_bytes(REFUSE[name]())
    code = main(["triangulate", str(src), "-o", str(tmp_path / "o.stl"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and name in err
    assert not (tmp_path / "o.stl").exists()


@pytest.mark.parametrize(
    "argv", [["--classes", "2"], ["--up", "sideways"], ["--dem-encoding", "cmyk"], ["--classes", "two"], ["--bogus"]]
)
def test_bad_options_one_line(argv, tmp_path, capsys):
    write_cloud(tmp_path / "c.npy", sample("first", 2000))
    with pytest.raises(SystemExit) if argv[0] in ("--dem-encoding", "--bogus") else _nothing():
        code = main(["triangulate", str(tmp_path / "c.npy"), "-o", str(tmp_path / "o.stl"), "--quiet", *argv])
        assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


FUZZ = settings(
    max_examples=60, deadline=2000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)


def _only_input_errors(path):
    try:
        pts = read_cloud(path)
    except InputError:
        return
    assert pts.ndim == 2 and pts.shape[1] == 3


@FUZZ
@given(st.binary(max_size=400))
def test_fuzz_text_reader(tmp_path, data):
    p = tmp_path / "f.xyz"
    p.write_bytes(data)
    _only_input_errors(p)


@FUZZ
@given(
    st.lists(
        st.sampled_from(["1", "2.5", "-3e2", "nan", "x", ",", " ", "\t", "\n", "#", ";", "1e999", "."]), max_size=80
    )
)
def test_fuzz_text_tokens(tmp_path, tokens):
    p = tmp_path / "t.csv"
    p.write_text("".join(tokens))
    _only_input_errors(p)


@FUZZ
@given(st.binary(max_size=300), st.integers(0, 400))
def test_fuzz_ply_reader(tmp_path, tail, cut):
    head = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 20\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n"
    )
    good = head + np.random.default_rng(0).random((20, 3)).astype("<f4").tobytes()
    p = tmp_path / "f.ply"
    p.write_bytes(good[:cut] + tail if cut < len(good) else good + tail)
    _only_input_errors(p)


@FUZZ
@given(st.binary(max_size=300), st.integers(0, 300), st.sampled_from(["ascii", "binary", "binary_compressed"]))
def test_fuzz_pcd_reader(tmp_path, tail, cut, data):
    head = (
        f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 1\n"
        f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 10\nDATA {data}\n"
    ).encode()
    needs("pypcd4", "pcd")
    p = tmp_path / "f.pcd"
    p.write_bytes(head[:cut] + tail if cut < len(head) else head + tail)
    _only_input_errors(p)


def test_a_missing_extra_is_named_in_one_line(tmp_path, capsys, monkeypatch):
    (tmp_path / "p.e57").write_bytes(b"ASTM-E57" + b"\0" * 100)
    monkeypatch.setitem(__import__("sys").modules, "pye57", None)  # as if the e57 extra were not installed
    assert main(["triangulate", str(tmp_path / "p.e57"), "-o", str(tmp_path / "o.stl")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "scanmesh triangulate: reading E57 needs pye57: pip install 'scanmesh[e57]' (or 'scanmesh[all]')"
    assert not (tmp_path / "o.stl").exists()
