"""Pictures of a mesh: a shaded 3D view, its triangles, and its error against the cloud.

The 3D view is rasterized here (compiled, a z-buffer, Lambert shading of each
facet under a light from the upper left, coloured by height), so a 100 k
facet mesh draws in well under a second without a display and without one
polygon per facet.  The panels are put together with matplotlib (Agg).
"""

from __future__ import annotations

import os

import cython
import numpy as np

from ..errors import ParameterError, require_extra

if cython.compiled:
    from cython.cimports.libc.math import ceil, floor
else:
    from math import ceil, floor


def view_matrix(azimuth, elevation):
    """Rotation taking model coordinates to view coordinates (x right, y up, z towards the eye)."""
    a = np.radians(azimuth)
    e = np.radians(elevation)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.sin(e), np.cos(e)], [0, -np.cos(e), np.sin(e)]])
    return rx @ rz


@cython.ccall
def _raster(
    sx: cython.double[:],
    sy: cython.double[:],
    sz: cython.double[:],
    tri: cython.longlong[:, ::1],
    shade: cython.double[:],
    colour_t: cython.double[:],
    width: cython.Py_ssize_t,
    height: cython.Py_ssize_t,
    img_t: cython.double[:, ::1],
    img_shade: cython.double[:, ::1],
    depth: cython.double[:, ::1],
) -> cython.void:
    """Z-buffer rasterization: per pixel the nearest facet's shade and colour parameter."""
    f: cython.Py_ssize_t
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    for f in range(tri.shape[0]):
        a, b, c = tri[f, 0], tri[f, 1], tri[f, 2]
        x0, y0, x1, y1, x2, y2 = sx[a], sy[a], sx[b], sy[b], sx[c], sy[c]
        den = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if den == 0.0:
            continue
        i0 = max(cython.cast(cython.Py_ssize_t, floor(min(x0, x1, x2))), 0)
        i1 = min(cython.cast(cython.Py_ssize_t, ceil(max(x0, x1, x2))), width - 1)
        j0 = max(cython.cast(cython.Py_ssize_t, floor(min(y0, y1, y2))), 0)
        j1 = min(cython.cast(cython.Py_ssize_t, ceil(max(y0, y1, y2))), height - 1)
        for j in range(j0, j1 + 1):
            py = j + 0.5
            for i in range(i0, i1 + 1):
                px = i + 0.5
                l1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / den
                l2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / den
                l0 = 1.0 - l1 - l2
                if l0 < 0.0 or l1 < 0.0 or l2 < 0.0:
                    continue
                d = l0 * sz[a] + l1 * sz[b] + l2 * sz[c]
                if d > depth[j, i]:
                    depth[j, i] = d
                    img_shade[j, i] = shade[f]
                    img_t[j, i] = l0 * colour_t[a] + l1 * colour_t[b] + l2 * colour_t[c]


def shaded_view(vertices, triangles, width=1000, height=700, azimuth=-35.0, elevation=40.0, z_exaggeration=1.0):
    """An RGBA image (height, width, 4) of the mesh seen from (azimuth, elevation) degrees."""
    matplotlib = require_extra("matplotlib", "pictures", "drawing pictures")

    v = np.asarray(vertices, dtype=np.float64).copy()
    tri = np.ascontiguousarray(triangles, dtype=np.int64)
    v -= v.mean(axis=0)
    v[:, 2] *= z_exaggeration
    zt = v[:, 2] - v[:, 2].min()
    zt = zt / max(zt.max(), 1e-300)
    p = v @ view_matrix(azimuth, elevation).T
    span = max(np.ptp(p[:, 0]) / (0.92 * width), np.ptp(p[:, 1]) / (0.92 * height), 1e-300)
    sx = (p[:, 0] - p[:, 0].min()) / span + 0.04 * width
    sy = (p[:, 1].max() - p[:, 1]) / span + 0.04 * height  # image rows grow downwards
    # facet normals, made to face the viewer, lit from the upper left and the eye
    f = v[tri]
    n = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    n = n @ view_matrix(azimuth, elevation).T
    n *= np.where(n[:, 2] < 0, -1.0, 1.0)[:, None]
    light = np.array([-0.5, 0.6, 0.62])
    light /= np.linalg.norm(light)
    shade = 0.25 + 0.75 * np.clip(n @ light, 0.0, 1.0)
    img_t = np.zeros((height, width))
    img_shade = np.zeros((height, width))
    depth = np.full((height, width), -np.inf)
    _raster(sx, sy, p[:, 2], tri, shade, zt, width, height, img_t, img_shade, depth)
    rgba = matplotlib.colormaps["terrain"](0.15 + 0.7 * img_t)
    # a pale height tint under strong shading, so relief reads before colour
    rgba[..., :3] = (0.45 * rgba[..., :3] + 0.55 * 0.85) * img_shade[..., None]
    rgba[np.isinf(depth)] = (1.0, 1.0, 1.0, 1.0)
    return rgba


def point_errors(vertices, triangles, cloud):
    """Signed vertical error of each cloud point against the mesh (NaN where uncovered), via the referee."""
    from ..referee.locate import locate

    owner, err = locate(vertices, triangles, cloud)
    err[owner < 0] = np.nan
    return err


def error_image(cloud, err, size=900):
    """Per-pixel max |error| of the points in an XY raster, and its extent.

    Pixels are two mean point spacings wide (about four points each), at most
    ``size`` pixels along the longer side.
    """
    x, y = cloud[:, 0], cloud[:, 1]
    ok = np.isfinite(err)
    x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    spacing = np.sqrt(max((x1 - x0) * (y1 - y0), 1e-300) / len(cloud))
    step = max(max(x1 - x0, y1 - y0) / size, 2.0 * spacing)
    nx = int((x1 - x0) / step) + 1
    ny = int((y1 - y0) / step) + 1
    i = np.clip(((x[ok] - x0) / step).astype(np.int64), 0, nx - 1)
    j = np.clip(((y[ok] - y0) / step).astype(np.int64), 0, ny - 1)
    img = np.full(nx * ny, np.nan)
    vals = np.abs(err[ok])
    order = np.argsort(vals, kind="stable")
    img[(j * nx + i)[order]] = vals[order]  # the largest value of each pixel is written last
    return img.reshape(ny, nx), (x0, x0 + nx * step, y0, y0 + ny * step)


PICTURE_FORMATS = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".svg": "svg", ".pdf": "pdf"}


def picture_format(path):
    """The picture format of ``path``'s extension (PNG without one); any other extension is refused."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if not ext:
        return "png"
    if ext not in PICTURE_FORMATS:
        raise ParameterError(f"cannot draw {path}: use .png, .jpg, .svg or .pdf")
    return PICTURE_FORMATS[ext]


def render(
    vertices: np.ndarray,
    triangles: np.ndarray,
    out: str | os.PathLike,
    cloud: np.ndarray | None = None,
    precision: float | None = None,
    title: str | None = None,
    dpi: int = 110,
    unit: str = "mm",
) -> None:
    """Write a picture (PNG, JPEG, SVG or PDF by ``out``'s extension): shaded 3D view and triangles;
    with a cloud, the error map and histogram."""
    fmt = picture_format(out)
    matplotlib = require_extra("matplotlib", "pictures", "drawing pictures")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    rows = 2 if cloud is not None else 1
    fig, axs = plt.subplots(rows, 2, figsize=(13, 5.2 * rows), squeeze=False)
    axs = axs.ravel()
    axs[0].imshow(shaded_view(v, tri, 1100, 750))
    axs[0].set_axis_off()
    axs[0].set_title("shaded view")
    axs[1].triplot(v[:, 0], v[:, 1], tri, lw=0.15, color="k")
    axs[1].set_aspect("equal")
    axs[1].set_title(f"{len(tri):,} triangles, {len(v):,} vertices")
    if cloud is not None:
        err = point_errors(v, tri, cloud)
        img, ext = error_image(cloud, err)
        vmax = precision if precision else np.nanmax(img)
        im = axs[2].imshow(img, origin="lower", extent=ext, cmap="inferno", vmin=0, vmax=vmax)
        axs[2].set_aspect("equal")
        fig.colorbar(im, ax=axs[2], fraction=0.046, pad=0.04, label=f"|vertical error| ({unit})")
        axs[2].set_title("error of the covered points (white: uncovered)")
        e = np.abs(err[np.isfinite(err)])
        # from zero: a near-vertical facet's huge errors would leave numpy no room for 60 bins
        top = float(e.max()) if len(e) and e.max() > 0 else 1.0
        axs[3].hist(e, bins=60, range=(0.0, top), color="steelblue")
        axs[3].set_yscale("log")
        axs[3].set_xlabel(f"|vertical error| ({unit})")
        axs[3].set_ylabel("points")
        if precision:
            axs[3].axvline(precision, color="r", ls="--", label=f"precision {precision:g}")
            axs[3].legend()
        axs[3].set_title(f"max {e.max() if len(e) else 0:.5f}, RMS {np.sqrt(np.mean(e**2)) if len(e) else 0:.5f}")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    from ..io.outputs import atomic_write

    atomic_write(out, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi))
    plt.close(fig)
