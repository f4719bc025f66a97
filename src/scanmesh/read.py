"""Stage: read. Point clouds from XYZ/TXT/CSV/ASC, PLY, LAS/LAZ and NPY.

The format comes from the file's first bytes (PLY, LAS/LAZ and NPY carry a
magic number), else from its extension; a text file is parsed by numpy's C
reader.  Every failure is an :class:`InputError` naming the file.
"""

import os

import numpy as np

from .errors import InputError

TEXT_EXTENSIONS = {".xyz", ".txt", ".csv", ".asc", ".pts"}


def sniff(path):
    """The cloud format of ``path``: 'npy', 'ply', 'las', or 'text'."""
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
    ext = os.path.splitext(path)[1].lower()
    if ext in TEXT_EXTENSIONS or _looks_like_text(head):
        return "text"
    raise InputError(f"{path}: unknown point cloud format (expected XYZ/TXT/CSV/ASC, PLY, LAS/LAZ or NPY)")


def _looks_like_text(head):
    try:
        text = head.decode("ascii")
    except UnicodeDecodeError:
        return False
    return all(c.isprintable() or c in "\r\n\t" for c in text)


def read_cloud(path):
    """Read a point cloud file as an (N, 3) float64 array of x, y, z."""
    path = os.fspath(path)
    kind = sniff(path)
    reader = {"npy": _read_npy, "ply": _read_ply, "las": _read_las, "text": _read_text}[kind]
    pts = reader(path)
    if len(pts) == 0:
        raise InputError(f"{path}: the file holds no points")
    return pts


def _read_npy(path):
    try:
        a = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError/EOFError/OSError for damaged files
        raise InputError(f"{path}: unreadable NPY file ({exc})") from None
    if a.dtype.names:
        try:
            a = np.column_stack([a[n] for n in ("x", "y", "z")])
        except (KeyError, ValueError):
            raise InputError(f"{path}: NPY record array needs fields x, y, z") from None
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


def _read_las(path):
    import laspy

    try:
        las = laspy.read(path)
        pts = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)]).astype(np.float64)
    except Exception as exc:  # laspy raises LaspyException and others for damaged files
        raise InputError(f"{path}: unreadable LAS/LAZ file ({exc})") from None
    return pts


def _text_layout(path):
    """(rows to skip, delimiter) from the first lines of a text cloud."""
    skip = 0
    with open(path, "rb") as fh:
        for raw in fh:
            try:
                line = raw.decode("utf-8").strip()
            except UnicodeDecodeError:
                raise InputError(f"{path}: not a text point cloud (binary data on line {skip + 1})") from None
            if not line or line.startswith("#") or line.startswith("//"):
                skip += 1
                continue
            delim = "," if "," in line else (";" if ";" in line else None)
            fields = line.split(delim)
            try:
                if len(fields) < 3:
                    raise ValueError
                [float(f) for f in fields[:3]]
            except ValueError:
                return skip + 1, delim  # a header line
            return skip, delim
    return skip, None


def _read_text(path):
    skip, delim = _text_layout(path)
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty body is reported below, not as a warning
            a = np.loadtxt(path, delimiter=delim, skiprows=skip, usecols=(0, 1, 2), comments=("#", "//"), ndmin=2)
    except (ValueError, IndexError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else "unparsable"
        raise InputError(f"{path}: not a numeric x y z table ({msg})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text point cloud (binary data)") from None
    return np.ascontiguousarray(a, dtype=np.float64)
