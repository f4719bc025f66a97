"""The data's own surface, and the box each vertex's height must stay in (the two-sided guarantee).

Every covered point must lie within the precision of the mesh; every mesh vertex must lie within
the precision of the data's surface too, so that nothing stands between the points that the points
do not hold (a spike over a split point, a corner the optimiser moved). The data's surface of a
cloud is the linear interpolant over the Delaunay triangulation of its points where that triangle
is at most DOMAIN_SPACINGS point spacings long (``cloud.py``; the spacing from the bounding box, as
the referee takes it); of a raster, the bilinear interpolant of its pixel centres (``raster.py``).
A vertex outside that domain (the outline's half-pixel, a hole's rim, a bay) must stay within the
z range of the points in its own triangles, plus or minus the precision: those change as the mesh
does, so ``stages/guard.py`` holds that rule on the final mesh (a box made while refining, from the
points near, only kept refinement from the heights it needed near a steep outline).

Each vertex's box is worked out once, when a height is first asked of it (its XY never changes):
``bound_vertices``. The heights stay in it: least squares clamps to it (``clamp_heights``), the
optimiser's height moves stay in it, a collapse keeps the survivor's height.
"""

from __future__ import annotations

import numpy as np

from ...core.layout import D_BOTH, D_INSIDE, D_OUTSIDE
from ...core.tolerances import DOMAIN_SPACINGS, SURFACE_SAME_REL
from ..cells import bounds
from .buckets import cloud_index, mark_dead
from .cloud import cloud_bounds
from .raster import raster_bounds, raster_grid


class Surface:
    """The kept points (or a raster's pixel centres), centred as the mesh's points, for ``bounds``."""

    def __init__(self, spacing, grid=None, index=None):
        self.spacing = float(spacing)  # the bounding box's point spacing
        self.grid = grid  # raster.RasterGrid or None
        self.index = index  # cloud.CloudIndex or None

    def bounds(self, qx, qy):
        """(dlo, dhi, kind, znear) for each query: the data's heights there (dlo <= D <= dhi; one
        value unless points are cocircular or share an XY; NaN outside), D_INSIDE, D_OUTSIDE or
        D_BOTH, and the z of the nearest point (NaN when none is near)."""
        qx, qy = np.ascontiguousarray(qx, np.float64), np.ascontiguousarray(qy, np.float64)
        out = np.full((4, len(qx)), np.nan)
        if self.grid is not None:
            raster_bounds(self.grid, qx, qy, out)
        else:
            reach = DOMAIN_SPACINGS * self.spacing
            cloud_bounds(self.index, reach, (SURFACE_SAME_REL * self.spacing) ** 2, qx, qy, out)
        return out[0], out[1], out[2].astype(np.int8), out[3]

    def remove(self, xyz):
        """Leave the points ``xyz`` (centred) out from now on (the mesher named and removed them)."""
        if self.index is not None and len(xyz):
            mark_dead(self.index, xyz)


def bbox_spacing(extent, n):
    """sqrt(width * height / N): the point spacing the domain's DOMAIN_SPACINGS are counted in."""
    w, h = float(extent[0]), float(extent[1])
    return float(np.sqrt(w * h / n)) if w * h > 0 else (max(w, h) / n or 1.0)


def build_surface(cloud, fr, n_whole, spacing, raster=None):
    """The Surface of a clean cloud in the frame ``fr`` (``n_whole``: the whole cloud's points, for a
    tiled part; ``spacing`` the occupied area's, for the buckets); ``raster`` the pixel size (sx, sy)
    when the cloud is a raster's pixel centres (a lattice: else it is meshed as a cloud)."""
    sp = bbox_spacing(fr.extent, n_whole)
    cloud = np.asarray(cloud, np.float64)
    pmin, pmax = bounds(cloud)  # one pass (a tile's points with their context: not the frame's box)
    if raster is not None:
        grid = raster_grid(cloud, fr.centre, float(raster[0]), float(raster[1]), pmin, pmax)
        if grid is not None:
            return Surface(sp, grid=grid)
    lo, hi = bucket_box(cloud, fr.centre, pmin, pmax)
    # the finer of the occupied area's spacing and the box's: a stray point's cells (so the occupied
    # area) are far too coarse
    w, d = hi - lo
    finer = min(spacing, bbox_spacing(hi - lo, len(cloud))) if w * d > 0 else spacing
    return Surface(sp, index=cloud_index(cloud, fr.centre, lo, hi, finer))


def bucket_box(cloud, centre, pmin, pmax):
    """The box the surface's buckets cover (centred): the points' 1-99 percentile box, grown by half
    its size each way, within their bounds (pmin, pmax); a point beyond it goes to the edge's bucket
    (a stray point 1 km away would otherwise make buckets of the whole part)."""
    xy = cloud[:: max(1, len(cloud) // 100000), :2] - centre[:2]
    p1, p99 = np.percentile(xy, 1, axis=0), np.percentile(xy, 99, axis=0)
    grow = 0.5 * (p99 - p1)
    lo = np.maximum(p1 - grow, pmin[:2] - centre[:2])
    hi = np.minimum(p99 + grow, pmax[:2] - centre[:2])
    return lo, hi


def vertex_box(dlo, dhi, kind, p):
    """The heights a vertex may take: within p of every height the data's surface may have there
    (inside it, and where a referee may find either); unbounded outside it, where the guard
    (stages/guard.py) holds the vertex to its own triangles' points on the final mesh. An empty box
    (cocircular points further apart than 2p) is its middle."""
    lo = np.where(kind == D_OUTSIDE, -np.inf, dhi - p)
    hi = np.where(kind == D_OUTSIDE, np.inf, dlo + p)
    lo, hi = np.where(np.isnan(lo), -np.inf, lo), np.where(np.isnan(hi), np.inf, hi)
    empty = lo > hi  # both finite then
    mid = 0.5 * (np.where(empty, lo, 0.0) + np.where(empty, hi, 0.0))
    return np.where(empty, mid, lo), np.where(empty, mid, hi)


def bound_vertices(mesh):
    """Work out the box of every vertex that has none yet (new since the last call)."""
    nv = mesh.nv
    todo = np.flatnonzero(np.isnan(mesh.vlo[:nv]))
    if len(todo):
        dlo, dhi, kind, _ = mesh.surface.bounds(mesh.vx[todo], mesh.vy[todo])
        mesh.vlo[todo], mesh.vhi[todo] = vertex_box(dlo, dhi, kind, mesh.surface_precision)
        mesh.vkind[todo] = kind


def boxes(mesh):
    """Every vertex's (lo, hi) box: the two-sided guarantee's, or unbounded without one."""
    if mesh.surface is None:
        return np.full(len(mesh.vx), -np.inf), np.full(len(mesh.vx), np.inf)
    bound_vertices(mesh)
    return mesh.vlo, mesh.vhi


def clamp_heights(mesh, z, zshift, free=None):
    """z (heights of mesh's vertices, float32-exact) into each unpinned vertex's box (of those where
    ``free`` is True), in place, staying float32-exact (the nearest float32 inside the box)."""
    if mesh.surface is None:
        return
    bound_vertices(mesh)
    nv = min(len(z), mesh.nv)
    lo, hi = mesh.vlo[:nv], mesh.vhi[:nv]
    out = ((z[:nv] < lo) | (z[:nv] > hi)) & np.isnan(mesh.vpin[:nv])
    out = np.flatnonzero(out if free is None else out & free[:nv])
    if len(out):
        z[out] = snap_into(np.clip(z[out], lo[out], hi[out]), lo[out], hi[out], zshift)


def snap_into(z, lo, hi, zshift):
    """The float32-exact heights (written at z + zshift) nearest z, inside [lo, hi] where one is."""
    w = (z + zshift).astype(np.float32)
    back = w.astype(np.float64) - zshift
    w = np.where(back > hi, np.nextafter(w, np.float32(-np.inf)), w)
    w = np.where(back < lo, np.nextafter(w, np.float32(np.inf)), w)
    return w.astype(np.float64) - zshift


__all__ = ["Surface", "bbox_spacing", "bound_vertices", "build_surface", "clamp_heights", "vertex_box"]
__all__ += ["D_BOTH", "D_INSIDE", "D_OUTSIDE", "SURFACE_SAME_REL"]
