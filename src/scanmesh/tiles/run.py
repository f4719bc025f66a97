"""Steps 3 and 4 of a tiled run on Dask: the seams decided once from both sides, then the tiles
meshed with their seams pinned and locked."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import shutil
import signal
import tempfile
import threading
import time

import numpy as np

from ..core.threads import use_cores
from ..errors import NothingToMesh, ParameterError, ScanmeshError
from ..io.outputs import remove_stale, temporary_prefix
from ..methods import METHODS
from ..options import Options
from ..pipeline import run
from ..seams import Seams, line_heights
from .bucket import bucket, load_piece
from .merge import merge
from .plan import survey_file


def _sub(sv, p):
    return sv._replace(gx=sv.gx[p.cols[0] : p.cols[1] + 1], gy=sv.gy[p.rows[0] : p.rows[1] + 1])


def _share_cores(threads):
    """The kernels' threads for this task (the calling thread's own setting): a worker's share of the
    machine's cores, so workers that each run a thread per core do not oversubscribe them (the
    kernels launched often, coarsening's batches, then wait on descheduled threads)."""
    if threads:
        use_cores(max(1, min(threads, os.cpu_count() or 1)))


def mesh_seam(p, sv, o, pins, threads=None):
    """Step 3: a corner's patch or a seam segment's strip meshed by our method without the optimise
    stage (no triangle crosses its seam lines), ``pins`` (centred x, y, z) pinned first; returns its
    vertices on its seam lines (centred x, y, z). Without points to mesh, the start grid's vertices on
    the lines, at heights interpolated between the pins (0 without any), so both sides still agree.
    ``threads``: the kernels' threads for it (_share_cores)."""
    _share_cores(threads)
    cloud = load_piece(p.name)
    meth = dataclasses.replace(METHODS[o.method], optimise=())
    seams = Seams(p.lines, pins, False)
    part = _sub(sv, p)
    if len(cloud) >= 3:
        try:
            return run(cloud, 0, o, None, part=part, seams=seams, method=meth).seam
        except NothingToMesh:
            pass
    x0, _, y0, _ = p.lines
    xy = []
    if x0 == x0:
        xy.append(np.column_stack([np.full(len(part.gy), x0), part.gy]))
    if y0 == y0:
        xy.append(np.column_stack([part.gx, np.full(len(part.gx), y0)]))
    xy = np.unique(np.concatenate(xy), axis=0)
    return np.column_stack([xy, line_heights(xy, pins)])


def mesh_tile(p, sv, o, xyz, threads=None, around=()):
    """Step 4: one tile with its seam vertices pinned and its seams locked; returns its
    Triangulation (None when it holds too few points to mesh). ``around``: the pieces of the strips
    along its seams, whose points beyond them complete the data's surface near its edges."""
    _share_cores(threads)
    cloud = load_piece(p.name)
    if len(cloud) < 3:
        return None
    context = np.concatenate([load_piece(q.name) for q in around]) if around else None
    try:
        return run(cloud, 0, o, None, part=_sub(sv, p), seams=Seams(p.lines, xyz, True), context=context)
    except NothingToMesh:
        return None  # a tile of a few stray points


def probe_scheduler(address, timeout=5.0):
    """Refuse at once a scheduler address nothing answers at (Dask would retry for half a minute)."""
    import socket
    from urllib.parse import urlsplit

    url = urlsplit(address if "://" in address else "tcp://" + address)
    if url.scheme not in ("tcp", "tls"):
        return  # inproc://, ucx://: Dask's own to reach
    if not url.hostname:
        raise ParameterError(f"--scheduler must look like tcp://host:8786, got {address!r}")
    try:
        with socket.create_connection((url.hostname, url.port or 8786), timeout=timeout):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__.replace("Error", " error").lower()
        raise ParameterError(f"no Dask scheduler answers at {address}: {why}") from None


def _client(scheduler, workers, processes):
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    # workers stopped by Ctrl-C or SIGTERM leave semaphores that multiprocessing's resource tracker (a
    # process of its own, started now, reading this environment) removes, and warns of on our stderr
    quiet = "ignore:resource_tracker:UserWarning"
    if quiet not in os.environ.get("PYTHONWARNINGS", ""):
        os.environ["PYTHONWARNINGS"] = ",".join(w for w in (os.environ.get("PYTHONWARNINGS"), quiet) if w)
    # the memory budget is kept by the tile sizes: Dask's own limit would restart a busy worker
    with _workers_ignore_sigint():
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=processes,
            memory_limit=0,
            dashboard_address=None,
            # no dashboard, but the scheduler's health server still listens: on any free local port
            # (its default, 8787, held by another run on this machine, made Dask warn on our stderr)
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,  # a task's failure comes back to us as its exception: one line, ours
        )
    return Client(cluster), cluster


@contextlib.contextmanager
def _workers_ignore_sigint():
    """Start worker processes with SIGINT ignored (an ignored signal stays ignored across exec, and
    Python keeps it so): Ctrl-C reaches the whole process group, and only we answer it, in one line;
    the workers go when we close the cluster."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def triangulate_tiled(
    path, o, tiles=None, memory=None, scheduler=None, workers=None, processes=True, progress=None, folder=None
):
    """Mesh the cloud at ``path`` in tiles on Dask (see the module docstring); returns a Triangulation
    whose stats cover the whole cloud (``stats.tiles`` lists each tile's)."""
    t0 = time.perf_counter()
    workers = workers or os.cpu_count() or 1
    seconds = {}
    tiling = survey_file(path, o, memory, tiles, workers)
    sv, cols, rows = tiling.survey, tiling.cols, tiling.rows
    nx, ny = len(cols) - 1, len(rows) - 1
    seconds["survey"] = time.perf_counter() - t0
    if progress:
        progress("tiles", tiles=(nx, ny), points=tiling.points)
    remove_stale(folder or tempfile.gettempdir())  # a killed run's tile folders: gigabytes
    folder = tempfile.mkdtemp(prefix=temporary_prefix("scanmesh-tiles-"), dir=folder)
    try:
        t = time.perf_counter()
        try:
            pieces = bucket(path, tiling, folder)
        except OSError as exc:  # a full disk: the old outputs are kept, one line says why
            raise ScanmeshError(
                f"cannot write the tiles' pieces in {os.path.dirname(folder)}: {exc.strerror}"
            ) from None
        seconds["bucket"] = time.perf_counter() - t
        t = time.perf_counter()
        client, cluster = _client(scheduler, workers, processes)
        try:
            # a local cluster's workers share this machine's cores; a real cluster's keep their own
            threads = None if scheduler else max(1, (os.cpu_count() or 1) // workers)
            results = _mesh_parts(client, pieces, sv, o, cols, rows, threads)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        seconds["mesh"] = time.perf_counter() - t
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    t = time.perf_counter()
    result = merge(results, tiling, o, seconds)
    seconds["merge"] = time.perf_counter() - t
    result.stats.stage_seconds = dict(seconds)
    result.stats.seconds = time.perf_counter() - t0
    return result


def _mesh_parts(client, pieces, sv, o, cols, rows, threads=None):
    """Steps 3 and 4 on the cluster: the corners, then every seam segment pinned at its corners, then
    the tiles pinned on their seams; returns the tiles' Triangulations. ``threads``: the kernels' threads
    per task (None: the workers' own)."""
    corners, vertical, horizontal, tiles = pieces
    none = np.empty((0, 3))
    futures = {key: client.submit(mesh_seam, p, sv, o, none, threads, pure=False) for key, p in corners.items()}
    corner_z = {}
    for key, xyz in zip(futures, client.gather(list(futures.values())), strict=True):
        p = corners[key]
        at = xyz[(xyz[:, 0] == p.lines[0]) & (xyz[:, 1] == p.lines[2])]
        corner_z[key] = at[0] if len(at) else np.array([p.lines[0], p.lines[2], 0.0])

    def pins(*keys):
        got = [corner_z[k] for k in keys if k in corner_z]
        return np.array(got) if got else none

    seg = {}
    for (k, b), p in vertical.items():
        seg["v", k, b] = client.submit(mesh_seam, p, sv, o, pins((k, b), (k, b + 1)), threads, pure=False)
    for (j, a), p in horizontal.items():
        seg["h", j, a] = client.submit(mesh_seam, p, sv, o, pins((a, j), (a + 1, j)), threads, pure=False)
    seam = dict(zip(seg, client.gather(list(seg.values())), strict=True))
    futures = []
    for (a, b), p in tiles.items():
        keys = (("v", a, b), ("v", a + 1, b), ("h", b, a), ("h", b + 1, a))
        xyz = [seam[key] for key in keys if key in seam]
        xyz = np.unique(np.concatenate(xyz), axis=0) if xyz else none
        strips = [vertical.get((a, b)), vertical.get((a + 1, b)), horizontal.get((b, a)), horizontal.get((b + 1, a))]
        strips += [corners.get(k) for k in ((a, b), (a + 1, b), (a, b + 1), (a + 1, b + 1))]
        around = [q for q in strips if q is not None]
        futures.append(client.submit(mesh_tile, p, sv, o, xyz, threads, around, pure=False))
    return client.gather(futures)


TILED_OPTIONS = (
    "precision",
    "cells",
    "nseg",
    "seg_length",
    "area_min",
    "percent_subd",
    "ratio_height",
    "origin",
    "method",
    "min_hole",
)  # of triangulate's keywords, the ones a tiled run takes (the rest need the whole cloud at once)


def tiled_options(**kw):
    """Options for triangulate_tiled from triangulate's keywords (the others at their defaults)."""
    unknown = set(kw) - set(TILED_OPTIONS)
    if unknown:
        raise ParameterError(f"a tiled run does not take {', '.join(sorted(unknown))}")
    o = Options(**kw)
    if o.method != "ours":
        raise ParameterError("--tiles meshes with our method only (the paper's has no seams to keep)")
    return o
