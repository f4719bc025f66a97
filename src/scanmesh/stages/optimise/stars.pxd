from scanmesh.core.views cimport MeshArrays

cdef class Tuning:
    cdef public double flip_gain, height_gain, minimax_tol
    cdef public long long minimax_steps

cpdef (Py_ssize_t, int) walk_ccw(MeshArrays M, Py_ssize_t t0, Py_ssize_t v, long long[::1] out_t) noexcept nogil
cpdef Py_ssize_t closed_star(MeshArrays M, Py_ssize_t t0, Py_ssize_t v, long long[::1] out_t) noexcept nogil
cpdef Py_ssize_t open_star(MeshArrays M, Py_ssize_t t0, Py_ssize_t v, long long[::1] out_t) noexcept nogil
cpdef Py_ssize_t star_total(MeshArrays M, long long[::1] star, Py_ssize_t ns) noexcept nogil
cpdef Py_ssize_t star_neighbours(int[:, ::1] tv, long long[::1] star, Py_ssize_t ns, Py_ssize_t v, long long[::1] out) noexcept nogil
cpdef void mark_corners(MeshArrays M, long long[::1] tris, Py_ssize_t n, unsigned char[::1] marks, unsigned char bits) noexcept nogil
cpdef double worst_first(MeshArrays M, double[::1] vz, Py_ssize_t t) noexcept nogil
