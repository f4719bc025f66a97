from scanmesh.core.views cimport MeshArrays

cpdef (int, double) fit_range(double[::1] px, double[::1] py, double[::1] pz, Py_ssize_t start, Py_ssize_t count, double x0, double y0, double x1, double y1, double x2, double y2, double[::1] plane, double[::1] stat) noexcept nogil
cpdef double triangle_error(MeshArrays M, double[::1] vz, Py_ssize_t t) noexcept nogil
