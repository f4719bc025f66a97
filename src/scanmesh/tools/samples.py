"""Synthetic benchmark surfaces (``scanmesh sample``), sampled at random XY like a scan.

Designed from the paper's figures 16-17 and 22 (sizes and point counts from
Table 2 and section 4.2):

- ``first``: untrimmed, 89 x 40 x 13 mm, 13,936,807 points: a saddle-like
  sweep with two Gaussian bumps (one narrow) and a low ripple.
- ``second``: trimmed, 178 x 80 x 26 mm, 18,743,100 points: a wavy double
  dome over a rectangle with two holes (a disc and an ellipse) and five
  cutouts at its borders (a half disc, a V notch, a rectangular slot, a
  rounded bite and a corner chamfer).
- ``mask``: 200 x 200 x 43 mm, 25,618,568 points: a face-like relief (brow,
  eye sockets with eye holes, nose, cheeks, lips, chin, ears) on an oval
  outline, with scanner-like Gaussian noise of 0.01 mm unless told otherwise.
"""

from __future__ import annotations

import os

import numpy as np

SAMPLES = {}


def _register(name, size, default_n, inside=None, noise=0.0):
    def wrap(fn):
        SAMPLES[name] = dict(fn=fn, size=size, n=default_n, inside=inside, noise=noise)
        return fn

    return wrap


def second_inside(x, y):
    """The trimmed domain of `second` (x in [0, 178], y in [0, 80])."""
    keep = np.ones(np.shape(x), bool)
    keep &= np.hypot(x - 55.0, y - 42.0) > 9.0  # hole 1: disc
    keep &= ((x - 120.0) / 14.0) ** 2 + ((y - 38.0) / 7.0) ** 2 > 1.0  # hole 2: ellipse
    keep &= np.hypot(x - 30.0, y - 80.0) > 12.0  # cutout 1: half disc at the top
    keep &= ~((y < 22.0 - 2.0 * np.abs(x - 90.0)) & (y >= 0))  # cutout 2: V notch at the bottom
    keep &= ~((x > 163.0) & (np.abs(y - 50.0) < 6.0))  # cutout 3: slot in the right side
    keep &= np.hypot(x + 4.0, y - 30.0) > 14.0  # cutout 4: rounded bite in the left side
    keep &= x + (80.0 - y) > 18.0  # cutout 5: chamfered top-left corner ...
    keep &= (178.0 - x) + y > 16.0  # ... and bottom-right corner
    return keep


def mask_inside(x, y):
    """The outline of `mask` (x, y in [0, 200]): an oval face with ears and two eye holes."""
    u = (x - 100.0) / 80.0
    v = (y - 100.0) / 100.0
    face = u**2 + v**2 < 1.0
    ears = (((np.abs(x - 100.0) - 84.0) / 16.0) ** 2 + ((y - 112.0) / 24.0) ** 2) < 1.0
    eyes = (((x - 72.0) / 11.0) ** 2 + ((y - 122.0) / 6.0) ** 2 < 1.0) | (
        ((x - 128.0) / 11.0) ** 2 + ((y - 122.0) / 6.0) ** 2 < 1.0
    )
    return (face | ears) & ~eyes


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


@_register("second", (178.0, 80.0, 26.0), 18_743_100, inside=second_inside)
def second_height(x, y):
    u = x / 178.0
    v = y / 80.0
    return (
        np.sin(np.pi * u) * np.sin(np.pi * v)
        + 0.6 * np.exp(-((u - 0.3) ** 2 + (v - 0.55) ** 2) / 0.03)
        + 0.5 * np.exp(-((u - 0.75) ** 2 + (v - 0.4) ** 2) / 0.02)
        + 0.12 * np.sin(5.0 * np.pi * u + 1.0) * np.sin(4.0 * np.pi * v)
        + 0.3 * u
    )


def _bump(x, y, cx, cy, sx, sy, h):
    return h * np.exp(-(((x - cx) / sx) ** 2 + ((y - cy) / sy) ** 2))


@_register("mask", (200.0, 200.0, 43.0), 25_618_568, inside=mask_inside, noise=0.01)
def mask_height(x, y):
    u = (x - 100.0) / 80.0
    v = (y - 100.0) / 100.0
    dome = 30.0 * np.sqrt(1.0 - 0.45 * u**2 - 0.35 * v**2)  # > 0 over the whole outline: no wall
    z = dome
    z += _bump(x, y, 100.0, 138.0, 45.0, 7.0, 4.0)  # brow
    z -= _bump(x, y, 72.0, 122.0, 15.0, 10.0, 6.0) + _bump(x, y, 128.0, 122.0, 15.0, 10.0, 6.0)  # sockets
    nose = _bump(x, y, 100.0, 95.0, 7.0, 22.0, 12.0) + _bump(x, y, 100.0, 78.0, 10.0, 6.0, 4.0)
    z += nose
    z += _bump(x, y, 68.0, 82.0, 16.0, 14.0, 3.0) + _bump(x, y, 132.0, 82.0, 16.0, 14.0, 3.0)  # cheeks
    z += _bump(x, y, 100.0, 56.0, 16.0, 3.5, 2.5) + _bump(x, y, 100.0, 47.0, 14.0, 3.5, 2.5)  # lips
    z -= _bump(x, y, 100.0, 51.5, 18.0, 1.2, 1.5)  # mouth line
    z += _bump(x, y, 100.0, 22.0, 18.0, 10.0, 3.0)  # chin
    ear = _bump(x, y, 12.0, 112.0, 8.0, 20.0, 6.0) + _bump(x, y, 188.0, 112.0, 8.0, 20.0, 6.0)
    z += ear - 0.6 * (_bump(x, y, 12.0, 112.0, 3.0, 10.0, 6.0) + _bump(x, y, 188.0, 112.0, 3.0, 10.0, 6.0))
    return z


def sample(
    name: str, n: int | None = None, seed: int = 0, noise: float | None = None, outliers: float = 0.0
) -> np.ndarray:
    """Random-XY sample of surface ``name`` as an (n, 3) float64 array.

    Points fall uniformly at random over the surface's trimmed domain; z is
    scaled so the surface spans exactly the paper's height.  ``noise`` (mm) is
    Gaussian z noise (default: the surface's own, 0.01 for `mask`);
    ``outliers`` a fraction of points thrown off by up to 5% of the height.
    """
    spec = SAMPLES[name]
    n = spec["n"] if n is None else int(n)
    noise = spec["noise"] if noise is None else float(noise)
    sx, sy, sz = spec["size"]
    rng = np.random.default_rng(seed)
    x, y = _uniform_xy(rng, n, sx, sy, spec["inside"])
    # the normalisation is fixed by a dense reference grid so it does not depend on n
    gx, gy = np.meshgrid(np.linspace(0, sx, 801), np.linspace(0, sy, 801))
    if spec["inside"] is not None:
        keep = spec["inside"](gx, gy)
        gx, gy = gx[keep], gy[keep]
    g = spec["fn"](gx, gy)
    z = (spec["fn"](x, y) - g.min()) * (sz / (g.max() - g.min()))
    if noise > 0:
        z += rng.normal(0.0, noise, n)
    if outliers > 0:
        k = int(round(outliers * n))
        idx = rng.choice(n, k, replace=False)
        z[idx] += rng.normal(0.0, 0.05 * sz, k)
    return np.column_stack([x, y, z])


def _uniform_xy(rng, n, sx, sy, inside):
    """n points uniform over [0, sx] x [0, sy], restricted to ``inside``."""
    if inside is None:
        return rng.uniform(0.0, sx, n), rng.uniform(0.0, sy, n)
    xs, ys, have = [], [], 0
    while have < n:
        m = int(1.3 * (n - have)) + 1000
        x = rng.uniform(0.0, sx, m)
        y = rng.uniform(0.0, sy, m)
        k = inside(x, y)
        xs.append(x[k])
        ys.append(y[k])
        have += int(k.sum())
    return np.concatenate(xs)[:n], np.concatenate(ys)[:n]


def write_cloud(path: str | os.PathLike, pts: np.ndarray) -> None:
    """Write an (N, 3) cloud as .npy, .ply (binary) or text (.xyz/.txt/.csv/.asc)."""
    import os

    from ..errors import ScanmeshError
    from ..io.outputs import atomic_write

    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".npy":
        atomic_write(path, lambda fh: np.save(fh, pts))
    elif ext == ".ply":
        import plyfile

        v = np.empty(len(pts), [("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
        v["x"], v["y"], v["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        ply = plyfile.PlyData([plyfile.PlyElement.describe(v, "vertex")], text=False)
        atomic_write(path, ply.write)
    elif ext in (".xyz", ".txt", ".csv", ".asc", ".pts"):
        delim = "," if ext == ".csv" else " "
        atomic_write(path, lambda fh: np.savetxt(fh, pts, fmt="%.6f", delimiter=delim))
    else:
        raise ScanmeshError(f"{path}: unknown cloud extension {ext!r} (use .npy, .ply, .xyz, .txt, .csv)")
