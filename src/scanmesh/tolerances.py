"""Every numeric tolerance and numba flag of scanmesh, in one place.

Lengths are in the cloud's units (millimetres by convention).
"""

# numba: cache compiled kernels on disk so the second run starts fast.
# fastmath stays off everywhere: the error bound is the product, and
# reassociated sums would make it (and the output bytes) unreproducible.
NUMBA_OPTS = dict(cache=True, nogil=True, fastmath=False)

# A triangle's points are "collinear in XY" when the determinant of their XY
# covariance is below this fraction of its squared trace (scale free).
COLLINEAR_REL = 1e-10

# Fewest points a triangle needs to get a least-squares plane (paper 3.4).
MIN_POINTS_FIT = 3

# A split is refused when a child would be smaller than this fraction of the
# cloud's XY bounding-box area (a floor against degenerate facets; about
# 3.6e-6 mm^2 on an 89 x 40 mm part, i.e. edges of a few micrometres).
AREA_FLOOR_REL = 1e-9

# A split point must lie at least this fraction of the side length away from
# both ends of the side it is inserted on (categories 1 and 2).
SIDE_MARGIN_REL = 1e-3

# Stage 3 gives up after this many unify/refine rounds (each round is reported).
MAX_ROUNDS = 60

# Float32 output: coordinates are written relative to a local origin when the
# half-ulp of float32 at the largest coordinate exceeds this fraction of the
# precision (UTM-sized clouds).
FLOAT32_HALF_ULP = 2.0 ** -24
ORIGIN_FRACTION_OF_PRECISION = 0.01

# Quality (3.9): a point z range below this fraction of the cloud's z extent is
# treated as flat when computing T_height / P_height.
FLAT_Z_REL = 1e-12

# Vertex heights (3.5): a plane is left out of a vertex's candidates when its
# leverage there (prediction variance over the points' noise variance) exceeds
# this and the vertex has a better plane.  Dense triangles have leverages of a
# few hundredths, so this only acts where few points sit far from a vertex,
# the regime where fitted planes extrapolate wildly.
MAX_LEVERAGE = 1.0

# Least-squares vertex heights (our fourth candidate, fit.lsq_heights): the
# relative weight of the pull towards the paper's z_avg that keeps the sparse
# system definite where a vertex sees few points.
LSQ_PRIOR_WEIGHT = 1e-6

# Category 5 uses longest-edge propagation: sides within this relative length
# count as equally long, and a propagation path is at most this long.
LONGEST_TIE_REL = 1e-9
LEPP_MAX_PATH = 256

# Categories 1-4 (3.7): a nearest-point distance below this many mean point
# spacings always counts as "close".  With random sampling a gap of one or two
# spacings is chance, not an empty region: at 4 spacings the chance that a
# 45-degree corner of a densely covered triangle looks empty is about 0.2%.
# On the paper's dense clouds this floor is below percent_subd * side for
# every triangle above area_min_tr, so it changes nothing there.
CLOSE_MIN_SPACINGS = 4.0

# Noise estimate (reported as noise_rms and supported_precision): the median
# plane-fit RMS over triangles with at least this many points, times this.
NOISE_MIN_POINTS = 20
NOISE_SIGMAS = 5.0

# Default initial grid (Table 1): 5 mm segments, lengthened for sparse clouds
# so an initial rectangle holds at least this many points on average.
DEFAULT_SEG_LENGTH = 5.0
MIN_POINTS_PER_RECTANGLE = 100
