"""Elevation grids people have besides images: the ESRI ASCII grid (``.asc``: a six-line header,
then rows of heights, north first) and SRTM ``.hgt`` tiles (big-endian int16 samples on a 1 or
3 arc-second grid, 1201 or 3601 square, -32768 where the radar saw nothing). One point per
sample, nodata dropped, the georeferencing kept: the grid's own coordinates for ESRI; for SRTM,
metres east and north of the tile's south-west corner (an equirectangular frame at the tile's
middle latitude, so x, y and z share one unit), the corner named in the metadata."""

from __future__ import annotations

import math
import os
import re

import numpy as np

from ..core.tolerances import RASTER_MAX_PIXELS
from ..errors import InputError

ESRI_KEYS = ("ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter", "cellsize", "nodata_value")
SRTM_SIDES = {1201: 3.0, 3601: 1.0}  # samples per side: arc-seconds between samples
SRTM_VOID = -32768
METRES_PER_DEGREE_LAT = 111_132.954  # the mean meridian degree (WGS84), enough for a 1-degree tile
METRES_PER_DEGREE_LON_EQUATOR = 111_319.491


_BOM = b"\xef\xbb\xbf"
_ESRI_LINE = re.compile(rb"[ \t\r\n]*([A-Za-z_]+)[ \t]+([^\s]+)[ \t]*(\r\n|\r|\n)")


def is_esri_grid(head):
    """Whether a file's first bytes open an ESRI ASCII grid header (any of its keys first, after a
    UTF-8 byte-order mark if there is one)."""
    m = _ESRI_LINE.match(head.removeprefix(_BOM))
    return m is not None and m.group(1).lower().decode() in ESRI_KEYS


def read_esri_grid(path, pixel_size, meta):
    """An ESRI ASCII grid as one point per cell centre, in the grid's own coordinates."""
    with open(path, "rb") as fh:
        data = fh.read()
    header, body = _esri_header(path, data.removeprefix(_BOM))
    for key in ("ncols", "nrows"):
        if not (math.isfinite(header[key]) and header[key] >= 1 and header[key] == int(header[key])):
            raise InputError(f"{path}: the grid's {key} must be a whole number >= 1, got {header[key]:.6g}")
    if header["ncols"] * header["nrows"] > RASTER_MAX_PIXELS:
        cells = header["ncols"] * header["nrows"]
        raise InputError(f"{path}: {cells:.3g} cells is more than the {RASTER_MAX_PIXELS:,} a grid may have")
    nx, ny = int(header["ncols"]), int(header["nrows"])
    for key in ("xllcorner", "xllcenter", "yllcorner", "yllcenter"):
        if key in header and not math.isfinite(header[key]):
            raise InputError(f"{path}: the grid's {key} must be a finite number, got {header[key]:g}")
    cell = float(pixel_size) if pixel_size is not None else header["cellsize"]
    if not (math.isfinite(cell) and cell > 0):
        raise InputError(f"{path}: the grid's cellsize must be positive, got {cell:g}")
    # a corner names the lower-left cell's corner, a center its centre
    x0 = header["xllcenter"] if "xllcenter" in header else header.get("xllcorner", 0.0) + 0.5 * cell
    y0 = header["yllcenter"] if "yllcenter" in header else header.get("yllcorner", 0.0) + 0.5 * cell
    try:
        z = np.array(body.split(), dtype=np.float64)
    except ValueError:
        raise InputError(f"{path}: the grid holds a value that is not a number") from None
    if len(z) != nx * ny:
        raise InputError(f"{path}: the header promises {nx} x {ny} = {nx * ny:,} cells, the file holds {len(z):,}")
    z = z.reshape(ny, nx)
    jj, ii = np.mgrid[0:ny, 0:nx]
    pts = np.column_stack([x0 + ii.ravel() * cell, y0 + (ny - 1 - jj.ravel()) * cell, z.ravel()])
    keep = np.isfinite(pts[:, 2])
    if "nodata_value" in header:
        keep &= pts[:, 2] != header["nodata_value"]
    meta.update(pixel_size=[cell, cell], raster_shape=[ny, nx], nodata_pixels=int((~keep).sum()))
    meta.update(georeference={"lower_left_centre": [float(x0), float(y0)], "cellsize": cell})
    return pts[keep]


def _esri_header(path, data):
    """The header's keys (lower case, float values) and the rest of the file."""
    header = {}
    pos = 0
    for _ in range(len(ESRI_KEYS)):
        m = _ESRI_LINE.match(data, pos)
        if m is None or m.group(1).lower().decode() not in ESRI_KEYS:
            break
        try:
            header[m.group(1).lower().decode()] = float(m.group(2))
        except ValueError:
            raise InputError(f"{path}: the grid header's {m.group(1).decode()} is not a number") from None
        pos = m.end()
    missing = [k for k in ("ncols", "nrows", "cellsize") if k not in header]
    if missing:
        raise InputError(f"{path}: the ESRI grid header has no {', '.join(missing)}")
    return header, data[pos:]


def srtm_side(path):
    """The samples per side of an SRTM tile from its size (None: not one)."""
    if os.path.splitext(os.fspath(path))[1].lower() != ".hgt":
        return None
    size = os.path.getsize(path)
    return next((n for n in SRTM_SIDES if size == 2 * n * n), None)


def read_hgt(path, meta, pixel_size=None):
    """An SRTM tile as one point per sample, in metres east and north of its south-west corner (its
    latitude from the tile's name: without one, ``pixel_size`` must say the spacing)."""
    n = srtm_side(path)
    if n is None:
        sizes = ", ".join(f"{2 * s * s:,} bytes ({s} x {s})" for s in SRTM_SIDES)
        raise InputError(f"{path}: an SRTM .hgt tile is {sizes}; this one is {os.path.getsize(path):,} bytes")
    lat0, lon0 = _tile_corner(path)
    if lat0 is None and pixel_size is None:
        raise InputError(
            f"{path}: an SRTM tile's spacing depends on its latitude, which its name gives (N35E138.hgt): "
            "rename it, or give --pixel-size"
        )
    z = np.fromfile(path, dtype=">i2").reshape(n, n).astype(np.float64)
    step = 1.0 / (n - 1)  # degrees between samples: the edges are shared with the next tiles
    if pixel_size is not None:
        sx = sy = float(pixel_size)
    else:
        sx = step * METRES_PER_DEGREE_LON_EQUATOR * math.cos(math.radians(lat0 + 0.5))
        sy = step * METRES_PER_DEGREE_LAT
    jj, ii = np.mgrid[0:n, 0:n]
    pts = np.column_stack([ii.ravel() * sx, (n - 1 - jj.ravel()) * sy, z.ravel()])
    keep = pts[:, 2] != SRTM_VOID
    meta.update(units="metre", pixel_size=[sx, sy], raster_shape=[n, n], nodata_pixels=int((~keep).sum()))
    meta.update(georeference={"south_west_corner_lat_lon": [lat0, lon0], "arc_seconds": SRTM_SIDES[n]})
    return pts[keep]


def _tile_corner(path):
    """(latitude, longitude) of the tile's south-west corner from its name (N35E138.hgt), or Nones."""
    m = re.match(r"([NS])(\d{1,2})([EW])(\d{1,3})", os.path.basename(os.fspath(path)), re.IGNORECASE)
    if m is None:
        return None, None
    lat = int(m.group(2)) * (1 if m.group(1).upper() == "N" else -1)
    lon = int(m.group(4)) * (1 if m.group(3).upper() == "E" else -1)
    if not (-90 <= lat <= 89 and -180 <= lon <= 179):  # a tile's south-west corner
        raise InputError(f"{path}: no SRTM tile is named so: its corner {m.group(0)} is not on the globe")
    return lat, lon
