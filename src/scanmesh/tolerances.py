"""Every numeric tolerance and numba flag of scanmesh, in one place.

Lengths are in the cloud's units (millimetres by convention).
"""

# numba: cache compiled kernels on disk so the second run starts fast.
# fastmath stays off everywhere: the error bound is the product, and
# reassociated sums would make it (and the output bytes) unreproducible.
NUMBA_OPTS = dict(cache=True, nogil=True, fastmath=False)

# The counting sorts of the cells and the grid (cells._bucket, grid.fill_by_owner) and the bounds
# work in at most this many slices of the cloud, in parallel; the output is the same for any number
# of threads.
FILL_CHUNKS = 8

# A triangle's points are "collinear in XY" when the determinant of their XY
# covariance is below this fraction of its squared trace (scale free).
COLLINEAR_REL = 1e-10

# Fewest points a triangle needs to get a least-squares plane (paper 3.4).
MIN_POINTS_FIT = 3

# A split is refused when a child would be smaller than this fraction of the
# cloud's XY bounding-box area (a floor against degenerate facets; about
# 3.6e-6 mm^2 on an 89 x 40 mm part, i.e. edges of a few micrometres).
AREA_FLOOR_REL = 1e-9

# No move makes a child whose height is under this fraction of its longest
# side (the referee reads a vertex within 1e-5 edge lengths of an edge as a
# T-junction; this keeps a margin of 100 below that, and a child this thin
# would block the next pin on its long side).
SLIVER_REL = 1e-3
# Our corner cuts (categories 1, 2, 4) are optional moves: their children must
# be this far from a sliver, so a cut never leaves a needle that no later
# split or pin can enter (the paper's method keeps SLIVER_REL).
CUT_SLIVER_REL = 0.02

# A split point must lie at least this fraction of the side length away from
# both ends of the side it is inserted on (categories 1 and 2).
SIDE_MARGIN_REL = 1e-3

# Stage 3 gives up after this many unify/refine rounds (each round is reported).
# The paper's loop converges in a few rounds or not at all; ours pins at most
# one point per triangle a round, so it may need more rounds on noisy data.
MAX_ROUNDS = 60
MAX_ROUNDS_PINNED = 400

# Our stage 3 (refine.wants_split): a triangle above the precision gets a
# category-5 split while it holds at least SPLIT_MIN_POINTS points and its
# last forced split brought its error down to SPLIT_GAIN of what it was;
# otherwise its worst point is pinned as a vertex.
SPLIT_MIN_POINTS = 8
SPLIT_GAIN = 0.9
# Stage 3 acts on the worst WORST_FIRST of the triangles above the precision
# each round (1: all of them, the paper's batch), so refinement goes worst
# first as greedy insertion does: fixing the worst often fixes its neighbours
# (measured: 10-25% fewer triangles on the real scans than the batch).  After
# WORST_FIRST_ROUNDS rounds it acts on all of them.
WORST_FIRST = 0.1
WORST_FIRST_ROUNDS = 200
# After a round that changed at most LOCAL_MAX_FRACTION of the triangles, the
# heights are solved again only within LOCAL_RINGS rings of the changes.
LOCAL_MAX_FRACTION = 0.25
LOCAL_RINGS = 2

# Coarsening (optimise.coarsen): passes of edge collapses, the largest vertex
# star it looks at, and the most points a collapse (or a flip) may move (each
# copies its star's points; this bounds the pass's time). At 2,000 a full-size
# cloud coarsened nothing (`second`, 18.7 M points, Nseg 140x70: 0 collapses,
# 18,309 triangles; at 20,000: 6,816 collapses, 4,677 triangles, 6 s more).
# At 20,000 the full-size `mask` (25.6 M) at 0.5 mm kept most of a fine start
# grid (Nseg 200x200: 4,003 triangles against 1,694 from 25x25); at 100,000:
# 1,508 against 1,187, in 25 s; `second` 140x70 at 0.05: 2,335 in 9 s; the
# 13.9 M `first` case unchanged (4.9 s). Each triangle's worst points are tried
# first, so a collapse that fails mostly fails within them, whatever the star.
COARSEN_PASSES = 3
COARSEN_MAX_STAR = 24
COARSEN_MAX_POINTS = 100000
# A coarsening pass works out the next COARSEN_BATCH vertices' best collapses on the cores, against
# the mesh as it is, then makes them in order, using each answer only when no collapse before it in
# the batch touched that vertex's star (else it works it out again): the serial pass's result,
# byte for byte. COARSEN_BATCH_POINTS caps the point-owner room the batch's answers keep.
COARSEN_BATCH = 64
COARSEN_BATCH_POINTS = 2_000_000
# An outline vertex at a reflex corner merges along the outline (the mesh grows over the empty ear
# it leaves) when the new side stays within EAR_HEIGHT_REL x the closeness floor of trimming's
# outline (ear heights add up along the outline: Mesh.overhang), no other part of the outline enters
# the ear, and a hole it shrinks stays at least --min-hole wide. The floor is half --min-hole by
# default, so at 2 the outline moves out by at most one min-hole. Measured on `mask` at 0.5 mm, the
# four Nseg cases of Table 9: full size, 2: 1,138-1,239 triangles (8.9% apart), where a bound of 1
# per ear (heights not added up) gave 1,185-1,472 (24%); 1 M points, 2: 550-626, 1.5: 562-671,
# 1: 597-777. A 3 mm notch of a synthetic part (tests/test_optimise.py) stays open along its length.
# The test scans the outline, so it is off on outlines of more than EAR_MAX_OUTLINE edges.
EAR_HEIGHT_REL = 2.0
EAR_MAX_OUTLINE = 20000
# A reflex merge on a hole keeps the hole this much wider than --min-hole (the referee's rounding).
HOLE_MARGIN_REL = 1e-6
# Flips (optimise.flip) and minimax heights (optimise.fit_heights). A flip is
# made when it lowers the pair's max error by FLIP_GAIN_REL (no flips on
# rounding); a height move when it lowers its star's by HEIGHT_GAIN_REL. Moves
# of 1e-6 gave 5% fewer triangles on `first` (13.9 M, 0.005) than 1e-2 but
# cost 6.3 s against 1.6 s. One height sweep per round, and rounds of
# coarsen + flip + heights until one changes nothing (at most OPTIMISE_ROUNDS;
# later rounds look only where something moved). A vertex's 1-D minimax stops
# within MINIMAX_TOL_REL of its optimum, after at most MINIMAX_STEPS steps.
FLIP_GAIN_REL = 1e-6
HEIGHT_GAIN_REL = 1e-2
FLIP_SWEEPS = 4
HEIGHT_SWEEPS = 1
OPTIMISE_ROUNDS = 8
MINIMAX_STEPS = 40
MINIMAX_TOL_REL = 1e-3
# Each triangle keeps its CORE_POINTS worst points at the front of its range: the passes test them
# first and solve the heights on them (every point is still checked before a change is kept).
CORE_POINTS = 16

# A pin remakes at most this many triangles around it (its Delaunay cavity).
MAX_CAVITY = 32
# The point arrays hold this much room past the cloud for the points cavity
# insertions and collapses copy (compacted in place when it runs out):
# N / POINT_ROOM_DIV, at least POINT_ROOM_MIN points. Each compaction moves
# every point; at N/64 coarsening a full-size cloud compacted 238 times (13 s),
# at N/4 14 times (1 s), for 6 bytes a point.
POINT_ROOM_DIV = 4
POINT_ROOM_MIN = 65536

# A pin that falls within this many sqrt(area floor) of a free vertex pins
# that vertex instead (the point is closer to it than any triangle may be thin).
PIN_SNAP_FLOORS = 1.0

# Points "at the same XY" for the non-height-field test (condition.name_points):
# closer than this many mean point spacings, but never closer than the float32
# resolution of the output.  A surface z = f(x, y) through two such points
# with z apart by more than twice the precision would be steeper than
# 2 * precision / (0.1 * spacing): a wall, not a part surface.
SAME_XY_SPACINGS = 0.1
# neighbours the outlier test fits its local plane to
NAME_NEIGHBOURS = 12

# Holes (trim.py): an empty region enclosed by data and narrower than this
# many mean point spacings is a sampling gap and stays meshed (--min-hole).
MIN_HOLE_SPACINGS = 10.0

# Float32 output: coordinates are written relative to a local origin when the
# half-ulp of float32 at the largest coordinate exceeds this fraction of the
# precision (UTM-sized clouds).
FLOAT32_HALF_ULP = 2.0**-24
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

# Least-squares vertex heights (ours, fit.lsq_heights): the weight, relative
# to the median data weight of a vertex, of the hinge prior (each interior
# side's bend) that keeps the system definite where a vertex sees few points
# or none; zero on any plane, so planar data is not biased.
LSQ_PRIOR_WEIGHT = 1e-6
# Later rounds solve by conjugate gradients from the previous heights (a
# round changes the mesh locally); past this many steps, a direct solve.
LSQ_CG_RTOL = 1e-12
LSQ_CG_MAXITER = 300

# Category 5 uses longest-edge propagation: sides within this relative length
# count as equally long, and a propagation path is at most this long.
LONGEST_TIE_REL = 1e-9
LEPP_MAX_PATH = 256

# Categories 1-4 (3.7): a nearest-point distance below this many mean point
# spacings always counts as "close".  With random sampling a gap of one or two
# spacings is chance, not an empty region: at 4 spacings the chance that a
# 45-degree corner of a densely covered triangle looks empty is about 0.2%.
# On the paper's dense clouds this floor is below percent_subd * side for
# every triangle above area_min_tr, so it changes nothing there.  Ours raises
# it to half of --min-hole (pipeline: a corner emptier than that could not
# hold a hole that opens); --method paper has no floor.
CLOSE_MIN_SPACINGS = 4.0

# Noise estimate (reported as noise_rms and supported_precision): quadratic
# surfaces are fitted to patches of about NOISE_PATCH_POINTS neighbouring
# points (a quadratic over a few point spacings leaves no shape residual a
# scan can resolve); the median RMS residual over the patches with at least
# NOISE_MIN_POINTS points is the noise, NOISE_SIGMAS times it the precision
# the data supports (a max over millions of Gaussian samples reaches ~5 sigma).
NOISE_PATCH_POINTS = 48
NOISE_MIN_POINTS = 12
NOISE_MAX_PATCHES = 4000
NOISE_SIGMAS = 5.0

# Our grid (not the paper's) covers the bounding box grown by this many mean
# point spacings: a point pinned within float32 rounding of the outline would
# make a sliver that reads as a T-junction.
GRID_PAD_SPACINGS = 0.5

# Default initial grid (Table 1): 5 mm segments, lengthened for sparse clouds
# so an initial rectangle holds at least this many points on average.
DEFAULT_SEG_LENGTH = 5.0
MIN_POINTS_PER_RECTANGLE = 100
# ... and at most this many rectangles per point when it is not given: a stray point far away would
# otherwise make a grid of the empty box (a 1 km stray took 4x the memory and 7x the time)
MAX_RECTANGLES_PER_POINT = 0.04

# A run meets its precision only when the mesh also covers the data: at
# least this fraction of the kept points lies in a written triangle.
MIN_COVERED_FRACTION = 0.999

# A cloud whose bounding box is this many times the size of its 1-99 percentile box holds coordinates
# that are errors in the file (a row at 1e30), not a part: refused, naming the points
FAR_SPREAD = 1e6
# Ours refines to (1 - this) times the precision: an error exactly at the precision (quantised data: integer
# heights at precision 0.5) must stay within it under the referee's rounding too (measured 1.4e-14 over)
PRECISION_MARGIN_REL = 1e-9

# --max-triangles (pipeline.within_budget): the search starts at BUDGET_START_REL of the cloud's
# relief (or the precision asked), steps by 4x to bracket the budget, then bisects until the
# precisions that fit and that do not are within BUDGET_STEP_REL; at most BUDGET_MAX_RUNS whole runs.
# BUDGET_START stands in for the options' precision when none is asked.
BUDGET_START_REL = 1e-2
BUDGET_STEP_REL = 0.05
BUDGET_MAX_RUNS = 24
BUDGET_START = 1.0

# LAS/LAZ files are read this many points at a time into one array (read_las.read_las): lazrs
# decompresses a read's LAZ chunks on every core. Measured on `first` (13.9 M points, 117 MB LAZ):
# 2.3-3.0 s and 425 MB at 1 M (0.25 M: 3.5 s; 4 M: 3.6 s), against 4.9-6.1 s and 1,138 MB read whole.
LAS_CHUNK_POINTS = 1_000_000

# Tiled runs (tiles.py): a seam's strip spans SEAM_STRIP_CELLS start-grid rectangles on each side of it;
# the input is streamed TILE_CHUNK_POINTS at a time; AUTO sizes tiles so one worker meshes a tile within
# its share of --memory, at TILE_BYTES_PER_POINT a point (measured: 958 MB for 13.9 M points untiled,
# 69 B; with the copy a worker reads and the room for cavities, 100) over TILE_WORKER_BYTES of its own
# (the interpreter, numba, Dask: about 350 MB measured).
SEAM_STRIP_CELLS = 2
TILE_CHUNK_POINTS = 4_000_000
TILE_BYTES_PER_POINT = 100
TILE_WORKER_BYTES = 400 * 2**20
# The pieces' temporary files are written past the page cache (O_DIRECT, where the system has it) in
# blocks of PIECE_BLOCK bytes, through one staging buffer of PIECE_STAGE bytes. Measured on the VM here,
# 1 GB: 0.5 s direct against 4.4 s buffered (the buffered path's kernel time); pieces of a cloud larger
# than memory outgrow the cache anyway.
PIECE_BLOCK = 4096
PIECE_STAGE = 8 * 2**20
# Tiles are sized on a count grid of FINE_CELLS along the longer side; a start-grid rectangle may hold at
# most 1 / CORNER_MARGIN of a tile (a corner's patch is 2 x 2 rectangles), else AUTO refines the start grid.
FINE_CELLS = 1024
CORNER_MARGIN = 16
# A tile seats each seam vertex by at most this many longest-side splits of the triangle on its side.
SEAM_SEAT_SPLITS = 24

# The text reader (read_text.py) parses a file in at most TEXT_CHUNKS pieces of at least TEXT_CHUNK_BYTES,
# in parallel; a piece may leave TEXT_SLOW_TOKENS tokens (nan, inf, long mantissas) to Python's float.
TEXT_CHUNKS = 64
TEXT_CHUNK_BYTES = 1 << 20
TEXT_SLOW_TOKENS = 4096
