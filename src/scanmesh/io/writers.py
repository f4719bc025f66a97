"""The mesh writers, by format: the format from ``-o``'s extension (or ``--format``), and what every
writer shares (the unit's names and scale, the header line a reader of ours reads back).

Coordinates: the float32 formats (STL, glTF, 3MF) hold the vertices relative to the local origin
(float32 would lose the digits of UTM-sized coordinates) and state the origin (STL: its header;
glTF: the node's translation; 3MF: metadata); OBJ, PLY (doubles) and LandXML hold the cloud's own
coordinates in full."""

from __future__ import annotations

import os

import numpy as np

from ..errors import ParameterError
from .conventions import facing_up, header_line, origin_text, unit_label

FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".glb": "glb", ".3mf": "3mf", ".xml": "landxml"}
"""Output formats by file extension."""


def format_of(path, fmt=None):
    """The format to write ``path`` in: ``fmt`` when given, else its extension's (none: STL; an
    unknown one is refused)."""
    if fmt is not None:
        if fmt not in FORMATS.values():
            raise ParameterError(f"--format must be one of {', '.join(sorted(set(FORMATS.values())))}, got {fmt!r}")
        ext = os.path.splitext(os.fspath(path))[1].lower()
        if ext in FORMATS and FORMATS[ext] != fmt:  # a client opens by extension: a glb named .stl opens as neither
            says = f"its extension says {FORMATS[ext]}, --format says {fmt}"
            raise ParameterError(f"{path}: {says}: name it *{_ext_of(fmt)}")
        return fmt
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if not ext:
        return "stl"
    if ext not in FORMATS:
        known = ", ".join(FORMATS)
        raise ParameterError(f"cannot tell the format of {path} from its extension (use {known} or --format)")
    return FORMATS[ext]


def _ext_of(fmt):
    return next(e for e, f in FORMATS.items() if f == fmt)


def output_format(path, fmt=None, ascii=False, solid=False):
    """``format_of``, and --ascii refused for any format but STL, --solid for LandXML (a TIN surface:
    walls and base would be faces of no plan area): the CLI asks before reading, the API before
    writing."""
    fmt = format_of(path, fmt)
    if ascii and fmt != "stl":
        raise ParameterError(f"--ascii is for STL only, not {fmt}")
    if solid and fmt == "landxml":
        raise ParameterError(
            f"{path}: LandXML holds a TIN surface, not a solid: write the solid as .stl, .3mf, .obj, .ply or "
            ".glb, or leave out --solid"
        )
    return fmt


def stl_origin_fits(origin, units=None):
    """Refuse an origin whose text does not fit the STL's 80-byte header whole (cut, it would read
    back as another number)."""
    head = f"scanmesh STL, units {unit_label(units)}. origin {origin_text(origin)};"
    if len(head) > 80:
        raise ParameterError(
            f"the origin {origin_text(origin)} does not fit an STL's 80-byte header ({len(head)} characters "
            "with its unit): give --origin with fewer digits, or write another format"
        )


def write_mesh(path, fmt, vertices, triangles, origin, units=None, note="", ascii=False, up=True):
    """Write the mesh (``vertices`` relative to ``origin``, float32-exact) in format ``fmt``; ``units``
    the cloud's (None: mm). ``up``: each facet turned to face +Z (a surface); False keeps the given
    order (a solid, outward)."""
    unit = unit_label(units)
    vertices = np.asarray(vertices, np.float64)
    triangles = np.asarray(triangles, np.int64)
    if up:
        triangles = facing_up(vertices, triangles)
    if fmt == "stl":
        from .stl import write_stl

        # the origin goes first: the header holds 80 characters and check reads it back
        stl_origin_fits(origin, units)
        stl_note = "origin %s; %s" % (origin_text(origin), note)
        return write_stl(path, vertices, triangles, ascii=ascii, note=stl_note, units=units, up=False)
    if fmt == "obj":  # relative to the origin, as the STL: a float32 reader keeps every digit
        from .obj import write_obj

        return write_obj(path, vertices, triangles, header_line("obj", unit, origin, note))
    if fmt == "ply":
        from .ply import write_ply_mesh

        return write_ply_mesh(path, vertices, triangles, header_line("ply", unit, origin, note))
    if fmt == "glb":
        from .glb import write_glb

        return write_glb(path, vertices, triangles, origin, unit, note, creased_solid=not up)
    if fmt == "3mf":
        from .threemf import write_3mf

        return write_3mf(path, vertices, triangles, origin, unit, note)
    if fmt == "landxml":  # civil CAD takes the real frame; the frame the heights were rounded in, stated
        from .landxml import write_landxml

        absolute = vertices + np.asarray(origin, np.float64)
        frame = "float32 frame " + origin_text(origin) + "; "
        return write_landxml(path, absolute, triangles, unit, frame + note)
    raise ParameterError(f"unknown format {fmt!r}")
