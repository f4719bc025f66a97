"""Stage: fit. Least-squares planes (paper 3.5, eq. 1-2) and vertex heights (unification).

A triangle's points occupy one contiguous range ``[start, start + count)`` of
the point arrays, so every kernel here is a loop over a slice.

Per-triangle statistics (``tstat`` columns, see ``ST_*``) are gathered in the
same pass as the plane sums: the nearest point to each vertex and side
midpoint (section 3.7), the farthest point from each vertex (category 1) and
the z range of the points (quality, 3.9).

Vertex heights are one function per rule: the paper's z_max / z_min / z_avg
of the incident planes (``vertex_heights``) and our least-squares heights
over shared vertices (``lsq_heights``), which need no plane per triangle and
hold pinned vertices at their points' heights.  ``unify`` picks among rules.
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from numba import njit, prange

from .layout import FILTERED, FIT_DEGENERATE, FIT_EMPTY, FIT_OK, N_STAT, ST_LEVERAGE, ST_ZMAX, ST_ZMIN
from .tolerances import (
    COLLINEAR_REL,
    LSQ_CG_MAXITER,
    LSQ_CG_RTOL,
    LSQ_PRIOR_WEIGHT,
    MAX_LEVERAGE,
    MIN_POINTS_FIT,
    NUMBA_OPTS,
)

# vertex height rules (paper 3.5: one rule for all vertices); Z_LSQ is ours
Z_MAX, Z_MIN, Z_AVG, Z_LSQ = 0, 1, 2, 3
Z_RULE_NAMES = ("z_max", "z_min", "z_avg", "z_lsq")
PAPER_RULES = (Z_MAX, Z_MIN, Z_AVG)


@njit(**NUMBA_OPTS)
def _plane_from_sums(count, sx, sy, sz, sxx, sxy, syy, sxz, syz, cx, cy, zr):
    """The least-squares plane from sums about (cx, cy, zr): (ok, A, B, C, mean x, mean y, cxx, cxy, cyy, det)."""
    n = float(count)
    mx = sx / n
    my = sy / n
    mz = sz / n
    cxx = sxx - n * mx * mx
    cxy = sxy - n * mx * my
    cyy = syy - n * my * my
    cxz = sxz - n * mx * mz
    cyz = syz - n * my * mz
    det = cxx * cyy - cxy * cxy
    tr = cxx + cyy
    if not (tr > 0.0) or det <= COLLINEAR_REL * tr * tr:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    a = (cxz * cyy - cyz * cxy) / det
    b = (cyz * cxx - cxz * cxy) / det
    c = (mz + zr) - a * (mx + cx) - b * (my + cy)
    return True, a, b, c, mx + cx, my + cy, cxx, cxy, cyy, det


@njit(**NUMBA_OPTS)
def fit_range(px, py, pz, start, count, x0, y0, x1, y1, x2, y2, plane, stat):
    """Fit z = A x + B y + C to points [start, start+count) of a triangle.

    Writes (A, B, C) into ``plane`` and the statistics into ``stat``; returns
    (status, independent error).  The sums are taken about the triangle's
    centroid so they stay well conditioned whatever the coordinates.
    """
    for k in range(N_STAT):
        stat[k] = 0.0
    plane[0] = 0.0
    plane[1] = 0.0
    plane[2] = 0.0
    if count == 0:
        return FIT_EMPTY, 0.0
    cx = (x0 + x1 + x2) / 3.0
    cy = (y0 + y1 + y2) / 3.0
    zr = pz[start]
    m0x = 0.5 * (x0 + x1)
    m0y = 0.5 * (y0 + y1)
    m1x = 0.5 * (x1 + x2)
    m1y = 0.5 * (y1 + y2)
    m2x = 0.5 * (x2 + x0)
    m2y = 0.5 * (y2 + y0)
    ns0 = ns1 = ns2 = nm0 = nm1 = nm2 = np.inf
    fs0 = fs1 = fs2 = 0.0
    zmin = np.inf
    zmax = -np.inf
    sx = sy = sz = sxx = sxy = syy = sxz = syz = 0.0
    for i in range(start, start + count):
        x = px[i]
        y = py[i]
        z = pz[i]
        d = (x - x0) ** 2 + (y - y0) ** 2
        ns0 = min(ns0, d)
        fs0 = max(fs0, d)
        d = (x - x1) ** 2 + (y - y1) ** 2
        ns1 = min(ns1, d)
        fs1 = max(fs1, d)
        d = (x - x2) ** 2 + (y - y2) ** 2
        ns2 = min(ns2, d)
        fs2 = max(fs2, d)
        nm0 = min(nm0, (x - m0x) ** 2 + (y - m0y) ** 2)
        nm1 = min(nm1, (x - m1x) ** 2 + (y - m1y) ** 2)
        nm2 = min(nm2, (x - m2x) ** 2 + (y - m2y) ** 2)
        zmin = min(zmin, z)
        zmax = max(zmax, z)
        dx = x - cx
        dy = y - cy
        dz = z - zr
        sx += dx
        sy += dy
        sz += dz
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
        sxz += dx * dz
        syz += dy * dz
    stat[0] = np.sqrt(ns0)
    stat[1] = np.sqrt(ns1)
    stat[2] = np.sqrt(ns2)
    stat[3] = np.sqrt(nm0)
    stat[4] = np.sqrt(nm1)
    stat[5] = np.sqrt(nm2)
    stat[6] = np.sqrt(fs0)
    stat[7] = np.sqrt(fs1)
    stat[8] = np.sqrt(fs2)
    stat[ST_ZMIN] = zmin
    stat[ST_ZMAX] = zmax
    if count < MIN_POINTS_FIT:
        return FIT_DEGENERATE, 0.0
    ok, a, b, c, gx, gy, cxx, cxy, cyy, det = _plane_from_sums(count, sx, sy, sz, sxx, sxy, syy, sxz, syz, cx, cy, zr)
    if not ok:
        return FIT_DEGENERATE, 0.0
    plane[0] = a
    plane[1] = b
    plane[2] = c
    # leverage h = 1/n + d^T C^-1 d of each vertex (d from the points' mean):
    # how much a plane fitted to these points amplifies their noise there
    n = float(count)
    for k in range(3):
        if k == 0:
            dx, dy = x0 - gx, y0 - gy
        elif k == 1:
            dx, dy = x1 - gx, y1 - gy
        else:
            dx, dy = x2 - gx, y2 - gy
        stat[ST_LEVERAGE + k] = 1.0 / n + (dx * dx * cyy - 2.0 * dx * dy * cxy + dy * dy * cxx) / det
    err = 0.0
    for i in range(start, start + count):
        e = abs(pz[i] - (a * px[i] + b * py[i] + c))
        if e > err:
            err = e
    return FIT_OK, err


@njit(**NUMBA_OPTS)
def snap(v, shift):
    """The float64 value of ``v`` once written as float32 at ``v + shift``."""
    return np.float64(np.float32(v + shift)) - shift


@njit(**NUMBA_OPTS)
def vertex_heights(nt, nv, tv, tplane, tstat, tflag, vx, vy, rule, zshift, max_leverage, out_z):
    """Give every vertex one z from the planes of its unfiltered triangles.

    ``rule`` is Z_MAX, Z_MIN or Z_AVG (paper 3.5).  A plane whose leverage at
    the vertex exceeds ``max_leverage`` (it extrapolates from a few points far
    away) is left out when the vertex has a better one; with dense points no
    plane is left out and this is the paper's rule.  Vertices with no
    unfiltered triangle get 0 (they are not written).  Heights are snapped to float32 so
    the mesh measured here is the mesh written to the STL.
    """
    zmax = np.full(nv, -np.inf)
    zmin = np.full(nv, np.inf)
    zsum = np.zeros(nv)
    cnt = np.zeros(nv, np.int32)
    best_h = np.full(nv, np.inf)
    for t in range(nt):
        if tflag[t] & FILTERED:
            continue
        for k in range(3):
            v = tv[t, k]
            best_h[v] = min(best_h[v], tstat[t, ST_LEVERAGE + k])
    for t in range(nt):
        if tflag[t] & FILTERED:
            continue
        a = tplane[t, 0]
        b = tplane[t, 1]
        c = tplane[t, 2]
        for k in range(3):
            v = tv[t, k]
            h = tstat[t, ST_LEVERAGE + k]
            if h > max_leverage and h > best_h[v]:
                continue
            z = a * vx[v] + b * vy[v] + c
            zmax[v] = max(zmax[v], z)
            zmin[v] = min(zmin[v], z)
            zsum[v] += z
            cnt[v] += 1
    for v in range(nv):
        if cnt[v] == 0:
            out_z[v] = 0.0
        elif rule == Z_MAX:
            out_z[v] = snap(zmax[v], zshift)
        elif rule == Z_MIN:
            out_z[v] = snap(zmin[v], zshift)
        else:
            out_z[v] = snap(zsum[v] / cnt[v], zshift)


@njit(**NUMBA_OPTS)
def facet_plane(x0, y0, z0, x1, y1, z1, x2, y2, z2):
    """Coefficients (A, B, C) of the plane through three vertices."""
    ux = x1 - x0
    uy = y1 - y0
    uz = z1 - z0
    wx = x2 - x0
    wy = y2 - y0
    wz = z2 - z0
    d = ux * wy - uy * wx
    a = (uz * wy - uy * wz) / d
    b = (ux * wz - uz * wx) / d
    return a, b, z0 - a * x0 - b * y0


@njit(**NUMBA_OPTS)
def triangle_error(tv, ts, tc, vx, vy, vz, px, py, pz, t):
    """Mesh (C0) error of triangle t: max |z - mesh(x, y)| over its points."""
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    a, b, c = facet_plane(vx[i0], vy[i0], vz[i0], vx[i1], vy[i1], vz[i1], vx[i2], vy[i2], vz[i2])
    e = 0.0
    for i in range(ts[t], ts[t] + tc[t]):
        d = abs(pz[i] - (a * px[i] + b * py[i] + c))
        if d > e:
            e = d
    return e


@njit(parallel=True, **NUMBA_OPTS)
def c0_errors(tris, tv, ts, tc, tflag, vx, vy, vz, px, py, pz, out_err):
    """Mesh (C0) error of each triangle of ``tris``: max |z - mesh(x, y)| over its points."""
    for j in prange(tris.shape[0]):
        t = tris[j]
        if tflag[t] & FILTERED:
            out_err[t] = 0.0
            continue
        out_err[t] = triangle_error(tv, ts, tc, vx, vy, vz, px, py, pz, t)


@njit(parallel=True, **NUMBA_OPTS)
def fit_all(nt, tv, ts, tc, vx, vy, px, py, pz, tplane, terr, tstat, tflag, strict):
    """Fit every triangle; with ``strict`` (the paper, 3.4) filter those with too few or collinear points."""
    for t in prange(nt):
        a = tv[t, 0]
        b = tv[t, 1]
        c = tv[t, 2]
        st, err = fit_range(px, py, pz, ts[t], tc[t], vx[a], vy[a], vx[b], vy[b], vx[c], vy[c], tplane[t], tstat[t])
        terr[t] = err
        tflag[t] = FILTERED if (strict and st != FIT_OK) else 0


def fit_mesh(mesh, strict):
    """``fit_all`` over a Mesh's first ``mesh.nt`` triangles (planes, errors and stats in place)."""
    m = mesh
    fit_all(m.nt, m.tv, m.ts, m.tc, m.vx, m.vy, m.px, m.py, m.pz, m.tplane, m.terr, m.tstat, m.tflag, strict)


@njit(parallel=True, **NUMBA_OPTS)
def local_normal_equations(tris, tv, ts, tc, tflag, vx, vy, px, py, pz, out_m, out_r):
    """Blocks of the least-squares system for vertex heights, one per triangle of ``tris``.

    With barycentric coordinates l_a of each point, out_m[j] holds the upper
    triangle of sum(l_a l_b) (order 00, 01, 02, 11, 12, 22) and out_r[j]
    sum(l_a z), for t = tris[j].
    """
    for j in prange(tris.shape[0]):
        t = tris[j]
        for k in range(6):
            out_m[j, k] = 0.0
        for k in range(3):
            out_r[j, k] = 0.0
        if tflag[t] & FILTERED:
            continue
        i0 = tv[t, 0]
        i1 = tv[t, 1]
        i2 = tv[t, 2]
        x0, y0 = vx[i0], vy[i0]
        ax, ay = vx[i1] - x0, vy[i1] - y0
        bx, by = vx[i2] - x0, vy[i2] - y0
        d = ax * by - ay * bx
        m00 = m01 = m02 = m11 = m12 = m22 = r0 = r1 = r2 = 0.0
        for i in range(ts[t], ts[t] + tc[t]):
            qx = px[i] - x0
            qy = py[i] - y0
            l1 = (qx * by - qy * bx) / d
            l2 = (ax * qy - ay * qx) / d
            l0 = 1.0 - l1 - l2
            z = pz[i]
            m00 += l0 * l0
            m01 += l0 * l1
            m02 += l0 * l2
            m11 += l1 * l1
            m12 += l1 * l2
            m22 += l2 * l2
            r0 += l0 * z
            r1 += l1 * z
            r2 += l2 * z
        out_m[j, 0] = m00
        out_m[j, 1] = m01
        out_m[j, 2] = m02
        out_m[j, 3] = m11
        out_m[j, 4] = m12
        out_m[j, 5] = m22
        out_r[j, 0] = r0
        out_r[j, 1] = r1
        out_r[j, 2] = r2


@njit(**NUMBA_OPTS)
def snap_all(z, zshift):
    for i in range(z.shape[0]):
        z[i] = snap(z[i], zshift)


def hinge_rows(tv, tn, tris, live, vx, vy):
    """Sparse rows (E, V) of the hinge residuals of the sides of ``tris`` with a live triangle across.

    For side a -> b of t = (a, b, c) with the live neighbour (b, a, d), the
    residual is z_d minus the plane of t at d: zero for any plane, so a prior
    on it bends the mesh as little as it can without biasing planar data.
    Each side is taken once (from its lower-numbered triangle when both are in ``tris``).
    """
    rows, cols, vals = [], [], []
    e = 0
    in_tris = np.zeros(len(live), bool)
    in_tris[tris] = True
    for k in range(3):
        t = tris
        n = tn[t, k]
        ok = n >= 0
        nk = n[ok]
        ok[ok] = live[nk] & ((nk > t[ok]) | ~in_tris[nk])
        t, n = t[ok], n[ok]
        a, b, c = tv[t, k], tv[t, (k + 1) % 3], tv[t, (k + 2) % 3]
        d = np.full(len(t), -1, np.int64)
        for j in range(3):
            hit = (tv[n, j] == b) & (tv[n, (j + 1) % 3] == a)
            d[hit] = tv[n[hit], (j + 2) % 3]
        x0, y0, x1, y1, x2, y2 = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
        den = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        l1 = ((vx[d] - x0) * (y2 - y0) - (x2 - x0) * (vy[d] - y0)) / den
        l2 = ((x1 - x0) * (vy[d] - y0) - (vx[d] - x0) * (y1 - y0)) / den
        r = e + np.arange(len(t))
        rows += [r, r, r, r]
        cols += [d, a, b, c]
        vals += [np.ones(len(t)), -(1.0 - l1 - l2), -l1, -l2]
        e += len(t)
    if e == 0:
        return None
    return scipy.sparse.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(e, len(vx))
    ).tocsr()


# SuperLU on an SPD matrix: a symmetric fill-reducing order, and the diagonal as the pivot (stable
# for SPD). Its default partial pivoting (threshold 1.0) breaks the order: measured on 1,393 points
# under a 100x50 grid (the hinge prior alone holds most vertices), 8.1 M factor entries and 2.4 s
# per solve against 0.70 M and 0.03 s.
LU_ORDER = "MMD_AT_PLUS_A"
LU_OPTIONS = dict(SymmetricMode=True, DiagPivotThresh=0.0)


def solve_spd(mat, rhs, guess=None):
    """Solve the symmetric positive definite ``mat`` x = ``rhs``.

    With a guess (the previous round's heights), conjugate gradients with a
    Jacobi preconditioner, which converges in a few dozen steps when a round
    changed the mesh only locally; else, or when they do not converge, a
    sparse LU factorisation in symmetric mode.  The mesh error is measured
    afterwards on the heights found, so the tolerance only costs optimality.
    """
    if guess is not None:
        inv_diag = 1.0 / mat.diagonal()
        pre = scipy.sparse.linalg.LinearOperator(mat.shape, matvec=lambda v: inv_diag * v, dtype=np.float64)
        x, info = scipy.sparse.linalg.cg(mat, rhs, x0=guess, rtol=LSQ_CG_RTOL, maxiter=LSQ_CG_MAXITER, M=pre)
        if info == 0:
            return x
    lu = scipy.sparse.linalg.splu(mat.tocsc(), permc_spec=LU_ORDER, options=LU_OPTIONS)
    return lu.solve(rhs)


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
    m = np.zeros((len(tris), 6))
    r = np.zeros((len(tris), 3))
    local_normal_equations(
        tris, mesh.tv, mesh.ts, mesh.tc, mesh.tflag, mesh.vx, mesh.vy, mesh.px, mesh.py, mesh.pz, m, r
    )
    tri = mesh.tv[tris].astype(np.int64)
    a, b = np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2])
    upper = a != b
    rows = np.concatenate([tri[:, a].ravel(), tri[:, b[upper]].ravel()])
    cols = np.concatenate([tri[:, b].ravel(), tri[:, a[upper]].ravel()])
    data = np.concatenate([m.ravel(), m[:, upper].ravel()])
    mat = scipy.sparse.coo_matrix((data, (rows, cols)), shape=(nv, nv)).tocsr()
    rhs = np.bincount(tri.ravel(), weights=r.ravel(), minlength=nv)
    if held is None or mesh.lsq_eps is None:
        diag = mat.diagonal()
        has_points = diag > 0
        mesh.lsq_eps = weight * (float(np.median(diag[has_points])) if has_points.any() else 1.0)
    eps = mesh.lsq_eps
    hinge = hinge_rows(
        mesh.tv[:nt].astype(np.int64), mesh.tn[:nt].astype(np.int64), tris, live_mask, mesh.vx[:nv], mesh.vy[:nv]
    )
    if hinge is not None:
        mat = mat + eps * (hinge.T @ hinge)
    in_mesh = np.zeros(nv, bool)
    in_mesh[tri.ravel()] = True
    if hinge is not None:
        in_mesh[np.unique(hinge.indices)] = True
    # a tiny pull to 0 keeps a mesh without any data definite
    mat = (mat + scipy.sparse.diags(np.where(in_mesh, eps * 1e-9, 1.0))).tocsr()
    pinned = ~np.isnan(mesh.vpin[:nv])
    z = np.zeros(nv) if guess is None else guess[:nv].copy()
    z[pinned] = mesh.vpin[:nv][pinned]
    fixed = pinned | ~in_mesh
    if held is not None:
        fixed |= held[:nv]
    free = np.flatnonzero(~fixed)
    if len(free):
        g = None if guess is None else guess[free]
        sub = mat[free]
        rhs_free = rhs[free] - sub[:, np.flatnonzero(fixed)] @ z[fixed]
        z[free] = solve_spd(sub[:, free].tocsr(), rhs_free, g)
    if held is None:
        z[~in_mesh] = 0.0
    snap_all(z, zshift)
    if held is not None:
        z[held[:nv]] = guess[:nv][held[:nv]]
    return z


class Heights(NamedTuple):
    """Vertex heights of one unification, and the mesh (C0) error they give."""

    vz: np.ndarray  # (V,) vertex z, centred, float32-exact once shifted
    err_t: np.ndarray  # (T,) max |z - mesh(x, y)| over each triangle's points
    error: float  # the mesh error: the max of err_t over live triangles
    rule: int  # the Z_* rule that won


@njit(**NUMBA_OPTS)
def _extend(tv, tflag, nt, vpin, z, known):
    """Fill the unknown heights of z from the mean of the known vertices of their triangles, twice."""
    acc = np.zeros(z.shape[0])
    cnt = np.zeros(z.shape[0])
    for _ in range(2):
        acc[:] = 0.0
        cnt[:] = 0.0
        for t in range(nt):
            if tflag[t] & FILTERED:
                continue
            s = 0.0
            k = 0
            unknown = False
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


def extend_heights(mesh, vz):
    """A guess of every vertex height from ``vz`` of the vertices that existed then.

    New vertices take their pin, or the mean of their known neighbours' heights
    (twice over, for vertices two steps from a known one): the start of the
    next least-squares solve.
    """
    nv = mesh.nv
    z = np.zeros(nv)
    known = np.zeros(nv, np.bool_)
    k = min(len(vz), nv)
    z[:k] = vz[:k]
    known[:k] = True
    pinned = ~np.isnan(mesh.vpin[:nv])
    z[pinned] = mesh.vpin[:nv][pinned]
    known |= pinned
    if not known.all():
        _extend(mesh.tv, mesh.tflag, mesh.nt, mesh.vpin, z, known)
    return z


def unify(mesh, zshift, rules=(Z_LSQ,), max_leverage=MAX_LEVERAGE, guess=None, local=None):
    """Vertex unification (paper 3.5, stages 1 and 3): one height rule for all vertices.

    Each rule of ``rules`` gives a candidate; the one with the lowest mesh
    error wins.  The paper uses ``PAPER_RULES`` (z_max, z_min, z_avg of the
    incident planes); ours is least squares with pinned vertices.  A plane
    whose leverage at a vertex exceeds ``max_leverage`` is left out of that
    vertex's paper candidates when a better one exists (``np.inf`` turns the
    guard off, as the paper has it).  ``guess`` (the previous heights, see
    ``extend_heights``) starts the least-squares solve.

    ``local`` = (previous Heights, free vertex mask, the live triangles
    touching a free vertex): least squares only, the vertices outside the
    mask held, and only those triangles measured again (refine's later rounds, where a round changes a
    few places).
    """
    nt, nv = mesh.nt, mesh.nv
    if local is not None:
        prev, free, touch = local
        vz = lsq_heights(mesh, zshift, tris=touch, held=~free, guess=guess)
        err_t = np.zeros(nt)
        err_t[: len(prev.err_t)] = prev.err_t[:nt]
        c0_errors(touch, mesh.tv, mesh.ts, mesh.tc, mesh.tflag, mesh.vx, mesh.vy, vz, mesh.px, mesh.py, mesh.pz, err_t)
        return Heights(vz, err_t, float(err_t.max()) if nt else 0.0, Z_LSQ)  # filtered triangles hold 0
    best = None
    every = np.arange(nt)
    for rule in rules:
        if rule == Z_LSQ:
            vz = lsq_heights(mesh, zshift, guess=guess)
        else:
            vz = np.zeros(nv)
            vertex_heights(
                nt, nv, mesh.tv, mesh.tplane, mesh.tstat, mesh.tflag, mesh.vx, mesh.vy, rule, zshift, max_leverage, vz
            )
        err_t = np.zeros(nt)
        c0_errors(every, mesh.tv, mesh.ts, mesh.tc, mesh.tflag, mesh.vx, mesh.vy, vz, mesh.px, mesh.py, mesh.pz, err_t)
        err = float(err_t.max()) if nt else 0.0
        if best is None or err < best.error:
            best = Heights(vz, err_t, err, rule)
    return best
