"""The least-squares system's sparse matrices, made as SciPy makes them, value for value.

``lsq`` solves the heights by conjugate gradients as SciPy's, or by SciPy's SuperLU; building its
matrices with SciPy's sparse algebra (a COO turned CSR, the hinge product H'H, sums, slices) cost
more than the solve, and importing it 0.15 s of every command. These kernels make the same CSR
arrays directly (held in ``CSR``, not SciPy's matrix): every index, and every value summed in
the order SciPy's own C++ sums it (``std::sort``'s for a row's duplicates, ``csr_matmat``'s,
``csr_binop_csr``'s, ``csr_matvec``'s), so the heights, and the reference meshes, keep their bits
(tests/test_kernels.py compares them with SciPy's)."""

import cython
import numpy as np
from cython.parallel import prange

from ..core.threads import cores

if cython.compiled:
    from cython.cimports.scanmesh.stages.std_sort import insertion_sort, std_sort
else:
    from .std_sort import insertion_sort, std_sort


class CSR:
    """A sparse matrix's compressed rows as SciPy's canonical CSR holds them (each row's columns
    increasing, none twice), without SciPy's sparse module: importing it (with the array-API layer
    and scipy.linalg it pulls in) cost about 0.15 s of every command, more than a small mesh's
    whole solve (docs/decisions.md). ``scipy()`` gives SciPy's matrix of the same arrays."""

    __slots__ = ("data", "indices", "indptr", "shape")

    def __init__(self, data, indices, indptr, shape):
        self.data = data
        self.indices = np.asarray(indices, np.int64)
        self.indptr = np.asarray(indptr, np.int64)
        self.shape = (int(shape[0]), int(shape[1]))

    @property
    def nnz(self):
        return int(self.indptr[self.shape[0]])

    def _rows(self):
        """Each stored entry's row."""
        return np.repeat(np.arange(self.shape[0]), np.diff(self.indptr))

    def diagonal(self):
        """The diagonal's values (0 where a row stores none), as SciPy's ``diagonal`` reads them."""
        n = min(self.shape)
        rows = self._rows()
        on = (rows == self.indices[: len(rows)]) & (rows < n)
        d = np.zeros(n)
        d[rows[on]] = self.data[: len(rows)][on]
        return d

    def tocsc(self):
        """The compressed columns (data, row indices, column pointers): SciPy's ``csr_tocsc``, which
        lays each column's entries out in row order (a stable sort by column)."""
        nnz = self.nnz
        cols = self.indices[:nnz]
        order = np.argsort(cols, kind="stable")
        rows = self._rows()
        colptr = np.zeros(self.shape[1] + 1, np.int64)
        np.cumsum(np.bincount(cols, minlength=self.shape[1]), out=colptr[1:])
        return self.data[:nnz][order], rows[order], colptr

    def scipy(self):
        import scipy.sparse

        return scipy.sparse.csr_matrix((self.data, self.indices, self.indptr), shape=self.shape)


def hinge_rows(tv, tn, tris, live, vx, vy, cols_of=None, ncols=None):
    """Sparse rows (E, V) of the hinge residuals of the sides of ``tris`` with a live triangle across.

    For side a -> b of t = (a, b, c) with the live neighbour (b, a, d), the
    residual is z_d minus the plane of t at d: zero for any plane, so a prior
    on it bends the mesh as little as it can without biasing planar data.
    Each side is taken once (from its lower-numbered triangle when both are in ``tris``).
    ``cols_of``: a renumbering of the vertices (``ncols`` of them) for the columns.
    The rows go side 0 of every triangle of ``tris`` first, then side 1, then side 2, each row's
    entries by column: the matrix a COO of (d, a, b, c) entries would make, to the bit.
    """
    tris = np.asarray(tris, np.int64)
    in_tris = np.zeros(len(live), np.uint8)
    in_tris[tris] = 1
    live8 = np.ascontiguousarray(live, np.uint8)
    cols = np.arange(len(vx), dtype=np.int64) if cols_of is None else np.asarray(cols_of, np.int64)
    most = 3 * len(tris)
    indptr = np.zeros(most + 1, np.int64)
    indices = np.empty(4 * most, np.int64)
    data = np.empty(4 * most)
    e = _hinge_fill(tv, tn, tris, live8, in_tris, vx, vy, cols, indptr, indices, data)
    if e == 0:
        return None
    nnz = int(indptr[e])
    return CSR(data[:nnz], indices[:nnz], indptr[: e + 1], (e, len(vx) if ncols is None else ncols))


@cython.ccall
def _hinge_fill(
    tv: cython.int[:, ::1],
    tn: cython.int[:, ::1],
    tris: cython.longlong[::1],
    live: cython.uchar[::1],
    in_tris: cython.uchar[::1],
    vx: cython.double[::1],
    vy: cython.double[::1],
    cols: cython.longlong[::1],
    indptr: cython.longlong[::1],
    indices: cython.longlong[::1],
    data: cython.double[::1],
) -> cython.Py_ssize_t:
    """hinge_rows' CSR arrays; returns the number of rows."""
    e: cython.Py_ssize_t = 0
    nnz: cython.Py_ssize_t = 0
    k: cython.int
    j: cython.int
    i: cython.Py_ssize_t
    for k in range(3):
        for i in range(tris.shape[0]):
            t = tris[i]
            n = tn[t, k]
            if n < 0 or not live[n] or not (n > t or not in_tris[n]):
                continue
            a = tv[t, k]
            b = tv[t, (k + 1) % 3]
            c = tv[t, (k + 2) % 3]
            d: cython.longlong = -1
            for j in range(3):  # the neighbour's corner across a -> b (the last match, as numpy's)
                if tv[n, j] == b and tv[n, (j + 1) % 3] == a:
                    d = tv[n, (j + 2) % 3]
            if d < 0:
                d = vx.shape[0] - 1  # numpy's index -1
            x0, y0, x1, y1, x2, y2 = vx[a], vy[a], vx[b], vy[b], vx[c], vy[c]
            den = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
            l1 = ((vx[d] - x0) * (y2 - y0) - (x2 - x0) * (vy[d] - y0)) / den
            l2 = ((x1 - x0) * (vy[d] - y0) - (vx[d] - x0) * (y1 - y0)) / den
            indices[nnz], indices[nnz + 1], indices[nnz + 2], indices[nnz + 3] = cols[d], cols[a], cols[b], cols[c]
            data[nnz], data[nnz + 1], data[nnz + 2], data[nnz + 3] = 1.0, -(1.0 - l1 - l2), -l1, -l2
            insertion_sort(indices, data, nnz, nnz + 4)  # by column, stably, as CSR sorts four entries
            nnz = _sum_runs(indices, data, nnz, nnz + 4, nnz)  # a repeated column summed (none in a valid mesh)
            e += 1
            indptr[e] = nnz
    return e


def coo_normal(at, m, n):
    """The normal matrix as SciPy makes it from the COO of every triangle's nine entries."""
    a, b = np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2])
    upper = a != b
    rows = np.concatenate([at[:, a].ravel(), at[:, b[upper]].ravel()])
    cols = np.concatenate([at[:, b].ravel(), at[:, a[upper]].ravel()])
    data = np.concatenate([m.ravel(), m[:, upper].ravel()])
    import scipy.sparse  # the reference (tests) and the fallback for a row std::sort would heap-sort

    return scipy.sparse.coo_matrix((data, (rows, cols)), shape=(n, n)).tocsr()


# coo_normal, to the bit, without its COO: SciPy's conversion puts each row's entries in input
# order (the six upper entries of every triangle, then the three lower ones of every triangle),
# sorts every row with libstdc++'s std::sort by column unless all rows are already sorted, and
# sums each column's run left to right. std::sort is not stable: the order of a diagonal's terms,
# and so its last bit, is its introsort's, replayed here step by step (std_sort.py).

ALL_SORTED = 2  # _normal_rows' answer when the rows it was asked for are all sorted and it stopped


def normal_csr(at, m, indptr, indices, data, rows=None):
    """coo_normal's CSR arrays (indptr of n + 1 zeros in); False if a row would need a heap sort.
    ``rows`` (a mask of the n rows): only those rows made, the others left empty, each made row
    to the bit as in the whole matrix (a local solve reads only its free vertices' rows: two
    thirds of a region's rows on Fuji at 2 m are the held ones around it). SciPy sorts every row
    unless all are sorted already, so when every row asked for is sorted, all rows are made."""
    n = indptr.shape[0] - 1
    if rows is not None:
        want = np.ascontiguousarray(rows, np.uint8)
        got = _normal_rows(at, m, indptr, indices, data, want, True)
        if got != ALL_SORTED:
            return bool(got)
        indptr[:] = 0
    return bool(_normal_rows(at, m, indptr, indices, data, np.ones(n, np.uint8), False))


@cython.ccall
def _normal_rows(
    at: cython.longlong[:, ::1],
    m: cython.double[:, ::1],
    indptr: cython.longlong[::1],
    indices: cython.longlong[::1],
    data: cython.double[::1],
    want: cython.uchar[::1],
    stop_if_sorted: cython.bint,
) -> cython.int:
    """normal_csr's rows ``want``: 1 made, 0 if a row would need a heap sort, or ALL_SORTED (with
    ``stop_if_sorted``) when every wanted row came out sorted, before any is sorted or summed."""
    ra = cython.declare(cython.int[9], [0, 0, 0, 1, 1, 2, 1, 2, 2])
    cb = cython.declare(cython.int[9], [0, 1, 2, 1, 2, 2, 0, 0, 1])
    mk = cython.declare(cython.int[9], [0, 1, 2, 3, 4, 5, 1, 2, 4])
    nt: cython.Py_ssize_t = at.shape[0]
    n: cython.Py_ssize_t = indptr.shape[0] - 1
    j: cython.Py_ssize_t
    q: cython.int
    i: cython.Py_ssize_t
    for j in range(nt):
        for q in range(3):
            if want[at[j, q]]:
                indptr[at[j, q] + 1] += 3
    for i in range(n):
        indptr[i + 1] += indptr[i]
    fill_ = np.asarray(indptr[:n]).copy()
    fill: cython.longlong[::1] = fill_
    for part in range(2):  # the six upper entries of every triangle, then the three lower ones
        for j in range(nt):
            for q in range(6 * part, 6 + 3 * part):
                row = at[j, ra[q]]
                if not want[row]:
                    continue
                dest = fill[row]
                indices[dest] = at[j, cb[q]]
                data[dest] = m[j, mk[q]]
                fill[row] = dest + 1
    is_sorted: cython.bint = True
    for i in range(n):
        for dest in range(indptr[i], indptr[i + 1] - 1):
            if indices[dest] > indices[dest + 1]:
                is_sorted = False
                break
        if not is_sorted:
            break
    if is_sorted and stop_if_sorted:
        return ALL_SORTED
    if not is_sorted:
        for i in range(n):
            if not std_sort(indices, data, indptr[i], indptr[i + 1]):
                return 0
    nnz: cython.Py_ssize_t = 0
    end: cython.Py_ssize_t = 0
    for i in range(n):  # csr_sum_duplicates
        start: cython.Py_ssize_t = end
        end = indptr[i + 1]
        nnz = _sum_runs(indices, data, start, end, nnz)
        indptr[i + 1] = nnz
    return 1


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _sum_runs(
    key: cython.longlong[::1],
    val: cython.double[::1],
    lo: cython.Py_ssize_t,
    hi: cython.Py_ssize_t,
    out: cython.Py_ssize_t,
) -> cython.Py_ssize_t:
    """The sorted pairs [lo, hi) with each run of one key summed left to right, written from ``out``
    (at most lo: in place); returns where they end."""
    jj: cython.Py_ssize_t = lo
    while jj < hi:
        k = key[jj]
        x: cython.double = val[jj]
        jj += 1
        while jj < hi and key[jj] == k:
            x += val[jj]
            jj += 1
        key[out] = k
        val[out] = x
        out += 1
    return out


def scipy_free_system(mat, hinge, eps, dg, rhs, free, kept, zk):
    """The free rows' matrix (free x free) and right side, by SciPy's sparse algebra on the CSR
    ``mat`` and ``hinge`` (what ``free_system`` makes, value for value: tests/test_kernels.py)."""
    import scipy.sparse

    mat = mat.scipy()
    if hinge is not None:
        h = hinge.scipy()
        mat = mat + eps * (h.T @ h)
    mat = (mat + scipy.sparse.diags(dg)).tocsr()
    sub = mat[free]
    return sub[:, free].tocsr(), rhs[free] - sub[:, kept] @ zk


def free_system(mat, hinge, eps, dg, rhs, free, kept, zk):
    """scipy_free_system's matrix and right side from ``_free_rows``, value for value (``mat``, ``hinge``: CSR)."""
    n = mat.shape[0]
    slot = np.empty(n, np.int64)
    slot[free] = np.arange(len(free))
    slot[kept] = -1 - np.arange(len(kept))
    if hinge is None:
        hp, hj, hx = np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0)
    else:
        hp, hj, hx = hinge.indptr, hinge.indices, hinge.data  # CSR keeps its indices as int64
    dp = mat.indptr
    # the free rows in a few contiguous parts, one per core (each row's values do not depend on the part)
    parts = int(max(1, min(cores(), len(free) // FREE_ROWS_PART)))
    ap = np.zeros(len(free) + 1, np.int64)
    rhs_free = np.empty(len(free))
    aj, ax = _free_rows(
        dp, mat.indices, mat.data, hp, hj, hx, n, eps, dg, np.asarray(free, np.int64), slot,
        np.ascontiguousarray(zk), rhs, parts, ap, rhs_free,
    )  # fmt: skip
    return CSR(ax, aj, ap, (len(free), len(free))), rhs_free


FREE_ROWS_PART = 4096  # free rows a core's part of _free_rows holds at least


@cython.ccall
def _free_rows(
    dp: cython.longlong[::1],
    dj: cython.longlong[::1],
    dx: cython.double[::1],
    hp: cython.longlong[::1],
    hj: cython.longlong[::1],
    hx: cython.double[::1],
    n: cython.Py_ssize_t,
    eps: cython.double,
    dg: cython.double[::1],
    free: cython.longlong[::1],
    slot: cython.longlong[::1],
    zk: cython.double[::1],
    rhs: cython.double[::1],
    parts: cython.Py_ssize_t,
    ap: cython.longlong[::1],
    rhs_free: cython.double[::1],
):
    """The free rows of D + eps H'H + diag(dg) (D: the data's canonical CSR, H: the hinge rows),
    their free columns as CSR (ap, and the returned column and value arrays) and rhs - (their kept
    columns) zk, the rows in ``parts`` contiguous parts on the cores. Each value as SciPy's chain
    makes it: H'H's entry summed from 0 over the hinges in increasing order (csr_matmat), the three
    matrices added entry by entry with exact zeros dropped (csr_binop_csr), the kept part summed from
    0 in column order (csr_matvec)."""
    ne: cython.Py_ssize_t = hp.shape[0] - 1
    nf: cython.Py_ssize_t = free.shape[0]
    tp_ = np.zeros(n + 1, np.int64)  # H transposed: each vertex's hinges, in increasing order
    tp: cython.longlong[::1] = tp_
    e: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    i: cython.Py_ssize_t
    f: cython.Py_ssize_t
    q: cython.Py_ssize_t
    for jj in range(hj.shape[0]):
        tp[hj[jj] + 1] += 1
    for i in range(n):
        tp[i + 1] += tp[i]
    ti_ = np.empty(hj.shape[0], np.int64)
    tx_ = np.empty(hj.shape[0])
    at_ = tp_[:n].copy()
    ti: cython.longlong[::1] = ti_
    tx: cython.double[::1] = tx_
    at: cython.longlong[::1] = at_
    for e in range(ne):
        for jj in range(hp[e], hp[e + 1]):
            i = hj[jj]
            ti[at[i]] = e
            tx[at[i]] = hx[jj]
            at[i] += 1
    # each row's room: its data entries, four products per hinge at it (a hinge row holds four), the
    # diagonal; the rows written at their room's start, then closed up
    room_ = np.zeros(nf + 1, np.int64)
    room: cython.longlong[::1] = room_
    for f in range(nf):
        i = free[f]
        room[f + 1] = room[f] + (dp[i + 1] - dp[i]) + 4 * (tp[i + 1] - tp[i]) + 1
    aj_ = np.empty(room[nf], np.int64)
    ax_ = np.empty(room[nf])
    aj: cython.longlong[::1] = aj_
    ax: cython.double[::1] = ax_
    sums: cython.double[:, ::1] = np.zeros((parts, n))  # one row of scratch per part
    nxt_ = np.full((parts, n), -1, np.int64)
    nxt: cython.longlong[:, ::1] = nxt_
    row_k: cython.longlong[:, ::1] = np.empty((parts, n), np.int64)
    row_v: cython.double[:, ::1] = np.empty((parts, n))
    end_ = np.zeros(parts, np.int64)
    end: cython.longlong[::1] = end_
    part: cython.Py_ssize_t
    for part in prange(parts, nogil=True, schedule="static"):
        q = room[part * nf // parts]
        for f in range((part * nf) // parts, ((part + 1) * nf) // parts):
            q = _free_row(
                dp, dj, dx, hp, hj, hx, tp, ti, tx, n, eps, dg, free[f], slot, zk, rhs, f, q, aj, ax, rhs_free,
                sums[part], nxt[part], row_k[part], row_v[part],
            )  # fmt: skip
            ap[f + 1] = q
        end[part] = q
    out: cython.Py_ssize_t = 0
    for part in range(parts):  # close up: each part's entries follow the one before (never later)
        lo = (part * nf) // parts
        hi = ((part + 1) * nf) // parts
        shift = room[lo] - out
        for jj in range(room[lo], end[part]):
            aj[jj - shift] = aj[jj]
            ax[jj - shift] = ax[jj]
        for f in range(lo, hi):
            ap[f + 1] -= shift
        out = end[part] - shift
    return aj_[:out], ax_[:out]


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _free_row(
    dp: cython.longlong[::1],
    dj: cython.longlong[::1],
    dx: cython.double[::1],
    hp: cython.longlong[::1],
    hj: cython.longlong[::1],
    hx: cython.double[::1],
    tp: cython.longlong[::1],
    ti: cython.longlong[::1],
    tx: cython.double[::1],
    n: cython.Py_ssize_t,
    eps: cython.double,
    dg: cython.double[::1],
    i: cython.Py_ssize_t,
    slot: cython.longlong[::1],
    zk: cython.double[::1],
    rhs: cython.double[::1],
    f: cython.Py_ssize_t,
    out: cython.Py_ssize_t,
    aj: cython.longlong[::1],
    ax: cython.double[::1],
    rhs_free: cython.double[::1],
    sums: cython.double[::1],
    nxt: cython.longlong[::1],
    row_k: cython.longlong[::1],
    row_v: cython.double[::1],
) -> cython.Py_ssize_t:
    """_free_rows' row i (the f-th free one), written from ``out``; returns where it ends."""
    jj: cython.Py_ssize_t
    kk: cython.Py_ssize_t
    e: cython.Py_ssize_t
    k: cython.Py_ssize_t
    head: cython.longlong = -2
    length: cython.Py_ssize_t = 0
    for jj in range(tp[i], tp[i + 1]):  # csr_matmat's row i of H'H
        e = ti[jj]
        v = tx[jj]
        for kk in range(hp[e], hp[e + 1]):
            k = hj[kk]
            sums[k] += v * hx[kk]
            if nxt[k] == -1:
                nxt[k] = head
                head = k
                length += 1
    m: cython.Py_ssize_t = 0
    for _ in range(length):
        if sums[head] != 0.0:
            row_k[m] = head
            row_v[m] = sums[head] * eps
            m += 1
        k = head
        head = nxt[k]
        nxt[k] = -1
        sums[k] = 0.0
    insertion_sort(row_k, row_v, 0, m)  # by column (distinct)
    # D + eps H'H, then + diag(dg), each merge dropping exact zeros; the free part out
    a_pos: cython.Py_ssize_t = dp[i]
    b_pos: cython.Py_ssize_t = 0
    diag_left: cython.bint = True
    kept_sum: cython.double = 0.0
    while True:
        ka = dj[a_pos] if a_pos < dp[i + 1] else n
        kb = row_k[b_pos] if b_pos < m else n
        k = min(ka, kb)
        if diag_left and i < k:
            k = i
        if k >= n:
            break
        # an entry in one matrix only is x + 0 = x; a sum that is exactly zero (+-0) is dropped by
        # the first merge, and the diagonal's 0 + dg equals it + dg
        if ka == k and kb == k:
            sv = dx[a_pos] + row_v[b_pos]
            a_pos += 1
            b_pos += 1
        elif ka == k:
            sv = dx[a_pos]
            a_pos += 1
        elif kb == k:
            sv = row_v[b_pos]
            b_pos += 1
        else:  # the diagonal, absent from both
            sv = 0.0
        if k == i:
            diag_left = False
            sv = sv + dg[i]
        if sv == 0.0:
            continue
        c = slot[k]
        if c >= 0:
            aj[out] = c
            ax[out] = sv
            out += 1
        else:
            kept_sum += sv * zk[-1 - c]
    rhs_free[f] = rhs[i] - kept_sum
    return out
