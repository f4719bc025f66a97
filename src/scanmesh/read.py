"""Stage: read. Point clouds from XYZ/TXT/CSV/ASC, PLY, LAS/LAZ, NPY, PCD,
E57 and DEM rasters (grey or Terrain-RGB PNG, GeoTIFF).

The format comes from the file's first bytes (all but text carry a magic
number), else from its extension; a text file is parsed by numpy's C reader.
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

from .errors import InputError, require_extra

TEXT_EXTENSIONS = {".xyz", ".txt", ".csv", ".asc", ".pts"}


def sniff(path):
    """The cloud format of ``path``: 'npy', 'ply', 'las', 'pcd', 'e57', 'png', 'tiff' or 'text'."""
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
    first = head.lstrip().split(b"\n", 1)[0]
    if first.startswith(b"# .PCD") or first.startswith(b"VERSION") or os.path.splitext(path)[1].lower() == ".pcd":
        return "pcd"
    ext = os.path.splitext(path)[1].lower()
    if ext in TEXT_EXTENSIONS or _looks_like_text(head):
        return "text"
    raise InputError(
        f"{path}: unknown point cloud format (expected XYZ/TXT/CSV/ASC, PLY, LAS/LAZ, NPY, PCD, E57, PNG or GeoTIFF)"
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
        from .read_las import read_las  # numba: loaded only for LAS/LAZ

        pts = read_las(path, classes, returns, meta)
    elif kind in ("png", "tiff"):
        pts = _read_raster(path, kind, dem_encoding, pixel_size, meta)
    else:
        pts = {"npy": _read_npy, "ply": _read_ply, "text": _read_text, "pcd": _read_pcd, "e57": _read_e57}[kind](path)
    if len(pts) == 0:
        raise InputError(
            f"{path}: the file holds no points"
            + (" after the class/return filter" if kind == "las" and (classes is not None or returns != "all") else "")
        )
    meta["points_read"] = int(len(pts))
    return pts, meta


def _read_npy(path):
    """An .npy file's points. A float64 (N, 3) C-ordered file is mapped, not copied: its pages come
    from the file as the stages first read them (the 334 MB `first` file: a 0.14-0.22 s read
    gone, and the bounds pass over the mapping as fast as over memory); the cloud is only read."""
    try:
        a = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError/EOFError/OSError for damaged files
        raise InputError(f"{path}: unreadable NPY file ({exc})") from None
    if a.dtype.names:
        try:
            a = np.column_stack([a[n] for n in ("x", "y", "z")])
        except (KeyError, ValueError):
            raise InputError(f"{path}: NPY record array needs fields x, y, z") from None
    if np.iscomplexobj(a):
        raise InputError(f"{path}: NPY array holds complex numbers; a cloud is real x, y, z")
    if a.ndim == 2 and a.shape[0] == 3 and a.shape[1] > 3:
        raise InputError(f"{path}: NPY array is (3, {a.shape[1]}): points must be rows; save its transpose")
    if a.ndim != 2 or a.shape[1] < 3 or not np.issubdtype(a.dtype, np.number):
        raise InputError(f"{path}: NPY array must be numeric (N, 3), got {a.dtype} {a.shape}")
    return np.ascontiguousarray(a[:, :3], dtype=np.float64)


def _read_ply(path):
    import plyfile

    try:
        ply = plyfile.PlyData.read(path)
        vert = ply["vertex"]
        pts = np.column_stack([np.asarray(vert[c], dtype=np.float64) for c in ("x", "y", "z")])
    except KeyError:
        raise InputError(f"{path}: PLY file has no vertex element with x, y, z") from None
    except Exception as exc:  # plyfile raises several types for truncated/garbled files
        raise InputError(f"{path}: unreadable PLY file ({exc})") from None
    return pts


def _read_pcd(path):
    PointCloud = require_extra("pypcd4", "pcd", "reading PCD").PointCloud

    try:
        pc = PointCloud.from_path(path)
        if not all(f in pc.fields for f in ("x", "y", "z")):
            raise InputError(f"{path}: PCD file has no x, y, z fields (it has {', '.join(pc.fields)})")
        pts = np.asarray(pc.numpy(("x", "y", "z")), dtype=np.float64)
    except InputError:
        raise
    except Exception as exc:  # pypcd4 raises several types for truncated/garbled files
        raise InputError(f"{path}: unreadable PCD file ({type(exc).__name__}: {exc})") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{path}: unreadable PCD file (bad point layout)")
    return pts


def _read_e57(path):
    pye57 = require_extra("pye57", "e57", "reading E57")

    try:
        e57 = pye57.E57(path)
        parts = []
        for i in range(e57.scan_count):
            scan = e57.read_scan(i, ignore_missing_fields=True, transform=True)
            parts.append(np.column_stack([scan["cartesianX"], scan["cartesianY"], scan["cartesianZ"]]))
        pts = np.concatenate(parts).astype(np.float64) if parts else np.empty((0, 3))
    except Exception as exc:  # libE57 raises its own exception types
        raise InputError(f"{path}: unreadable E57 file ({exc})") from None
    return pts


def _read_raster(path, kind, encoding, pixel_size, meta):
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
    jj, ii = np.mgrid[0:ny, 0:nx]
    pts = np.column_stack([(ii.ravel() + 0.5) * sx, (ny - 0.5 - jj.ravel()) * sy, z.ravel()])
    keep = np.isfinite(pts[:, 2]) if nodata is None else (pts[:, 2] != nodata) & np.isfinite(pts[:, 2])
    meta.update(dem_encoding=encoding, pixel_size=[sx, sy], raster_shape=[int(ny), int(nx)])
    meta.update(nodata=nodata, nodata_pixels=int((~keep).sum()))
    return pts[keep]


RASTER_MAX_PIXELS = 60_000_000  # a point per pixel: 60 M points is a few GB of mesher memory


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


def _text_layout(path):
    """(rows to skip, delimiter, the x, y, z columns) from the first lines of a text cloud.

    A first line that is not numbers is a header; when it names columns x,
    y and z (any case, quoted or not) those columns are read, else the first
    three.  A UTF-8 byte-order mark is not part of the first value.
    """
    skip = 0
    with open(path, "rb") as fh:
        for raw in fh:
            try:
                line = raw.decode("utf-8-sig" if skip == 0 else "utf-8").strip()
            except UnicodeDecodeError:
                raise InputError(f"{path}: not a text point cloud (binary data on line {skip + 1})") from None
            if not line or line.startswith("#") or line.startswith("//"):
                skip += 1
                continue
            delim = "," if "," in line else (";" if ";" in line else None)
            fields = [f.strip().strip("\"'").lower() for f in line.split(delim)]
            try:
                if len(fields) < 3:
                    raise ValueError
                [float(f) for f in fields[:3]]
            except ValueError:
                return skip + 1, delim, _named_columns(path, fields)  # a header line
            return skip, delim, (0, 1, 2)
    return skip, None, (0, 1, 2)


def _named_columns(path, names):
    """The indices of x, y and z in a header's names; the first three columns when it names none."""
    if not {"x", "y", "z"} & set(names):
        return (0, 1, 2)
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise InputError(f"{path}: the header names columns but not {', '.join(missing)}")
    return tuple(names.index(c) for c in ("x", "y", "z"))


def _read_text(path):
    skip, delim, cols = _text_layout(path)
    from .read_text import parse

    fast = parse(path, skip, delim, cols)  # None: loadtxt reads it (and says what is wrong)
    if fast is not None and len(fast):
        return fast
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty body is reported below, not as a warning
            a = np.loadtxt(
                path,
                delimiter=delim,
                skiprows=skip,
                usecols=cols,
                comments=("#", "//"),
                ndmin=2,
                encoding="utf-8-sig",
            )
    except (ValueError, IndexError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else "unparsable"
        raise InputError(f"{path}: not a numeric x y z table ({msg})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text point cloud (binary data)") from None
    return np.ascontiguousarray(a, dtype=np.float64)
