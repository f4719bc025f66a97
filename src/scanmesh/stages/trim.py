"""Stage: trim. Which empty triangles go, so a hole in the mesh is a hole in the part.

Refinement never filters data; it leaves triangles with no point where the
data has gaps.  Here the empty triangles are grouped into connected regions
(across shared sides):

- a region that reaches the outline of the grid is outside the part: it goes,
  so the outline follows the data (notches of the outline are not holes);
- a region enclosed by data is a hole when it is at least ``min_hole`` wide
  (4 area / perimeter: the diameter of a round hole): it opens;
- a narrower enclosed region is a sampling gap (random sampling leaves gaps
  a few spacings wide): it stays meshed, its heights from its neighbours.

Points taken out of the mesh as non-height-field or outliers still belong to
the triangle they fall in, which is therefore never empty.
"""

from typing import NamedTuple

import cython
import numpy as np

from ..core.layout import D_INSIDE

if cython.compiled:
    from cython.cimports.scanmesh.core.layout import ALL_FLAGS, FILTERED
else:
    from ..core.layout import ALL_FLAGS, FILTERED

ISLAND_TRIANGLES = 2  # a piece this small is no data of its own, however wide: joined
ISLAND_ROUNDS = 8  # attach_islands' rounds (a wedge given back may leave another island behind)
MAX_WEDGE = 64  # the most triangles round a vertex one walk looks at


@cython.cfunc
@cython.inline
@cython.nogil
@cython.exceptval(check=False)
def _cell(v: float, lo: float, w: float, n: cython.Py_ssize_t) -> cython.Py_ssize_t:
    return min(max(cython.cast(cython.Py_ssize_t, (v - lo) / w), 0), n - 1)


@cython.ccall
def _bucket(
    vx: cython.double[::1],
    vy: cython.double[::1],
    tv: cython.int[:, ::1],
    tris: cython.longlong[::1],
    x0: float,
    y0: float,
    w: float,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
):
    """Triangles of ``tris`` per bucket (CSR), by their bounding boxes."""
    count_ = np.zeros(nx * ny + 1, np.int64)
    count: cython.longlong[::1] = count_
    items_ = np.empty(0, np.int64)
    items: cython.longlong[::1] = items_
    fill: cython.longlong[::1] = count_
    c: cython.Py_ssize_t
    q: cython.Py_ssize_t
    for pas in range(2):
        if pas == 1:
            for c in range(nx * ny):
                count[c + 1] += count[c]
            items_ = np.empty(count[nx * ny], np.int64)
            items = items_
            fill = count_[: nx * ny].copy()
        for q in range(tris.shape[0]):
            t = tris[q]
            a, b, d = tv[t, 0], tv[t, 1], tv[t, 2]
            i0 = _cell(min(vx[a], vx[b], vx[d]), x0, w, nx)
            i1 = _cell(max(vx[a], vx[b], vx[d]), x0, w, nx)
            j0 = _cell(min(vy[a], vy[b], vy[d]), y0, w, ny)
            j1 = _cell(max(vy[a], vy[b], vy[d]), y0, w, ny)
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    if pas == 0:
                        count[j * nx + i + 1] += 1
                    else:
                        items[fill[j * nx + i]] = t
                        fill[j * nx + i] += 1
    return count_, items_


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def _locate(
    vx: cython.double[::1],
    vy: cython.double[::1],
    tv: cython.int[:, ::1],
    start: cython.longlong[::1],
    items: cython.longlong[::1],
    x0: float,
    y0: float,
    w: float,
    nx: cython.Py_ssize_t,
    ny: cython.Py_ssize_t,
    qx: cython.double[::1],
    qy: cython.double[::1],
    out: cython.longlong[::1],
) -> cython.void:
    p: cython.Py_ssize_t
    q: cython.Py_ssize_t
    for p in range(qx.shape[0]):
        out[p] = -1
        c = _cell(qy[p], y0, w, ny) * nx + _cell(qx[p], x0, w, nx)
        for q in range(start[c], start[c + 1]):
            t = items[q]
            a, b, d = tv[t, 0], tv[t, 1], tv[t, 2]
            if (
                (vx[b] - vx[a]) * (qy[p] - vy[a]) - (vy[b] - vy[a]) * (qx[p] - vx[a]) >= 0.0
                and (vx[d] - vx[b]) * (qy[p] - vy[b]) - (vy[d] - vy[b]) * (qx[p] - vx[b]) >= 0.0
                and (vx[a] - vx[d]) * (qy[p] - vy[d]) - (vy[a] - vy[d]) * (qx[p] - vx[d]) >= 0.0
            ):
                out[p] = t
                break


def locate(mesh, tris, qx, qy):
    """The triangle of ``tris`` holding each point (qx, qy) (-1 where none does)."""
    out = np.full(len(qx), -1, np.int64)
    if len(qx) == 0 or len(tris) == 0:
        return out
    v = mesh.tv[tris].ravel()
    x0, y0 = float(mesh.vx[v].min()), float(mesh.vy[v].min())
    ex, ey = float(mesh.vx[v].max()) - x0, float(mesh.vy[v].max()) - y0
    n = int(np.clip(np.sqrt(len(tris) / 2.0), 1, 2048))
    w = max(ex, ey, 1e-300) / n * (1 + 1e-9)
    start, items = _bucket(mesh.vx, mesh.vy, mesh.tv, np.ascontiguousarray(tris, np.int64), x0, y0, w, n, n)
    _locate(
        mesh.vx,
        mesh.vy,
        mesh.tv,
        start,
        items,
        x0,
        y0,
        w,
        n,
        n,
        np.ascontiguousarray(qx, np.float64),
        np.ascontiguousarray(qy, np.float64),
        out,
    )
    return out


def empty_regions(nt, tn, empty):
    """Label the connected regions of empty triangles (-1 for the others); returns (labels, count)."""
    label = np.full(nt, -1, np.int64)
    count = _label_regions(nt, np.ascontiguousarray(tn), np.ascontiguousarray(empty).view(np.uint8), label)
    return label, count


@cython.ccall
def _label_regions(
    nt: cython.Py_ssize_t, tn: cython.int[:, ::1], empty: cython.uchar[::1], label: cython.longlong[::1]
) -> cython.Py_ssize_t:
    stack_ = np.empty(nt, np.int64)
    stack: cython.longlong[::1] = stack_
    count: cython.Py_ssize_t = 0
    s: cython.Py_ssize_t
    k: cython.int
    for s in range(nt):
        if not empty[s] or label[s] >= 0:
            continue
        label[s] = count
        top: cython.Py_ssize_t = 1
        stack[0] = s
        while top > 0:
            top -= 1
            t = stack[top]
            for k in range(3):
                n = tn[t, k]
                if n >= 0 and empty[n] and label[n] < 0:
                    label[n] = count
                    stack[top] = n
                    top += 1
        count += 1
    return count


class Trim(NamedTuple):
    trimmed: int  # empty triangles filtered (outside the outline, or in holes)
    holes_opened: int  # enclosed empty regions at least min_hole wide
    gaps_meshed: int  # enclosed empty regions narrower than min_hole, kept
    gap_widest: float  # the widest of those


def trim(mesh, keep, min_hole, min_width=0.0, surface=None):
    """Filter the empty triangles outside the outline and in holes (see module doc).

    ``keep`` marks triangles that must stay (they hold a named point).  An
    enclosed region's width is 4 area / perimeter of its polygon (the
    diameter of a round hole), the measure ``scanmesh check`` reports. A
    region narrower than ``min_width`` stays wherever it is: it lies between
    points, not beyond them. With the data's ``surface`` (ours), an empty
    triangle inside the data's domain is no empty area either (a raster's
    half-pixel triangles hold their pixel centres on their corners): one a
    corner cut or trimming filtered comes back (``restore_inside``).
    """
    nt = mesh.nt
    tv, tn, tflag = mesh.tv[:nt], mesh.tn[:nt], mesh.tflag[:nt]
    live = (tflag & FILTERED) == 0
    empty = live & (mesh.tc[:nt] == 0) & ~keep[:nt]
    label, count = empty_regions(nt, tn, empty)
    if count == 0:
        return Trim(0, 0, 0, 0.0)
    lab = np.maximum(label, 0)
    # a region reaches the outline through a side on it or a side facing a filtered triangle
    nb = np.where(tn >= 0, tn, 0)
    outward = ((tn < 0) | ((tflag[nb] & FILTERED) != 0)).any(axis=1)
    outside = np.zeros(count, bool)
    outside[label[empty & outward]] = True
    # area and perimeter of each region: its sides facing a triangle of another region or none
    x, y = mesh.vx[tv], mesh.vy[tv]
    area = 0.5 * ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0]))
    side = np.hypot(np.roll(x, -1, axis=1) - x, np.roll(y, -1, axis=1) - y)
    across = np.where(tn >= 0, label[nb], -1)
    rim = empty[:, None] & (across != label[:, None])
    region_area = np.bincount(lab[empty], weights=area[empty], minlength=count)
    region_perim = np.bincount(np.repeat(lab, 3)[rim.ravel()], weights=side.ravel()[rim.ravel()], minlength=count)
    width = 4.0 * region_area / np.maximum(region_perim, 1e-300)
    opened = ~outside & (width >= min_hole)
    gaps = ~outside & ~opened
    drop = empty & ((outside | opened) & (width >= min_width))[lab]
    mesh.tflag[:nt][drop] |= FILTERED
    restored = restore_inside(mesh, surface) if surface is not None else 0
    back = attach_islands(mesh, min_hole) + restored
    back += close_narrow(mesh, min_hole) if back else 0
    return Trim(
        int(drop.sum()) - back, int(opened.sum()), int(gaps.sum()), float(width[gaps].max()) if gaps.any() else 0.0
    )


def restore_inside(mesh, surface):
    """Give back the filtered triangles whose corners and centroid all lie inside the data's domain:
    data lies around them on every side (they are empty only of points strictly inside: a raster's
    half-pixel triangles). Returns how many came back."""
    nt = mesh.nt
    out = np.flatnonzero((mesh.tflag[:nt] & FILTERED) != 0)
    if not len(out):
        return 0
    tv = mesh.tv[out]
    x = np.column_stack([mesh.vx[tv], mesh.vx[tv].mean(axis=1)])
    y = np.column_stack([mesh.vy[tv], mesh.vy[tv].mean(axis=1)])
    kind = surface.bounds(x.ravel(), y.ravel())[2].reshape(-1, 4)
    back = out[(kind == D_INSIDE).all(axis=1)]
    mesh.tflag[back] &= np.uint8(ALL_FLAGS ^ FILTERED)
    return len(back)


def attach_islands(mesh, min_hole):
    """Give back the empty triangles that join each island (a piece that touches the rest only at a
    vertex, narrower than ``min_hole`` or of at most ISLAND_TRIANGLES triangles: a few points beyond
    a notch, a pin's lone triangle) to the piece it touches, the smaller wedge around that vertex,
    until no island is left; returns how many came back. Pieces that touch nothing stay (data of
    their own), and so do pinches between wider pieces (two boundary loops of the data meeting at a
    vertex)."""
    back = []
    for _ in range(ISLAND_ROUNDS):
        nt = mesh.nt
        live = (mesh.tflag[:nt] & FILTERED) == 0
        piece, count = empty_regions(nt, mesh.tn[:nt], live)
        joined = 0
        small = np.bincount(piece[piece >= 0], minlength=count) <= ISLAND_TRIANGLES
        for p in np.flatnonzero((_piece_widths(mesh, piece, count, live) < min_hole) | small):
            wedge = _joining_wedge(mesh, piece, p)
            if wedge:
                mesh.tflag[wedge] &= np.uint8(ALL_FLAGS ^ FILTERED)
                piece[wedge] = p  # this round's other islands see it joined
                joined += len(wedge)
                back += wedge
        if not joined:
            break
    return len(back)


def close_narrow(mesh, min_hole):
    """Give back every enclosed filtered region (no side on the grid's outline) narrower than
    ``min_hole``: joining a wedge or restoring triangles can leave one, and an enclosed empty region
    that narrow is a gap, meshed. Returns how many triangles came back."""
    nt = mesh.nt
    tn, tflag = mesh.tn[:nt], mesh.tflag[:nt]
    filtered = (tflag & FILTERED) != 0
    label, count = empty_regions(nt, tn, filtered)
    if not count:
        return 0
    reaches = np.zeros(count, bool)
    reaches[label[filtered & (tn < 0).any(axis=1)]] = True
    width = _region_widths(mesh, label, count, filtered)
    narrow = np.flatnonzero(~reaches & (width < min_hole))
    give = filtered & np.isin(label, narrow)
    mesh.tflag[:nt][give] &= np.uint8(ALL_FLAGS ^ FILTERED)
    return int(give.sum())


def _piece_widths(mesh, piece, count, live):
    """4 area / perimeter of each piece of live triangles (the measure of a hole's width)."""
    return _region_widths(mesh, piece, count, live)


def _region_widths(mesh, piece, count, live):
    """4 area / perimeter of each region ``piece`` labels among the triangles of the mask ``live``."""
    nt = mesh.nt
    tv, tn = mesh.tv[:nt], mesh.tn[:nt]
    x, y = mesh.vx[tv], mesh.vy[tv]
    area = 0.5 * ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0]))
    side = np.hypot(np.roll(x, -1, axis=1) - x, np.roll(y, -1, axis=1) - y)
    rim = live[:, None] & ((tn < 0) | ~live[np.maximum(tn, 0)])
    lab = np.maximum(piece, 0)
    a = np.bincount(lab[live], weights=area[live], minlength=count)
    p = np.bincount(np.repeat(lab, 3)[rim.ravel()], weights=side.ravel()[rim.ravel()], minlength=count)
    return 4.0 * a / np.maximum(p, 1e-300)


def _joining_wedge(mesh, piece, p):
    """The filtered triangles between piece p and another piece around a vertex they share (the
    wedge of fewest triangles, of the walks both ways round each shared vertex); [] when none."""
    tv, tn, tflag = mesh.tv, mesh.tn, mesh.tflag
    best = None
    for t in np.flatnonzero(piece == p):
        for k in range(3):
            for step in (2, 0):  # counter-clockwise round tv[t, k] (across its side in), clockwise (out)
                wedge, u = [], t
                for _ in range(MAX_WEDGE):
                    j = int(np.flatnonzero(tv[u] == tv[t, k])[0])
                    u = int(tn[u, (j + step) % 3])
                    if u < 0 or piece[u] == p or not (tflag[u] & FILTERED):
                        break
                    wedge.append(u)
                if u >= 0 and piece[u] not in (p, -1) and wedge and (best is None or len(wedge) < len(best)):
                    best = wedge
    return best or []
