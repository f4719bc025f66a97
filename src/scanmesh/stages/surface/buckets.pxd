# what stages/surface/cloud.py takes of buckets.py (buckets.py defines it)
cpdef Py_ssize_t clamp_cell(double v, Py_ssize_t n) noexcept nogil
