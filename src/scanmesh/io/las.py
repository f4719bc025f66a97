"""LAS and LAZ point clouds, chunk by chunk.

laspy reads the file's records a chunk at a time (a LAZ file's chunks are
decompressed on every core by lazrs); one compiled kernel turns each chunk's
integer X, Y, Z into coordinates (``X * scale + offset``, the double laspy's
own scaling makes) written straight to their place in the output, so the
records never sit in memory whole and no scaled copy is made per field.
"""

import os
import re

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import LAS_CHUNK_POINTS, LAZ_MAX_POINTS_PER_BYTE
from ..errors import InputError

LINEAR_UNITS = {9001: "metre", 9002: "foot", 9003: "US survey foot", 9030: "nautical mile", 9036: "kilometre"}


def las_units(header):
    """The linear unit of a LAS file's coordinate system, from its GeoTIFF keys or WKT (None if unknown)."""
    for vlr in header.vlrs:
        for key in getattr(vlr, "geo_keys", []) or []:
            if key.id == 3076 and key.value_offset in LINEAR_UNITS:  # ProjLinearUnitsGeoKey
                return LINEAR_UNITS[key.value_offset]
            if key.id == 3072 and (32601 <= key.value_offset <= 32660 or 32701 <= key.value_offset <= 32760):
                return "metre"  # a WGS 84 UTM zone
    for vlr in header.vlrs:
        wkt = getattr(vlr, "string", None)
        if isinstance(wkt, bytes):
            wkt = wkt.decode("ascii", "replace")
        if wkt:
            units = re.findall(r'UNIT\["([^"]+)"', wkt)
            if units:
                unit = units[len(units) - 1]
                return {"meter": "metre", "feet": "foot", "us_survey_foot": "US survey foot"}.get(unit.lower(), unit)
    return None


@cython.ccall
def scale_into(
    ix: cython.const[cython.int][:],
    iy: cython.const[cython.int][:],
    iz: cython.const[cython.int][:],
    scales: cython.double[::1],
    offsets: cython.double[::1],
    out: cython.double[:, ::1],
) -> cython.void:
    """out[i] = (ix[i], iy[i], iz[i]) * scales + offsets: the records' integer coordinates as doubles."""
    sx, sy, sz = scales[0], scales[1], scales[2]
    ox, oy, oz = offsets[0], offsets[1], offsets[2]
    i: cython.Py_ssize_t
    for i in prange(ix.shape[0], nogil=True, schedule="static"):
        out[i, 0] = ix[i] * sx + ox
        out[i, 1] = iy[i] * sy + oy
        out[i, 2] = iz[i] * sz + oz


def _keep(p, classes, returns):
    """The records of chunk ``p`` the class and return filters keep (None: all of them)."""
    keep = None
    if classes is not None:
        keep = np.isin(np.asarray(p.classification), np.asarray(list(classes)))
    if returns != "all":
        rn = np.asarray(p.return_number)
        first_last = rn == 1 if returns == "first" else rn == np.asarray(p.number_of_returns)
        keep = first_last if keep is None else keep & first_last
    return keep


def _too_many(path, announced):
    return InputError(f"{path}: unreadable LAS/LAZ file (more points than the header's {announced:,})")


def las_chunks(path, size=LAS_CHUNK_POINTS, classes=None, returns="all", into=None):
    """A LAS/LAZ file's kept points as (m, 3) float64 arrays of about ``size`` points, in file order,
    then (points in the file, units). With ``into``, each chunk's rows are written to into's next
    rows (a view of them yielded), and more rows than it holds raise InputError."""
    import laspy

    try:
        with laspy.open(path) as f:
            units = las_units(f.header)
            scales = np.asarray(f.header.scales, np.float64)
            offsets = np.asarray(f.header.offsets, np.float64)
            if not (np.all(np.isfinite(scales)) and np.all(scales != 0) and np.all(np.isfinite(offsets))):
                raise InputError(
                    f"{path}: its header's scale factors {tuple(scales.tolist())} and offsets "
                    f"{tuple(offsets.tolist())} must be finite, the scales non-zero: no coordinate can be read"
                )
            n = k = 0
            for p in f.chunk_iterator(size):
                n += len(p)
                keep = _keep(p, classes, returns)
                arr = p.array
                ix, iy, iz = arr["X"], arr["Y"], arr["Z"]
                if keep is not None:
                    ix, iy, iz = ix[keep], iy[keep], iz[keep]
                if into is None:
                    xyz = np.empty((len(ix), 3))
                elif k + len(ix) > len(into):
                    raise _too_many(path, len(into))
                else:
                    xyz = into[k : k + len(ix)]
                scale_into(ix, iy, iz, scales, offsets, xyz)
                k += len(xyz)
                yield xyz
    except InputError:
        raise
    except Exception as exc:  # laspy raises LaspyException and others for damaged files
        raise InputError(f"{path}: unreadable LAS/LAZ file ({exc})") from None
    return n, units


def _most_points(header, size):
    """The most points the file's bytes can hold: its records' room for LAS; for LAZ,
    LAZ_MAX_POINTS_PER_BYTE a byte (no compressor does better)."""
    room = max(0, size - int(header.offset_to_point_data))
    if header.are_points_compressed:
        return room * LAZ_MAX_POINTS_PER_BYTE
    return room // int(header.point_format.size)


def read_las(path, classes=None, returns="all", meta=None):
    """The kept points, filled chunk by chunk into one array: the file's records never sit in
    memory whole (a whole read held about 4x the cloud at its peak, and decompressed on one core)."""
    import laspy

    try:
        with laspy.open(path) as f:
            announced = int(f.header.point_count)
            holds = _most_points(f.header, os.path.getsize(path))
    except Exception as exc:
        raise InputError(f"{path}: unreadable LAS/LAZ file ({exc})") from None
    if announced > holds:  # before an array of the header's size is made
        raise InputError(
            f"{path}: the header claims {announced:,} points, more than the file holds ({holds:,} at most)"
        )
    pts = np.empty((announced, 3))
    k = 0
    it = las_chunks(path, LAS_CHUNK_POINTS, classes, returns, into=pts)
    while True:
        try:
            k += len(next(it))
        except StopIteration as stop:
            n, units = stop.value
            break
    if meta is not None:
        meta.update(units=units, points_in_file=int(n), points_filtered_out=int(n - k))
    return pts[:k]
