# The integer tolerances the compiled kernels size their C arrays by (tolerances.py holds the same
# values for Python; tests/test_lint.py checks the two agree). Float tolerances are read from
# tolerances.py when a kernel module is imported.
cdef enum:
    FILL_CHUNKS = 8
    MIN_POINTS_FIT = 3
    LEPP_MAX_PATH = 256
    MAX_CAVITY = 32
    CAVITY_ROOM = 35
    COARSEN_MAX_STAR = 24
    COARSEN_STAR3 = 72
    COARSEN_GEOMETRY = 360
    CORE_POINTS = 16
    WORST_CANDIDATES = 256
    SEAM_SEAT_SPLITS = 24
    ERROR_CHUNKS = 8
    MAX_COCIRCLE = 8
    COCIRCLE_ROOM = 9
    SURFACE_BLOCK = 32
