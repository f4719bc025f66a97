cdef Py_ssize_t slab(double v, const double[::1] lines) noexcept nogil
