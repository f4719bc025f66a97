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
    """Max |z - mesh(x, y)| of the points, each in the triangle holding it."""
    worst = 0.0
    for p in points:
        for t in tri:
            lam = barycentric(vxyz[t, :2], p[None, :2])[0]
            if (lam >= -1e-9).all():
                worst = max(worst, abs(p[2] - lam @ vxyz[t, 2]))
                break
    return worst
