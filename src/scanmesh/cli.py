"""The ``scanmesh`` command: a thin, timed line of library calls.

    scanmesh triangulate CLOUD -o OUT.stl [--precision P] [--max-triangles N] [params] [--json METRICS.json]
    scanmesh check MESH.stl CLOUD [--precision P] [--json OUT.json]
    scanmesh render MESH [--cloud CLOUD] -o view.png
    scanmesh toolpath MESH -o PART.nc [--tool ball:3] [--strategy parallel-x|parallel-y|waterline]
    scanmesh sample NAME -n N -o CLOUD

Exit status: 0 done (for triangulate: every covered point within the
precision), 1 done but not met (triangulate: the mesh is written and one line
on stderr says why; check: the mesh fails), 2 refused (one line on stderr,
nothing half-written).
"""

import argparse
import json
import os
import re
import signal
import sys
import time
import warnings

import numpy as np

from .errors import ScanmeshError, require_extra
from .write import check_outputs, staged_outputs, unit_label


def _add_triangulate(sub):
    p = sub.add_parser("triangulate", help="turn a point cloud into an STL within a vertical tolerance")
    p.add_argument("cloud", help="XYZ/TXT/CSV/ASC, PLY, LAS/LAZ, NPY, PCD, E57 or PNG/GeoTIFF DEM point cloud")
    p.add_argument("-o", "--output", required=True, help="output STL path")
    p.add_argument(
        "--precision",
        type=float,
        default=None,
        help="max vertical error, in the cloud's unit: mm unless the file says otherwise (default 0.05; "
        "with --max-triangles, the finest error wanted, default none)",
    )
    p.add_argument(
        "--max-triangles",
        type=int,
        default=None,
        metavar="N",
        help="the finest mesh of at most N triangles (whole runs at precisions found by bisection)",
    )
    p.add_argument("--cells", default=None, help="bucketing cells NXxNY (default 200 along the longer side)")
    p.add_argument("--nseg", default=None, help="initial grid rectangles NXxNY (default from --seg-length)")
    p.add_argument(
        "--seg-length", default=None, help="initial segment length LX[xLY] (default 5, longer for sparse clouds)"
    )
    p.add_argument(
        "--area-min", type=float, default=0.05, help="area_min_tr, an area in the cloud's unit squared (default 0.05)"
    )
    p.add_argument("--percent-subd", type=float, default=0.30, help="percent_subd, a fraction (default 0.30)")
    p.add_argument("--ratio-height", type=float, default=10.0, help="T_height/P_height limit (default 10)")
    p.add_argument("--origin", default=None, help="X,Y,Z subtracted from the STL coordinates (default: automatic)")
    p.add_argument("--regular", action="store_true", help="stop after the initial regular triangulation")
    p.add_argument(
        "--method",
        default="ours",
        choices=["ours", "paper"],
        help="ours (default: meets the precision on any height field) or the paper's method exactly",
    )
    p.add_argument(
        "--min-hole",
        type=float,
        default=None,
        metavar="D",
        help="empty regions enclosed by data narrower than D stay meshed (default 10 point spacings)",
    )
    _add_input_options(p)
    _add_condition_options(p)
    p.add_argument(
        "--tiles",
        default=None,
        metavar="AUTO|NXxNY",
        help="mesh in tiles on Dask, the input streamed (AUTO: as many as --memory needs); the seams conform",
    )
    p.add_argument("--memory", default=None, help="with --tiles: the memory budget of the run, e.g. 4GB (default 4GB)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with --tiles: a Dask scheduler (tcp://host:8786) whose workers share this file system "
        "(default: a local cluster, one worker per core)",
    )
    p.add_argument("--ascii", action="store_true", help="write an ASCII STL (default binary)")
    p.add_argument("--json", default=None, help="write the metrics to this JSON file")
    p.add_argument(
        "--report",
        default=None,
        metavar="DIR",
        help="write DIR/report.html: summary, parameters, pictures and a 3D view, opens offline",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display and no summary")


def _add_input_options(p):
    p.add_argument("--classes", default=None, help="LAS/LAZ: keep these classification codes, e.g. 2,9")
    p.add_argument("--returns", default="all", choices=["all", "first", "last"], help="LAS/LAZ: which returns to keep")
    p.add_argument(
        "--dem-encoding",
        default="auto",
        choices=["auto", "grey", "terrain-rgb"],
        help="rasters: how a pixel holds its height (auto: grey for one band, Terrain-RGB for RGB)",
    )
    p.add_argument(
        "--pixel-size",
        type=float,
        default=None,
        help="rasters: ground size of a pixel (default: the GeoTIFF's, else 1)",
    )


def _add_condition_options(p):
    p.add_argument(
        "--up",
        default="+z",
        help="the tool axis of the cloud: +z (default), -z, +y, -y, +x, -x (write --up=-z for a minus sign)",
    )
    p.add_argument("--dedupe", action="store_true", help="collapse exactly repeated points")
    p.add_argument(
        "--remove-outliers",
        action="store_true",
        help="drop statistical outliers (mean distance to 8 neighbours > mean + 2 sigma), "
        "and the gross outliers the mesher names",
    )
    p.add_argument(
        "--top-surface",
        action="store_true",
        help="keep only points seen from the tool axis (drops vertical walls and undercuts, "
        "and the points the mesher finds no height field can hold)",
    )


def _load_options(args):
    classes = None
    if args.classes:
        try:
            classes = [int(c) for c in args.classes.split(",")]
        except ValueError:
            raise ScanmeshError(f"--classes must be comma-separated integers, got {args.classes!r}") from None
    return dict(classes=classes, returns=args.returns, dem_encoding=args.dem_encoding, pixel_size=args.pixel_size)


def _add_check(sub):
    p = sub.add_parser("check", help="measure any mesh against a cloud, trusting nothing of the mesher")
    p.add_argument("mesh", help="STL (binary or ASCII), PLY or OBJ mesh")
    p.add_argument("cloud", help="the point cloud the mesh should approximate")
    p.add_argument("--precision", type=float, default=None, help="fail (exit 1) when the max error exceeds this")
    p.add_argument(
        "--min-covered",
        type=float,
        default=0.999,
        help="fail (exit 1) when the mesh covers less of the cloud than this fraction (default 0.999)",
    )
    p.add_argument("--json", default=None, help="write every figure to this JSON file")
    p.add_argument("--origin", default=None, help="X,Y,Z added to the mesh (default: read from a scanmesh STL header)")
    _add_input_options(p)
    _add_condition_options(p)
    p.add_argument("--quiet", action="store_true", help="no summary")


def _add_render(sub):
    p = sub.add_parser("render", help="pictures of a mesh: shaded view, triangles, and error against a cloud")
    p.add_argument("mesh", help="STL (binary or ASCII), PLY or OBJ mesh")
    p.add_argument("--cloud", default=None, help="a cloud to map the vertical error of")
    p.add_argument("-o", "--output", required=True, help="output PNG")
    p.add_argument("--precision", type=float, default=None, help="error colour scale and histogram line")
    p.add_argument("--origin", default=None, help="X,Y,Z added to the mesh (default: read from a scanmesh STL header)")
    _add_input_options(p)
    p.add_argument("--up", default="+z", help="the tool axis of the cloud")


def _add_toolpath(sub):
    p = sub.add_parser("toolpath", help="3-axis roughing and finishing G-code over a mesh (OpenCAMLib)")
    p.add_argument("mesh", help="STL (binary or ASCII), PLY or OBJ mesh, Z the tool axis")
    p.add_argument("-o", "--output", required=True, help="output G-code (.nc, .ngc, .gcode)")
    p.add_argument("--tool", default="ball:3", help="ball:D, flat:D or bull:D:R in mm (default ball:3)")
    p.add_argument("--strategy", default="parallel-x", help="finishing: parallel-x, parallel-y or waterline")
    p.add_argument("--stepover", type=float, default=0.2, help="distance between finishing lines (default 0.2)")
    p.add_argument("--sampling", type=float, default=0.1, help="largest step along a line (default 0.1)")
    p.add_argument("--step-down", type=float, default=1.0, help="z between roughing and waterline levels (1)")
    p.add_argument("--allowance", type=float, default=0.3, help="material roughing leaves on (default 0.3)")
    p.add_argument("--no-roughing", action="store_true", help="finishing only")
    p.add_argument("--stock", type=float, default=None, help="stock top Z (default mesh top + 1)")
    p.add_argument("--safe-z", type=float, default=None, help="rapid height (default stock top + 5)")
    p.add_argument("--feed", type=float, default=1000.0, help="cutting feed, mm/min (default 1000)")
    p.add_argument("--plunge-feed", type=float, default=300.0, help="plunge feed, mm/min (default 300)")
    p.add_argument("--rapid", type=float, default=5000.0, help="rapid rate for the time estimate (5000)")
    p.add_argument("--spindle", type=float, default=12000.0, help="spindle speed, rpm (0: no spindle word)")
    p.add_argument("--dialect", default="linuxcnc", help="linuxcnc, grbl or fanuc (default linuxcnc)")
    p.add_argument("--preview", default=None, help="write a PNG of the path over the mesh")
    p.add_argument("--json", default=None, help="write every figure to this JSON file")
    p.add_argument("--origin", default=None, help="X,Y,Z the mesh is relative to (default: its STL header's)")
    p.add_argument("--quiet", action="store_true", help="no progress display and no summary")


def _add_sample(sub):
    from .samples import SAMPLES

    p = sub.add_parser("sample", help="write a synthetic benchmark cloud")
    p.add_argument("name", choices=sorted(SAMPLES))
    p.add_argument("-n", type=float, default=None, help="number of points (default: the paper's)")
    p.add_argument("-o", "--output", required=True, help="output cloud (.npy, .xyz/.txt/.csv, .ply)")
    p.add_argument("--noise", type=float, default=0.0, help="Gaussian z noise sigma in mm")
    p.add_argument("--outliers", type=float, default=0.0, help="fraction of points made outliers")
    p.add_argument("--seed", type=int, default=0)


def _parse_origin(text):
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != 3 or not np.all(np.isfinite(vals)):
        raise ScanmeshError(f"--origin must be X,Y,Z numbers, got {text!r}")
    return tuple(vals)


def _write_json(path, data):
    from .stats import json_safe
    from .write import _atomic_write

    text = json.dumps(json_safe(data), indent=2, sort_keys=True, allow_nan=False).encode()  # NaN is not JSON: null
    _atomic_write(path, lambda fh: fh.write(text))


class _Progress:
    """Live status line on stderr: stage, triangles so far, error against precision."""

    def __init__(self, precision, quiet):
        self.precision = precision
        self.unit = "mm"  # the cloud's, once it is read
        self.status = None
        if not quiet and sys.stderr.isatty():
            from rich.console import Console

            self.status = Console(stderr=True).status("reading")
            self.status.start()

    def __call__(self, stage, triangles=0, round=0, error=None, **_):
        if self.status is None:
            return
        goal = "" if self.precision is None else f" / {self.precision:g}"
        err = "" if error is None else f", error {error:.5g}{goal} {self.unit}"
        self.status.update(f"{stage}: round {round}, {triangles:,} triangles{err}")

    def stop(self):
        if self.status is not None:
            self.status.stop()


def _summary(stats, path):
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"scanmesh -> {path}", show_header=False)
    t.add_column("", style="bold")
    t.add_column("")
    ok = "met" if stats.precision_met else "NOT met"
    unit = unit_label(stats.units)
    t.add_row(f"Error ({unit})", f"{stats.error:.5f}  (precision {stats.precision:g}: {ok})")
    t.add_row("Number of triangles and vertices", f"{stats.triangles:,}  {stats.vertices:,}")
    if stats.max_triangles is not None:
        t.add_row("Triangle budget", f"{stats.max_triangles:,} ({stats.budget_runs} runs searched the precision)")
    t.add_row("Ratio T_height/P_height", f"{stats.ratio_height_max:.2f}")
    t.add_row("Points covered", f"{stats.points_covered:,} of {stats.points:,} ({100 * stats.covered_fraction:.3f}%)")
    if stats.unreachable_triangles:
        t.add_row(
            "Precision not reachable here",
            f"{stats.unreachable_triangles} triangles ({stats.unreachable_points:,} points), "
            f"max error {stats.unreachable_max_error:.5f}",
        )
    removed = {k: v for k, v in stats.points_removed.items() if v}
    if removed:
        t.add_row("Points removed", ", ".join(f"{k} {v:,}" for k, v in removed.items()))
    if stats.units:
        t.add_row("Coordinate units", str(stats.units))
    if stats.non_height_field_points or stats.outlier_points:
        t.add_row("Points no height field holds", _named_text(stats))
    if stats.pinned_points:
        t.add_row("Points pinned as vertices", f"{stats.pinned_points:,}")
    if stats.min_hole is not None and stats.gaps_meshed is not None:
        t.add_row(
            "Holes",
            f"{stats.holes_opened} opened; {stats.gaps_meshed} gaps narrower than "
            f"--min-hole {stats.min_hole:.4g} ({10:g} point spacings by default) stay meshed",
        )
    if stats.precision_below_noise or not stats.precision_met:
        t.add_row(
            "Precision the data supports",
            f"about {stats.supported_precision:g} (noise RMS {stats.noise_rms:.3g} from local quadratic fits)",
        )
    if any(stats.origin):
        t.add_row("STL origin", ", ".join(f"{v:g}" for v in stats.origin))
    stages = "  ".join(f"{k} {v:.2f}" for k, v in stats.stage_seconds.items())
    t.add_row("Processing time", f"{stats.seconds:.2f} s  ({stages})")
    Console().print(t)


def _named_text(stats):
    parts = []
    if stats.non_height_field_points:
        parts.append(
            f"{stats.non_height_field_points:,} at the same XY as points more than twice the precision "
            "away in z (walls, overhangs): --top-surface drops them"
        )
    if stats.outlier_points:
        parts.append(f"{stats.outlier_points:,} gross outliers: --remove-outliers drops them")
    return "; ".join(parts)


def _miss_reason(stats):
    """One line: why the precision was not met."""
    unit = unit_label(stats.units)
    named_kept = stats.non_height_field_points + stats.outlier_points - stats.named_points_removed
    if stats.triangles == 0:
        return "the mesh has no triangle"
    if stats.max_triangles is not None and stats.error > stats.precision:
        return f"the finest mesh within --max-triangles {stats.max_triangles:,} reaches {stats.error:.5g} {unit}"
    if stats.covered_fraction < 0.999:
        return f"only {100 * stats.covered_fraction:.2f}% of the points are covered" + (
            "" if stats.method != "paper" else " (the paper's method filters sparse triangles)"
        )
    if named_kept and stats.named_max_error >= stats.error - 1e-12:
        worst = stats.named_worst[0] if stats.named_worst else None
        at = f", worst at {worst[0]:.6g},{worst[1]:.6g},{worst[2]:.6g}" if worst else ""
        return f"error {stats.error:.5g} {unit} on points no height field holds ({_named_text(stats)}){at}"
    if stats.triangle_cap_reached:
        return f"error {stats.error:.5g} {unit}: the triangle cap was reached"
    return (
        f"error {stats.error:.5g} {unit} in {stats.unreachable_triangles} triangles "
        f"({stats.unreachable_points} points) that could not be refined further"
    )


def _peak_memory_mb():
    """Peak resident memory of this process so far, in MiB.

    VmHWM belongs to this program's own address space; ru_maxrss would carry
    over the parent's peak through fork and exec.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _condition(cloud, args):
    """Conditioning steps asked for on the command line; returns (cloud, removed counts)."""
    from . import condition

    removed = {}
    cloud = condition.to_up(cloud, args.up)
    cloud, removed["nonfinite"] = condition.drop_nonfinite(cloud)
    if args.dedupe:
        cloud, removed["duplicates"] = condition.collapse_duplicates(cloud)
    if args.remove_outliers:
        cloud, removed["outliers"] = condition.remove_outliers(cloud)
    if args.top_surface:
        cloud, removed["hidden"] = condition.top_surface(cloud)
        if args.precision is not None:
            cloud, removed["same_xy"] = condition.drop_same_xy(cloud, args.precision)
    return cloud, removed


def _mesh_options(args, progress):
    """triangulate's keyword arguments from the command line."""
    return dict(
        precision=args.precision,
        cells=args.cells,
        nseg=args.nseg,
        seg_length=args.seg_length,
        area_min=args.area_min,
        percent_subd=args.percent_subd,
        ratio_height=args.ratio_height,
        origin=_parse_origin(args.origin),
        regular=args.regular,
        method=args.method,
        min_hole=args.min_hole,
        remove_non_height_field=args.top_surface,
        remove_outliers=args.remove_outliers,
        max_triangles=args.max_triangles,
        progress=progress,
    )


def _warn_noise(args, progress):
    """A progress callback that also says, once, when the precision is below the data's noise."""

    def progress_and_warn(stage, **info):
        asked = args.precision is not None and args.max_triangles is None  # a budget's runs search
        if stage == "noise" and not args.quiet and asked and args.precision < info["supported_precision"]:
            print(
                f"scanmesh triangulate: precision {args.precision:g} is below the noise of the data "
                f"(it supports about {info['supported_precision']:g}): going on; expect many triangles",
                file=sys.stderr,
            )
        progress(stage, **info)

    return progress_and_warn


def _add_run_facts(stats, args, meta, removed, points_read, seconds):
    """What only the command knows: input, unit, conditioning, read and write times, memory."""
    stats.stage_seconds = {"read": seconds["read"], **stats.stage_seconds, "write": seconds["write"]}
    stats.seconds = seconds["total"]
    stats.input = os.path.abspath(args.cloud)
    stats.input_format = meta["format"]
    stats.units = meta.get("units")
    stats.points_read = points_read
    stats.points_removed = removed
    stats.points_dropped_nonfinite += removed.get("nonfinite", 0)
    if "points_filtered_out" in meta:
        removed["las_filter"] = meta["points_filtered_out"]
    for key in ("dem_encoding", "pixel_size", "raster_shape"):
        if key in meta:
            setattr(stats, key, meta[key])
    stats.parameters.update(
        up=args.up,
        dedupe=args.dedupe,
        remove_outliers=args.remove_outliers,
        top_surface=args.top_surface,
        classes=args.classes,
        returns=args.returns,
        ascii=bool(args.ascii),
    )
    removed["named_by_mesher"] = stats.named_points_removed
    stats.output = os.path.abspath(args.output)
    stats.peak_memory_mb = _peak_memory_mb()


def _check_before_reading(args):
    """Every parameter that can be wrong whatever the cloud, refused before a 50 M-line file is read."""
    from .condition import up_axis
    from .pipeline import check_options
    from .read import check_load_options

    up_axis(args.up)
    opts = _load_options(args)  # --classes
    check_load_options(opts["returns"], opts["dem_encoding"], opts["pixel_size"])
    _parse_origin(args.origin)
    if args.command == "triangulate":
        if args.tiles is None and (args.memory is not None or args.scheduler is not None):
            raise ScanmeshError("--memory and --scheduler go with --tiles")
        if args.tiles is not None:
            from .tiles import parse_memory, parse_tiles

            parse_tiles(args.tiles)
            parse_memory(args.memory)
        if args.precision is None and args.max_triangles is None:
            args.precision = 0.05
        check_options(**{k: v for k, v in _mesh_options(args, None).items() if k != "progress"})


def cmd_triangulate(args):
    from .pipeline import triangulate
    from .read import load

    t_start = time.perf_counter()
    outputs = {"-o": args.output, "--json": args.json}
    if args.report:
        require_extra("matplotlib", "pictures", "--report")
        outputs.update({"--report": os.path.join(args.report, "report.html")})
        outputs.update({"--report picture": os.path.join(args.report, "view.png")})
    check_outputs(outputs, [args.cloud], folders={"--report": args.report} if args.report else None)
    _check_before_reading(args)
    if args.tiles is not None:
        return _triangulate_tiled(args, t_start)
    progress = _Progress(args.precision, args.quiet)
    seconds = {}
    try:
        t0 = time.perf_counter()
        cloud, meta = load(args.cloud, **_load_options(args))
        progress.unit = unit_label(meta.get("units"))
        points_read = len(cloud)
        cloud, removed = _condition(cloud, args)
        seconds["read"] = time.perf_counter() - t0
        result = triangulate(cloud, **_mesh_options(args, _warn_noise(args, progress)))
        if not args.report:
            del cloud  # the report maps the error of every point; nothing else needs the cloud now
    finally:
        progress.stop()
    with staged_outputs():  # the STL, the JSON and the report land together, or none does
        t0 = time.perf_counter()
        result.to_stl(args.output, ascii=args.ascii, units=meta.get("units"))
        seconds["write"] = time.perf_counter() - t0
        stats = result.stats
        seconds["total"] = time.perf_counter() - t_start
        _add_run_facts(stats, args, meta, removed, points_read, seconds)
        if args.json:
            _write_json(args.json, stats.to_json())
        if args.report:
            from .report import write_report

            write_report(args.report, result, cloud, name=os.path.basename(args.cloud))
    return _finish(stats, args)


def _finish(stats, args):
    """The summary, and the exit status: 1 (and why, on stderr) when the precision is not met."""
    if not args.quiet:
        _summary(stats, args.output)
    if not stats.precision_met:
        print(f"scanmesh triangulate: precision {stats.precision:g} not met: {_miss_reason(stats)}", file=sys.stderr)
        return 1
    return 0


def _check_tiled(args):
    """The options a tiled run cannot take: each needs the whole cloud in memory at once."""
    whole = {
        "--report": args.report,
        "--max-triangles": args.max_triangles,
        "--classes": args.classes,
        "--returns": args.returns != "all",
        "--dedupe": args.dedupe,
        "--remove-outliers": args.remove_outliers,
        "--top-surface": args.top_surface,
        "--up": args.up != "+z",
        "--regular": args.regular,
    }
    given = [k for k, v in whole.items() if v]
    if given:
        raise ScanmeshError(f"--tiles streams the cloud and cannot take {', '.join(given)}")


def _triangulate_tiled(args, t_start):
    """``triangulate --tiles``: tiles.triangulate_tiled, then the STL and JSON as an untiled run writes them."""
    from . import tiles

    require_extra("distributed", "tiles", "--tiles")
    _check_tiled(args)
    memory = tiles.parse_memory(args.memory) if args.memory is not None else 4 * 10**9
    grid = tiles.parse_tiles(args.tiles)
    every = _mesh_options(args, None)
    o = tiles.tiled_options(**{k: every[k] for k in tiles.TILED_OPTIONS})

    def say(stage, **info):
        if not args.quiet and stage == "tiles":
            nx, ny = info["tiles"]
            print(f"scanmesh triangulate: {info['points']:,} points in {nx}x{ny} tiles", file=sys.stderr)

    folder = os.path.dirname(os.path.abspath(args.output))
    result = tiles.triangulate_tiled(
        args.cloud, o, tiles=grid, memory=memory, scheduler=args.scheduler, progress=say, folder=folder
    )
    with staged_outputs():
        t0 = time.perf_counter()
        result.to_stl(args.output, ascii=args.ascii)
        stats = result.stats
        stats.stage_seconds["write"] = time.perf_counter() - t0
        stats.seconds = time.perf_counter() - t_start
        stats.input = os.path.abspath(args.cloud)
        stats.output = os.path.abspath(args.output)
        stats.parameters.update(tiles=args.tiles, memory=memory, scheduler=args.scheduler)
        stats.peak_memory_mb = _peak_memory_mb()
        if args.json:
            _write_json(args.json, stats.to_json())
    return _finish(stats, args)


def _print_check(r):
    """The referee's figures as a table on stdout."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"scanmesh check: {'PASSED' if r['passed'] else 'FAILED'}", show_header=False)
    t.add_column("", style="bold")
    t.add_column("")
    t.add_row("Facets / vertices / boundary edges", f"{r['triangles']:,} / {r['vertices']:,} / {r['boundary_edges']:,}")
    prec = (
        ""
        if r["precision"] is None
        else f"  (precision {r['precision']:g}: {r['points_over_precision']:,} points over)"
    )
    t.add_row("Max / RMS vertical error", f"{r['max_error']:.6f} / {r['rms_error']:.6f}{prec}")
    if r["worst_point"] is not None:
        t.add_row("Worst point", ", ".join(f"{c:.6f}" for c in r["worst_point"]))
    t.add_row(
        "Covered points",
        f"{r['points_covered']:,} of {r['points']:,} ({100 * r['covered_fraction']:.3f}%; "
        f"at least {100 * r['min_covered']:g}% to pass)",
    )
    if r["nonfinite_facets"]:
        t.add_row("Facets with NaN or infinite corners", f"{r['nonfinite_facets']:,} (the mesh is invalid)")
    t.add_row(
        "Overlaps / T-junctions / non-manifold", f"{r['overlaps']} / {r['t_junctions']} / {r['non_manifold_edges']}"
    )
    t.add_row(
        "Degenerate / downward / bad normals",
        f"{r['degenerate_facets']} / {r['downward_facets']} / {r['normals_disagree']}",
    )
    t.add_row("Overreach (mesh area over empty XY)", f"{100 * r['overreach_fraction']:.3f}%")
    if r["holes"]:
        sizes = ", ".join(f"{h['width']:.4g}" for h in r["hole_sizes"][:8])
        t.add_row("Holes (interior loops)", f"{r['holes']}; narrowest widths {sizes}")
    else:
        t.add_row("Holes (interior loops)", "none")
    Console().print(t)


def cmd_check(args):
    from .check import check_files
    from .read import read_cloud

    check_outputs({"--json": args.json}, [args.mesh, args.cloud])
    _check_before_reading(args)
    if not (0 <= args.min_covered <= 1):
        raise ScanmeshError(f"--min-covered must be between 0 and 1, got {args.min_covered}")
    if args.precision is not None and not (args.precision > 0 and np.isfinite(args.precision)):
        raise ScanmeshError(f"--precision must be a positive number, got {args.precision}")
    cloud, _ = _condition(read_cloud(args.cloud, **_load_options(args)), args)
    report = check_files(
        args.mesh, cloud, precision=args.precision, origin=_parse_origin(args.origin), min_covered=args.min_covered
    )
    report["cloud"] = os.path.abspath(args.cloud)
    if args.json:
        _write_json(args.json, report)
    if not args.quiet:
        _print_check(report)
    return 0 if report["passed"] else 1


def cmd_render(args):
    from .condition import to_up
    from .read import read_cloud
    from .read_mesh import open_mesh
    from .render import render

    check_outputs({"-o": args.output}, [args.mesh, args.cloud])
    _check_before_reading(args)
    require_extra("matplotlib", "pictures", "scanmesh render")
    mesh = open_mesh(args.mesh, _parse_origin(args.origin))
    facets = mesh.facets + np.asarray(mesh.origin, dtype=np.float64)
    verts, idx = np.unique(facets.reshape(-1, 3), axis=0, return_inverse=True)
    cloud = None
    if args.cloud:
        cloud = to_up(read_cloud(args.cloud, **_load_options(args)), args.up)
        cloud = cloud[np.isfinite(cloud).all(axis=1)]
    title = os.path.basename(args.mesh)
    unit = mesh.unit or "mm"
    render(verts, idx.reshape(-1, 3), args.output, cloud=cloud, precision=args.precision, title=title, unit=unit)
    return 0


def cmd_toolpath(args):
    from . import toolpath as tp
    from .read_mesh import open_mesh

    opts = tp.Options(
        tool=tp.parse_tool(args.tool),
        strategy=args.strategy,
        stepover=args.stepover,
        sampling=args.sampling,
        step_down=args.step_down,
        allowance=args.allowance,
        roughing=not args.no_roughing,
        stock=args.stock,
        safe_z=args.safe_z,
        feed=args.feed,
        plunge_feed=args.plunge_feed,
        rapid=args.rapid,
        spindle=args.spindle,
        dialect=args.dialect,
    )
    opts.check()
    check_outputs({"-o": args.output, "--json": args.json, "--preview": args.preview}, [args.mesh])
    require_extra("opencamlib", "toolpath", "scanmesh toolpath")
    if args.preview:
        require_extra("matplotlib", "pictures", "--preview")
    t0 = time.perf_counter()
    facets, _, origin, unit = open_mesh(args.mesh, _parse_origin(args.origin))
    unit = unit or "mm"
    progress = _StageProgress(args.quiet)
    try:
        job = tp.plan(facets, opts, origin=origin, unit=unit, progress=progress)
    finally:
        progress.stop()
    from .write import _atomic_write

    figures = dict(job.figures(opts), mesh=os.path.abspath(args.mesh), output=os.path.abspath(args.output))
    figures.update(facets=int(len(facets)), origin=list(origin), unit=unit, seconds=time.perf_counter() - t0)
    with staged_outputs():
        _atomic_write(args.output, lambda fh: fh.write(job.program.text.encode("ascii")))
        if args.preview:
            title = f"{os.path.basename(args.mesh)}: {opts.tool}, {opts.strategy}"
            tp.preview(args.preview, facets, job.finishing, title, unit=unit, roughing_passes=job.roughing)
        if args.json:
            _write_json(args.json, figures)
    if not args.quiet:
        _print_toolpath(figures)
    return 0


class _StageProgress:
    """Live "stage: done of total" line on stderr for long toolpath runs."""

    def __init__(self, quiet):
        self.status = None
        if not quiet and sys.stderr.isatty():
            from rich.console import Console

            self.status = Console(stderr=True).status("reading")
            self.status.start()

    def __call__(self, stage, done=0, total=0):
        if self.status is not None:
            self.status.update(f"{stage}: {done:,} of {total:,}")

    def stop(self):
        if self.status is not None:
            self.status.stop()


def _print_toolpath(f):
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"scanmesh toolpath: {f['output']}", show_header=False)
    t.add_column("", style="bold")
    t.add_column("")
    t.add_row("Tool and strategy", f"{f['tool']}, {f['strategy']}, stepover {f['stepover']:g}, {f['dialect']}")
    t.add_row("Facets", f"{f['facets']:,}")
    t.add_row(
        "Cutter locations",
        f"{f['cutter_locations']:,} ({f['roughing_passes']} roughing, {f['finishing_passes']} finishing passes)",
    )
    t.add_row(
        f"Path length ({f['unit']})",
        f"{f['path_length']:,.1f} (cut {f['cut_length']:,.1f}, plunge "
        f"{f['plunge_length']:,.1f}, rapid {f['rapid_length']:,.1f})",
    )
    t.add_row("Estimated machining time", f"{f['machining_minutes']:.1f} min at feed {f['feed']:g}")
    t.add_row(
        "Computing time",
        f"{f['seconds']:.2f} s  (" + "  ".join(f"{k} {v:.2f}" for k, v in f["stage_seconds"].items()) + ")",
    )
    Console().print(t)


def cmd_sample(args):
    from .samples import sample, write_cloud

    check_outputs({"-o": args.output}, [])
    n = args.n
    if n is not None and not (np.isfinite(n) and 3 <= n <= 1e9 and n == int(n)):
        raise ScanmeshError(f"-n must be a whole number of points from 3 to 1e9, got {n:g}")
    if not (np.isfinite(args.noise) and args.noise >= 0):
        raise ScanmeshError(f"--noise must be >= 0, got {args.noise:g}")
    if not (0 <= args.outliers <= 1):
        raise ScanmeshError(f"--outliers must be a fraction between 0 and 1, got {args.outliers:g}")
    pts = sample(
        args.name, None if args.n is None else int(args.n), seed=args.seed, noise=args.noise, outliers=args.outliers
    )
    write_cloud(args.output, pts)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (and exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see --help)\n")


def _no_hugepages():
    """Ask numpy not to madvise huge pages for its arrays, unless NUMPY_MADVISE_HUGEPAGE says otherwise.

    A command touches a few times the cloud's size of fresh memory once. Where the kernel compacts
    memory for each huge page (measured on the 2-core VM here: 1.6 s per 136 MB touched, against
    0.04 s without) that alone was more than a second of the 13.9 M point run; elsewhere huge
    pages gain little for a single pass over each array."""
    toggle = getattr(getattr(np, "_core", np).multiarray, "_set_madvise_hugepage", None)
    if toggle is not None and "NUMPY_MADVISE_HUGEPAGE" not in os.environ:
        toggle(False)


def main(argv=None):
    parser = _Parser(prog="scanmesh", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_triangulate(sub)
    _add_check(sub)
    _add_render(sub)
    _add_toolpath(sub)
    _add_sample(sub)
    args = parser.parse_args(argv)
    # the command speaks in its own one-line messages: library warnings (matplotlib glyphs, numpy casts)
    # would be more lines on stderr for the same run
    warnings.filterwarnings("ignore")
    _no_hugepages()
    previous = _on_sigterm(_terminated)  # SIGTERM cleans up as Ctrl-C does
    try:
        commands = dict(
            triangulate=cmd_triangulate, check=cmd_check, render=cmd_render, toolpath=cmd_toolpath, sample=cmd_sample
        )
        return commands[args.command](args)
    except ScanmeshError as exc:
        msg = " ".join(str(exc).split())  # libraries' messages may span lines: one line, always
        # a very long path is shortened in the middle, so the reason after it is never cut off
        msg = re.sub(r"\S{120,}", lambda m: m.group(0)[:50] + "..." + m.group(0)[-60:], msg)
        print(f"scanmesh {args.command}: {msg[:2000]}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"scanmesh {args.command}: out of memory", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"scanmesh {args.command}: interrupted", file=sys.stderr)
        return 130
    except SystemError as exc:
        # a signal that lands while numba compiles or dispatches comes back wrapped: still an interrupt
        if isinstance(exc.__context__, KeyboardInterrupt) or isinstance(exc.__cause__, KeyboardInterrupt):
            print(f"scanmesh {args.command}: interrupted", file=sys.stderr)
            return 130
        raise
    finally:
        _on_sigterm(previous)


def _terminated(signum, frame):
    raise KeyboardInterrupt


def _on_sigterm(handler):
    """Install a SIGTERM handler (main thread only, where signals are delivered); returns the old one."""
    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, TypeError):  # not the main thread, or no previous Python handler to restore
        return None


def entry():
    """The ``scanmesh`` command: main(), then out without the interpreter's teardown, which spends
    about 0.25 s unloading numba's kernels and threads after any run (measured on a 250 k and a
    13.9 M point cloud alike). By then every output is written and closed, and a Dask cluster shut."""
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed pipe: nothing more can be said
        pass
    os._exit(code if isinstance(code, int) else 1)


if __name__ == "__main__":
    entry()
