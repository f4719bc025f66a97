"""PLY by plyfile: clouds read (ASCII or binary), meshes written (binary little-endian, double
coordinates in the cloud's own frame, the unit in a comment)."""

from __future__ import annotations

import os

import numpy as np

from ..errors import InputError
from .outputs import atomic_write

_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2}
_SIZES.update({"int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8})


def check_counts(path):
    """Refuse a PLY whose header promises more elements than its bytes can hold (before anything is
    allocated for them), or, in ASCII, other rows than it has."""
    with open(path, "rb") as fh:
        head = fh.read(65536)
    end = head.find(b"end_header")
    if end < 0:
        return  # plyfile says what is wrong
    start = head.find(b"\n", end) + 1 or len(head)
    fmt, elements = "ascii", []  # (name, count, least bytes a record takes)
    for line in head[:end].decode("ascii", "replace").splitlines():
        w = line.split()
        if w[:1] == ["format"] and len(w) > 1:
            fmt = w[1]
        elif w[:1] == ["element"] and len(w) == 3 and w[2].isdigit():
            elements.append([w[1], int(w[2]), 0])
        elif w[:1] == ["property"] and elements and len(w) >= 3:
            # a list holds at least its count; an ASCII value at least a digit and a space
            elements[-1][2] += 2 if fmt == "ascii" else _SIZES.get(w[2], 1)
    need = sum(n * max(per, 1) for _, n, per in elements)
    size = os.path.getsize(path) - start
    if need > size:
        raise InputError(f"{path}: the PLY header promises {need:,} bytes of elements, the file holds {size:,}")
    if fmt == "ascii":
        with open(path, "rb") as fh:
            fh.seek(start)
            rows = sum(1 for line in fh if line.strip())
        promised = sum(n for _, n, _ in elements)
        if rows != promised:
            raise InputError(f"{path}: the PLY header promises {promised:,} rows, the file holds {rows:,}")


def read_ply(path):
    import plyfile

    check_counts(path)
    try:
        ply = plyfile.PlyData.read(path)
        vert = ply["vertex"]
        pts = np.column_stack([np.asarray(vert[c], dtype=np.float64) for c in ("x", "y", "z")])
    except KeyError:
        raise InputError(f"{path}: PLY file has no vertex element with x, y, z") from None
    except Exception as exc:  # plyfile raises several types for truncated/garbled files
        raise InputError(f"{path}: unreadable PLY file ({exc})") from None
    return pts


def write_ply_mesh(path, vertices, triangles, header):
    """Write vertices (V, 3) as doubles and triangles (T, 3) as a binary little-endian PLY mesh."""
    import plyfile

    vert = np.empty(len(vertices), [("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    vert["x"], vert["y"], vert["z"] = vertices[:, 0], vertices[:, 1], vertices[:, 2]
    face = np.empty(len(triangles), [("vertex_indices", "<u4", (3,))])
    face["vertex_indices"] = triangles
    ply = plyfile.PlyData(
        [
            plyfile.PlyElement.describe(vert, "vertex"),
            plyfile.PlyElement.describe(face, "face", len_types={"vertex_indices": "u1"}),
        ],
        text=False,
        byte_order="<",
        comments=[header],
    )
    atomic_write(path, ply.write)
