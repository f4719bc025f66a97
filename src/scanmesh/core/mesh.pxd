cpdef void _compact(double[::1] px, double[::1] py, double[::1] pz, long long[::1] ts, long long[::1] tc, long long[::1] order, double[::1] qx, double[::1] qy, double[::1] qz) noexcept nogil
cdef void argsort_small(long long* key, Py_ssize_t n, long long* out) noexcept nogil
cdef Py_ssize_t _partition(long long* key, long long* r, Py_ssize_t low, Py_ssize_t high) noexcept nogil
cdef void settle_homes(long long* s0, long long* c0, long long* count, Py_ssize_t n, long long* home) noexcept nogil
cdef Py_ssize_t settle_ptr(double[::1] px, double[::1] py, double[::1] pz, long long[::1] ts, long long[::1] tc, long long* tris, Py_ssize_t n, long long* s0, long long* c0, long long* count, Py_ssize_t end, double[::1] sx, double[::1] sy, double[::1] sz) noexcept nogil
