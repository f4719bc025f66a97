"""Binary glTF (``.glb``) by pygltflib: positions relative to the local origin as float32, in metres
as glTF requires (millimetres and feet scaled, the scale kept in the asset's extras), per-vertex
normals, uint32 indices; the node holds the origin as its translation and turns our Z-up into
glTF's Y-up. Read back by ``read_glb`` (``check``, ``render``, ``toolpath``)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .conventions import METRES, vertex_normals
from .outputs import atomic_write

Z_UP_TO_Y_UP = [-(0.5**0.5), 0.0, 0.0, 0.5**0.5]  # the node's rotation (x, y, z, w): -90 degrees about X


def creased(vertices, triangles):
    """A solid's vertices split along its creases, so each face shades with its own normal: the top
    keeps shared vertices (smooth), every wall and base facet gets its own three (flat)."""
    f = vertices[triangles]
    nz = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])[:, 2]
    top = nz > 0
    used, inverse = np.unique(triangles[top].ravel(), return_inverse=True)
    flat = np.flatnonzero(~top)
    v = np.concatenate([vertices[used], vertices[triangles[flat]].reshape(-1, 3)])
    t = np.empty_like(triangles)
    t[top] = inverse.reshape(-1, 3)
    t[flat] = len(used) + np.arange(3 * len(flat)).reshape(-1, 3)
    return v, t


def write_glb(path, vertices, triangles, origin, unit, note="", creased_solid=False):
    """Write vertices (V, 3) relative to ``origin`` and triangles (T, 3) as a .glb file
    (``creased_solid``: split along the solid's creases first)."""
    import pygltflib as g

    if creased_solid:
        vertices, triangles = creased(vertices, triangles)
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
    its first mesh's triangles where its node places them (positions scaled back from metres by the
    asset's extras)."""
    import pygltflib as g

    try:
        gltf = g.GLTF2().load_binary(path)
        prim = gltf.meshes[0].primitives[0]
        blob = gltf.binary_blob()
        if prim.mode not in (None, g.TRIANGLES):
            raise InputError(f"{path}: the glTF mesh's primitive is not triangles (mode {prim.mode})")
        pos = _accessor(gltf, blob, prim.attributes.POSITION).reshape(-1, 3).astype(np.float64)
        idx = _accessor(gltf, blob, prim.indices).reshape(-1, 3).astype(np.int64)
        world = _mesh_matrix(gltf, 0)
    except InputError:
        raise
    except Exception as exc:  # pygltflib raises several types for damaged files
        raise InputError(f"{path}: unreadable glTF binary ({exc})") from None
    scale, origin, unit = _extras(path, gltf)
    if idx.size and (idx.min() < 0 or idx.max() >= len(pos)):
        raise InputError(f"{path}: a triangle of the glTF mesh names a vertex it does not have")
    ours = _node_matrix(rotation=Z_UP_TO_Y_UP, translation=_y_up(np.asarray(origin) * scale))
    if world is None:
        raise InputError(f"{path}: no node of the glTF scene shows its mesh")
    if not np.array_equal(world, ours):  # moved, scaled or turned since it was written: where it now is
        y_up = pos @ (world[:3, :3] @ _Z_TO_Y).T + world[:3, 3]
        pos = (y_up @ _Z_TO_Y) - np.asarray(origin) * scale
    return (pos / scale)[idx], origin, unit


_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # our Z-up to glTF's Y-up


def _y_up(v):
    return [float(v[0]), float(v[2]), float(-v[1])]


def _extras(path, gltf):
    """(metres per unit, origin, unit) from the asset's extras, refused when they are not numbers."""
    info = (gltf.asset.extras or {}).get("scanmesh", {}) if isinstance(gltf.asset.extras, dict) else None
    try:
        scale = float(info.get("metres_per_unit", 1.0))
        origin = tuple(float(c) for c in info.get("origin", (0.0, 0.0, 0.0)))
    except (AttributeError, TypeError, ValueError):
        raise InputError(f"{path}: the glTF's scanmesh extras are malformed (its scale and origin: numbers)") from None
    if not (np.isfinite(scale) and scale > 0) or len(origin) != 3 or not np.all(np.isfinite(origin)):
        raise InputError(f"{path}: the glTF's scanmesh extras need a positive scale and a finite X,Y,Z origin")
    unit = info.get("units")
    return scale, origin, unit if isinstance(unit, str) else None


def _node_matrix(matrix=None, translation=None, rotation=None, scale=None):
    """A glTF node's local 4 x 4 transform: its matrix (column-major), or T * R * S."""
    if matrix is not None:
        return np.asarray(matrix, np.float64).reshape(4, 4).T
    x, y, z, w = rotation if rotation is not None else (0.0, 0.0, 0.0, 1.0)
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r * np.asarray(scale if scale is not None else (1.0, 1.0, 1.0), np.float64)
    m[:3, 3] = translation if translation is not None else (0.0, 0.0, 0.0)
    return m


def _mesh_matrix(gltf, mesh):
    """The world transform of the first node of the scene that shows ``mesh`` (None: none does)."""
    scene = gltf.scenes[gltf.scene or 0] if gltf.scenes else None
    stack = [(n, np.eye(4)) for n in (scene.nodes if scene else range(len(gltf.nodes)))]
    seen = set()
    while stack:
        k, parent = stack.pop(0)
        if k in seen:  # a node graph with a cycle is no tree
            raise ValueError("the node graph has a cycle")
        seen.add(k)
        n = gltf.nodes[k]
        world = parent @ _node_matrix(n.matrix, n.translation, n.rotation, n.scale)
        if n.mesh == mesh:
            return world
        stack += [(c, world) for c in n.children or []]
    return None


def _accessor(gltf, blob, k):
    acc = gltf.accessors[k]
    view = gltf.bufferViews[acc.bufferView]
    dtype = np.dtype({5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[acc.componentType])
    width = {"SCALAR": 1, "VEC3": 3}[acc.type]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    stride = view.byteStride or dtype.itemsize * width
    if acc.count and start + (acc.count - 1) * stride + dtype.itemsize * width > len(blob):
        raise ValueError("an accessor reaches past the buffer")
    rows = np.ndarray((acc.count, width), dtype, buffer=blob, offset=start, strides=(stride, dtype.itemsize))
    return rows.ravel()
