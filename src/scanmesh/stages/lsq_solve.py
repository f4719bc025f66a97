"""Solving the least-squares heights' system (``lsq``): conjugate gradients from the last round's
heights when there are some, else SciPy's compiled SuperLU, called as its ``splu`` calls it but
without importing ``scipy.sparse`` (docs/decisions.md). Both give SciPy's own answer to the bit."""

import importlib.machinery
import importlib.util
import os
import sys
import threading

import cython
import numpy as np

from ..core.tolerances import LSQ_CG_MAXITER, LSQ_CG_RTOL, LU_OPTIONS, LU_ORDER


def solve_spd(mat, rhs, guess=None):
    """Solve the symmetric positive definite ``mat`` x = ``rhs``.

    With a guess (the previous round's heights), conjugate gradients with a
    Jacobi preconditioner (``cg_jacobi``), which converges in a few dozen steps
    when a round changed the mesh only locally; else, or when they do not
    converge, a sparse LU factorisation in symmetric mode.  The mesh error is
    measured afterwards on the heights found, so the tolerance only costs
    optimality.
    """
    if guess is not None:
        x = np.array(guess, dtype=np.float64)
        ok = cg_jacobi(
            mat.indptr, mat.indices, mat.data, 1.0 / mat.diagonal(),
            np.ascontiguousarray(rhs, np.float64), x, LSQ_CG_RTOL, LSQ_CG_MAXITER,
        )  # fmt: skip
        if ok:
            return x
    try:
        lu = splu(mat)
    except RuntimeError as exc:  # SuperLU's own allocation failure is a RuntimeError, not a MemoryError
        if "memory" in str(exc).lower() or "malloc" in str(exc).lower():
            raise MemoryError(str(exc)) from None
        raise
    return lu.solve(rhs)


def splu(mat):
    """SuperLU's factors of the CSR ``mat``: what ``scipy.sparse.linalg.splu(mat.tocsc(),
    permc_spec=LU_ORDER, options=LU_OPTIONS)`` gives, the same call of SciPy's compiled module
    with the same arrays and options, without importing scipy.sparse (``superlu``)."""
    data, rows, colptr = mat.tocsc()
    options = dict(DiagPivotThresh=None, ColPerm=LU_ORDER, PanelSize=None, Relax=None)  # splu's own
    options.update(LU_OPTIONS)
    try:
        return superlu().gstrf(
            mat.shape[0], len(data), data, rows.astype(np.intc), colptr.astype(np.intc),
            csc_construct_func=_csc_array, ilu=False, options=options,
        )  # fmt: skip
    except TypeError:  # a SciPy whose module takes other arguments: its own splu
        import scipy.sparse.linalg

        return scipy.sparse.linalg.splu(mat.scipy().tocsc(), permc_spec=LU_ORDER, options=LU_OPTIONS)


def _csc_array(*args, **kwargs):  # the factors' L and U, made only if asked for
    import scipy.sparse

    return scipy.sparse.csc_array(*args, **kwargs)


SUPERLU = "scipy.sparse.linalg._dsolve._superlu"
_SUPERLU = []
_SUPERLU_LOCK = threading.Lock()


def superlu():
    """SciPy's SuperLU module, loaded from its file alone (or as imported already): importing it
    the usual way runs scipy.sparse.linalg's package, with scipy.sparse, scipy.linalg and the
    array-API layer, about 0.15 s of every command; the compiled module needs only numpy. Where
    SciPy lays its files out otherwise, the usual import."""
    with _SUPERLU_LOCK:  # a threaded tiled run's first solves, at once
        if not _SUPERLU:
            _SUPERLU.append(sys.modules.get(SUPERLU) or _superlu_alone() or importlib.import_module(SUPERLU))
    return _SUPERLU[0]


def _superlu_alone():
    spec = importlib.util.find_spec("scipy")  # finds the package without running it
    if spec is None or not spec.submodule_search_locations:
        return None
    where = os.path.join(spec.submodule_search_locations[0], "sparse", "linalg", "_dsolve")
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = os.path.join(where, "_superlu" + suffix)
        if os.path.exists(path):
            loader = importlib.machinery.ExtensionFileLoader(SUPERLU, path)
            module = importlib.util.module_from_spec(
                importlib.util.spec_from_file_location(SUPERLU, path, loader=loader)
            )
            loader.exec_module(module)
            return module
    return None


@cython.ccall
def cg_jacobi(
    ap: cython.longlong[::1],
    aj: cython.longlong[::1],
    ax: cython.double[::1],
    inv_diag: cython.double[::1],
    b,
    x,
    rtol: cython.double,
    maxiter: cython.Py_ssize_t,
) -> cython.bint:
    """Conjugate gradients on the CSR matrix (ap, aj, ax) from ``x`` (in place), Jacobi-preconditioned;
    True when the residual's norm fell below rtol |b| within maxiter steps.

    SciPy's ``cg`` step for step (1.12 and later, M = diag(inv_diag)): the same products in
    the same order, its dot products and norms by numpy's BLAS as it takes them, so the same
    heights to the bit, without a linear-operator call chain per product (a later round's
    solve of a few hundred rows spent 90% of its time there)."""
    n: cython.Py_ssize_t = ap.shape[0] - 1
    r_, z_, p_, q_ = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    bv: cython.double[::1] = b
    xv: cython.double[::1] = x
    r: cython.double[::1] = r_
    z: cython.double[::1] = z_
    p: cython.double[::1] = p_
    q: cython.double[::1] = q_
    dot = np.dot
    bnrm2: cython.double = np.sqrt(dot(b, b))
    atol: cython.double = max(0.0, rtol * bnrm2)
    if bnrm2 == 0.0:
        xv[:] = bv  # as SciPy, which returns b itself
        return True
    i: cython.Py_ssize_t
    if np.any(x):
        _csr_matvec(ap, aj, ax, xv, q)
        for i in range(n):
            r[i] = bv[i] - q[i]
    else:
        r[:] = bv
    rho_prev: cython.double = 0.0
    rho: cython.double
    alpha: cython.double
    beta: cython.double
    it: cython.Py_ssize_t
    for it in range(maxiter):
        if np.sqrt(dot(r_, r_)) < atol:
            return True
        for i in range(n):
            z[i] = inv_diag[i] * r[i]
        rho = dot(r_, z_)
        if it > 0:
            beta = rho / rho_prev
            for i in range(n):
                p[i] = p[i] * beta
            for i in range(n):
                p[i] = p[i] + z[i]
        else:
            p[:] = z
        _csr_matvec(ap, aj, ax, p, q)
        alpha = rho / dot(p_, q_)
        for i in range(n):
            xv[i] = xv[i] + alpha * p[i]
        for i in range(n):
            r[i] = r[i] - alpha * q[i]
        rho_prev = rho
    return False


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _csr_matvec(
    ap: cython.longlong[::1], aj: cython.longlong[::1], ax: cython.double[::1], v: cython.double[::1],
    out: cython.double[::1],
) -> cython.void:  # fmt: skip
    """out = A v, each row summed from 0 in its stored order (SciPy's csr_matvec)."""
    i: cython.Py_ssize_t
    k: cython.Py_ssize_t
    for i in range(out.shape[0]):
        s: cython.double = 0.0
        for k in range(ap[i], ap[i + 1]):
            s += ax[k] * v[aj[k]]
        out[i] = s
