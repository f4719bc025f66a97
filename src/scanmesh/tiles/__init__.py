"""Tiled meshing on Dask: a cloud larger than memory, in tiles whose seams conform.

The data flow, every step on the coordinator streaming the input in chunks
(never the whole cloud in memory), the meshing on Dask workers:

1. survey: one pass for the bounds (for LAS/LAZ the header's, when the next
   pass finds them exact), one for the cells' occupancy; from them
   the frame, the point spacing and the start grid lines of the whole cloud,
   exactly what an untiled run computes (``survey.Survey``), and the tiles:
   blocks of whole grid rectangles sized for the memory budget;
2. bucket: a third pass writes each tile's points, and each seam strip's (the
   grid columns or rows on both sides of a seam), to temporary files;
3. seams: each seam is decided once, from the points on both sides of it: a
   strip of SEAM_STRIP_CELLS grid rectangles either side is meshed (our
   method without the optimise stage, no triangle crossing the seam line),
   and its vertices on the line, with their heights, are the seam.  Vertical
   seams first; a horizontal strip pins its crossings with them first, so a
   corner where four tiles meet has one height;
4. tiles: each tile is meshed with its seam vertices pinned on its outline
   and its seams locked (``seams.Seams``: no split, collapse or height
   move changes them), so two tiles meet on the same vertices and heights,
   and every point of a tile is still held within the precision by its own
   refinement (pins), like an untiled run;
5. merge: the tiles' vertices are welded where they are equal (the seams'
   are, bit for bit) and the facets written as one STL.

The points on a seam line itself are held by the seam's strip, whose mesh
has the seam's sides as sides.
"""

from .plan import parse_memory, parse_tiles
from .run import TILED_OPTIONS, probe_scheduler, tiled_options, triangulate_tiled

__all__ = ["parse_memory", "parse_tiles", "probe_scheduler", "tiled_options", "triangulate_tiled", "TILED_OPTIONS"]
