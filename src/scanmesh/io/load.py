"""Stage: read. Point clouds from XYZ/TXT/CSV/ASC, PLY, LAS/LAZ, NPY, PCD,
E57 and DEMs (grey or Terrain-RGB PNG, GeoTIFF, ESRI ASCII grid, SRTM .hgt), one reader per format.

The format comes from the file's first bytes (all but text carry a magic
number), else from its extension.
Every failure is an :class:`InputError` naming the file.  :func:`load`
returns the points and what the file says about them (format, units, what a
filter kept); :func:`read_cloud` just the points.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile

import numpy as np

from ..errors import InputError
from .e57 import read_e57
from .grids import is_esri_grid, read_esri_grid, read_hgt
from .npy import read_npy
from .pcd import read_pcd
from .ply import read_ply
from .raster import read_raster
from .text import read_text

TEXT_EXTENSIONS = {".xyz", ".txt", ".csv", ".asc", ".pts"}


def sniff(path):
    """The cloud format of ``path``: 'npy', 'ply', 'las', 'pcd', 'e57', 'png', 'tiff', 'esri-grid',
    'hgt' or 'text'."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    if os.path.isdir(path):
        raise InputError(f"{path}: is a folder, not a point cloud file")
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if not head:
        raise InputError(f"{path}: the file is empty")
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head[:3] == b"ply" and head[3:4] in (b"\n", b"\r"):
        return "ply"
    if head.startswith(b"LASF"):
        return "las"
    if head.startswith(b"ASTM-E57"):
        return "e57"
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "png"
    if head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "tiff"
    if is_esri_grid(head):
        return "esri-grid"
    if os.path.splitext(path)[1].lower() == ".hgt":
        return "hgt"  # raw samples, no magic: the reader checks the size
    first = head.lstrip().split(b"\n", 1)[0]
    if first.startswith(b"# .PCD") or first.startswith(b"VERSION") or os.path.splitext(path)[1].lower() == ".pcd":
        return "pcd"
    ext = os.path.splitext(path)[1].lower()
    if ext in TEXT_EXTENSIONS or _looks_like_text(head):
        return "text"
    raise InputError(
        f"{path}: unknown point cloud format (expected XYZ/TXT/CSV/ASC, PLY, LAS/LAZ, NPY, PCD, E57, PNG, "
        "GeoTIFF, an ESRI ASCII grid or SRTM .hgt)"
    )


def _looks_like_text(head):
    try:
        text = head.decode("ascii")
    except UnicodeDecodeError:
        return False
    return all(c.isprintable() or c in "\r\n\t" for c in text)


def read_cloud(path: str | os.PathLike, **options) -> np.ndarray:
    """Read a point cloud file as an (N, 3) float64 array of x, y, z (see :func:`load`)."""
    return load(path, **options)[0]


def load(
    path: str | os.PathLike,
    classes: list[int] | None = None,
    returns: str = "all",
    dem_encoding: str = "auto",
    pixel_size: float | None = None,
) -> tuple[np.ndarray, dict]:
    """Read a point cloud file; return ((N, 3) float64 points, metadata dict).

    Parameters
    ----------
    classes : sequence of int, optional
        LAS/LAZ only: keep these classification codes (e.g. 2 = ground).
    returns : {"all", "first", "last"}
        LAS/LAZ only: keep every return, first returns or last returns.
    dem_encoding : {"auto", "grey", "terrain-rgb"}
        Rasters only: how a pixel holds its height ("auto": grey for one
        channel, Terrain-RGB for RGB(A)).
    pixel_size : float, optional
        Rasters only: ground size of a pixel; default the GeoTIFF's own pixel
        scale, else 1.
    """
    path = os.fspath(path)
    check_load_options(returns, dem_encoding, pixel_size)
    with _seekable(path) as real:
        try:
            return _load(real, classes, returns, dem_encoding, pixel_size)
        except InputError as exc:
            if real == path:
                raise
            raise InputError(str(exc).replace(real, path)) from None  # name what the user gave


def check_load_options(returns="all", dem_encoding="auto", pixel_size=None):
    """Refuse reader options that are wrong whatever the file (before it is opened)."""
    if returns not in ("all", "first", "last"):
        raise InputError(f"--returns must be all, first or last, got {returns!r}")
    if dem_encoding not in ("auto", "grey", "terrain-rgb"):
        raise InputError(f"--dem-encoding must be auto, grey or terrain-rgb, got {dem_encoding!r}")
    if pixel_size is not None and not (np.isfinite(pixel_size) and pixel_size > 0):
        raise InputError(f"--pixel-size must be > 0, got {pixel_size:g}")


@contextlib.contextmanager
def _seekable(path):
    """A path the readers can open twice: ``-`` (stdin), a FIFO or a device is first copied to a temporary file.

    Sniffing the format reads the head of a file and the reader opens it
    again; a stream would lose that head (or block for a second writer).
    """
    special = path == "-" or (os.path.exists(path) and not os.path.isfile(path) and not os.path.isdir(path))
    if not special:
        yield path
        return
    suffix = "" if path == "-" else os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=".scanmesh-input-", suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as out:
            if path == "-":
                shutil.copyfileobj(sys.stdin.buffer, out, 1 << 20)
            else:
                with open(path, "rb") as src:
                    shutil.copyfileobj(src, out, 1 << 20)
        yield tmp
    finally:
        os.unlink(tmp)


def _load(path, classes, returns, dem_encoding, pixel_size):
    kind = sniff(path)
    if kind not in ("las",) and (classes is not None or returns != "all"):
        raise InputError(f"{path}: --classes and --returns apply to LAS/LAZ files only, this is {kind.upper()}")
    meta = {"format": kind, "units": None}
    if kind == "las":
        from .las import read_las  # laspy: loaded only for LAS/LAZ

        pts = read_las(path, classes, returns, meta)
    elif kind in ("png", "tiff"):
        pts = read_raster(path, kind, dem_encoding, pixel_size, meta)
    elif kind == "esri-grid":
        pts = read_esri_grid(path, pixel_size, meta)
    elif kind == "hgt":
        pts = read_hgt(path, meta, pixel_size)
    else:
        pts = {"npy": read_npy, "ply": read_ply, "text": read_text, "pcd": read_pcd, "e57": read_e57}[kind](path)
    if len(pts) == 0:
        raise InputError(
            f"{path}: the file holds no points"
            + (" after the class/return filter" if kind == "las" and (classes is not None or returns != "all") else "")
        )
    meta["points_read"] = int(len(pts))
    resolve_units(meta)
    return pts, meta


# what a format's coordinates are when the file does not say: terrain formats metres, parts mm
METRE_FORMATS = {"png": "a DEM raster", "tiff": "a GeoTIFF", "esri-grid": "an ESRI grid", "hgt": "SRTM"}
METRE_FORMATS.update({"pcd": "PCD", "e57": "E57", "las": "LAS without a CRS"})
MM_FORMATS = {"text": "a text cloud", "npy": "NPY", "ply": "PLY"}
# --units: the names the writers and summaries know a unit by
UNIT_OPTIONS = {"mm": "mm", "cm": "cm", "m": "metre", "in": "in", "ft": "foot", "us-ft": "US survey foot"}


def resolve_units(meta, override=None):
    """meta's ``units`` (None: millimetres) and ``units_source``: ``override`` (--units), else what
    the file says, else its format's convention (metres for terrain formats, millimetres for parts)."""
    kind = meta.get("format")
    if override is not None:
        meta.update(units=UNIT_OPTIONS[override], units_source="--units")
    elif meta.get("units"):
        meta["units_source"] = meta.get("units_source") or "from the file"
    elif kind in METRE_FORMATS:
        meta.update(units="metre", units_source=f"assumed: {METRE_FORMATS[kind]} is metres")
    else:
        meta.update(units=None, units_source=f"assumed: {MM_FORMATS.get(kind, 'the cloud')} is millimetres")
    return meta


def file_units(path, override=None):
    """resolve_units for a file not read whole (a tiled run): its format, and a LAS header's CRS."""
    meta = {"format": sniff(path), "units": None}
    if override is None and meta["format"] == "las":
        import laspy

        from .las import las_units

        with laspy.open(path) as f:
            meta["units"] = las_units(f.header)
    return resolve_units(meta, override)
