# The typed views the compiled kernels take (views.py defines them).
cdef class MeshArrays:
    cdef public double[::1] px, py, pz, vx, vy, vpin, terr, tlast
    cdef public int[:, ::1] tv, tn
    cdef public long long[::1] ts, tc, ctr
    cdef public double[:, ::1] tplane, tstat
    cdef public unsigned char[::1] tflag
    cdef public int[::1] queue

cdef class Params:
    cdef public double precision, area_min, percent, area_floor, xshift, yshift, zshift, tcap_limit
    cdef public double min_close, strict, lepp, min_hole, seam_x0, seam_x1, seam_y0, seam_y1, seam_lock
