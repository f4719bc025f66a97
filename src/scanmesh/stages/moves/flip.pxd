from scanmesh.core.views cimport MeshArrays, Params

cpdef void flip_side(MeshArrays M, Py_ssize_t t, int k, Py_ssize_t s, Py_ssize_t d) noexcept nogil
cpdef int unsliver(MeshArrays M, Params prm, Py_ssize_t t) noexcept nogil
