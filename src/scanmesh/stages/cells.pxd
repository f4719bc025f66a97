cpdef Py_ssize_t cell_of(double v, double lo, double width, Py_ssize_t n) noexcept nogil
