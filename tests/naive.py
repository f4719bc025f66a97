"""Plain NumPy twins of the kernels, written for clarity, not speed (stumpy's tests/naive.py is the model)."""

import numpy as np


def orient(a, b, q):
    """Twice the signed area of (a, b, q) for rows q."""
    return (b[0] - a[0]) * (q[:, 1] - a[1]) - (b[1] - a[1]) * (q[:, 0] - a[0])


def plane_fit(x, y, z):
    """(A, B, C) of z = A x + B y + C by least squares."""
    coef, *_ = np.linalg.lstsq(np.column_stack([x, y, np.ones_like(x)]), z, rcond=None)
    return coef


def barycentric(tri_xy, q):
    """Barycentric coordinates (N, 3) of points q (N, 2) in the triangle tri_xy (3, 2)."""
    t = np.column_stack([tri_xy[1] - tri_xy[0], tri_xy[2] - tri_xy[0]])
    l12 = np.linalg.solve(t, (q - tri_xy[0]).T).T
    return np.column_stack([1 - l12.sum(axis=1), l12])


def mesh_heights_lsq(vxy, tri, points, pinned=None):
    """Vertex heights minimising sum (z - mesh(x, y))^2 by a dense solve (every vertex sees points)."""
    n = len(vxy)
    rows = []
    for p in points:
        for t in tri:
            lam = barycentric(vxy[t], p[None, :2])[0]
            if (lam >= -1e-12).all():
                row = np.zeros(n)
                row[t] = lam
                rows.append((row, p[2]))
                break
    a = np.array([r for r, _ in rows])
    b = np.array([z for _, z in rows])
    if pinned:
        fixed = np.array(sorted(pinned))
        free = np.setdiff1d(np.arange(n), fixed)
        zf = np.array([pinned[i] for i in fixed])
        sol, *_ = np.linalg.lstsq(a[:, free], b - a[:, fixed] @ zf, rcond=None)
        z = np.zeros(n)
        z[free], z[fixed] = sol, zf
        return z
    return np.linalg.lstsq(a, b, rcond=None)[0]


def c0_error(vxyz, tri, points):
    """Max |z - mesh(x, y)| of the points, each in the first triangle holding it."""
    _, err = locate(vxyz, tri, points)
    return float(np.abs(err).max())


def grid_owner(x, y, gx, gy):
    """The grid triangle of each point by the documented rule: the half-open rectangle (the outer
    slabs open outward), then lower (2r) when strictly right of its diagonal, else upper (2r + 1)."""
    nsx, nsy = len(gx) - 1, len(gy) - 1
    i = np.clip(np.searchsorted(gx, x, side="right") - 1, 0, nsx - 1)
    j = np.clip(np.searchsorted(gy, y, side="right") - 1, 0, nsy - 1)
    cross = (gx[i + 1] - gx[i]) * (y - gy[j]) - (gy[j + 1] - gy[j]) * (x - gx[i])
    return 2 * (j * nsx + i) + (cross >= 0)


def filter_poor(tv, tn, filtered, vz, zmin, zmax, limit, flat):
    """The quality filter as a plain loop: drop boundary triangles with T_height / P_height > limit until stable."""
    filtered = filtered.copy()

    def ratio(t):
        th = vz[tv[t]].max() - vz[tv[t]].min()
        ph = zmax[t] - zmin[t]
        return 0.0 if th <= flat else th / max(ph, flat)

    changed = True
    while changed:
        changed = False
        for t in range(len(tv)):
            boundary = any(n < 0 or filtered[n] for n in tn[t])
            if not filtered[t] and boundary and ratio(t) > limit:
                filtered[t] = True
                changed = True
    return filtered


def quadratic_rms(x, y, z):
    """RMS residual (n - 6 degrees of freedom) of z about its least-squares quadratic in x, y."""
    a = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
    coef, *_ = np.linalg.lstsq(a, z, rcond=None)
    r = z - a @ coef
    return np.sqrt(r @ r / (len(z) - 6))


def locate(vxyz, tri, points):
    """Each point's first triangle holding it (-1: none) and its signed error z - mesh(x, y)."""
    owner = np.full(len(points), -1)
    err = np.zeros(len(points))
    for k, t in enumerate(tri):  # one triangle at a time, over every point not yet placed
        free = np.flatnonzero(owner < 0)
        lam = barycentric(vxyz[t, :2], points[free, :2])
        inside = (lam >= -1e-9).all(axis=1)
        owner[free[inside]] = k
        err[free[inside]] = points[free[inside], 2] - lam[inside] @ vxyz[t, 2]
    return owner, err


def barycentric_blocks(vxy, tri, points_of):
    """Per triangle: sum of l l^T (3 x 3) and sum of l z (3,) over its points (the least-squares blocks)."""
    m = np.zeros((len(tri), 3, 3))
    r = np.zeros((len(tri), 3))
    for k, t in enumerate(tri):
        p = points_of[k]
        if len(p):
            lam = barycentric(vxy[t], p[:, :2])
            m[k] = lam.T @ lam
            r[k] = lam.T @ p[:, 2]
    return m, r


def paper_vertex_heights(tv, planes, vxy, rule):
    """z_max, z_min or z_avg (rule 0, 1, 2) of the incident planes at each vertex (NaN: no triangle)."""
    values = [[] for _ in range(len(vxy))]
    for t, (a, b, c) in zip(tv, planes, strict=True):
        for v in t:
            values[v].append(a * vxy[v, 0] + b * vxy[v, 1] + c)
    pick = (np.max, np.min, np.mean)[rule]
    return np.array([pick(z) if z else np.nan for z in values])


def regions(neighbours, member):
    """Connected components of the member triangles over shared sides (scipy's graph labelling)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = np.repeat(np.arange(len(neighbours)), 3)
    n = neighbours.ravel()
    keep = (n >= 0) & member[t] & member[np.maximum(n, 0)]
    graph = coo_matrix((np.ones(keep.sum()), (t[keep], n[keep])), shape=(len(member), len(member)))
    _, label = connected_components(graph, directed=False)
    return np.where(member, label, -1)


def hinge_coo(tv, tn, tris, live, vx, vy, cols_of=None, ncols=None):
    """The hinge rows as the COO of (d, a, b, c) entries per side, side 0 of every triangle first
    (the NumPy form lsq_system.hinge_rows had before its kernel): (rows, cols, vals, shape) or None."""
    rows, cols, vals = [], [], []
    e = 0
    in_tris = np.zeros(len(live), bool)
    in_tris[tris] = True
    for k in range(3):
        t = tris
        n = tn[t, k].astype(np.int64)
        ok = n >= 0
        nk = n[ok]
        ok[ok] = live[nk] & ((nk > t[ok]) | ~in_tris[nk])
        t, n = t[ok], n[ok]
        a, b, c = (tv[t, (k + j) % 3].astype(np.int64) for j in range(3))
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
    col = np.concatenate(cols)
    if cols_of is not None:
        col = cols_of[col]
    return np.concatenate(rows), col, np.concatenate(vals), (e, len(vx) if ncols is None else ncols)
