from scanmesh.core.views cimport MeshArrays, Params

cdef class Outline:
    cdef public long long[:, ::1] oe
    cdef public unsigned char[::1] olive
    cdef public long long[::1] ctr_e, hole_of
    cdef public double[::1] hole_area, hole_perim, overhang
    cdef public double ear_height

cdef bint _ear_clear(double[::1] vx, double[::1] vy, long long[:, ::1] oe, unsigned char[::1] olive, Py_ssize_t ne, Py_ssize_t b, Py_ssize_t v, Py_ssize_t a) noexcept nogil
cpdef void outline_merge(Outline ol, Py_ssize_t b, Py_ssize_t v, Py_ssize_t a) noexcept nogil
cpdef (double, double) merged_hole(double[::1] vx, double[::1] vy, double area, double perim, Py_ssize_t b, Py_ssize_t v, Py_ssize_t a) noexcept nogil
cpdef (Py_ssize_t, Py_ssize_t, Py_ssize_t) outline_move(MeshArrays M, Params prm, Py_ssize_t v, Py_ssize_t t0, long long[::1] deg, long long[::1] star, Outline ol) noexcept nogil
cpdef hole_loops(long long[:, ::1] oe, Py_ssize_t ne, double[::1] vx, double[::1] vy, Py_ssize_t nv)
