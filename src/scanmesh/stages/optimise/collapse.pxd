from scanmesh.core.views cimport MeshArrays, Params

cpdef double collapse_error(MeshArrays M, double[::1] vz, long long[::1] star, Py_ssize_t ns, Py_ssize_t v, Py_ssize_t u, double precision, double area_floor, bint cores_only=*, signed char[::1] own=*) noexcept nogil
cdef Py_ssize_t best(MeshArrays M, double[::1] vz, long long[::1] star, Py_ssize_t ns, Py_ssize_t v, long long[::1] cand, Py_ssize_t nc, Params prm, double[::1] bound, signed char[::1] own, signed char[::1] spare) noexcept nogil
cdef void commit(MeshArrays M, long long[::1] star, Py_ssize_t ns, Py_ssize_t v, Py_ssize_t u, long long[::1] vt, signed char[::1] owner, double[::1] sx, double[::1] sy, double[::1] sz) noexcept nogil
