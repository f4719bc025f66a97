"""Reading triangle meshes (STL binary/ASCII, PLY, OBJ, glTF binary, 3MF, LandXML TIN) and the unit
and local origin a scanmesh file states (its header line, io/writers.header_line).

The referee, ``render`` and ``toolpath`` read meshes through here; the cloud
readers are behind ``load``.
"""

from __future__ import annotations

import os
import re
from typing import NamedTuple

import numpy as np

from ..core.tolerances import MESH_COORD_MAX
from ..errors import InputError


def read_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None, str]:
    """Read a triangle mesh as (facets (T, 3, 3) float64, stored normals (T, 3) or None, header text)."""
    path = os.fspath(path)
    facets, normals, header = _read_any_mesh(path)
    if len(facets) == 0:
        raise InputError(f"{path}: the mesh has no facets")
    return facets, normals, header


def _read_any_mesh(path):
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    if os.path.isdir(path):
        raise InputError(f"{path}: is a folder, not a mesh file")
    with open(path, "rb") as fh:
        data = fh.read()
    if not data:
        raise InputError(f"{path}: the file is empty")
    ext = os.path.splitext(path)[1].lower()
    if data[:3] == b"ply":
        return _read_ply_mesh(path)
    if ext == ".obj":
        return _read_obj(path, data), None, _first_comment(data)
    if data[:4] == b"glTF":
        from .conventions import header_line
        from .glb import read_glb

        facets, origin, unit = read_glb(path)
        return facets, None, header_line("glb", unit or "m", origin)
    if data[:2] == b"PK" and ext == ".3mf":
        from .threemf import read_3mf

        facets, header, unit = read_3mf(path)
        if header_unit(header):  # the model's unit attribute is what every 3MF client reads: it wins
            m = _UNIT_RE.match(header)
            return facets, None, header[: m.start(1)] + unit + header[m.end(1) :]
        return facets, None, f"scanmesh 3MF, units {unit}. {header}"
    if _is_landxml(data):
        from .landxml import read_landxml

        facets, header, unit = read_landxml(path)
        return (
            facets,
            None,
            header if header_unit(header) or unit is None else f"scanmesh LANDXML, units {unit}. {header}",
        )
    ascii_like = data.lstrip()[:5].lower() == b"solid" and b"endfacet" in data[:4096].lower()
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        # exactly its records, or (not ASCII) its records then padding some writers add
        if len(data) == 84 + 50 * n or (len(data) > 84 + 50 * n and not ascii_like):
            rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), n, 84)
            return rec["v"].astype(np.float64), rec["n"].astype(np.float64), data[:80].decode("ascii", "replace")
    if data.lstrip()[:5].lower() == b"solid":
        return _read_ascii_stl(path, data)
    raise InputError(f"{path}: not a readable mesh (binary STL of wrong length, or unknown format)")


_FLOAT = rb"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"


def _read_ascii_stl(path, raw):
    data = raw.lower()  # keywords may be upper case (SOLID, FACET NORMAL, VERTEX); 1E-3 reads as 1e-3
    verts = re.findall(rb"vertex\s+" + _FLOAT + rb"\s+" + _FLOAT + rb"\s+" + _FLOAT, data)
    norms = re.findall(rb"facet\s+normal\s+" + _FLOAT + rb"\s+" + _FLOAT + rb"\s+" + _FLOAT, data)
    nfacet = data.count(b"endfacet")
    if nfacet == 0 or len(verts) != 3 * nfacet or len(norms) != nfacet or b"endsolid" not in data:
        raise InputError(f"{path}: truncated or malformed ASCII STL")
    v = np.array(verts, dtype=np.float64).reshape(-1, 3, 3)
    n = np.array(norms, dtype=np.float64).reshape(-1, 3)
    return v, n, raw.split(b"\n", 1)[0].decode("ascii", "replace")


def _read_ply_mesh(path):
    import plyfile

    from .ply import check_counts

    check_counts(path)
    try:
        ply = plyfile.PlyData.read(path)
        vert = ply["vertex"]
        xyz = np.column_stack([np.asarray(vert[c], dtype=np.float64) for c in ("x", "y", "z")])
        faces = ply["face"].data
        name = faces.dtype.names[0]
        tri = np.array([list(f) for f in faces[name]])
    except Exception as exc:
        raise InputError(f"{path}: unreadable PLY mesh ({exc})") from None
    if tri.ndim != 2 or tri.shape[1] != 3:
        raise InputError(f"{path}: PLY mesh faces must be triangles")
    if tri.size and (tri.min() < 0 or tri.max() >= len(xyz)):
        raise InputError(f"{path}: a face of the PLY mesh names a vertex it does not have")
    return xyz[tri], None, (ply.comments or [""])[0]


def _is_landxml(data):
    """An XML file whose root is LandXML: UTF-8 (with or without a byte-order mark) or UTF-16."""
    head = data[:2000]
    if head[:2] in (b"\xff\xfe", b"\xfe\xff"):
        head = head.decode("utf-16", "replace").encode("utf-8")
    head = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    return head[:1] == b"<" and b"LandXML" in head


def _first_comment(data):
    """The text of a file's first line when it is a '#' comment (our OBJ's header), else ''."""
    line = data.split(b"\n", 1)[0].decode("utf-8", "replace").strip()
    return line[1:].strip() if line.startswith("#") else ""


def _read_obj(path, data):
    """Vertices and faces of a Wavefront OBJ; polygons fan-triangulated.

    A negative index counts back from the vertices read so far (OBJ's rule),
    so it is resolved when its face is read, not at the end.
    """
    v = []
    f = []
    for number, line in enumerate(data.decode("utf-8", "replace").splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        try:
            if parts[0] == "v":
                if len(parts) < 4:
                    raise InputError(f"{path}: line {number}: a vertex needs x, y and z")
                v.append([float(p) for p in parts[1:4]])
            elif parts[0] == "f":
                idx = [int(p.split("/")[0]) for p in parts[1:]]
                idx = [i - 1 if i > 0 else len(v) + i for i in idx]
                if len(idx) < 3 or any(not 0 <= i < len(v) for i in idx):
                    raise InputError(f"{path}: line {number}: a face needs 3 or more indices of vertices read so far")
                for k in range(1, len(idx) - 1):
                    f.append([idx[0], idx[k], idx[k + 1]])
        except ValueError:
            raise InputError(f"{path}: line {number}: unreadable OBJ line") from None
    if not v:
        raise InputError(f"{path}: unreadable OBJ mesh (no vertices)")
    return np.array(v, dtype=np.float64)[np.array(f, dtype=np.int64).reshape(-1, 3)]


_ORIGIN_RE = re.compile(r"origin\s+([^,;\s]+),([^,;\s]+),([^,;\s]+)")
_FRAME_RE = re.compile(r"float32 frame\s+([^,;\s]+),([^,;\s]+),([^,;\s]+)")

_UNIT_RE = re.compile(r"^(?:solid )?scanmesh \w+, units ([^.]+)\.")


def header_unit(header: str) -> str | None:
    """The unit a scanmesh file's header states ("mm", "ft", ...), or None."""
    m = _UNIT_RE.match((header or "").strip())
    return m.group(1) if m else None


def unit_factor(mesh_unit, cloud_unit):
    """What a mesh's coordinates are multiplied by to be in the cloud's unit (1 when either is not
    known, or they are one unit)."""
    from .conventions import METRES

    if mesh_unit is None or cloud_unit is None or mesh_unit == cloud_unit:
        return 1.0
    if mesh_unit not in METRES or cloud_unit not in METRES:
        return 1.0
    return METRES[mesh_unit] / METRES[cloud_unit]


class MeshFile(NamedTuple):
    """A mesh as its file holds it: facets in the file's own frame, and what its header states."""

    facets: np.ndarray  # (T, 3, 3), relative to ``origin``
    normals: np.ndarray | None
    origin: tuple  # the header's local origin, or the one given
    unit: str | None  # the header's unit, None when it states none
    frame: tuple  # what its coordinates were rounded to float32 relative to: the origin, or as stated


def open_mesh(mesh_path: str | os.PathLike, origin: tuple | None = None, finite: bool = False) -> MeshFile:
    """Read a mesh file once: facets, stored normals, local origin (``origin`` overrides the header's),
    unit. ``finite``: refuse a mesh with a NaN or infinite corner (render and toolpath cannot draw or
    cut one; check measures it as invalid)."""
    facets, normals, header = read_mesh(mesh_path)
    if finite and not np.isfinite(facets).all():
        bad = int((~np.isfinite(facets).all(axis=(1, 2))).sum())
        raise InputError(f"{mesh_path}: {bad} facet(s) have a NaN or infinite corner; the mesh cannot be used")
    if origin is None:
        m = _ORIGIN_RE.search(header or "")
        try:
            origin = tuple(float(g) for g in m.groups()) if m else (0.0, 0.0, 0.0)
        except ValueError:
            raise InputError(
                f"{mesh_path}: the header's origin {m.group(0)!r} is not three numbers; give --origin X,Y,Z"
            ) from None
        if not np.all(np.isfinite(origin)):
            raise InputError(f"{mesh_path}: the header's origin {m.group(0)!r} is not finite; give --origin X,Y,Z")
    finite_corners = facets[np.isfinite(facets)]  # a NaN facet is check's to call invalid
    reach = (float(np.abs(finite_corners).max()) if finite_corners.size else 0.0) + float(np.max(np.abs(origin)))
    if reach > MESH_COORD_MAX:  # past any frame on Earth: every later sum would overflow
        raise InputError(
            f"{mesh_path}: the mesh reaches {reach:.3g} with its origin, past {MESH_COORD_MAX:g}, no frame on "
            "Earth: if its origin is wrong, give --origin X,Y,Z"
        )
    m = _FRAME_RE.search(header or "")
    try:
        frame = tuple(float(g) for g in m.groups()) if m else tuple(origin)
    except ValueError:
        frame = tuple(origin)
    return MeshFile(facets, normals, tuple(origin), header_unit(header), frame)


def mesh_with_origin(mesh_path: str | os.PathLike, origin: tuple | None = None, with_normals: bool = False) -> tuple:
    """Facets of a mesh file in the cloud's frame: its stored origin (or ``origin``) added back."""
    m = open_mesh(mesh_path, origin)
    if with_normals:
        return m.facets, m.normals, m.origin
    return m.facets + np.asarray(m.origin, dtype=np.float64), m.origin
