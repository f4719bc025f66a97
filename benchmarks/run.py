"""The benchmark: the paper's tables at full size, the peers side by side, scaling.

    pip install ".[bench]"
    python benchmarks/run.py            # full size (the paper's point counts)
    python benchmarks/run.py --quick    # about 1 M points per surface, a few minutes

Writes ``benchmarks/results/<scale>/REPORT.md`` with PNG plots and the raw
``results.json``.  Every error, count and coverage figure is measured on the
mesh by the referee (``scanmesh.check.check_mesh``), never taken from the
mesher's own report.  Clouds are cached under ``benchmarks/.cache``.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

import scanmesh
from paper import PAPER
from peers import greedy_insertion
from scanmesh.cli.process import no_hugepages
from scanmesh.referee.check import check_mesh
from scanmesh.tools.samples import SAMPLES, sample

HERE = os.path.dirname(os.path.abspath(__file__))

PEER_PRECISION = {"first": 0.01, "second": 0.05, "mask": 0.1}
GREEDY_MAX_POINTS = 2_000_000  # the batch greedy peer locates every point in every pass (scipy)
SHARED_DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data")
# the real scans of ../shared/data: (label, file, precision, load options, up axis, --top-surface)
REAL = [
    ("autzen ground (LAZ, ft)", "autzen-trim/autzen_trim.laz", 0.5, dict(classes=[2]), "+z", False),
    ("hexbin ground (LAS, m)", "pdal-hexbin-crop/hexbin-crop.las", 0.25, dict(classes=[2]), "+z", False),
    ("ISPRS samp11 ground (PCD, m, --top-surface)", "isprs-samp11/samp11-utm-ground.pcd", 0.5, {}, "+z", True),
    (
        "mug stereo scan (PCD, m, --up=-z --top-surface)",
        "pcl-mug-stereo/table_scene_mug_stereo_textured.pcd",
        0.005,
        {},
        "-z",
        True,
    ),
    ("Fuji Terrain-RGB, 30 m pixels (m)", "fuji-terrain-rgb/fuji.png", 30.0, dict(pixel_size=30.0), "+z", False),
    ("Fuji Terrain-RGB, 30 m pixels (m)", "fuji-terrain-rgb/fuji.png", 5.0, dict(pixel_size=30.0), "+z", False),
]
DELAUNAY_MAX_POINTS = 2_000_000  # scipy's Qhull takes ~35 s per 2 M random points
PEER_MAX_TRIANGLES = 2_000_000  # a raster peer's search stops missing beyond this (~60 s a try on 25 M points)


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def cloud_for(name, n, cache):
    path = os.path.join(cache, f"{name}-{n}.npy")
    if not os.path.exists(path):
        os.makedirs(cache, exist_ok=True)
        np.save(path, sample(name, n, seed=0))
    return path, np.load(path)


def referee(vertices, triangles, cloud, precision, origin=(0.0, 0.0, 0.0)):
    facets = np.asarray(vertices, dtype=np.float64)[np.asarray(triangles)] + np.asarray(origin)
    return check_mesh(facets, cloud, precision=precision)


def measure(cloud, precision, **kw):
    """Triangulate in process (cloud already loaded), then referee the result."""
    t = time.perf_counter()
    r = scanmesh.triangulate(cloud, precision=precision, **kw)
    sec = time.perf_counter() - t
    c = check_mesh(r.facets(), cloud, precision=precision)
    return dict(
        precision=precision,
        nseg=r.stats.parameters["nseg"],
        seconds=sec,
        triangles=c["triangles"],
        vertices=c["vertices"],
        error=c["max_error"],
        rms=c["rms_error"],
        covered=c["covered_fraction"],
        overreach=c["overreach_fraction"],
        valid=c["valid"],
        ratio=r.stats.ratio_height_max,
        unreachable=r.stats.unreachable_triangles,
        vertex_error=c["max_vertex_error"],
        vertices_over=c["vertices_over"],
        met=c["max_error"] <= precision and c["vertices_over"] == 0,
        reported_error=r.stats.error,
    )


def smallest_regular(cloud, precision, extent, params):
    """Smallest proportional Nseg whose regular grid the referee finds within precision."""
    aspect = extent[0] / extent[1]

    def run(k):
        nseg = (max(1, round(aspect * k)), k) if aspect >= 1 else (k, max(1, round(k / aspect)))
        m = measure(cloud, precision, nseg=nseg, regular=True, **params)
        return m

    lo, hi, best = 1, 16, None
    while True:
        best = run(hi)
        if best["met"]:
            break
        lo, hi = hi, hi * 2
        if hi > 2048:
            return None
    while hi - lo > 1:
        mid = (lo + hi) // 2
        m = run(mid)
        if m["met"]:
            hi, best = mid, m
        else:
            lo = mid
    return best


# ---------------------------------------------------------------- peers


_RASTERS = {}


def rasterize(cloud, spacing):
    """(z, x0, y0, seconds) of ``_rasterize``, kept per cloud and spacing: the raster peers of every
    precision share it (it takes ~160 s on the 25 M points of `mask`); ``seconds`` is the time it
    took to make, which each peer's time includes."""
    key = (cloud.__array_interface__["data"][0], cloud.shape)
    if _RASTERS.get("cloud") != key:  # one cloud at a time: a raster is 200 MB at full size
        _RASTERS.clear()
        _RASTERS["cloud"] = key
    if spacing not in _RASTERS:
        t = time.perf_counter()
        z, x0, y0 = _rasterize(cloud, spacing)
        _RASTERS[spacing] = z, x0, y0, time.perf_counter() - t
    return _RASTERS[spacing]


def _rasterize(cloud, spacing):
    """z at the centre of each pixel of the given size, from the cloud.

    Each pixel takes a least-squares plane through the points of its 3x3
    pixel neighbourhood, evaluated at its centre (a pixel's own points are
    too few, and their mean sits off-centre); pixels with too few points
    around them take their nearest filled neighbour.  Built from per-pixel
    moment sums, so it costs a few passes over the cloud.
    """
    from scipy import ndimage

    x0, y0 = cloud[:, 0].min(), cloud[:, 1].min()
    nx = int(np.ceil((cloud[:, 0].max() - x0) / spacing)) + 1
    ny = int(np.ceil((cloud[:, 1].max() - y0) / spacing)) + 1
    fx = (cloud[:, 0] - x0) / spacing
    fy = (cloud[:, 1] - y0) / spacing
    i = np.clip(fx.astype(np.int64), 0, nx - 1)
    j = np.clip(fy.astype(np.int64), 0, ny - 1)
    k = j * nx + i
    u = fx - i - 0.5
    v = fy - j - 0.5
    zc = cloud[:, 2] - cloud[:, 2].mean()

    def acc(w=None):
        return np.bincount(k, weights=w, minlength=nx * ny).reshape(ny, nx).astype(np.float64)

    n, su, sv, sz = acc(), acc(u), acc(v), acc(zc)
    suu, suv, svv, suz, svz = acc(u * u), acc(u * v), acc(v * v), acc(u * zc), acc(v * zc)
    z = np.zeros((ny, nx))
    done = np.zeros((ny, nx), bool)
    for radius in (1, 2, 3):
        t = {key: np.zeros((ny, nx)) for key in ("n", "u", "v", "z", "uu", "uv", "vv", "uz", "vz")}
        for dj in range(-radius, radius + 1):
            for di in range(-radius, radius + 1):
                # neighbour q = p + (di, dj): its point offsets seen from p's centre are (u + di, v + dj)
                src = (slice(max(dj, 0), ny + min(dj, 0)), slice(max(di, 0), nx + min(di, 0)))
                dst = (slice(max(-dj, 0), ny + min(-dj, 0)), slice(max(-di, 0), nx + min(-di, 0)))
                qn, qu, qv, qz = n[src], su[src], sv[src], sz[src]
                t["n"][dst] += qn
                t["u"][dst] += qu + di * qn
                t["v"][dst] += qv + dj * qn
                t["z"][dst] += qz
                t["uu"][dst] += suu[src] + 2 * di * qu + di * di * qn
                t["uv"][dst] += suv[src] + di * qv + dj * qu + di * dj * qn
                t["vv"][dst] += svv[src] + 2 * dj * qv + dj * dj * qn
                t["uz"][dst] += suz[src] + di * qz
                t["vz"][dst] += svz[src] + dj * qz
        # solve [[uu uv u][uv vv v][u v n]] (A, B, C) = (uz, vz, z) for C by Cramer's rule
        det = (
            t["uu"] * (t["vv"] * t["n"] - t["v"] ** 2)
            - t["uv"] * (t["uv"] * t["n"] - t["v"] * t["u"])
            + t["u"] * (t["uv"] * t["v"] - t["vv"] * t["u"])
        )
        detc = (
            t["uu"] * (t["vv"] * t["z"] - t["v"] * t["vz"])
            - t["uv"] * (t["uv"] * t["z"] - t["v"] * t["uz"])
            + t["u"] * (t["uv"] * t["vz"] - t["vv"] * t["uz"])
        )
        good = ~done & (t["n"] >= 6) & (det > 1e-6 * np.maximum(t["n"], 1) ** 3)
        z[good] = detc[good] / det[good]
        done |= good
        if done.all():
            break
    z += cloud[:, 2].mean()
    if not done.all():
        idx = ndimage.distance_transform_edt(~done, return_distances=False, return_indices=True)
        z = z[tuple(idx)]
    return z, x0, y0


def orient_up(xyz, tri):
    """Triangles reordered so each facet faces +Z, as any STL writer for CAM would."""
    tri = np.asarray(tri, dtype=np.int64).copy()
    a, b, c = xyz[tri[:, 0]], xyz[tri[:, 1]], xyz[tri[:, 2]]
    down = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    tri[down] = tri[down][:, ::-1]
    return tri


def height_field_ok(c):
    """A peer's mesh counts when it is a height field a 3-axis CAM can take: no overlap, no facet down."""
    return c["overlaps"] == 0 and c["downward_facets"] == 0


def _search(evaluate, lo, hi, precision, steps=9, log_scale=True):
    """Bisect a threshold in [lo, hi] (larger = coarser) for the coarsest verified result.

    A miss with more than PEER_MAX_TRIANGLES ends the search: every later try is finer, so larger
    still (on `mask` at 0.05 the raster peers stay at 0.093 from 0.7 M triangles down to their
    pixels, and the search ran for an hour).  It then returns a row that says so."""
    best = None
    for _ in range(steps):
        mid = np.sqrt(lo * hi) if log_scale else 0.5 * (lo + hi)
        m = evaluate(mid)
        if m["error"] <= precision:
            best, lo = m, mid
        elif m["triangles"] > PEER_MAX_TRIANGLES and best is None:
            return dict(
                name=m["name"],
                failed=f"no threshold met it within {PEER_MAX_TRIANGLES:,} triangles; at threshold "
                f"{m['threshold']:.4g} it had {m['triangles']:,} with checked max error {m['checked_error']:.4f}",
            )
        else:
            hi = mid
    return best


def peer_delatin(cloud, precision, spacing):
    from pydelatin import Delatin

    z, x0, y0, t_raster = rasterize(cloud, spacing)
    ny = z.shape[0]

    def evaluate(thr):
        t = time.perf_counter()
        d = Delatin(z.astype(np.float32), max_error=thr)
        sec = time.perf_counter() - t + t_raster
        v = d.vertices.astype(np.float64)
        xyz = np.column_stack([x0 + (v[:, 0] + 0.5) * spacing, y0 + (ny - 1 - v[:, 1] + 0.5) * spacing, v[:, 2]])
        c = referee(xyz.astype(np.float32), orient_up(xyz, d.triangles), cloud, precision)
        return _peer_row("pydelatin (greedy insertion, raster)", c, sec, thr)

    return _search(evaluate, precision / 50, precision * 2, precision)


def peer_martini(cloud, precision, spacing):
    from pymartini import Martini

    ext = max(np.ptp(cloud[:, 0]), np.ptp(cloud[:, 1]))
    size = 2 ** int(np.ceil(np.log2(ext / spacing))) + 1
    size = min(size, 4097)  # martini's grid is square, 2^k + 1; larger does not fit in memory here
    step = ext / (size - 1)
    z, x0, y0, t_raster = rasterize(cloud, step)
    t = time.perf_counter()
    z = z[:size, :size]
    h, w = z.shape
    # pad the square grid by repeating the edge, and drop the facets over the padding afterwards
    grid = np.pad(z, ((0, size - h), (0, size - w)), mode="edge").astype(np.float32)
    m = Martini(size)
    tile = m.create_tile(grid)
    t_build = time.perf_counter() - t + t_raster

    def evaluate(thr):
        t = time.perf_counter()
        v, tri = tile.get_mesh(thr)
        sec = time.perf_counter() - t + t_build
        v = v.astype(np.int64)
        xyz = np.column_stack([x0 + (v[:, 0] + 0.5) * step, y0 + (v[:, 1] + 0.5) * step, grid[v[:, 1], v[:, 0]]])
        tri = np.asarray(tri).reshape(-1, 3)
        keep = (v[tri, 0].min(axis=1) < w - 1) & (v[tri, 1].min(axis=1) < h - 1)
        c = referee(xyz.astype(np.float32), orient_up(xyz, tri[keep]), cloud, precision)
        return _peer_row(f"pymartini (RTIN, {size}x{size} raster)", c, sec, thr)

    return _search(evaluate, precision / 50, precision * 2, precision)


def peer_delaunay_qem(cloud, precision):
    import fast_simplification
    from scipy.spatial import Delaunay

    sub = cloud
    if len(cloud) > DELAUNAY_MAX_POINTS:
        rng = np.random.default_rng(0)
        sub = cloud[rng.choice(len(cloud), DELAUNAY_MAX_POINTS, replace=False)]
    t = time.perf_counter()
    tri = Delaunay(sub[:, :2]).simplices.astype(np.int32)
    t_del = time.perf_counter() - t
    pts32 = sub.astype(np.float32)
    label = "Delaunay + QEM decimation" + ("" if sub is cloud else f" (of a {len(sub):,} point subsample)")

    def evaluate(count):
        count = int(count)
        t = time.perf_counter()
        v, f = fast_simplification.simplify(pts32, tri, target_count=count)
        sec = time.perf_counter() - t + t_del
        c = referee(v.astype(np.float32), orient_up(v, f), cloud, precision)
        return _peer_row(label, c, sec, count)

    # fewer triangles = coarser, so search on 1 / count
    best = None
    tried = []
    lo, hi = 1.0 / len(tri), 1.0 / 500
    for _ in range(8):
        mid = np.sqrt(lo * hi)
        m = evaluate(1.0 / mid)
        tried.append(m)
        if m["error"] <= precision:
            best, lo = m, mid
        else:
            hi = mid
    if best is None:
        # say why: the finest attempt's checked error and folds
        m = max(tried, key=lambda r: r["triangles"])
        return dict(
            name=label,
            failed=f"no count met it as a height field; at {m['triangles']:,} triangles the checked "
            f"max error was {m['checked_error']:.4f} with {m['overlaps']} XY overlaps",
        )
    return best


def _peer_row(name, c, sec, threshold):
    # a mesh that is not a height field does not count as meeting the precision
    return dict(
        name=name,
        triangles=c["triangles"],
        vertices=c["vertices"],
        error=c["max_error"] if height_field_ok(c) else np.inf,
        checked_error=c["max_error"],
        t_junctions=c["t_junctions"],
        covered=c["covered_fraction"],
        overreach=c["overreach_fraction"],
        valid=c["valid"],
        overlaps=c["overlaps"],
        downward=c["downward_facets"],
        seconds=sec,
        threshold=float(threshold),
    )


# ---------------------------------------------------------------- the CLI, as a user runs it


def peer_greedy(cloud, precision):
    """The greedy Delaunay insertion peer (peers.py) on the points themselves."""
    if len(cloud) > GREEDY_MAX_POINTS:
        return dict(
            name="greedy Delaunay insertion (points)",
            failed=f"not run above {GREEDY_MAX_POINTS:,} points (a scipy pass per insertion batch)",
        )
    t = time.perf_counter()
    v, tri = greedy_insertion(cloud, precision)
    sec = time.perf_counter() - t
    return _peer_row("greedy Delaunay insertion (points)", referee(v, tri, cloud, precision), sec, precision)


def peer_delatin_raster(z, pixel, cloud, precision):
    """pydelatin on a raster's own pixels (its home ground), threshold lowered until the referee agrees."""
    from pydelatin import Delatin

    sx, sy = np.broadcast_to(np.asarray(pixel, dtype=np.float64), (2,))  # the reader's [x, y] pixel size
    thr = precision
    for _ in range(12):
        t = time.perf_counter()
        d = Delatin(z.astype(np.float32), max_error=thr)
        sec = time.perf_counter() - t
        v = d.vertices.astype(np.float64)
        # pydelatin's y runs up from the last row; the reader puts row 0 at the top, y = (ny - 0.5 - row) * pixel
        xyz = np.column_stack([(v[:, 0] + 0.5) * sx, (v[:, 1] + 0.5) * sy, v[:, 2]])
        c = referee(xyz, orient_up(xyz, d.triangles), cloud, precision)
        if c["max_error"] <= precision:
            return _peer_row("pydelatin (the raster's own pixels)", c, sec, thr)
        thr *= 0.97
    return None


def real_data():
    """Ours, the greedy insertion peer and (rasters) pydelatin on the scans of ../shared/data."""
    from scanmesh.io.load import load
    from scanmesh.stages import condition

    rows = []
    for label, rel, p, opts, up, top in REAL:
        path = os.path.join(SHARED_DATA, rel)
        if not os.path.exists(path):
            continue
        pts, meta = load(path, **opts)
        pts, _ = condition.drop_nonfinite(condition.to_up(pts, up))
        if top:
            pts, _ = condition.top_surface(pts)
            pts, _ = condition.drop_same_xy(pts, p)
        row = dict(name=label, precision=p, points=len(pts), units=meta.get("units"), peers=[])
        for method in ("ours", "paper"):
            t = time.perf_counter()
            r = scanmesh.triangulate(pts, precision=p, method=method, remove_non_height_field=top)
            sec = time.perf_counter() - t
            c = check_mesh(r.facets(), pts, precision=p)
            row["peers"].append(
                dict(
                    _peer_row(f"scanmesh --method {method}", c, sec, p), holes=c["holes"], narrowest=c["hole_narrowest"]
                )
            )
        row["peers"].append(peer_greedy(pts, p))
        if meta["format"] in ("png", "tiff"):
            ny, nx = meta["raster_shape"]
            z = pts[:, 2].reshape(ny, nx)
            row["peers"].append(
                peer_delatin_raster(z, meta["pixel_size"], pts, p)
                or dict(name="pydelatin (the raster's own pixels)", failed="no threshold met it")
            )
        log("real", label, p, [(q.get("name"), q.get("triangles"), q.get("checked_error")) for q in row["peers"]])
        rows.append(row)
    return rows


def run_cli(cloud_path, precision, nseg, out_dir, extra=()):
    stl = os.path.join(out_dir, "cli.stl")
    js = os.path.join(out_dir, "cli.json")
    t = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "scanmesh.cli",
            "triangulate",
            cloud_path,
            "-o",
            stl,
            "--precision",
            str(precision),
            "--nseg",
            f"{nseg[0]}x{nseg[1]}",
            "--json",
            js,
            "--quiet",
            *extra,
        ],
        check=True,
    )
    wall = time.perf_counter() - t
    with open(js) as fh:
        m = json.load(fh)
    os.remove(stl)
    m["wall_seconds"] = wall
    return m


# ---------------------------------------------------------------- report


def machine():
    info = dict(python=platform.python_version(), platform=platform.platform(), cores=os.cpu_count())
    try:
        with open("/proc/cpuinfo") as fh:
            info["cpu"] = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
        with open("/proc/meminfo") as fh:
            info["memory_gib"] = round(int(fh.readline().split()[1]) / 2**20, 1)
    except (OSError, StopIteration):
        pass
    import numba

    info.update(numpy=np.__version__, numba=numba.__version__, scanmesh=scanmesh.__version__)
    return info


def target_row(sizes, cache, out):
    """The headline target: `first` at 0.005, Nseg 100x50, the whole command from an .npy file."""
    path, _ = cloud_for("first", sizes["first"], cache)
    m = run_cli(path, 0.005, (100, 50), out)
    st = m["stage_seconds"]
    row = dict(
        wall=m["wall_seconds"],
        inside=m["seconds"],
        load_and_cells=st["read"] + st["cells"],
        peak_mb=m["peak_memory_mb"],
        cloud_mb=m["points"] * 24 / 2**20,
        triangles=m["triangles"],
        error=m["error"],
    )
    log("target", row)
    return row


def paper_tables(name, cloud, spec):
    """Tables 3, 7, 9: the regular grid, ours and the paper's method per case and precision."""
    rows, paper_rows = [], []
    for case in spec["cases"]:
        reg = measure(cloud, spec["precisions"][0], nseg=case, regular=True, **spec["params"])
        reg["kind"] = "regular"
        rows.append(reg)
        for p in spec["precisions"]:
            m = measure(cloud, p, nseg=case, **spec["params"])
            m["kind"] = "adaptive"
            rows.append(m)
            log(name, case, p, {k: m[k] for k in ("triangles", "error", "seconds", "covered", "unreachable")})
            m = measure(cloud, p, nseg=case, method="paper", **spec["params"])
            m["kind"] = "paper"
            paper_rows.append(m)
    return rows, paper_rows


def parameter_sweeps(cloud):
    """Tables 5 and 6 on `second`: area_min and percent_subd at 0.05, Nseg 60x30."""
    kw = dict(nseg=(60, 30), cells=(200, 100))
    return dict(
        area_min=[
            dict(value=a, **measure(cloud, 0.05, area_min=a, percent_subd=0.30, **kw)) for a in (4, 2, 1, 0.2, 0.05)
        ],
        percent_subd=[
            dict(value=q, **measure(cloud, 0.05, area_min=0.05, percent_subd=q, **kw))
            for q in (0.6, 0.5, 0.4, 0.3, 0.2)
        ],
        sweep_regular=measure(cloud, 0.05, regular=True, **kw),
    )


def run_peers(name, section, cloud, p, spacing):
    """Every peer driven to precision p, as rows (a peer that fails is a row that says so)."""
    rows = []
    for label, fn, fn_args in (
        ("greedy Delaunay insertion (points)", peer_greedy, (cloud, p)),
        ("pydelatin (greedy insertion, raster)", peer_delatin, (cloud, p, spacing)),
        ("pymartini (RTIN, raster)", peer_martini, (cloud, p, spacing)),
        ("Delaunay + QEM decimation", peer_delaunay_qem, (cloud, p)),
    ):
        try:
            row = fn(*fn_args)
        except Exception as exc:  # a peer failing is a result to report, not a reason to stop
            row = dict(name=label, failed=f"{type(exc).__name__}: {exc}")
        rows.append(row or dict(name=label, failed="no threshold tried met the precision"))
        log(name, section, p, rows[-1].get("name"), rows[-1].get("triangles"), rows[-1].get("seconds"))
    return rows


def peer_rows(name, cloud, spec, extent):
    """Ours (best of two grids) and every peer at the same verified precision."""
    p = PEER_PRECISION[name]
    ours = min(
        (measure(cloud, p, nseg=c, **spec["params"]) for c in spec["cases"][1:3]),
        key=lambda m: (not m["met"], m["triangles"]),
    )
    ours["name"] = f"scanmesh (Nseg {ours['nseg'][0]}x{ours['nseg'][1]})"
    spacing = float(np.sqrt(np.prod(extent) / len(cloud)))
    peers = [ours] + run_peers(name, "peer", cloud, p, spacing)
    return dict(precision=p, spacing=spacing, rows=peers)


def peer_grid(name, cloud, spec, extent, table, previous=None, peers=None):
    """At every precision of the paper's table: each peer driven to it, and ours in every Nseg case
    (from ``table``; the report picks the lightest peer that meets it, ``report.meets``). The
    peers of ``previous`` (an earlier run's peer_grid on the same cloud) are reused: they do not
    depend on scanmesh; so are those of ``peers``, this run's peer_rows)."""
    known = {row["precision"]: row["peers"] for row in previous or []}
    if peers:  # the peers section's precision is one of the table's: its peers are already run
        known.setdefault(peers["precision"], peers["rows"][1:])
    spacing = float(np.sqrt(np.prod(extent) / len(cloud)))
    out = []
    for p in spec["precisions"]:
        ours = [r for r in table if r["kind"] == "adaptive" and r["precision"] == p]
        peers = known.get(p) or run_peers(name, "peer grid", cloud, p, spacing)
        counts = [r["triangles"] for r in ours]
        out.append(
            dict(
                precision=p,
                ours=[dict(nseg=r["nseg"], triangles=r["triangles"], error=r["error"], met=r["met"]) for r in ours],
                nseg_spread=max(counts) / min(counts) - 1 if counts else None,
                peers=peers,
            )
        )
    return out


def picture(name, cloud, spec, out):
    """The same picture `scanmesh render` draws, for one case of the surface."""
    from scanmesh.tools.render import render

    case, p = spec["cases"][1], spec["precisions"][-1]
    r = scanmesh.triangulate(cloud, precision=p, nseg=case, **spec["params"])
    png = f"mesh-{name}.png"
    render(
        r.vertices + np.asarray(r.stats.origin),
        r.triangles,
        os.path.join(out, png),
        cloud=cloud,
        precision=p,
        title=f"{name}: Nseg {case[0]}x{case[1]}, precision {p} mm",
    )
    return png


def scaling_rows(quick, cache, out):
    """Whole-command time and memory on `first` at 0.005 against the number of points."""
    rows = []
    counts = [250_000, 500_000, 1_000_000] if quick else [1_000_000, 4_000_000, 13_936_807, 25_000_000]
    for n in counts:
        path, _ = cloud_for("first", n, cache)
        m = run_cli(path, 0.005, (100, 50), out)
        rows.append(
            dict(
                points=n,
                wall=m["wall_seconds"],
                inside=m["seconds"],
                peak_mb=m["peak_memory_mb"],
                cloud_mb=n * 24 / 2**20,
                triangles=m["triangles"],
                error=m["error"],
            )
        )
        log("scaling", rows[-1])
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="about 1 M points per surface")
    ap.add_argument("--out", default=None, help="results folder (default benchmarks/results/<scale>)")
    ap.add_argument(
        "--skip",
        default="",
        help="comma list of sections to skip: targets,tables,regular,sweeps,peers,peergrid,pictures,real,scaling "
        "(the other sections of an earlier results.json are kept)",
    )
    ap.add_argument("--surfaces", default="first,second,mask", help="comma list of the surfaces to run (default all)")
    args = ap.parse_args()
    scale = "quick" if args.quick else "full"
    out = args.out or os.path.join(HERE, "results", scale)
    os.makedirs(out, exist_ok=True)
    cache = os.path.join(HERE, ".cache")
    skip = set(filter(None, args.skip.split(",")))
    sizes = {name: (1_000_000 if args.quick else spec["n"]) for name, spec in SAMPLES.items()}
    res = dict(machine=machine(), scale=scale, sizes=sizes)
    previous = os.path.join(out, "results.json")
    if (skip or set(args.surfaces.split(",")) != {"first", "second", "mask"}) and os.path.exists(previous):
        # a partial run updates the sections it runs and keeps the others
        with open(previous) as fh:
            old = json.load(fh)
        old.update(machine=res["machine"])
        res = old
    no_hugepages()  # as the CLI does: the in-process tables time what a user's command would
    scanmesh.triangulate(sample("first", 20000), precision=0.05, nseg=(2, 2))  # compile before timing

    if "targets" not in skip:
        res["target"] = target_row(sizes, cache, out)
    for name in [n for n in ("first", "second", "mask") if n in args.surfaces.split(",")]:
        spec = PAPER[name]
        path, cloud = cloud_for(name, sizes[name], cache)
        extent = np.ptp(cloud[:, :2], axis=0)
        sec = res.setdefault(name, {})
        if "tables" not in skip:
            sec["table"], sec["table_paper"] = paper_tables(name, cloud, spec)
        if "regular" not in skip and name != "mask":
            sec["smallest_regular"] = {}
            for p in spec["precisions"]:
                best = smallest_regular(cloud, p, extent, spec["params"])
                sec["smallest_regular"][str(p)] = best
                log(name, "smallest regular", p, best and (best["nseg"], best["triangles"]))
        if "sweeps" not in skip and name == "second":
            sec.update(parameter_sweeps(cloud))
        if "peers" not in skip:
            sec["peers"] = peer_rows(name, cloud, spec, extent)
        if "peergrid" not in skip and "table" in sec:
            known = sec.get("peer_grid"), sec.get("peers")
            sec["peer_grid"] = peer_grid(name, cloud, spec, extent, sec["table"], *known)
        if "pictures" not in skip:
            sec["picture"] = picture(name, cloud, spec, out)
        with open(os.path.join(out, "results.json"), "w") as fh:
            json.dump(res, fh, indent=1, default=float)

    if "real" not in skip:
        res["real"] = real_data()
    if "scaling" not in skip:
        res["scaling"] = scaling_rows(args.quick, cache, out)
    with open(os.path.join(out, "results.json"), "w") as fh:
        json.dump(res, fh, indent=1, default=float)
    from report import write_report

    write_report(res, out)
    log("wrote", os.path.join(out, "REPORT.md"))


if __name__ == "__main__":
    main()
