from scanmesh.core.views cimport MeshArrays, Params
from scanmesh.stages.moves.base cimport Scratch

cpdef bint split_in_two(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, int k, double mx, double my, Py_ssize_t row, bint shape=*) noexcept nogil
cpdef void commit_in_two(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, int k, Py_ssize_t m, Py_ssize_t partner_first, Py_ssize_t partner_second, Py_ssize_t second, Py_ssize_t row) noexcept nogil
cpdef double float32_step(double v, double shift, int step) noexcept nogil
cpdef bint split_side(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, int k, double mx, double my, double pin_z) noexcept nogil
cpdef Py_ssize_t pin_on_outline(MeshArrays M, Scratch S, Params prm, double x, double y, double z, long long[::1] border, long long[::1] nb) noexcept nogil
cpdef bint split_midpoint(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, int k) noexcept nogil
cpdef bint cut_corner(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, int k, double dist) noexcept nogil
cpdef bint split_longest(MeshArrays M, Scratch S, Params prm, Py_ssize_t t) noexcept nogil
