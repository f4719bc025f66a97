"""DEM rasters: 8/16-bit grey PNG, Terrain-RGB PNG and GeoTIFF, one point per pixel centre."""

from __future__ import annotations

import numpy as np

from ..core.tolerances import RASTER_MAX_PIXELS
from ..errors import InputError, require_extra


def read_raster(path, kind, encoding, pixel_size, meta):
    """A DEM raster as one point per pixel at the pixel's centre (row 0 is the top, +Y up)."""
    a, scale, nodata = _decode_raster(path, kind)
    if a.ndim == 2:
        channels = 1
    elif a.ndim == 3 and a.shape[2] in (1, 2, 3, 4):
        channels = a.shape[2]
    else:
        raise InputError(f"{path}: a DEM raster must be one grey or RGB(A) band, got shape {a.shape}")
    if encoding == "auto":
        encoding = "grey" if channels <= 2 else "terrain-rgb"
    if encoding == "terrain-rgb":
        if channels < 3:
            raise InputError(f"{path}: Terrain-RGB needs an RGB image, this one has {channels} channel(s)")
        rgb = a[..., :3].astype(np.float64)
        z = (rgb[..., 0] * 65536 + rgb[..., 1] * 256 + rgb[..., 2]) / 10.0 - 10000.0
    else:
        z = (a if a.ndim == 2 else a[..., 0]).astype(np.float64)
    if pixel_size is not None:  # checked by load()
        sx = sy = float(pixel_size)
    elif scale is not None:
        sx, sy = scale
        if not (np.isfinite(sx) and np.isfinite(sy) and sx > 0 and sy > 0):
            raise InputError(f"{path}: the GeoTIFF's pixel scale {sx:g} x {sy:g} is not positive; give --pixel-size")
    else:
        sx = sy = 1.0
    ny, nx = z.shape
    pts = np.empty((ny * nx, 3))  # filled in place: a 56 M pixel raster makes one cloud, not four
    grid = pts.reshape(ny, nx, 3)
    grid[..., 0] = (np.arange(nx) + 0.5) * sx
    grid[..., 1] = ((ny - 0.5 - np.arange(ny)) * sy)[:, None]
    grid[..., 2] = z
    del z
    keep = np.isfinite(pts[:, 2]) if nodata is None else (pts[:, 2] != nodata) & np.isfinite(pts[:, 2])
    voids = len(keep) - int(np.count_nonzero(keep))
    meta.update(dem_encoding=encoding, pixel_size=[sx, sy], raster_shape=[int(ny), int(nx)])
    meta.update(nodata=nodata, nodata_pixels=voids)
    return pts[keep] if voids else pts


def _decode_raster(path, kind):
    """(pixels, (sx, sy) pixel scale or None, nodata value or None); the size is checked before decoding."""
    scale, nodata = None, None
    Image = require_extra("PIL.Image", "raster", "reading PNG rasters") if kind == "png" else None
    tifffile = require_extra("tifffile", "raster", "reading GeoTIFF rasters") if kind != "png" else None
    try:
        if kind == "png":
            Image.MAX_IMAGE_PIXELS = None  # our own budget below, with its own message
            with Image.open(path) as im:
                _check_pixels(path, im.size[0] * im.size[1])
                im.load()
                a = np.asarray(im)
        else:
            with tifffile.TiffFile(path) as tif:
                page = tif.pages[0]
                _check_pixels(path, int(np.prod(page.shape[:2])))
                tag = page.tags.get("ModelPixelScaleTag")
                if tag is not None:
                    scale = (float(tag.value[0]), float(tag.value[1]))
                tag = page.tags.get("GDAL_NODATA")
                if tag is not None:
                    nodata = float(str(tag.value).strip("\x00 "))
                a = page.asarray()
    except InputError:
        raise
    except Exception as exc:  # Pillow/tifffile raise several types for damaged files
        raise InputError(f"{path}: unreadable {kind.upper()} raster ({exc})") from None
    return a, scale, nodata


def _check_pixels(path, n):
    if n > RASTER_MAX_PIXELS:
        raise InputError(
            f"{path}: {n:,} pixels is more than the {RASTER_MAX_PIXELS:,} a raster may have (one point each)"
        )
