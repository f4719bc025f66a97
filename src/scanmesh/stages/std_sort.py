"""libstdc++'s std::sort and insertion sort of (key, value) pairs, step for step: SciPy's C++
sorts a CSR row's duplicates with them, and the sums of equal keys follow their order, so
``lsq_system`` replays it to keep SciPy's values to the bit."""

import cython


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def std_sort(
    key: cython.longlong[::1], val: cython.double[::1], lo: cython.Py_ssize_t, hi: cython.Py_ssize_t
) -> cython.bint:
    """libstdc++'s std::sort of (key, val) pairs in [lo, hi) by key: its introsort loop (median of
    three, unguarded partition) then its final insertion sort; False where it would heap-sort."""
    if hi - lo < 2:
        return True
    depth: cython.int = 0
    w: cython.Py_ssize_t = hi - lo
    while w > 1:  # 2 * floor(log2(n))
        w >>= 1
        depth += 1
    if not _introsort_loop(key, val, lo, hi, 2 * depth):
        return False
    if hi - lo > 16:
        insertion_sort(key, val, lo, lo + 16)
        for i in range(lo + 16, hi):
            _linear_insert(key, val, i)
    else:
        insertion_sort(key, val, lo, hi)
    return True


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _introsort_loop(
    key: cython.longlong[::1], val: cython.double[::1], lo: cython.Py_ssize_t, hi: cython.Py_ssize_t, depth: cython.int
) -> cython.bint:
    while hi - lo > 16:
        if depth == 0:
            return False
        depth -= 1
        # __unguarded_partition_pivot: the median of (lo + 1, mid, hi - 1) moved to lo
        a: cython.Py_ssize_t = lo + 1
        b: cython.Py_ssize_t = lo + (hi - lo) // 2
        c: cython.Py_ssize_t = hi - 1
        if key[a] < key[b]:
            if key[b] < key[c]:
                _swap(key, val, lo, b)
            elif key[a] < key[c]:
                _swap(key, val, lo, c)
            else:
                _swap(key, val, lo, a)
        elif key[a] < key[c]:
            _swap(key, val, lo, a)
        elif key[b] < key[c]:
            _swap(key, val, lo, c)
        else:
            _swap(key, val, lo, b)
        first: cython.Py_ssize_t = lo + 1
        last: cython.Py_ssize_t = hi
        while True:  # __unguarded_partition around key[lo]
            while key[first] < key[lo]:
                first += 1
            last -= 1
            while key[lo] < key[last]:
                last -= 1
            if not (first < last):
                break
            _swap(key, val, first, last)
            first += 1
        if not _introsort_loop(key, val, first, hi, depth):
            return False
        hi = first
    return True


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _swap(
    key: cython.longlong[::1], val: cython.double[::1], i: cython.Py_ssize_t, j: cython.Py_ssize_t
) -> cython.void:
    key[i], key[j] = key[j], key[i]
    val[i], val[j] = val[j], val[i]


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def insertion_sort(
    key: cython.longlong[::1], val: cython.double[::1], lo: cython.Py_ssize_t, hi: cython.Py_ssize_t
) -> cython.void:
    i: cython.Py_ssize_t
    for i in range(lo + 1, hi):
        if key[i] < key[lo]:  # to the front: everything before moves one up
            k = key[i]
            v = val[i]
            j: cython.Py_ssize_t = i
            while j > lo:
                key[j] = key[j - 1]
                val[j] = val[j - 1]
                j -= 1
            key[lo] = k
            val[lo] = v
        else:
            _linear_insert(key, val, i)


@cython.cfunc
@cython.nogil
@cython.exceptval(check=False)
def _linear_insert(key: cython.longlong[::1], val: cython.double[::1], i: cython.Py_ssize_t) -> cython.void:
    k = key[i]
    v = val[i]
    j: cython.Py_ssize_t = i
    while k < key[j - 1]:
        key[j] = key[j - 1]
        val[j] = val[j - 1]
        j -= 1
    key[j] = k
    val[j] = v
