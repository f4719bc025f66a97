"""DEM rasters: 8/16-bit grey PNG, Terrain-RGB PNG and GeoTIFF, one point per pixel centre."""

from __future__ import annotations

import numpy as np

from ..core.tolerances import RASTER_MAX_PIXELS
from ..errors import InputError, require_extra


def read_raster(path, kind, encoding, pixel_size, meta):
    """A DEM raster as one point per pixel at the pixel's centre (row 0 is the top, +Y up): at its
    GeoTIFF tiepoint when it has one; a GeoTIFF in degrees in metres east and north of its
    south-west corner (as an SRTM tile), unless --pixel-size says otherwise."""
    a, scale, nodata, geo = _decode_raster(path, kind)
    if a.ndim == 2:
        channels = 1
    elif a.ndim == 3 and a.shape[2] in (1, 2, 3, 4):
        channels = a.shape[2]
    else:
        raise InputError(f"{path}: a DEM raster must be one grey or RGB(A) band, got shape {a.shape}")
    if encoding == "auto":
        if channels > 2 and kind != "png":  # a GeoTIFF of three bands is imagery more often than Terrain-RGB
            raise InputError(
                f"{path}: a GeoTIFF of {channels} bands is not a DEM band; give --dem-encoding terrain-rgb if it "
                "is Terrain-RGB"
            )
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
    x0, y_top = 0.0, ny * sy  # the raster's west edge and north edge
    if geo is not None and pixel_size is None:
        sx, sy, x0, y_top = _placed(path, geo, sx, sy, ny, meta)
    pts = np.empty((ny * nx, 3))  # filled in place: a 56 M pixel raster makes one cloud, not four
    grid = pts.reshape(ny, nx, 3)
    grid[..., 0] = x0 + (np.arange(nx) + 0.5) * sx
    grid[..., 1] = (y_top - (np.arange(ny) + 0.5) * sy)[:, None]
    grid[..., 2] = z
    del z
    keep = np.isfinite(pts[:, 2]) if nodata is None else (pts[:, 2] != nodata) & np.isfinite(pts[:, 2])
    voids = len(keep) - int(np.count_nonzero(keep))
    meta.update(dem_encoding=encoding, pixel_size=[sx, sy], raster_shape=[int(ny), int(nx)])
    meta.update(nodata=nodata, nodata_pixels=voids)
    return pts[keep] if voids else pts


GEOGRAPHIC, PIXEL_IS_POINT = 2, 2  # GTModelTypeGeoKey, GTRasterTypeGeoKey
LINEAR_UNITS = {9001: "metre", 9002: "foot", 9003: "US survey foot"}  # ProjLinearUnitsGeoKey
METRES_PER_DEGREE_LAT = 111_132.954  # as io/grids (SRTM): the mean meridian degree, enough for a tile
METRES_PER_DEGREE_LON_EQUATOR = 111_319.491


def _placed(path, geo, sx, sy, ny, meta):
    """(sx, sy, west edge, north edge) of a GeoTIFF from its tiepoint and model type; the unit and
    georeference into ``meta``."""
    tie, model, raster_type, linear = geo
    x0, y_top = 0.0, ny * sy
    if tie is not None:
        i, j, x, y = tie
        half = 0.5 if raster_type == PIXEL_IS_POINT else 0.0  # the tiepoint names a pixel's centre
        x0, y_top = x - (i + half) * sx, y + (j + half) * sy
        if not (np.isfinite(x0) and np.isfinite(y_top)):
            raise InputError(f"{path}: the GeoTIFF's tiepoint is not finite; give --pixel-size to mesh it unplaced")
    if model == GEOGRAPHIC:
        lat0, lon0 = y_top - ny * sy, x0
        if not (-90.0 <= lat0 and y_top <= 90.0 and -360.0 <= lon0 <= 360.0):
            raise InputError(f"{path}: the GeoTIFF is in degrees but its corner ({lon0:g}, {lat0:g}) is no place")
        k = float(np.cos(np.radians(0.5 * (lat0 + y_top))))
        meta.update(units="metre", georeference={"south_west_corner_lat_lon": [lat0, lon0], "degrees": [sx, sy]})
        return sx * METRES_PER_DEGREE_LON_EQUATOR * k, sy * METRES_PER_DEGREE_LAT, 0.0, ny * sy * METRES_PER_DEGREE_LAT
    if linear in LINEAR_UNITS:
        meta.update(units=LINEAR_UNITS[linear])
    if tie is not None:
        meta.update(georeference={"north_west_corner": [x0, y_top], "pixel_size": [sx, sy]})
    return sx, sy, x0, y_top


def _geokeys(page):
    """(tiepoint (i, j, x, y) or None, model type, raster type, linear unit code) of a GeoTIFF page."""
    tie = page.tags.get("ModelTiepointTag")
    tie = tuple(float(v) for v in tie.value[:2]) + tuple(float(v) for v in tie.value[3:5]) if tie is not None else None
    keys = {}
    tag = page.tags.get("GeoKeyDirectoryTag")
    if tag is not None:
        d = list(tag.value)
        for k in range(4, 4 + 4 * int(d[3]), 4):
            if d[k + 1] == 0:  # the value is the key's own (not in another tag)
                keys[int(d[k])] = int(d[k + 3])
    return tie, keys.get(1024), keys.get(1025), keys.get(3076)


def _is_overview(page):
    tag = page.tags.get("NewSubfileType")
    return tag is not None and bool(tag.value & 1)  # a reduced-resolution copy of the image


def _decode_raster(path, kind):
    """(pixels, (sx, sy) pixel scale or None, nodata value or None, GeoTIFF keys or None); the size is
    checked before decoding."""
    scale, nodata, geo = None, None, None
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
                pages = [
                    p for p in tif.pages if not (p.tags.get("NewSubfileType") and p.tags["NewSubfileType"].value & 1)
                ]
                if len(pages) > 1:  # overviews (reduced-resolution subfiles) aside
                    raise InputError(f"{path}: the TIFF holds {len(pages)} images; a DEM is one (split it first)")
                page = tif.pages[0]
                geo = _geokeys(page)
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
    return a, scale, nodata, geo


def _check_pixels(path, n):
    if n > RASTER_MAX_PIXELS:
        raise InputError(
            f"{path}: {n:,} pixels is more than the {RASTER_MAX_PIXELS:,} a raster may have (one point each)"
        )
