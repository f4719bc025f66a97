"""Binary glTF (``.glb``) by pygltflib: positions relative to the local origin as float32, in metres
as glTF requires (millimetres and feet scaled, the scale kept in the asset's extras), per-vertex
normals, uint32 indices; the node holds the origin as its translation and turns our Z-up into
glTF's Y-up. Read back by ``read_glb`` (``check``, ``render``, ``toolpath``)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .outputs import atomic_write
from .writers import METRES, vertex_normals

Z_UP_TO_Y_UP = [-(0.5**0.5), 0.0, 0.0, 0.5**0.5]  # the node's rotation (x, y, z, w): -90 degrees about X


def write_glb(path, vertices, triangles, origin, unit, note=""):
    """Write vertices (V, 3) relative to ``origin`` and triangles (T, 3) as a .glb file."""
    import pygltflib as g

    scale = METRES.get(unit, 1.0)
    pos = (vertices * scale).astype(np.float32)
    nrm = vertex_normals(vertices, triangles).astype(np.float32)
    idx = triangles.astype(np.uint32)
    blob = pos.tobytes() + nrm.tobytes() + idx.tobytes()
    views = [
        g.BufferView(buffer=0, byteOffset=0, byteLength=pos.nbytes, target=g.ARRAY_BUFFER),
        g.BufferView(buffer=0, byteOffset=pos.nbytes, byteLength=nrm.nbytes, target=g.ARRAY_BUFFER),
        g.BufferView(
            buffer=0, byteOffset=pos.nbytes + nrm.nbytes, byteLength=idx.nbytes, target=g.ELEMENT_ARRAY_BUFFER
        ),
    ]
    accessors = [
        g.Accessor(
            bufferView=0,
            componentType=g.FLOAT,
            count=len(pos),
            type=g.VEC3,
            max=pos.max(0).tolist(),
            min=pos.min(0).tolist(),
        ),
        g.Accessor(bufferView=1, componentType=g.FLOAT, count=len(nrm), type=g.VEC3),
        g.Accessor(bufferView=2, componentType=g.UNSIGNED_INT, count=idx.size, type=g.SCALAR),
    ]
    o = np.asarray(origin, np.float64) * scale
    node = g.Node(mesh=0, rotation=Z_UP_TO_Y_UP, translation=[float(o[0]), float(o[2]), float(-o[1])])
    extras = {"scanmesh": {"units": unit, "metres_per_unit": scale, "origin": [float(c) for c in origin], "note": note}}
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator="scanmesh", extras=extras),
        scene=0,
        scenes=[g.Scene(nodes=[0])],
        nodes=[node],
        meshes=[
            g.Mesh(primitives=[g.Primitive(attributes=g.Attributes(POSITION=0, NORMAL=1), indices=2, mode=g.TRIANGLES)])
        ],
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(blob))],
    )
    gltf.set_binary_blob(blob)
    data = b"".join(gltf.save_to_bytes())
    atomic_write(path, lambda fh: fh.write(data))


def read_glb(path):
    """(facets (T, 3, 3) relative to the origin, in the file's units; origin; unit) of a .glb file:
    its first mesh's triangles (positions scaled back from metres by the asset's extras)."""
    import pygltflib as g

    try:
        gltf = g.GLTF2().load_binary(path)
        prim = gltf.meshes[0].primitives[0]
        blob = gltf.binary_blob()
        pos = _accessor(gltf, blob, prim.attributes.POSITION).reshape(-1, 3).astype(np.float64)
        idx = _accessor(gltf, blob, prim.indices).reshape(-1, 3).astype(np.int64)
    except Exception as exc:  # pygltflib raises several types for damaged files
        raise InputError(f"{path}: unreadable glTF binary ({exc})") from None
    info = (gltf.asset.extras or {}).get("scanmesh", {})
    scale = float(info.get("metres_per_unit", 1.0))
    origin = tuple(float(c) for c in info.get("origin", (0.0, 0.0, 0.0)))
    if idx.size and (idx.min() < 0 or idx.max() >= len(pos)):
        raise InputError(f"{path}: a triangle of the glTF mesh names a vertex it does not have")
    return (pos / scale)[idx], origin, info.get("units")


def _accessor(gltf, blob, k):
    acc = gltf.accessors[k]
    view = gltf.bufferViews[acc.bufferView]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[acc.componentType]
    width = {"SCALAR": 1, "VEC3": 3}[acc.type]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    return np.frombuffer(blob, dtype, acc.count * width, start)
