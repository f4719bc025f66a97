cpdef double orient(double ax, double ay, double bx, double by, double cx, double cy) noexcept nogil
cpdef double incircle(double ax, double ay, double bx, double by, double cx, double cy, double dx, double dy) noexcept nogil
cpdef bint fine(double ax, double ay, double bx, double by, double cx, double cy, double floor, double rel=*) noexcept nogil
cpdef double snap(double v, double shift) noexcept nogil
cpdef (double, double, double) facet_plane(double x0, double y0, double z0, double x1, double y1, double z1, double x2, double y2, double z2) noexcept nogil
