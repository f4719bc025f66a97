"""Every numeric tolerance and tunable of scanmesh, in one place (the build's compiler flags: setup.py).

Lengths are in the cloud's units (millimetres by convention). Why each value
is what it is, with its measurements: docs/decisions.md.
"""

from __future__ import annotations

# parallel counting sorts and scans work in this many fixed slices: the same output on any thread count
FILL_CHUNKS = 8
FREE_CORES_EVERY = 0.2  # seconds between a run's looks at how many cores other programs leave free
FREE_CORES_CONFIRM = 0.01  # seconds to a second look when a look first sees another program running

# ---- geometry and fitting
COLLINEAR_REL = 1e-10  # points are collinear in XY below this det / trace^2 of their covariance
COLLINEAR_WIDTH_REL = 1e-9  # a cloud is one line when its XY width is below this x its size (rounding)
MIN_POINTS_FIT = 3  # fewest points a triangle's least-squares plane needs (paper 3.4)
AREA_FLOOR_REL = 1e-9  # no child smaller than this fraction of the XY box (or occupied) area
SLIVER_REL = 1e-3  # no child thinner than this fraction of its longest side (the referee's T-junction test is 1e-5)
CUT_SLIVER_REL = 0.02  # our corner cuts (optional moves) leave no child thinner than this
SIDE_MARGIN_REL = 1e-3  # a point put on a side stays this fraction of the side away from its ends
LONGEST_TIE_REL = 1e-9  # sides this close in length are equally long (category 5)
LEPP_MAX_PATH = 256  # the longest longest-edge propagation path of one split
MAX_LEVERAGE = 1.0  # a plane whose leverage at a vertex passes this is left out of its paper candidates
FLAT_Z_REL = 1e-12  # a point z range below this fraction of the cloud's is flat (T_height / P_height)
PRECISION_MARGIN_REL = 1e-9  # ours refines to (1 - this) x the precision: the referee's rounding finds it met too

# ---- refinement (stages/refine.py, subdivide.py, pins.py)
MAX_ROUNDS = 60  # stage-3 rounds of the paper's method
MAX_ROUNDS_PINNED = 400  # ... and of ours (one pin per triangle a round)
TCAP_PER_POINT = 16  # ours makes at most this many triangles a point (a pin's cavity remakes several; the paper's 4)
SPLIT_MIN_POINTS = 8  # a triangle above the precision is split while it holds this many points
SPLIT_GAIN = 0.9  # ... and its last forced split brought its error down to this fraction; else pinned
WORST_FIRST = 0.1  # each round acts on this worst fraction of the triangles above the precision
WORST_FIRST_ROUNDS = 200  # ... for this many rounds, then on all of them
LOCAL_MAX_FRACTION = 0.25  # a round that changed at most this fraction re-solves the heights locally
LOCAL_RINGS = 2  # ... within this many rings of the changes
MAX_CAVITY = 32  # a pin remakes at most this many triangles (its Delaunay cavity)
CAVITY_ROOM = MAX_CAVITY + 3  # the room of a cavity's outline arrays (two more sides than triangles)
PIN_SNAP_FLOORS = 1.0  # a pin this many sqrt(area floor) from a free vertex pins the vertex instead
SAME_XY_SPACINGS = 0.1  # points closer than this many spacings are one place to a height field
NAME_NEIGHBOURS = 12  # neighbours the outlier test fits its local plane to
OUTLIER_SIGMAS = 10.0  # a gross outlier is this far off its neighbours' plane in their scatter,
OUTLIER_PRECISIONS = 10.0  # ... in precisions,
OUTLIER_RELIEF = 0.5  # ... and in the cloud's relief
MAX_HEIGHT_FIELD_SLOPE = 100.0  # a same-XY pair steeper than this (89.4 degrees) is a wall
CLOSE_MIN_SPACINGS = 4.0  # a nearest point closer than this many spacings always counts as close (ours)
MIN_HOLE_SPACINGS = 10.0  # enclosed empty regions narrower than this many spacings stay meshed
TRIM_MIN_SPACINGS = 0.5  # ... and any empty region narrower than this many: it lies between points
POINT_ROOM_DIV = 4  # the point arrays keep N / this room for what moves copy (compacted when full)
POINT_ROOM_MIN = 65536  # ... and at least this many points

# ---- the data's surface and the vertex boxes (stages/surface.py, guard.py): the two-sided guarantee
DOMAIN_SPACINGS = 3.0  # a Delaunay triangle of the data at most this many (bounding box) spacings long is data
RASTER_LATTICE_REL = 1e-6  # of a pixel: how far a pixel centre may sit off its lattice and still be a raster
BASE_DEPTH_SIZES = 1000.0  # a solid's base at most this many times the mesh's size below it (deeper: sliver walls)
MESH_COORD_MAX = 1e12  # check refuses a mesh beyond this (its origin added): no frame on Earth is that large
DOMAIN_BAND_REL = 1e-6  # ... within this fraction of it, both rules hold (rounding: the referee's own sums)
COCIRCLE_REL = 1e-9  # a point this close to a circumcircle (its power, in r^2) is on it: either diagonal may be taken
SURFACE_SAME_REL = 1e-9  # a query this close to a point (in spacings) is at it
SURFACE_BUCKET_POINTS = 8.0  # the surface's buckets hold about this many points where there are points
SURFACE_MAX_CANDIDATES = 4096  # the most points one query looks at
ON_SIDE_ULPS = 2.0  # a point this many float32 steps (of the written coordinates) from a facet is on it: a
# pin's vertex is written where float32 puts it, its point is not
BOX_OUTSIDE_ROUNDS = 3  # refinement's last rounds that box the vertices outside the data beyond their points
GUARD_ROUNDS = 20  # the final guard's rounds of moving vertices over into their range (each pins what it needs)
MAX_COCIRCLE = 8  # cocircular points beyond this many are not enumerated (both rules then hold)
COCIRCLE_ROOM = MAX_COCIRCLE + 1
SURFACE_BLOCK = 32  # the surface index is sorted by blocks of this many buckets square first (cache)

# ---- heights (stages/lsq.py)
LSQ_PRIOR_WEIGHT = 1e-6  # the hinge prior's weight, relative to the median data weight of a vertex
LSQ_CG_RTOL = 1e-12  # later rounds solve by conjugate gradients from the previous heights,
LSQ_CG_MAXITER = 300  # ... a direct solve after this many steps
LU_ORDER = "MMD_AT_PLUS_A"  # SuperLU on the SPD normal equations: a symmetric fill-reducing order
LU_OPTIONS = dict(SymmetricMode=True, DiagPivotThresh=0.0)  # ... and the diagonal as the pivot

# ---- optimise (stages/optimise/)
OPTIMISE_ROUNDS = 8  # rounds of coarsen + flip + heights until one changes nothing
COARSEN_PASSES = 3  # collapse passes a round
COARSEN_MAX_STAR = 24  # the largest vertex star a collapse looks at
COARSEN_STAR3 = 3 * COARSEN_MAX_STAR  # the room of a star's corners, three a triangle
COARSEN_GEOMETRY = 5 * COARSEN_STAR3  # the room of its new triangles' corners' x, y, sides' x, y, planes
COARSEN_MAX_POINTS = 100000  # the most points one collapse or flip may move
COARSEN_BATCH = 64  # vertices whose best collapses are worked out together on the cores
COARSEN_BATCH_POINTS = 2_000_000  # ... and the point-owner room their answers keep
CORE_POINTS = 16  # each triangle keeps its worst this many points at the front of its range
WORST_CANDIDATES = 256  # ... found in one scan when at most this many could be among them, else two
EAR_HEIGHT_REL = 2.0  # a reflex outline merge stays within this many closeness floors (summed along the outline)
EAR_MAX_OUTLINE = 20000  # reflex merges scan the outline: off past this many outline edges
HOLE_MARGIN_REL = 1e-6  # a hole a merge shrinks stays this much wider than --min-hole
FLIP_GAIN_REL = 1e-6  # a flip lowers its pair's max error by at least this fraction
FLIP_SWEEPS = 4  # flip sweeps a round
HEIGHT_GAIN_REL = 1e-2  # a height move lowers its star's max error by at least this fraction
HEIGHT_SWEEPS = 1  # height sweeps a round
MINIMAX_STEPS = 40  # a vertex's 1-D minimax stops after this many steps,
MINIMAX_TOL_REL = 1e-3  # ... or within this fraction of its optimum

# ---- the cloud, the grid and the output (survey.py, stages/cells.py, grid.py)
DEFAULT_SEG_LENGTH = 5.0  # Table 1's initial segments,
MIN_POINTS_PER_RECTANGLE = 100  # ... lengthened until a start rectangle holds this many points on average
PLANAR_START_REL = 0.5  # ours starts from one rectangle when a plane holds every point within this of the precision
PLANAR_MAX_SQUARES_PER_POINT = 0.5  # ... tested for empty places on squares holding at least two points each
PLANE_CHUNK = 1 << 22  # points a plane fit takes at a time (its temporaries stay small)
MAX_RECTANGLES_PER_POINT = 0.04  # ... and at most this many rectangles a point (a stray point far away)
GRID_PAD_SPACINGS = 0.5  # our grid covers the box grown by this many spacings (no pin within rounding of it)
# a bounding box this many times the 1-99 percentile box holds errors of the file (at 9e4 the grid,
# stretched over the empty box, could no longer resolve the part)
FAR_SPREAD = 2e4
FLOAT32_HALF_ULP = 2.0**-24  # half a float32 ulp, relative
ORIGIN_FRACTION_OF_PRECISION = 0.01  # an origin is used when half an ulp of the output passes this x precision
MIN_COVERED_FRACTION = 0.999  # the precision is met only when the mesh covers this fraction of the points
MAX_GRID_SIDE = 2**24  # --cells, --nseg: at most this many along a side (and --tiles in all)
MAX_RECTANGLES_PER_GIVEN_POINT = 4  # an explicit --nseg may make this many rectangles a point (10,000 at least)
NOISE_PATCH_POINTS = 48  # the noise: quadratics fitted to patches of about this many points,
NOISE_MIN_POINTS = 12  # ... patches of at least this many,
NOISE_MAX_PATCHES = 4000  # ... at most this many of them,
NOISE_VERTEX_SHARE = 0.8  # ... refused (unless below_noise) when the mesh would keep about this share as vertices
NOISE_SIGMAS = 5.0  # ... and the precision the data supports: this many times their median RMS
COARSE_CELL_POINTS = 4096  # above this many points per occupied cell the noise patches use sparse cells
SPARSE_SAMPLE = 400_000  # ... built from this many points

# ---- conditioning (stages/condition.py)
OUTLIER_NEIGHBOURS = 8  # the statistical outlier filter (PDAL's): mean distance to this many neighbours
OUTLIER_MULTIPLIER = 2.0  # ... above the cloud's mean by this many standard deviations
TOP_CELL_SPACINGS = 3.0  # --top-surface: XY cells this many spacings wide (about 9 points each)
TOP_TOLERANCE_CELLS = 2.0  # ... a point this many cell widths below its cell's top is hidden (63 degrees)

# ---- --max-triangles (budget.py)
BUDGET_START_REL = 1e-2  # the search starts at this fraction of the relief (or the precision asked),
BUDGET_STEP_REL = 0.05  # ... and stops when the precisions that fit and that do not are this close
BUDGET_MAX_RUNS = 24  # ... after at most this many whole runs
BUDGET_START = 1.0  # the precision checks stand in with when none is asked

# ---- reading (io/)
LAS_CHUNK_POINTS = 1_000_000  # LAS/LAZ read this many points at a time (lazrs on every core)
LAZ_MAX_POINTS_PER_BYTE = 64  # a LAZ header claiming more points than this per byte of records is wrong
TEXT_CHUNKS = 64  # text parsed in at most this many pieces in parallel,
TEXT_CHUNK_BYTES = 1 << 20  # ... of at least this many bytes,
TEXT_SLOW_TOKENS = 4096  # ... each leaving at most this many tokens to Python's float
DD_ERROR_REL = 2.0**-100  # a double-double product is trusted this far from a rounding tie
RASTER_MAX_PIXELS = 60_000_000  # a raster is one point per pixel: a few GB of mesher memory at this

# ---- tiles (tiles/)
SEAM_STRIP_CELLS = 2  # a seam's strip spans this many start rectangles each side of it
TILE_CHUNK_POINTS = 4_000_000  # the input streams this many points at a time
TILE_BYTES_PER_POINT = 100  # AUTO sizes a tile at this many bytes a point,
TILE_WORKER_BYTES = 400 * 2**20  # ... over this much of the worker's own
TILE_MIN_POINTS = 10_000  # a tile that may hold fewer points than this: --memory is refused as too little
PIECE_BLOCK = 4096  # piece files are written past the page cache in blocks of this many bytes,
PIECE_STAGE = 8 * 2**20  # ... through one staging buffer this large
FINE_CELLS = 1024  # tiles are sized on a count grid this many cells along the longer side
CORNER_MARGIN = 16  # a start rectangle holds at most 1 / this of a tile (else AUTO refines the grid)
SEAM_SEAT_SPLITS = 24  # a tile seats a seam vertex by at most this many longest-side splits

# ---- the referee (referee/), relative to a facet's or edge's own size
INSIDE_REL = 1e-9  # barycentric slack when locating a point in a facet
OVERLAP_REL = 1e-6  # penetration (in edge lengths) beyond which two facets overlap
TJUNCTION_REL = 1e-5  # a vertex this close (in edge lengths) to an edge lies on it
NORMAL_DOT_MIN = 0.99  # a stored normal disagrees below this cosine
OVERREACH_CELL = 3.0  # occupancy cells are this many mean point spacings wide
ERROR_CHUNKS = 8  # the error summary's slices: its sums do not depend on the number of threads

# ---- toolpaths (tools/toolpath.py)
TOOLPATH_MAX_LOCATIONS = 20_000_000  # refused above this many cutter locations (each a few hundred bytes)
STEEP = 2.0  # dz / horizontal distance beyond which a move is made in two (63 degrees)

# ---- solids (tools/solid.py)
# a pinch vertex's copies move into their own fans by this many of its longest side (ten times the
# referee's T-junction reach, so no copy lies "on" a side of the other fan), and at least
PINCH_NUDGE_REL = 1e-4
PINCH_NUDGE_ULPS = 8  # ... this many float32 steps (the copies must stay apart once written)
THREEMF_MAX_MODEL_BYTES = 4 * 1024**3  # a 3MF model part unpacked (about 40 M triangles of XML)
THREEMF_MAX_RATIO = 100.0  # unpacked / packed above which a part over 1/16 of that is a zip bomb (XML: 3-8)
