"""Synthetic benchmark surfaces (``scanmesh sample``), sampled at random XY like a scan.

``first``: an untrimmed sculptured surface, 89 x 40 x 13 mm (paper Table 2):
a saddle-like sweep with two bumps and a ripple, smooth everywhere.
"""

import numpy as np

SAMPLES = {}


def _register(name, size, default_n):
    def wrap(fn):
        SAMPLES[name] = dict(fn=fn, size=size, n=default_n)
        return fn

    return wrap


def _normalise(z, height):
    z = z - z.min()
    return z * (height / z.max())


@_register("first", (89.0, 40.0, 13.0), 13_936_807)
def first_height(x, y):
    """Height of the `first` surface at (x, y) in [0, 89] x [0, 40] (before scaling to 13 mm)."""
    u = x / 89.0
    v = y / 40.0
    return (
        4.0 * (u - 0.5) ** 2
        - 2.5 * (v - 0.5) ** 2
        + 1.2 * np.exp(-((u - 0.3) ** 2 + (v - 0.6) ** 2) / 0.02)
        + 0.8 * np.exp(-((u - 0.72) ** 2 + (v - 0.35) ** 2) / 0.01)
        + 0.15 * np.sin(6.0 * np.pi * u) * np.cos(3.0 * np.pi * v)
    )


def sample(name, n=None, seed=0, noise=0.0, outliers=0.0):
    """Random-XY sample of surface ``name`` as an (n, 3) float64 array."""
    spec = SAMPLES[name]
    n = spec["n"] if n is None else int(n)
    sx, sy, sz = spec["size"]
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, sx, n)
    y = rng.uniform(0.0, sy, n)
    # the normalisation is fixed by a dense reference grid so it does not depend on n
    gx, gy = np.meshgrid(np.linspace(0, sx, 401), np.linspace(0, sy, 401))
    g = spec["fn"](gx, gy)
    z = (spec["fn"](x, y) - g.min()) * (sz / (g.max() - g.min()))
    if noise > 0:
        z += rng.normal(0.0, noise, n)
    if outliers > 0:
        k = int(round(outliers * n))
        idx = rng.choice(n, k, replace=False)
        z[idx] += rng.normal(0.0, 0.05 * sz, k)
    return np.column_stack([x, y, z])


def write_cloud(path, pts):
    """Write an (N, 3) cloud as .npy, .ply (binary) or text (.xyz/.txt/.csv/.asc)."""
    import os

    from .errors import ScanmeshError
    from .write import _atomic_write

    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".npy":
        _atomic_write(path, lambda fh: np.save(fh, pts))
    elif ext == ".ply":
        import plyfile

        v = np.empty(len(pts), [("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
        v["x"], v["y"], v["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        ply = plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex")], text=False)
        _atomic_write(path, ply.write)
    elif ext in (".xyz", ".txt", ".csv", ".asc", ".pts"):
        delim = "," if ext == ".csv" else " "
        _atomic_write(path, lambda fh: np.savetxt(fh, pts, fmt="%.6f", delimiter=delim))
    else:
        raise ScanmeshError(f"{path}: unknown cloud extension {ext!r} (use .npy, .ply, .xyz, .txt, .csv)")
