from scanmesh.core.views cimport MeshArrays, Params
from scanmesh.stages.moves.base cimport Scratch

cpdef bint insert_star(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, double mx, double my, double pin_z) noexcept nogil
cpdef bint insert_point(MeshArrays M, Scratch S, Params prm, Py_ssize_t t, double x, double y, double z) noexcept nogil
cdef Py_ssize_t cavity_boundary(MeshArrays M, long long* cav, Py_ssize_t ncav, unsigned char[::1] in_cav, long long* ea, long long* eb, long long* en, long long* eo) noexcept nogil
cpdef int insert_cavity(MeshArrays M, Params prm, Py_ssize_t t, double x, double y, double z, unsigned char[::1] in_cav) noexcept nogil
