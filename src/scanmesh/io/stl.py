"""STL output, binary by default, ASCII on request (paper 3.9).

Facets are oriented so their unit normal points up (+Z), and that normal is
written (pycam trusts stored normals; OpenCAMLib recomputes them).  A binary
header never starts with ``solid`` (OpenCAMLib would then parse the file as
ASCII)."""

from __future__ import annotations

import os

import numpy as np

from .conventions import facing_up, unit_label
from .outputs import atomic_write

STL_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def facet_normals(v):
    """Unit normals of (T, 3, 3) float32 facets, computed in float64."""
    v = v.astype(np.float64)
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1)
    length[length == 0] = 1.0
    return n / length[:, None]


def stl_facets(vertices, triangles, up=True):
    """(T, 3, 3) float32 facet corners, each facet turned so its normal points up (``up``; else as given)."""
    return vertices[facing_up(vertices, triangles) if up else triangles].astype(np.float32)


def header_text(note, units=None):
    """The 80-byte binary STL header: the cloud's unit, then the note."""
    unit = unit_label(units)
    text = (f"scanmesh STL, units {unit}. " + note).encode("ascii", "replace")[:80]
    return text.ljust(80, b" ")


def write_stl(
    path: str | os.PathLike,
    vertices: np.ndarray,
    triangles: np.ndarray,
    ascii: bool = False,
    note: str = "",
    units: str | None = None,
    up: bool = True,
) -> None:
    """Write facets (vertices (V, 3), triangles (T, 3)) as an STL file; ``up``: each facet turned to
    face +Z (a surface), else as given (a solid's outward facets)."""
    facets = stl_facets(np.asarray(vertices), np.asarray(triangles), up)
    normals = facet_normals(facets).astype(np.float32)

    def binary(fh):
        rec = np.zeros(len(facets), STL_RECORD)
        rec["normal"] = normals
        rec["v"] = facets
        fh.write(header_text(note, units))
        fh.write(np.uint32(len(facets)).tobytes())
        fh.write(rec.tobytes())

    def text(fh):
        # the name line carries what the binary header does (unit, origin), so check reads it back alike
        fh.write(b"solid " + header_text(note, units).rstrip() + b"\n")
        lines = []
        for n, f in zip(normals, facets, strict=False):
            lines.append(
                "facet normal %.7e %.7e %.7e\n  outer loop\n" % tuple(n)
                + "".join("    vertex %.9g %.9g %.9g\n" % tuple(p) for p in f)
                + "  endloop\nendfacet\n"
            )
        fh.write("".join(lines).encode("ascii"))
        fh.write(b"endsolid scanmesh\n")

    atomic_write(path, text if ascii else binary)
