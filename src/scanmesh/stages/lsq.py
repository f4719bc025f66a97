"""Least-squares vertex heights (ours): one sparse solve over the shared vertices, pins held.

Every covered point's vertical residual is linear in the heights of its
triangle's corners, so the normal equations are sparse (a vertex couples
with its neighbours). A weak hinge prior (zero on any plane) keeps them
definite where a vertex sees few points or none. ``fit.unify`` calls
``lsq_heights``; refine's later rounds solve only around what changed."""

import cython
import numpy as np
from cython.parallel import prange

from ..core.tolerances import LSQ_PRIOR_WEIGHT
from .lsq_solve import solve_spd
from .lsq_system import CSR, coo_normal, free_system, hinge_rows, normal_csr
from .surface import clamp_heights

if cython.compiled:
    from cython.cimports.scanmesh.core.layout import FILTERED
    from cython.cimports.scanmesh.core.predicates import snap
    from cython.cimports.scanmesh.core.views import MeshArrays
else:
    from ..core.layout import FILTERED
    from ..core.predicates import snap
    from ..core.views import MeshArrays


@cython.ccall
def local_normal_equations(
    M: MeshArrays, tris: cython.longlong[::1], out_m: cython.double[:, ::1], out_r: cython.double[:, ::1]
) -> cython.void:
    """Blocks of the least-squares system for vertex heights, one per triangle of ``tris``.

    With barycentric coordinates l_a of each point, out_m[j] holds the upper
    triangle of sum(l_a l_b) (order 00, 01, 02, 11, 12, 22) and out_r[j]
    sum(l_a z), for t = tris[j].
    """
    j: cython.Py_ssize_t
    for j in prange(tris.shape[0], nogil=True, schedule="static"):
        _normal_block(M, tris[j], out_m[j], out_r[j])


class NormalBlocks:
    """Each triangle's normal block and right side as last made, kept across refinement's rounds so
    a round makes only the blocks of the triangles it changed (the others' points and corners are
    as they were: the same sums in the same order). A block is used again only while its triangle
    has not been DIRTY since (``grow_free`` clears ``ok`` where it clears DIRTY) and its corners and
    point range are the ones it was made from."""

    def __init__(self):
        self.m = np.zeros((0, 6))
        self.r = np.zeros((0, 3))
        self.ok = np.zeros(0, np.uint8)
        self.key = np.zeros((0, 5), np.int64)  # corners, range start, count

    def fit(self, nt):
        """Room for ``nt`` triangles (new room not ok); returns self."""
        if nt > len(self.ok):
            cap = max(nt, 2 * len(self.ok), 1024)
            for name, a in (("m", self.m), ("r", self.r), ("ok", self.ok), ("key", self.key)):
                b = np.zeros((cap, *a.shape[1:]), a.dtype)
                b[: len(a)] = a
                setattr(self, name, b)
        return self


@cython.ccall
def kept_normal_equations(
    M: MeshArrays,
    tris: cython.longlong[::1],
    out_m: cython.double[:, ::1],
    out_r: cython.double[:, ::1],
    cm: cython.double[:, ::1],
    cr: cython.double[:, ::1],
    ok: cython.uchar[::1],
    key: cython.longlong[:, ::1],
) -> cython.void:
    """``local_normal_equations`` through the kept blocks (NormalBlocks' arrays): a kept block where
    it is still good, else made and kept."""
    j: cython.Py_ssize_t
    k: cython.int
    for j in prange(tris.shape[0], nogil=True, schedule="static"):
        t = tris[j]
        if (
            ok[t]
            and not (M.tflag[t] & FILTERED)
            and key[t, 0] == M.tv[t, 0]
            and key[t, 1] == M.tv[t, 1]
            and key[t, 2] == M.tv[t, 2]
            and key[t, 3] == M.ts[t]
            and key[t, 4] == M.tc[t]
        ):
            for k in range(6):
                out_m[j, k] = cm[t, k]
            for k in range(3):
                out_r[j, k] = cr[t, k]
        else:
            _normal_block(M, t, out_m[j], out_r[j])
            for k in range(6):
                cm[t, k] = out_m[j, k]
            for k in range(3):
                cr[t, k] = out_r[j, k]
            key[t, 0], key[t, 1], key[t, 2] = M.tv[t, 0], M.tv[t, 1], M.tv[t, 2]
            key[t, 3], key[t, 4] = M.ts[t], M.tc[t]
            ok[t] = 0 if M.tflag[t] & FILTERED else 1


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _normal_block(M: MeshArrays, t: cython.Py_ssize_t, m: cython.double[::1], r: cython.double[::1]) -> cython.void:
    k: cython.int
    i: cython.Py_ssize_t
    for k in range(6):
        m[k] = 0.0
    for k in range(3):
        r[k] = 0.0
    if M.tflag[t] & FILTERED:
        return
    i0 = M.tv[t, 0]
    i1 = M.tv[t, 1]
    i2 = M.tv[t, 2]
    x0: float = M.vx[i0]
    y0: float = M.vy[i0]
    ax: float = M.vx[i1] - x0
    ay: float = M.vy[i1] - y0
    bx: float = M.vx[i2] - x0
    by: float = M.vy[i2] - y0
    d: float = ax * by - ay * bx
    m00: float = 0.0
    m01: float = 0.0
    m02: float = 0.0
    m11: float = 0.0
    m12: float = 0.0
    m22: float = 0.0
    r0: float = 0.0
    r1: float = 0.0
    r2: float = 0.0
    for i in range(M.ts[t], M.ts[t] + M.tc[t]):
        qx = M.px[i] - x0
        qy = M.py[i] - y0
        l1 = (qx * by - qy * bx) / d
        l2 = (ax * qy - ay * qx) / d
        l0 = 1.0 - l1 - l2
        z = M.pz[i]
        m00 += l0 * l0
        m01 += l0 * l1
        m02 += l0 * l2
        m11 += l1 * l1
        m12 += l1 * l2
        m22 += l2 * l2
        r0 += l0 * z
        r1 += l1 * z
        r2 += l2 * z
    m[0] = m00
    m[1] = m01
    m[2] = m02
    m[3] = m11
    m[4] = m12
    m[5] = m22
    r[0] = r0
    r[1] = r1
    r[2] = r2


@cython.ccall
@cython.nogil
@cython.exceptval(check=False)
def snap_all(z: cython.double[::1], zshift: float) -> cython.void:
    i: cython.Py_ssize_t
    for i in range(z.shape[0]):
        z[i] = snap(z[i], zshift)


def lsq_heights(mesh, zshift, tris=None, held=None, guess=None, weight=LSQ_PRIOR_WEIGHT):
    """Vertex heights minimising the squared vertical residual of every covered point.

    The mesh is linear on each triangle, so the residuals are linear in the
    vertex heights; the normal equations are sparse (a vertex couples with its
    neighbours).  Pinned vertices (``vpin`` not NaN) keep their height.  A
    weak hinge prior of relative strength ``weight`` (``hinge_rows``: zero on
    a plane) keeps the system definite: a vertex with no point near it takes
    its height from its neighbours, so a triangle with 0, 1 or 2 points needs
    no plane of its own.

    Local mode (refine's later rounds): only the triangles ``tris`` take part,
    and the vertices where ``held`` is True keep their ``guess`` heights;
    ``guess`` also starts the iterative solve.  Returns the (V,) heights,
    float32-snapped, with held vertices unchanged.
    """
    nt, nv = mesh.nt, mesh.nv
    live_mask = (mesh.tflag[:nt] & FILTERED) == 0
    if tris is None:
        tris = np.flatnonzero(live_mask)
    tris = np.asarray(tris, np.int64)
    if held is not None and mesh.lsq_eps is not None:
        return _local_heights(mesh, zshift, tris, held, guess, live_mask)
    mat, rhs, tri = _data_equations(mesh, tris)
    if held is None or mesh.lsq_eps is None:
        diag = mat.diagonal()
        has_points = diag > 0
        mesh.lsq_eps = weight * (float(np.median(diag[has_points])) if has_points.any() else 1.0)
    eps = mesh.lsq_eps
    hinge = hinge_rows(mesh.tv[:nt], mesh.tn[:nt], tris, live_mask, mesh.vx[:nv], mesh.vy[:nv])
    in_mesh = np.zeros(nv, bool)
    in_mesh[tri.ravel()] = True
    if hinge is not None:
        in_mesh[hinge.indices] = True
    pinned = ~np.isnan(mesh.vpin[:nv])
    z = np.zeros(nv) if guess is None else guess[:nv].copy()
    z[pinned] = mesh.vpin[:nv][pinned]
    fixed = pinned | ~in_mesh
    if held is not None:
        fixed |= held[:nv]
    free, kept = np.flatnonzero(~fixed), np.flatnonzero(fixed)
    if len(free):
        g = None if guess is None else guess[free]
        dg = np.where(in_mesh, eps * 1e-9, 1.0)  # a tiny pull to 0 keeps a mesh without any data definite
        sub, rhs_free = free_system(mat, hinge, eps, dg, rhs, free, kept, z[kept])
        z[free] = solve_spd(sub, rhs_free, g)
    if held is None:
        z[~in_mesh] = 0.0
    snap_all(z, zshift)
    if held is not None:
        z[held[:nv]] = guess[:nv][held[:nv]]
    clamp_heights(mesh, z, zshift, None if held is None else ~held[:nv])
    return z


def _data_equations(mesh, tris, rows_of=None, n=None, rows=None):
    """The normal equations of the points of ``tris`` (V x V, CSR), their right side, the corners.
    ``rows_of``: a renumbering of the vertices (``n`` of them) for the rows and columns; ``rows``:
    a mask of the rows to make (normal_csr), the others empty."""
    n = mesh.nv if n is None else n
    m = np.zeros((len(tris), 6))
    r = np.zeros((len(tris), 3))
    kept = getattr(mesh, "blocks", None)
    if kept is None:
        local_normal_equations(mesh.arrays(), tris, m, r)
    else:
        kept.fit(mesh.nt)
        kept_normal_equations(mesh.arrays(), tris, m, r, kept.m, kept.r, kept.ok, kept.key)
    tri = mesh.tv[tris].astype(np.int64)
    at = np.ascontiguousarray(tri if rows_of is None else rows_of[tri])
    indptr = np.zeros(n + 1, np.int64)
    indices = np.empty(9 * len(tris), np.int64)
    data = np.empty(9 * len(tris))
    if normal_csr(at, m, indptr, indices, data, rows):
        nnz = int(indptr[n])
        mat = CSR(data[:nnz], indices[:nnz], indptr, (n, n))
    else:  # a row std::sort would heap-sort (never seen): SciPy's own conversion, whatever its order
        whole = coo_normal(at, m, n)  # (every row: the caller reads the ones it asked for)
        mat = CSR(whole.data, whole.indices, whole.indptr, (n, n))
    rhs = np.bincount(at.ravel(), weights=r.ravel(), minlength=n)
    return mat, rhs, tri


def _local_heights(mesh, zshift, tris, held, guess, live_mask):
    """lsq_heights' local mode, on the equations of the vertices ``tris`` and their hinges touch only.

    The same system as the whole-mesh matrices restricted to the free vertices,
    entry for entry: the vertices are renumbered in increasing order, so every
    row keeps its entries in the same order and every sum (duplicates, the
    hinge product, the fixed part of the right side) is taken in the same
    order; the solve then gives the same heights, at a cost that follows the
    region, not the mesh. ``_free_rows`` builds the free vertices' rows on the
    cores, each value as SciPy's chain of sparse products, sums and slices
    made it (``scipy_free_system``, the chain itself, which the tests hold it to)."""
    nt, nv = mesh.nt, mesh.nv
    eps = mesh.lsq_eps
    tv, tn = mesh.tv[:nt], mesh.tn[:nt]
    renum = np.zeros(nv, np.int64)
    loc = np.empty(nv, np.int64)
    n = _region(mesh.arrays(), tris, renum, loc)
    loc = loc[:n]
    hinge = hinge_rows(tv, tn, tris, live_mask, mesh.vx[:nv], mesh.vy[:nv], renum, n)
    in_mesh = np.zeros(n, bool)
    in_mesh[renum[mesh.tv[tris].ravel()]] = True
    if hinge is not None:
        in_mesh[hinge.indices] = True
    pinned = ~np.isnan(mesh.vpin[:nv])
    z = guess[:nv].copy()
    z[pinned] = mesh.vpin[:nv][pinned]
    fixed = pinned[loc] | ~in_mesh | held[:nv][loc]
    free, kept = np.flatnonzero(~fixed), np.flatnonzero(fixed)
    if len(free):
        mat, rhs, _ = _data_equations(mesh, tris, renum, n, rows=~fixed)  # only the free rows are read
        dg = np.where(in_mesh, eps * 1e-9, 1.0)
        sub, rhs_free = free_system(mat, hinge, eps, dg, rhs, free, kept, z[loc[kept]])
        z[loc[free]] = solve_spd(sub, rhs_free, guess[loc[free]])
    snap_all(z, zshift)
    z[held[:nv]] = guess[:nv][held[:nv]]
    clamp_heights(mesh, z, zshift, ~held[:nv])
    return z


@cython.ccall
def _region(
    M: MeshArrays, tris: cython.longlong[::1], renum: cython.longlong[::1], loc: cython.longlong[::1]
) -> cython.Py_ssize_t:
    """The vertices of ``tris`` and of their neighbours (the hinges reach each neighbour's far
    corner), in increasing order: loc[:n] (returns n), and renum[v] each one's place there."""
    j: cython.Py_ssize_t
    k: cython.int
    c: cython.int
    s: cython.Py_ssize_t
    v: cython.Py_ssize_t
    for j in range(tris.shape[0]):  # renum as the marks first
        for k in range(3):
            renum[M.tv[tris[j], k]] = 1
            s = M.tn[tris[j], k]
            if s >= 0:
                for c in range(3):
                    renum[M.tv[s, c]] = 1
    n: cython.Py_ssize_t = 0
    for v in range(renum.shape[0]):
        if renum[v]:
            renum[v] = n
            loc[n] = v
            n += 1
    return n


@cython.ccall
def _extend(M: MeshArrays, z: cython.double[::1], known: cython.uchar[::1], tris: cython.longlong[::1]) -> cython.void:
    """Fill the unknown heights of z from the mean of the known vertices of their triangles, twice.
    Only the triangles ``tris`` (increasing) are looked at: they must hold every unknown vertex's
    triangles, and the sums run in the same order as over the whole mesh."""
    tv, tflag = M.tv, M.tflag
    acc: cython.double[::1] = np.zeros(z.shape[0])
    cnt: cython.double[::1] = np.zeros(z.shape[0])
    q: cython.Py_ssize_t
    t: cython.Py_ssize_t
    j: cython.int
    v: cython.Py_ssize_t
    for _ in range(2):
        acc[:] = 0.0
        cnt[:] = 0.0
        for q in range(tris.shape[0]):
            t = tris[q]
            if tflag[t] & FILTERED:
                continue
            s: float = 0.0
            k: cython.int = 0
            unknown: cython.bint = False
            for j in range(3):
                v = tv[t, j]
                if known[v]:
                    s += z[v]
                    k += 1
                else:
                    unknown = True
            if unknown and k > 0:
                for j in range(3):
                    v = tv[t, j]
                    if not known[v]:
                        acc[v] += s / k
                        cnt[v] += 1.0
        for v in range(z.shape[0]):
            if not known[v] and cnt[v] > 0.0:
                z[v] = acc[v] / cnt[v]
                known[v] = True


def extend_heights(mesh, vz, tris=None, repin=True):
    """A guess of every vertex height from ``vz`` of the vertices that existed then.

    New vertices take their pin, or the mean of their known neighbours' heights
    (twice over, for vertices two steps from a known one): the start of the
    next least-squares solve. ``tris``: the live triangles (increasing) that hold
    every new vertex (refine's round: those touching what changed), else all.
    Pinned vertices take their pin again unless ``repin`` is False (the optimiser
    may have moved them: the guard keeps them where they are).
    """
    nv = mesh.nv
    z = np.zeros(nv)
    known = np.zeros(nv, np.uint8)  # bool, as bytes the kernel can take
    k = min(len(vz), nv)
    z[:k] = vz[:k]
    known[:k] = True
    pinned = ~np.isnan(mesh.vpin[:nv])
    if not repin:
        pinned[:k] = False
    z[pinned] = mesh.vpin[:nv][pinned]
    known |= pinned
    if not known.all():
        tris = np.arange(mesh.nt, dtype=np.int64) if tris is None else np.ascontiguousarray(tris, np.int64)
        _extend(mesh.arrays(), z, known, tris)
    return z
