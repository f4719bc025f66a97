cpdef Py_ssize_t _cell(double v, double lo, double w, Py_ssize_t n) noexcept nogil
