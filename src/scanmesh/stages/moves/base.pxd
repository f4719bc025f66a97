from scanmesh.core.views cimport MeshArrays, Params

cdef class Scratch:
    cdef public double[:, ::1] plane, stat
    cdef public double[::1] err, line, line2
    cdef public long long[::1] status, start, count

cpdef bint on_seam(Params prm, double ax, double ay, double bx, double by) noexcept nogil
cpdef void push(MeshArrays M, Py_ssize_t t) noexcept nogil
cpdef Py_ssize_t pop(MeshArrays M) noexcept nogil
cpdef void swap_points(double[::1] px, double[::1] py, double[::1] pz, Py_ssize_t i, Py_ssize_t j) noexcept nogil
cpdef (Py_ssize_t, Py_ssize_t) partition(double[::1] px, double[::1] py, double[::1] pz, Py_ssize_t s, Py_ssize_t c, double[::1] l1, double[::1] l2, bint has_l2) noexcept nogil
cpdef bint all_left(double[::1] px, double[::1] py, Py_ssize_t s, Py_ssize_t c, double ax, double ay, double bx, double by) noexcept nogil
cpdef int star_region(double mx, double my, double ax, double ay, double bx, double by, double cx, double cy, double x, double y) noexcept nogil
cpdef (Py_ssize_t, Py_ssize_t) partition_star(double[::1] px, double[::1] py, double[::1] pz, Py_ssize_t s, Py_ssize_t c, double mx, double my, double ax, double ay, double bx, double by, double cx, double cy) noexcept nogil
cpdef void fit_child(MeshArrays M, Scratch S, Py_ssize_t row, Py_ssize_t s, Py_ssize_t c, double ax, double ay, double bx, double by, double cx, double cy) noexcept nogil
cpdef void set_triangle(MeshArrays M, Py_ssize_t t, Py_ssize_t a, Py_ssize_t b, Py_ssize_t c, Py_ssize_t n0, Py_ssize_t n1, Py_ssize_t n2) noexcept nogil
cpdef void relink(int[:, ::1] tn, Py_ssize_t n, Py_ssize_t old, Py_ssize_t new) noexcept nogil
cpdef void store(MeshArrays M, Scratch S, Py_ssize_t t, Py_ssize_t row, bint parent_filtered, bint strict, double last) noexcept nogil
cpdef Py_ssize_t new_triangle(MeshArrays M) noexcept nogil
cpdef Py_ssize_t new_vertex(MeshArrays M, double x, double y, double pin_z) noexcept nogil
cpdef bint child_ok(Scratch S, Py_ssize_t row, bint parent_filtered, bint strict) noexcept nogil
cpdef int side_index(int[:, ::1] tv, Py_ssize_t n, Py_ssize_t p, Py_ssize_t q) noexcept nogil
cpdef (int, double) longest_side(MeshArrays M, Py_ssize_t t) noexcept nogil
