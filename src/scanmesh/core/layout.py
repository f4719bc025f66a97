"""The array layouts every kernel shares: flag bits, counter slots, stat columns.

One module so that fit, refine and quality name the same bits the same way
and none of them has to import another to learn them.
"""

from .tolerances import LEPP_MAX_PATH

# vertex height rules (paper 3.5: one rule for all vertices); Z_LSQ is ours
Z_MAX, Z_MIN, Z_AVG, Z_LSQ = 0, 1, 2, 3
Z_RULE_NAMES = ("z_max", "z_min", "z_avg", "z_lsq")
PAPER_RULES = (Z_MAX, Z_MIN, Z_AVG)

# tflag bits (uint8 per triangle)
FILTERED = 1  # dropped from the output (paper 3.4 / categories 1, 2, 4 / trimming / quality)
STUCK = 2  # no move could be made on it (a split and a pin were refused)
FORCED = 4  # stage 3 asks for a category-5 split (its C0 error > precision)
QUEUED = 8  # waiting in the subdivision queue
DIRTY = 16  # changed since the last unification (refine re-solves the heights around it)
ALL_FLAGS = 0xFF  # clear a bit with ``tflag[t] &= ALL_FLAGS ^ BIT``: ~BIT is negative, which the kernels run
# uncompiled (plain Python on numpy arrays) cannot store in uint8

# ctr slots (int64 counters shared with the kernels)
C_NV, C_NT, C_QHEAD, C_QLEN = 0, 1, 2, 3
C_CAT = 4  # 4..8: splits done per category 1..5
C_REFUSED = 9  # splits refused
C_PINS = 10  # pinned-point insertions
C_PEND = 11  # end of the used part of the point arrays (moves that remake several triangles append there)
N_CTR = 12

# tstat columns (float64 per triangle), filled by fit.fit_range
ST_NEAR_S = 0  # 0..2: distance from vertex k to its nearest point
ST_NEAR_M = 3  # 3..5: distance from midpoint of side k (v[k] -> v[k+1]) to its nearest point
ST_FAR_S = 6  # 6..8: distance from vertex k to its farthest point
ST_ZMIN = 9
ST_ZMAX = 10
ST_LEVERAGE = 11  # 11..13: leverage of vertex k in the plane fit (prediction variance / noise variance)
N_STAT = 14

# fit status of a triangle's points
FIT_EMPTY = 0  # no point
FIT_DEGENERATE = 1  # fewer than 3 points, or all collinear in XY
FIT_OK = 2

# run_queue / pin_worst return codes
DONE, NEED_SPACE, PAUSED, CAPPED = 0, 1, 2, 3
# insert_cavity return codes
REFUSED, MADE, NEED_POINTS = 0, 1, 2

# vertex marks of the optimise passes (uint8): who must look at a vertex again; a flip sweep marks for the next
MARK_COARSEN, MARK_FLIP, MARK_HEIGHT, MARK_FLIP_NEXT = 1, 2, 4, 8
MARK_ALL = MARK_COARSEN | MARK_FLIP | MARK_HEIGHT
NOT_AHEAD = -2  # think_ahead's answer for a vertex it left to the pass

# where a vertex lies against the data's surface (stages/surface.py): inside its domain (the vertex within the
# precision of it), outside (within the z range of its star's points), or both rules where the two cannot be told
D_INSIDE, D_OUTSIDE, D_BOTH = 0, 1, 2

# room one pop of the queue may need: a LEPP path of splits (2 triangles and 1 vertex each) plus a fallback
# split or a corner cut
ROOM_TRIANGLES = 2 * LEPP_MAX_PATH + 8
ROOM_VERTICES = LEPP_MAX_PATH + 4
N_TMP = 7  # scratch child rows: 0-2 children of t, 3-4 its first neighbour's, 5-6 the second's
