"""`scanmesh check --solid`: whether a mesh is a closed, 2-manifold, outward solid, and which of
its facets are the top (facing up) that the cloud measures; the walls and the base are not."""

from __future__ import annotations

import numpy as np

from .weld import weld


def solid_figures(facets):
    """Closed (every edge used twice), manifold (and every vertex's triangles one fan), outward
    (each edge run once each way, positive volume), the volume, 3D-degenerate facets, and the
    mask of the top facets (normal z > 0)."""
    verts, tri = weld(facets)
    n = len(tri)
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    undirected, uses = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    _, once_each_way = np.unique(directed, axis=0, return_counts=True)
    closed = bool((uses >= 2).all()) and len(uses) > 0
    edge_manifold = bool((uses <= 2).all())
    oriented = bool((once_each_way == 1).all())
    f = verts[tri] - verts.mean(axis=0)  # centred: the volume keeps its digits
    cross = np.cross(f[:, 1] - f[:, 0], f[:, 2] - f[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    longest = np.max(np.linalg.norm(f - np.roll(f, 1, axis=1), axis=2), axis=1)
    degenerate = int((area2 <= 1e-12 * np.maximum(longest, 1e-300) ** 2).sum())
    volume = float(np.einsum("ij,ij->i", f[:, 0], np.cross(f[:, 1], f[:, 2])).sum() / 6.0)
    manifold = edge_manifold and oriented and closed and _one_fan_per_vertex(tri)
    return dict(
        closed=closed,
        manifold=manifold,
        outward=bool(oriented and volume > 0),
        volume=volume,
        degenerate_facets_3d=degenerate,
        top=cross[:, 2] > 0,
        facets=n,
        vertices=int(len(verts)),
        edges=int(len(undirected)),
    )


def _one_fan_per_vertex(tri):
    """Whether the triangles around each vertex form one fan (a closed, oriented mesh): around v, the
    corner (v, a, b) is followed by the corner (v, b, c); the cycles these make are the fans."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = tri.ravel()
    a = np.roll(tri, -1, axis=1).ravel()
    b = np.roll(tri, -2, axis=1).ravel()
    nv = int(tri.max()) + 1
    key = v * nv + a
    order = np.argsort(key)
    pos = np.searchsorted(key[order], v * nv + b)
    pos = np.minimum(pos, len(key) - 1)
    found = key[order][pos] == v * nv + b
    if not found.all():
        return False
    corners = len(v)
    graph = coo_matrix((np.ones(corners), (np.arange(corners), order[pos])), shape=(corners, corners))
    fans = connected_components(graph, directed=True, connection="weak")[0]
    return fans == len(np.unique(v))
