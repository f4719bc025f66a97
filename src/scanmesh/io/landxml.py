"""LandXML 1.2 TIN surfaces (civil CAD: stake-out, volumes): one ``Surface`` whose ``Definition``
(``surfType="TIN"``) holds the points (``P``: northing, easting, elevation, i.e. "y x z", in the
cloud's own frame, 17 significant digits) and the faces (``F``: three 1-based point ids). The
``Units`` element from the cloud's unit. Written and read with the standard library's XML."""

from __future__ import annotations

import datetime
from xml.etree import ElementTree

import numpy as np

from ..errors import InputError
from .conventions import header_line
from .outputs import atomic_write

NS = "http://www.landxml.org/schema/LandXML-1.2"

# LandXML's linear units by our unit label; (Metric or Imperial, linearUnit)
UNITS_LANDXML = {
    "mm": ("Metric", "millimeter"),
    "cm": ("Metric", "centimeter"),
    "m": ("Metric", "meter"),
    "in": ("Imperial", "inch"),
    "kilometre": ("Metric", "kilometer"),
    "ft": ("Imperial", "foot"),
    "US ft": ("Imperial", "USSurveyFoot"),
}
LABELS_LANDXML = {linear: label for label, (_, linear) in UNITS_LANDXML.items()}


def write_landxml(path, vertices, triangles, unit, note=""):
    """Write vertices (V, 3) in the cloud's frame and triangles (T, 3) as a LandXML TIN surface."""
    system, linear = UNITS_LANDXML.get(unit, ("Metric", "meter"))
    now = datetime.datetime.now(datetime.timezone.utc)
    root = ElementTree.Element(
        "LandXML",
        {"xmlns": NS, "version": "1.2", "date": now.strftime("%Y-%m-%d"), "time": now.strftime("%H:%M:%S")},
    )
    units = ElementTree.SubElement(ElementTree.SubElement(root, "Units"), system)
    units.attrib.update({"linearUnit": linear, "areaUnit": "squareMeter" if system == "Metric" else "squareFoot"})
    units.attrib.update(
        {"volumeUnit": "cubicMeter" if system == "Metric" else "cubicFeet", "temperatureUnit": "celsius"}
    )
    units.attrib.update(
        {"pressureUnit": "milliBars" if system == "Metric" else "inHG", "angularUnit": "decimal degrees"}
    )
    units.attrib["directionUnit"] = "decimal degrees"
    ElementTree.SubElement(root, "Application", {"name": "scanmesh", "desc": header_line("landxml", unit, None, note)})
    surface = ElementTree.SubElement(ElementTree.SubElement(root, "Surfaces"), "Surface", {"name": "scanmesh"})
    _boundaries(ElementTree.SubElement(surface, "SourceData"), vertices, triangles)
    definition = ElementTree.SubElement(surface, "Definition", {"surfType": "TIN"})
    pnts = ElementTree.SubElement(definition, "Pnts")
    for k, (x, y, z) in enumerate(vertices.tolist(), 1):
        ElementTree.SubElement(pnts, "P", {"id": str(k)}).text = "%.17g %.17g %.17g" % (y, x, z)
    faces = ElementTree.SubElement(definition, "Faces")
    for a, b, c in (triangles + 1).tolist():
        ElementTree.SubElement(faces, "F").text = f"{a} {b} {c}"
    ElementTree.indent(root, space=" ")
    data = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ElementTree.tostring(root, encoding="utf-8") + b"\n"
    atomic_write(path, lambda fh: fh.write(data))


def _boundaries(source, vertices, triangles):
    """The surface's outline and holes as LandXML Boundaries (``outer`` counter-clockwise, ``void``
    clockwise, as their loops run), so civil CAD does not triangulate across them."""
    loops = boundary_loops(triangles)
    if not loops:
        return
    bounds = ElementTree.SubElement(source, "Boundaries")
    for k, loop in enumerate(loops, 1):
        ring = vertices[np.r_[loop, loop[:1]]]
        area = 0.5 * float(np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1]))
        kind = "outer" if area > 0 else "void"
        b = ElementTree.SubElement(bounds, "Boundary", {"name": f"{kind} {k}", "bndType": kind, "edgeTrim": "true"})
        ElementTree.SubElement(b, "PntList2D").text = " ".join("%.17g %.17g" % (y, x) for x, y in ring[:, :2].tolist())


def boundary_loops(triangles):
    """The closed loops of boundary edges (used by one triangle), each as its vertices in the order
    the counter-clockwise triangles run them; where a loop comes back to a vertex it passed (a pinch:
    two loops touching), the part between is a loop of its own."""
    t = np.asarray(triangles, np.int64)
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    width = int(t.max()) + 1
    border = edges[~np.isin(edges[:, 0] * width + edges[:, 1], edges[:, 1] * width + edges[:, 0])]
    out = {}
    for a, b in border.tolist():
        out.setdefault(a, []).append(b)
    loops = []
    for start in sorted(out):
        while out[start]:
            path, seen = [start], {start}
            v = out[start].pop(0)
            while v != start:
                if v in seen:  # a pinch: the part since v is a loop of its own
                    i = path.index(v)
                    loops.append(path[i:])
                    seen.difference_update(path[i + 1 :])
                    path = path[: i + 1]
                else:
                    path.append(v)
                    seen.add(v)
                if not out.get(v):
                    break  # an open chain (not a boundary a TIN can have)
                v = out[v].pop(0)
            else:
                loops.append(path)
    return [np.array(loop, np.int64) for loop in loops if len(loop) >= 3]


def read_landxml(path):
    """(facets (T, 3, 3) in the file's frame, header text, unit label or None) of the first TIN
    surface of a LandXML file."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError) as exc:
        raise InputError(f"{path}: unreadable LandXML file ({exc})") from None
    ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    definition = root.find(f".//{ns}Surface/{ns}Definition")
    if definition is None:
        raise InputError(f"{path}: the LandXML file holds no surface")
    ids, points = {}, []
    try:
        for p in definition.iter(f"{ns}P"):
            n, e, z = (float(c) for c in p.text.split()[:3])
            ids[p.get("id")] = len(points)
            points.append((e, n, z))
        tri = [[ids[i] for i in f.text.split()] for f in definition.iter(f"{ns}F") if f.get("i") != "1"]
        if any(len(t) != 3 for t in tri):
            raise ValueError("a face is not three points")
    except (ValueError, KeyError, AttributeError, TypeError):
        raise InputError(f"{path}: a LandXML point or face is malformed or names a point it does not have") from None
    unit = None
    for element in root.iter():
        if element.get("linearUnit"):
            unit = LABELS_LANDXML.get(element.get("linearUnit"), element.get("linearUnit"))
            break
    app = root.find(f"{ns}Application")
    header = app.get("desc", "") if app is not None else ""
    v = np.array(points, np.float64).reshape(-1, 3)
    return v[np.array(tri, np.int64).reshape(-1, 3)], header, unit
