"""What every mesh writer and reader agrees on: the units' short names and scale, the header line
a reader of ours reads back (unit, origin), the origin's exact text, facets turned to face +Z and
vertex normals. Its own module, so the writers and io/writers.py do not import each other."""

from __future__ import annotations

import numpy as np

METRES = {  # metres per unit, by the short names of headers and summaries
    "mm": 1e-3,
    "cm": 1e-2,
    "in": 0.0254,
    "m": 1.0,
    "ft": 0.3048,
    "US ft": 1200.0 / 3937.0,
    "kilometre": 1e3,
    "nautical mile": 1852.0,
}


SHORT_UNITS = {"metre": "m", "foot": "ft", "US survey foot": "US ft"}


def unit_label(units: str | None) -> str:
    """The short name of the cloud's unit for headers, tables and axes: mm unless the file said otherwise (SPEC)."""
    return SHORT_UNITS.get(units, units) or "mm"


def number_text(value):
    """The shortest text that reads back as the same float64 (a whole number without '.0')."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def origin_text(origin):
    return ",".join(number_text(o) for o in origin)


def header_line(fmt, unit, origin=None, note=""):
    """The line our readers read back: 'scanmesh FMT, units U. origin X,Y,Z; note'."""
    text = f"scanmesh {fmt.upper()}, units {unit}."
    if origin is not None:
        text += " origin " + origin_text(origin) + ";"
    return (text + " " + note).strip()


def facing_up(vertices, triangles):
    """The triangles turned, where need be, so each is counter-clockwise seen from +Z (judged on the
    float32 corners, as the STL writer judges them: every format holds the same triangles)."""
    v = vertices[triangles].astype(np.float32).astype(np.float64)
    nz = (v[:, 1, 0] - v[:, 0, 0]) * (v[:, 2, 1] - v[:, 0, 1]) - (v[:, 1, 1] - v[:, 0, 1]) * (v[:, 2, 0] - v[:, 0, 0])
    out = triangles.copy()
    out[nz < 0] = out[nz < 0][:, ::-1]
    return out


def vertex_normals(vertices, triangles):
    """Unit normals per vertex: the area-weighted mean of its facets' normals."""
    f = vertices[triangles]
    n = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    out = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(out, triangles[:, k], n)
    length = np.linalg.norm(out, axis=1)
    length[length == 0] = 1.0
    return out / length[:, None]
