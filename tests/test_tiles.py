"""Tiled meshing on a local Dask cluster: the seams conform and every covered point is within the precision."""

import json

import numpy as np
import pytest

import scanmesh
from helpers import needs
from scanmesh.cli import main
from scanmesh.errors import ParameterError
from scanmesh.referee.check import check_mesh
from scanmesh.tools.samples import write_cloud

distributed = needs("distributed", "tiles")

from scanmesh import tiles  # noqa: E402
from scanmesh.core import tolerances  # noqa: E402
from scanmesh.tiles import bucket, plan, stream  # noqa: E402

PRECISION = 0.01


def _part(n=40000, seed=5, lattice=False):
    """A wavy 60 x 40 part with a round hole; ``lattice``: the points on a 0.25 grid, so whole rows of
    them lie exactly on grid and seam lines."""
    rng = np.random.default_rng(seed)
    if lattice:
        g = np.arange(0, 60.0001, 0.25)
        h = np.arange(0, 40.0001, 0.25)
        xy = np.column_stack([np.tile(g, len(h)), np.repeat(h, len(g))])
    else:
        xy = rng.uniform((0, 0), (60, 40), (n, 2))
    xy = xy[np.hypot(xy[:, 0] - 38, xy[:, 1] - 17) > 6]
    z = 0.8 * np.sin(xy[:, 0] / 7) * np.cos(xy[:, 1] / 5) + 0.01 * xy[:, 0]
    return np.column_stack([xy, z + rng.normal(0, 0.001, len(xy))])


@pytest.fixture(scope="module")
def cluster():
    """One local cluster (threads: quick to start) for the module, reached as --scheduler would."""
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
    yield c.scheduler_address
    c.close()


@pytest.fixture(scope="module")
def clouds(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiles")
    out = {}
    for name, lattice in (("random", False), ("lattice", True)):
        cloud = _part(lattice=lattice)
        write_cloud(d / f"{name}.npy", cloud)
        out[name] = (d / f"{name}.npy", cloud)
    return out


def _tiled(path, cluster, grid, **kw):
    return tiles.triangulate_tiled(
        str(path), tiles.tiled_options(precision=PRECISION, **kw), tiles=grid, scheduler=cluster
    )


def _facets(r):
    f = r.facets().reshape(-1, 9)
    return f[np.lexsort(f.T[::-1])]


@pytest.mark.parametrize("name", ["random", "lattice"])
def test_tiles_conform_and_meet_the_precision(clouds, cluster, name):
    path, cloud = clouds[name]
    one = _tiled(path, cluster, (1, 1), nseg=(24, 16))
    six = _tiled(path, cluster, (3, 2), nseg=(24, 16))
    for r in (one, six):
        c = check_mesh(r.facets(), cloud, precision=PRECISION)
        assert c["passed"], c
        assert c["t_junctions"] == 0 and c["overlaps"] == 0 and c["non_manifold_edges"] == 0
        assert c["max_error"] <= PRECISION and c["holes"] == 1
        assert r.stats.precision_met and r.stats.points == len(cloud)
    assert len(six.stats.tiles) == 6 and sum(t["points"] for t in six.stats.tiles) == len(cloud)
    # the seams cost a few triangles: each tile's optimise stage stops at them
    assert one.stats.triangles <= six.stats.triangles <= 1.15 * one.stats.triangles


def test_one_tile_is_the_untiled_mesh(clouds, cluster):
    path, cloud = clouds["random"]
    one = _tiled(path, cluster, (1, 1), nseg=(24, 16))
    ref = scanmesh.triangulate(cloud, PRECISION, nseg=(24, 16))
    assert np.array_equal(_facets(one), _facets(ref))


def test_tiled_output_is_deterministic(clouds, cluster):
    path, _ = clouds["random"]
    a = _tiled(path, cluster, (3, 2), nseg=(24, 16))
    b = _tiled(path, cluster, (3, 2), nseg=(24, 16))
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.triangles, b.triangles)


def test_auto_tiles_fit_the_memory_budget():
    rng = np.random.default_rng(1)
    per = rng.integers(0, 5000, (40, 60))
    per[:, :10] = 0  # an empty band: tiles follow the points, not the box
    budget = 2 * (
        tolerances.TILE_WORKER_BYTES + 60_000 * tolerances.TILE_BYTES_PER_POINT
    )  # 60,000 points a tile, 2 workers
    cols, rows = plan.plan_tiles(per, None, budget, 2)
    sizes = [
        per[rows[b] : rows[b + 1], cols[a] : cols[a + 1]].sum()
        for a in range(len(cols) - 1)
        for b in range(len(rows) - 1)
    ]
    assert max(sizes) <= 60_000 and sum(sizes) == per.sum()
    assert cols[0] == 0 and cols[-1] == 60 and rows[0] == 0 and rows[-1] == 40
    assert np.all(np.diff(cols) >= 2 * tolerances.SEAM_STRIP_CELLS) and np.all(
        np.diff(rows) >= 2 * tolerances.SEAM_STRIP_CELLS
    )
    with pytest.raises(ParameterError, match="memory budget"):
        plan.plan_tiles(per, None, 2 * (tolerances.TILE_WORKER_BYTES + 100 * tolerances.TILE_BYTES_PER_POINT), 2)
    with pytest.raises(ParameterError, match="at least"):
        plan.plan_tiles(per, (40, 2), None, 2)


def test_parse_memory_and_tiles():
    assert tiles.parse_memory("4GB") == 4 * 10**9 and tiles.parse_memory("512MiB") == 512 * 2**20
    assert tiles.parse_tiles("auto") is None and tiles.parse_tiles("3x2") == (3, 2)
    for bad in ("4 parsecs", "-1GB", "0"):
        with pytest.raises(ParameterError):
            tiles.parse_memory(bad)
    for bad in ("3", "0x2", "axb"):
        with pytest.raises(ParameterError):
            tiles.parse_tiles(bad)


def _write_laz(path, cloud):
    import laspy

    hdr = laspy.LasHeader(point_format=3, version="1.2")
    hdr.scales, hdr.offsets = [0.0001] * 3, [0, 0, 0]
    las = laspy.LasData(hdr)
    las.x, las.y, las.z = cloud.T
    las.write(path)


def test_cli_tiles_from_laz(clouds, cluster, tmp_path, capsys):
    _, cloud = clouds["random"]
    _write_laz(tmp_path / "p.laz", cloud)
    stl, js = tmp_path / "o.stl", tmp_path / "o.json"
    argv = ["triangulate", tmp_path / "p.laz", "-o", stl, "--precision", PRECISION, "--nseg", "24x16"]
    code = main([str(a) for a in [*argv, "--tiles", "2x2", "--scheduler", cluster, "--json", js, "--quiet"]])
    assert code == 0, capsys.readouterr().err
    m = json.loads(js.read_text())
    assert len(m["tiles"]) == 4 and m["precision_met"] and m["points"] == len(cloud)
    assert main(["check", str(stl), str(tmp_path / "p.laz"), "--precision", str(PRECISION), "--quiet"]) == 0


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--memory", "4GB"], "go with --tiles"),
        (["--tiles", "0x2"], "--tiles must be"),
        (["--tiles", "2x2", "--memory", "lots"], "--memory must be"),
        (["--tiles", "2x2", "--top-surface"], "cannot take --top-surface"),
        (["--tiles", "2x2", "--max-triangles", "100"], "cannot take --max-triangles"),
    ],
)
def test_cli_tiles_refusals(clouds, tmp_path, capsys, extra, says):
    path, _ = clouds["random"]
    code = main(["triangulate", str(path), "-o", str(tmp_path / "o.stl"), *extra])
    assert code == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "o.stl").exists()


@pytest.mark.parametrize("direct", [True, False])
def test_piece_files_hold_exactly_what_was_written(tmp_path, monkeypatch, direct):
    """A piece file, written past the page cache in whole blocks (the last one padded, then cut) or
    buffered, holds the bytes appended to it, in order: writes shorter than a block, across the
    staging buffer, and a file system that refuses a direct write part way (EINVAL)."""
    import errno
    import os

    rng = np.random.default_rng(3)
    stage = bucket._Stage(3 * tolerances.PIECE_BLOCK)  # a small staging buffer: writes span it
    sizes = [0, 1, 24, tolerances.PIECE_BLOCK, 5000, 3 * tolerances.PIECE_BLOCK + 7, 20000, 24]
    data = [rng.integers(0, 256, n).astype(np.uint8) for n in sizes]
    if not direct:  # the file system refuses direct writes from the third one on
        calls = {"n": 0}
        write = os.write

        def refuse(fd, b):
            calls["n"] += 1
            if calls["n"] >= 3:
                raise OSError(errno.EINVAL, "no direct I/O here")
            return write(fd, b)

        monkeypatch.setattr(bucket.os, "write", refuse)
    f = bucket._PieceFile(str(tmp_path / "p.bin"), stage)
    for d in data:
        f.write(d)
    f.close()
    assert (tmp_path / "p.bin").read_bytes() == b"".join(d.tobytes() for d in data)
    assert direct == (f.fh is None)


def test_bucket_groups_rows_as_a_stable_sort_by_piece():
    """_group_rows puts the rows of each key together, in input order, and leaves out key -1."""
    rng = np.random.default_rng(4)
    c = rng.normal(size=(5000, 3))
    key = rng.integers(-1, 7, len(c))
    out = np.empty_like(c)
    start = bucket._group_rows(key, 7, c, out)
    for k in range(7):
        assert np.array_equal(out[start[k] : start[k + 1]], c[key == k])
    assert start[-1] == int((key >= 0).sum())


@pytest.mark.parametrize("header", ["exact", "wrong"])
def test_survey_of_a_laz_takes_its_header_bounds_when_they_are_exact(clouds, tmp_path, monkeypatch, header):
    """The survey of a LAS/LAZ file counts its cells over the header's bounds in one pass when that
    pass finds them exact (an .npy takes two), and passes again over the true ones when the header
    lies: either way the Survey and the tiles of the same points read as an .npy."""
    import struct

    from scanmesh.io.load import read_cloud

    _write_laz(tmp_path / "p.laz", clouds["random"][1])
    if header == "wrong":  # Min X (LAS 1.2 header, byte 187) a metre below the points
        raw = bytearray((tmp_path / "p.laz").read_bytes())
        raw[187:195] = struct.pack("<d", struct.unpack("<d", raw[187:195])[0] - 1.0)
        (tmp_path / "p.laz").write_bytes(bytes(raw))
    points = read_cloud(tmp_path / "p.laz")
    np.save(tmp_path / "p.npy", points)
    passes = {"n": 0}
    chunks = stream.chunks

    def counted(path, *a):
        passes["n"] += 1
        return chunks(path, *a)

    monkeypatch.setattr(plan, "chunks", counted)
    o = tiles.tiled_options(precision=PRECISION)
    got = plan.survey_file(str(tmp_path / "p.laz"), o, 2 * 10**9, (2, 2), 2)
    assert passes["n"] == (1 if header == "exact" else 2)
    want = plan.survey_file(str(tmp_path / "p.npy"), o, 2 * 10**9, (2, 2), 2)
    assert passes["n"] == (3 if header == "exact" else 4)  # the .npy: a pass for the bounds, one for the counts
    assert _same(got[:4], want[:4])  # survey (frame, spacing, area, points, grid lines), tile columns and rows


def _same(a, b):
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return np.array_equal(a, b)
