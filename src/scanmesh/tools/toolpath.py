"""After write: 3-axis toolpaths over the STL (OpenCAMLib's drop-cutter and waterline), written as G-code.

The paper's system machines its "good" triangles: roughing by z-levels, then
finishing along the intersections of parallel machining planes with the
mesh (section 3.9, Figure 14).  Here:

- every cutter location comes from OpenCAMLib (``opencamlib``, the library
  FreeCAD's 3D surface operation uses): the drop-cutter gives the lowest tool
  tip height that touches no facet, so a path on drop-cutter points does not
  gouge the mesh at those points;
- finishing runs parallel lines along X or Y with the adaptive drop-cutter
  (flat stretches get few points, curved ones many), or waterline loops at
  z-levels for steep walls;
- roughing clears z-levels from the stock top down, each level's cut held at
  or above the drop-cutter surface plus the allowance (no gouge by
  construction);
- the G-code (``gcode``) rapids only at the safe Z, plunges at the plunge
  feed and cuts at the feed, one comment line naming the tool and the
  parameters; ``DIALECTS`` holds what LinuxCNC, Grbl and Fanuc want
  differently.

Coordinates are the STL's own (a scanmesh STL written relative to a local
origin says so in its header; the G-code header states that origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.tolerances import STEEP, TOOLPATH_MAX_LOCATIONS
from ..errors import ParameterError, require_extra
from .gcode import DIALECTS, Program, gcode

STRATEGIES = ("parallel-x", "parallel-y", "waterline")


@dataclass(frozen=True)
class Tool:
    """A cutter: ``ball``, ``flat`` or ``bull`` (corner radius ``corner``), sizes in mm."""

    kind: str
    diameter: float
    corner: float = 0.0

    def __str__(self):
        return f"{self.kind}:{self.diameter:g}" + (f":{self.corner:g}" if self.kind == "bull" else "")

    def ocl(self, length):
        ocl = require_extra("opencamlib", "toolpath", "scanmesh toolpath")
        if self.kind == "ball":
            return ocl.BallCutter(self.diameter, length)
        if self.kind == "flat":
            return ocl.CylCutter(self.diameter, length)
        return ocl.BullCutter(self.diameter, self.corner, length)


def parse_tool(spec: str) -> Tool:
    """``ball:D``, ``flat:D`` or ``bull:D:R`` (diameter D, corner radius R, mm)."""
    parts = str(spec).lower().split(":")
    try:
        values = [float(p) for p in parts[1:]]
    except ValueError:
        values = []
    kind = parts[0]
    ok = (kind in ("ball", "flat") and len(values) == 1) or (kind == "bull" and len(values) == 2)
    if not ok or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"--tool must be ball:D, flat:D or bull:D:R, got {spec!r}")
    if not values[0] > 0:
        raise ParameterError(f"--tool diameter must be > 0, got {values[0]:g}")
    if kind == "bull" and not (0 < values[1] < values[0] / 2):
        raise ParameterError(f"--tool bull corner radius must be between 0 and D/2, got {values[1]:g}")
    return Tool(kind, values[0], values[1] if kind == "bull" else 0.0)


@dataclass(frozen=True)
class Options:
    """What a toolpath run uses; ``None`` heights default from the mesh (see ``resolve``)."""

    tool: Tool
    strategy: str = "parallel-x"
    stepover: float = 0.2
    sampling: float = 0.1
    step_down: float = 1.0
    allowance: float = 0.3
    roughing: bool = True
    stock: float | None = None  # stock top; default mesh top + 1
    safe_z: float | None = None  # default stock top + 5
    feed: float = 1000.0
    plunge_feed: float = 300.0
    rapid: float = 5000.0  # for the time estimate only (mm/min)
    spindle: float = 12000.0
    dialect: str = "linuxcnc"

    def check(self):
        """Refuse meaningless values before any work."""
        positive = dict(stepover=self.stepover, sampling=self.sampling, step_down=self.step_down, feed=self.feed)
        positive.update(plunge_feed=self.plunge_feed, rapid=self.rapid)
        for name, v in positive.items():
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"--{name.replace('_', '-')} must be a positive number, got {v:g}")
        if not (math.isfinite(self.allowance) and self.allowance >= 0):
            raise ParameterError(f"--allowance must be >= 0, got {self.allowance:g}")
        if not (math.isfinite(self.spindle) and self.spindle >= 0):
            raise ParameterError(f"--spindle must be >= 0, got {self.spindle:g}")
        if self.strategy not in STRATEGIES:
            raise ParameterError(f"--strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}")
        if self.dialect not in DIALECTS:
            raise ParameterError(f"--dialect must be one of {', '.join(DIALECTS)}, got {self.dialect!r}")
        for name in ("stock", "safe_z"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                raise ParameterError(f"--{name.replace('_', '-')} must be a finite number, got {v}")
        if self.stepover > self.tool.diameter:
            raise ParameterError(f"--stepover {self.stepover:g} is wider than the tool ({self.tool.diameter:g})")

    def resolve(self, zmin, zmax):
        """The stock top and safe Z for a mesh spanning [zmin, zmax]; refused when they would cut the mesh."""
        # rounded as the G-code writes them (4 decimals), so the figures and the program agree
        stock = round(zmax + 1.0 if self.stock is None else float(self.stock), 4)
        safe = round(stock + 5.0 if self.safe_z is None else float(self.safe_z), 4)
        if stock < zmax:
            raise ParameterError(f"--stock {stock:g} is below the mesh top {zmax:g}")
        if safe <= stock:
            if self.safe_z is None:  # stock + 5 rounds back to the stock itself at such a height
                raise ParameterError(
                    f"the mesh is too high ({zmax:g}) for a safe height 5 above the stock in 4 decimals; "
                    "give --origin to move it near zero"
                )
            raise ParameterError(f"--safe-z {safe:g} must be above the stock top {stock:g}")
        return stock, safe


class Surface:
    """The mesh as OpenCAMLib sees it, with the cutter; both kept alive here while OpenCAMLib runs.

    ``floor`` is where the tool tip stops when it touches nothing (holes,
    beyond the outline): the mesh's lowest point.
    """

    def __init__(self, facets, tool: Tool):
        ocl = require_extra("opencamlib", "toolpath", "scanmesh toolpath")
        self.ocl = ocl
        f = np.asarray(facets, dtype=np.float64)
        self.lo = f.reshape(-1, 3).min(axis=0)
        self.hi = f.reshape(-1, 3).max(axis=0)
        self.floor = float(self.lo[2])
        self.tool = tool
        self.cutter = tool.ocl(length=float(self.hi[2] - self.lo[2]) + 4 * tool.diameter)
        self.stl = ocl.STLSurf()
        point, triangle, add = ocl.Point, ocl.Triangle, self.stl.addTriangle
        for a, b, c in f.tolist():
            add(triangle(point(*a), point(*b), point(*c)))
        self._keep = []  # paths and operations OpenCAMLib holds references into

    def drop_line(self, p0, p1, sampling, adaptive=True):
        """Cutter locations (k, 3) along the segment p0 -> p1 (XY); adaptive refines down to sampling / 20."""
        ocl = self.ocl
        if adaptive:
            op = ocl.AdaptivePathDropCutter()
            op.setMinSampling(sampling / 20.0)
        else:
            op = ocl.PathDropCutter()
        op.setSTL(self.stl)
        op.setCutter(self.cutter)
        op.setSampling(sampling)
        op.setZ(self.floor)
        path = ocl.Path()
        path.append(ocl.Line(ocl.Point(p0[0], p0[1], 0.0), ocl.Point(p1[0], p1[1], 0.0)))
        self._keep[:] = [path, op]
        op.setPath(path)
        op.run()
        return np.array([(c.x, c.y, c.z) for c in op.getCLPoints()], dtype=np.float64).reshape(-1, 3)

    def drop_points(self, xy):
        """Drop-cutter tip heights at the points xy (n, 2): the referee of a path's Z."""
        ocl = self.ocl
        op = ocl.BatchDropCutter()
        op.setSTL(self.stl)
        op.setCutter(self.cutter)
        for x, y in np.asarray(xy, dtype=np.float64).tolist():
            op.appendPoint(ocl.CLPoint(x, y, self.floor))
        self._keep[:] = [op]
        op.run()
        return np.array([c.z for c in op.getCLPoints()], dtype=np.float64)

    def waterline(self, z, sampling):
        """Closed loops (each (k, 3), first point repeated last) where the cutter touches the mesh at tip height z."""
        op = self.ocl.AdaptiveWaterline()
        op.setSTL(self.stl)
        op.setCutter(self.cutter)
        op.setSampling(sampling)
        op.setMinSampling(sampling / 20.0)
        op.setZ(z)
        self._keep[:] = [op]
        op.run()
        loops = []
        for loop in op.getLoops():
            pts = np.array([(p.x, p.y, p.z) for p in loop], dtype=np.float64).reshape(-1, 3)
            if len(pts) >= 2:
                loops.append(np.vstack([pts, pts[:1]]))
        return loops


def parallel_lines(lo, hi, stepover, axis):
    """Segments ((x0, y0), (x1, y1)) across the XY box [lo, hi]: along X (axis 0) or Y, ``stepover`` apart."""
    across = 1 - axis
    n = max(1, int(math.ceil((hi[across] - lo[across]) / stepover - 1e-9)))
    offsets = np.linspace(lo[across], hi[across], n + 1)
    lines = []
    for k, c in enumerate(offsets):
        a, b = (lo[axis], hi[axis]) if k % 2 == 0 else (hi[axis], lo[axis])  # zigzag: every other line reversed
        p0, p1 = [0.0, 0.0], [0.0, 0.0]
        p0[axis], p1[axis], p0[across], p1[across] = a, b, c, c
        lines.append((tuple(p0), tuple(p1)))
    return lines


def finishing(surface: Surface, opts: Options, progress=None):
    """Polylines (each (k, 3) cutter locations) of the finishing pass."""
    if opts.strategy == "waterline":
        levels = waterline_levels(surface, opts.step_down)
        passes = []
        for i, z in enumerate(levels):
            passes += surface.waterline(z, opts.sampling)
            if progress:
                progress("waterline", done=i + 1, total=len(levels))
        return passes
    axis = 0 if opts.strategy == "parallel-x" else 1
    lines = parallel_lines(surface.lo, surface.hi, opts.stepover, axis)
    passes = []
    for i, (p0, p1) in enumerate(lines):
        passes.append(surface.drop_line(p0, p1, opts.sampling))
        if progress:
            progress("finishing", done=i + 1, total=len(lines))
    return passes


def waterline_levels(surface: Surface, step_down):
    """Tip heights from just under the mesh top down to just over its bottom, ``step_down`` apart."""
    top, bottom = float(surface.hi[2]), float(surface.lo[2])
    n = max(1, int(math.ceil((top - bottom) / step_down)))
    return list(np.linspace(top, bottom, n + 1)[1:-1]) or [0.5 * (top + bottom)]


def roughing(surface: Surface, opts: Options, stock, progress=None):
    """Z-level roughing: polylines at levels stock - step_down, ... held at or above drop-cutter + allowance.

    The drop-cutter surface is sampled once on parallel lines (adaptive, as
    finishing); each level cuts where material is left above the surface plus
    the allowance, at the level or the surface plus allowance, whichever is
    higher.  A level's cut never goes below the drop-cutter surface, so the
    roughing cannot gouge where finishing will pass.
    """
    axis = 0 if opts.strategy != "parallel-y" else 1
    step = max(opts.stepover, 0.5 * surface.tool.diameter)  # roughing steps over half the tool
    lines = parallel_lines(surface.lo, surface.hi, step, axis)
    floor_lines = []
    for i, (p0, p1) in enumerate(lines):
        cl = surface.drop_line(p0, p1, opts.sampling)  # adaptive: the moves between locations follow the surface
        cl[:, 2] += opts.allowance
        floor_lines.append(cl)
        if progress:
            progress("roughing", done=i + 1, total=len(lines))
    lowest = min(float(cl[:, 2].min()) for cl in floor_lines if len(cl))
    levels = []
    z = stock - opts.step_down
    while z > lowest:
        levels.append(z)
        z -= opts.step_down
    levels.append(lowest)
    passes = []
    above = stock
    for level in levels:
        for cl in floor_lines:
            passes += _level_segments(cl, level, above)
        above = level
    return passes


def _level_segments(cl, level, above):
    """Runs of a line where material is left between the surface (plus allowance) and ``above``."""
    z = np.maximum(cl[:, 2], level)
    cut = cl[:, 2] < above - 1e-9  # the level above did not reach the surface here: material is left
    out = []
    idx = np.flatnonzero(cut)
    if len(idx) == 0:
        return out
    breaks = np.flatnonzero(np.diff(idx) > 1)
    for run in np.split(idx, breaks + 1):
        lo, hi = max(run[0] - 1, 0), min(run[-1] + 1, len(cl) - 1)  # reach the neighbours: no step is left
        seg = np.column_stack([cl[lo : hi + 1, :2], z[lo : hi + 1]])
        if len(seg) >= 2:
            out.append(seg)
    return out


def machinable(surface: Surface, passes, offset):
    """Passes as the G-code will hold them, never below the drop-cutter surface plus ``offset``.

    XY is rounded to the program's 4 decimals and the cutter dropped again
    there (beside a cliff of the cutter-location surface a rounding step
    matters); Z is the higher of the two, rounded up.  Where consecutive
    locations fall or climb more steeply than STEEP, the move goes across at
    the higher Z and then straight down (or up and then across): a slanted
    line would cut into the cliff between them.
    """
    if not passes:
        return passes
    sizes = [len(p) for p in passes]
    pts = np.vstack(passes)
    xy = np.round(pts[:, :2], 4)
    z = np.maximum(pts[:, 2], surface.drop_points(xy) + offset)
    z = np.ceil(z * 1e4 - 1e-6) / 1e4
    out = []
    for p in np.split(np.column_stack([xy, z]), np.cumsum(sizes)[:-1]):
        out.append(_stair_steps(p))
    return out


def _stair_steps(p):
    """Split the moves of a polyline that fall or climb more steeply than STEEP into across-then-down."""
    if len(p) < 2:
        return p
    d = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))
    dz = np.diff(p[:, 2])
    steep = np.flatnonzero(np.abs(dz) > STEEP * d)
    if len(steep) == 0:
        return p
    rows = []
    last = 0
    for i in steep:
        rows.append(p[last : i + 1])
        a, b = p[i], p[i + 1]
        corner = [b[0], b[1], a[2]] if dz[i] < 0 else [a[0], a[1], b[2]]  # stay at the higher Z over the cliff
        rows.append(np.array([corner]))
        last = i + 1
    rows.append(p[last:])
    return np.vstack(rows)


def preview(path, facets, finishing_passes, title, unit="mm", roughing_passes=()):
    """A PNG of the path (finishing red, roughing blue) over the shaded mesh, seen from above."""
    matplotlib = require_extra("matplotlib", "pictures", "--preview")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io.conventions import vertex_normals
    from ..io.outputs import atomic_write
    from ..referee.check import weld

    verts, tri = weld(np.asarray(facets, dtype=np.float64))
    fig, ax = plt.subplots(figsize=(10, 10 * max(np.ptp(verts[:, 1]), 1e-9) / max(np.ptp(verts[:, 0]), 1e-9) + 1))
    # lit from the upper left (vertex normals from the facets), so the relief reads under the path
    vn = vertex_normals(verts, tri)
    light = np.array([-1.0, 1.0, 1.5]) / np.linalg.norm([-1.0, 1.0, 1.5])
    shade = np.clip(vn @ light, 0.0, 1.0)
    ax.tripcolor(verts[:, 0], verts[:, 1], tri, shade, shading="gouraud", cmap="Greys_r", vmin=0, vmax=1)
    for p in roughing_passes:
        ax.plot(p[:, 0], p[:, 1], lw=0.3, color="tab:blue", alpha=0.5)
    for p in finishing_passes:
        ax.plot(p[:, 0], p[:, 1], lw=0.4, color="tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel(f"X ({unit})")
    ax.set_ylabel(f"Y ({unit})")
    ax.set_title(title)
    fig.tight_layout()
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
    plt.close(fig)


@dataclass
class Toolpath:
    """A planned job: the G-code program, its passes and every figure for the summary and --json."""

    program: Program
    roughing: list
    finishing: list
    stock: float
    safe_z: float
    seconds: dict

    def figures(self, opts: Options):
        p = self.program
        return dict(
            tool=str(opts.tool),
            strategy=opts.strategy,
            stepover=opts.stepover,
            sampling=opts.sampling,
            step_down=opts.step_down,
            allowance=opts.allowance if opts.roughing else None,
            roughing=opts.roughing,
            stock=self.stock,
            safe_z=self.safe_z,
            feed=opts.feed,
            plunge_feed=opts.plunge_feed,
            rapid=opts.rapid,
            spindle=opts.spindle,
            dialect=opts.dialect,
            cutter_locations=p.cutter_locations,
            roughing_passes=len(self.roughing),
            finishing_passes=len(self.finishing),
            cut_length=p.cut_length,
            plunge_length=p.plunge_length,
            rapid_length=p.rapid_length,
            path_length=p.cut_length + p.plunge_length + p.rapid_length,
            machining_minutes=p.minutes,
            stage_seconds=dict(self.seconds),
        )


def refuse_too_many_locations(lo, hi, stock, opts):
    """Count the cutter locations before computing one: more than TOOLPATH_MAX_LOCATIONS would fill
    the memory (a stepover of 1e-7 mm asks for billions)."""
    ex, ey, ez = (float(hi[k] - lo[k]) for k in range(3))
    if opts.strategy == "waterline":
        finishing = (ez / opts.step_down + 1) * 2 * (ex + ey) / opts.sampling
    else:
        along, across = (ex, ey) if opts.strategy == "parallel-x" else (ey, ex)
        finishing = (across / opts.stepover + 1) * (along / opts.sampling + 1)
    levels = (float(stock) - float(lo[2])) / opts.step_down + 1 if opts.roughing else 0.0
    rough = levels * (ey / max(opts.stepover, 0.5 * opts.tool.diameter) + 1) * (ex / opts.sampling + 1)
    total = finishing + rough
    if not total <= TOOLPATH_MAX_LOCATIONS:
        raise ParameterError(
            f"--stepover {opts.stepover:g}, --sampling {opts.sampling:g} and --step-down {opts.step_down:g} "
            f"make about {total:.3g} cutter locations on this mesh, more than {TOOLPATH_MAX_LOCATIONS:,} "
            "(memory): make them larger"
        )


def plan(facets, opts: Options, origin=(0.0, 0.0, 0.0), unit="mm", progress=None) -> Toolpath:
    """Roughing (unless off) then finishing over the facets (T, 3, 3), as one G-code program."""
    import time

    opts.check()
    seconds = {}
    t0 = time.perf_counter()
    surface = Surface(facets, opts.tool)
    stock, safe = opts.resolve(float(surface.lo[2]), float(surface.hi[2]))
    refuse_too_many_locations(surface.lo, surface.hi, stock, opts)
    seconds["surface"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rough = roughing(surface, opts, stock, progress) if opts.roughing else []
    seconds["roughing"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    finish = finishing(surface, opts, progress)
    seconds["finishing"] = time.perf_counter() - t0
    header = (
        f"scanmesh toolpath: tool {opts.tool} {unit}, {opts.strategy}, stepover {opts.stepover:g}, "
        f"sampling {opts.sampling:g}, "
        + (f"roughing step-down {opts.step_down:g} allowance {opts.allowance:g}, " if opts.roughing else "")
        + f"stock {stock:g}, safe Z {safe:g}, feed {opts.feed:g}, plunge {opts.plunge_feed:g}"
        + (f"; coordinates relative to origin {','.join(f'{o:.17g}' for o in origin)}" if any(origin) else "")
    )
    t0 = time.perf_counter()
    rough = machinable(surface, rough, opts.allowance)
    if opts.strategy != "waterline":  # waterline loops are level: their height is the level itself
        finish = machinable(surface, finish, 0.0)
    seconds["machinable"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    program = gcode(rough + finish, opts, safe, header)
    seconds["gcode"] = time.perf_counter() - t0
    return Toolpath(program, rough, finish, stock, safe, seconds)
