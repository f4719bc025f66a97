cpdef void snap_all(double[::1] z, double zshift) noexcept nogil
