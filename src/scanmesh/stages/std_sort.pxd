cdef bint std_sort(long long[::1] key, double[::1] val, Py_ssize_t lo, Py_ssize_t hi) noexcept nogil
cdef void insertion_sort(long long[::1] key, double[::1] val, Py_ssize_t lo, Py_ssize_t hi) noexcept nogil
