"""3MF (the printing format) by lib3mf: one mesh object, its vertices relative to the local origin
(a slicer places the part on its bed anyway), the model's ``unit`` from the cloud's, the origin and
unit in the model's Description. Read back without lib3mf (the zip's XML) by ``read_3mf``."""

from __future__ import annotations

import ctypes
import re
import zipfile
from xml.etree import ElementTree

import numpy as np

from ..core.tolerances import THREEMF_MAX_MODEL_BYTES, THREEMF_MAX_RATIO
from ..errors import InputError
from .conventions import METRES, header_line
from .outputs import atomic_write

# 3MF's units by our unit label; a unit 3MF has not (kilometre, nautical mile) is written in metres
UNITS_3MF = {"mm": "MilliMeter", "cm": "CentiMeter", "in": "Inch", "m": "Meter", "ft": "Foot", "US ft": "Foot"}
NAMES_3MF = {"micron": 1e-6, "millimeter": 1e-3, "centimeter": 1e-2, "inch": 0.0254, "foot": 0.3048, "meter": 1.0}


def write_3mf(path, vertices, triangles, origin, unit, note=""):
    """Write vertices (V, 3) relative to ``origin`` and triangles (T, 3) as a .3mf file."""
    import lib3mf

    scale = 1.0
    if unit not in UNITS_3MF:
        scale, unit = METRES.get(unit, 1.0), "m"
        origin = [o * scale for o in origin]
        note = f"coordinates converted to metres; {note}"
    wrapper = lib3mf.get_wrapper()
    model = wrapper.CreateModel()
    model.SetUnit(getattr(lib3mf.ModelUnit, UNITS_3MF[unit]))
    mesh = model.AddMeshObject()
    mesh.SetName("scanmesh")
    pos = np.ascontiguousarray(vertices * scale, np.float32)
    idx = np.ascontiguousarray(triangles, np.uint32)
    pbuf = (lib3mf.Position * len(pos)).from_buffer_copy(pos.tobytes())
    tbuf = (lib3mf.Triangle * len(idx)).from_buffer_copy(idx.tobytes())
    lib = wrapper.lib
    wrapper.checkError(
        mesh,
        lib.lib3mf_meshobject_setgeometry(
            mesh._handle, ctypes.c_uint64(len(pos)), pbuf, ctypes.c_uint64(len(idx)), tbuf
        ),
    )
    group = model.GetMetaDataGroup()
    group.AddMetaData("", "Title", "scanmesh mesh", "string", False)
    group.AddMetaData("", "Description", header_line("3mf", unit, origin, note), "string", False)
    group.AddMetaData("", "Application", "scanmesh", "string", False)
    model.AddBuildItem(mesh, wrapper.GetIdentityTransform())
    data = exact_vertices(bytes(model.QueryWriter("3mf").WriteToBuffer()), pos)
    atomic_write(path, lambda fh: fh.write(data))


def exact_vertices(data, pos):
    """The 3MF package ``data`` with its model's vertices written so each reads back as the float32
    it is (nine significant digits): lib3mf writes them at a fixed number of decimals through a
    float32 product, which moves a coordinate by up to a few float32 steps (4e-6 at 90 mm), and
    with it an outline edge off the points it held."""
    import io

    src = zipfile.ZipFile(io.BytesIO(data))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            body = src.read(item)
            if item.filename.lower().endswith(".model"):
                text = body.decode("utf-8")
                a, b = text.index("<vertices>") + len("<vertices>"), text.index("</vertices>")
                rows = "".join(f'<vertex x="{x:.9g}" y="{y:.9g}" z="{z:.9g}" />' for x, y, z in pos.tolist())
                body = (text[:a] + rows + text[b:]).encode("utf-8")
            dst.writestr(item, body)
    return out.getvalue()


def _placed(path, root, ns, mesh, v):
    """The vertices where the build item of their object puts them (its 3 x 4 transform, 3MF's
    row-vector convention), as they are when it has none."""
    owner = next((o for o in root.iter(f"{ns}object") if o.find(f"{ns}mesh") is mesh), None)
    item = None
    if owner is not None:
        item = next((i for i in root.iter(f"{ns}item") if i.get("objectid") == owner.get("id")), None)
    text = item.get("transform") if item is not None else None
    if not text:
        return v
    try:
        m = np.array([float(c) for c in text.split()], np.float64).reshape(4, 3)
    except ValueError:
        raise InputError(f"{path}: the 3MF build item's transform is not 12 numbers") from None
    if not np.all(np.isfinite(m)):
        raise InputError(f"{path}: the 3MF build item's transform is not finite")
    if np.array_equal(m, np.vstack([np.eye(3), np.zeros(3)])):
        return v
    return v @ m[:3] + m[3]


def _not_a_bomb(path, info):
    """Refuse a model part that unpacks past THREEMF_MAX_MODEL_BYTES, or past a sixteenth of that
    at a ratio no XML of numbers reaches (a zip bomb), before it is unpacked."""
    ratio = info.file_size / max(info.compress_size, 1)
    if info.file_size > THREEMF_MAX_MODEL_BYTES or (
        info.file_size > THREEMF_MAX_MODEL_BYTES / 16 and ratio > THREEMF_MAX_RATIO
    ):
        raise InputError(
            f"{path}: its model part unpacks to {info.file_size:,} bytes ({ratio:.0f} times its packed size): "
            "more than a 3MF mesh we read may be"
        )


def read_3mf(path):
    """(facets (T, 3, 3) relative to the origin, in the model's unit; header text; unit label) of the
    first mesh object of a 3MF file (read from its XML part, without lib3mf)."""
    try:
        with zipfile.ZipFile(path) as z:
            info = next(i for i in z.infolist() if i.filename.lower().endswith(".model"))
            _not_a_bomb(path, info)
            root = ElementTree.fromstring(z.read(info))
    except InputError:
        raise
    except Exception as exc:  # a damaged zip, no model part, malformed XML
        raise InputError(f"{path}: unreadable 3MF file ({exc})") from None
    ns = re.match(r"\{.*\}", root.tag)
    ns = ns.group(0) if ns else ""
    mesh = root.find(f".//{ns}mesh")
    if mesh is None:
        raise InputError(f"{path}: the 3MF file holds no mesh")
    try:
        v = np.array([[float(e.get(c)) for c in "xyz"] for e in mesh.iter(f"{ns}vertex")], np.float64).reshape(-1, 3)
        t = [[int(e.get(c)) for c in ("v1", "v2", "v3")] for e in mesh.iter(f"{ns}triangle")]
    except (TypeError, ValueError):  # an attribute missing, or not a number (a triangle's: a whole one)
        raise InputError(f"{path}: a vertex or triangle of the 3MF mesh is missing a coordinate or index") from None
    t = np.array(t, np.int64).reshape(-1, 3)
    v = v.astype(np.float32).astype(np.float64)  # 3MF's coordinates are float32 (lib3mf's), as they were written
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise InputError(f"{path}: a triangle of the 3MF mesh names a vertex it does not have")
    v = _placed(path, root, ns, mesh, v)
    header = ""
    for m in root.iter(f"{ns}metadata"):
        if m.get("name") == "Description":
            header = m.text or ""
    unit = root.get("unit", "millimeter")
    label = {"millimeter": "mm", "centimeter": "cm", "inch": "in", "meter": "m", "foot": "ft"}.get(unit, unit)
    return v[t], header, label
