"""``scanmesh triangulate``: read, mesh (whole or in tiles), write the mesh (any format, surface or
solid), the JSON and the report together; exit 1 with one line when the precision is missed."""

import os
import sys
import time

import numpy as np

from ..errors import ScanmeshError, require_extra
from ..io.conventions import unit_label
from ..io.outputs import check_outputs, staged_outputs
from .args import check_before_reading, load_options, mesh_options, write_json, write_options
from .process import peak_memory_mb
from .summary import Progress, named_text, summary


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


def _add_run_facts(stats, args, meta, points_read, seconds):
    """What only the command knows: input, unit, read and write times, memory."""
    stats.stage_seconds = {"read": seconds["read"], **stats.stage_seconds, "write": seconds["write"]}
    stats.seconds = seconds["total"]
    stats.input = os.path.abspath(args.cloud)
    stats.input_format = meta["format"]
    stats.units = meta.get("units")
    stats.units_source = meta.get("units_source")
    stats.points_read = points_read
    if "points_filtered_out" in meta:
        stats.points_removed["las_filter"] = meta["points_filtered_out"]
    for key in ("dem_encoding", "pixel_size", "raster_shape", "georeference"):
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
    stats.output = os.path.abspath(args.output)
    stats.peak_memory_mb = peak_memory_mb()


def removed_path(args):
    """Beside the JSON, the points the mesher left out on request (--top-surface, --remove-outliers):
    ``check --exclude`` leaves them out too. None when there is no JSON or no such request."""
    if not args.json or not (args.top_surface or args.remove_outliers):
        return None
    return os.path.splitext(args.json)[0] + ".removed.npy"


def _add_written(stats, written):
    """What was written: the format, the unit, and the solid's figures (None for a surface)."""
    stats.output_format = written["format"]
    stats.output_units = written["units"]
    stats.solid = written["solid"]
    stats.printed = written["printed"]
    stats.parameters.update(solid=written["solid"] is not None)


def cmd_triangulate(args):
    from ..api import triangulate_with
    from ..io.load import load, resolve_units

    t_start = time.perf_counter()
    outputs = {"-o": args.output, "--json": args.json, "--json's removed points": removed_path(args)}
    if args.report:
        require_extra("matplotlib", "pictures", "--report")
        outputs.update({"--report": os.path.join(args.report, "report.html")})
        outputs.update({"--report picture": os.path.join(args.report, "view.png")})
    check_outputs(outputs, [args.cloud], folders={"--report": args.report} if args.report else None)
    check_before_reading(args)
    if args.tiles is not None:
        return _triangulate_tiled(args, t_start)
    progress = Progress(args.precision, args.quiet)
    seconds = {}
    try:
        t0 = time.perf_counter()
        cloud, meta = load(args.cloud, **load_options(args))
        resolve_units(meta, args.units)
        progress.unit = unit_label(meta.get("units"))
        points_read = len(cloud)
        seconds["read"] = time.perf_counter() - t0
        result = triangulate_with(cloud, mesh_options(args, meta), _warn_noise(args, progress))
        if not args.report:
            del cloud  # the report maps the error of every point; nothing else needs the cloud now
    finally:
        progress.stop()
    with staged_outputs():  # the STL, the JSON and the report land together, or none does
        t0 = time.perf_counter()
        written = result.write(args.output, **write_options(args, meta.get("units")))
        seconds["write"] = time.perf_counter() - t0
        stats = result.stats
        _add_written(stats, written)
        seconds["total"] = time.perf_counter() - t_start
        _add_run_facts(stats, args, meta, points_read, seconds)
        if args.json:
            write_json(args.json, stats.to_json())
        if removed_path(args):
            from ..io.outputs import atomic_write

            atomic_write(removed_path(args), lambda fh: np.save(fh, result.removed_points))
        if args.report:
            from ..tools.report import write_report

            write_report(args.report, result, cloud, name=os.path.basename(args.cloud))
    return finish(stats, args)


def finish(stats, args):
    """The summary, and the exit status: 1 (and why, on stderr) when the precision is not met."""
    if not args.quiet:
        summary(stats, args.output)
    if stats.budget_met is False:
        why = (
            "the regular grid has {:,} triangles (--nseg or --seg-length sets it)"
            if args.regular
            else "the coarsest mesh of this cloud has {:,} triangles (its outline and holes need them)"
        )
        print(
            f"scanmesh triangulate: --max-triangles {stats.max_triangles:,} not met: {why.format(stats.triangles)}",
            file=sys.stderr,
        )
        return 1
    if not stats.precision_met:
        print(f"scanmesh triangulate: precision {stats.precision:g} not met: {miss_reason(stats)}", file=sys.stderr)
        return 1
    return 0


def miss_reason(stats):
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
        return f"error {stats.error:.5g} {unit} on points no height field holds ({named_text(stats)}){at}"
    if stats.triangle_cap_reached:
        return f"error {stats.error:.5g} {unit}: the triangle cap was reached"
    if stats.vertices_over and stats.error <= stats.precision:
        return (
            f"{stats.vertices_over:,} vertices lie further than the precision from the data's surface "
            f"(worst {max(stats.max_vertex_error, stats.vertex_outside_excess):.5g} {unit})"
            + (" (the paper's method does not hold them)" if stats.method == "paper" else "")
        )
    return (
        f"error {stats.error:.5g} {unit} in {stats.unreachable_triangles} triangles "
        f"({stats.unreachable_points} points) that could not be refined further"
    )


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
    from .. import tiles
    from ..io.load import file_units

    require_extra("distributed", "tiles", "--tiles")
    _check_tiled(args)
    if args.scheduler:
        tiles.probe_scheduler(args.scheduler)
    memory = tiles.parse_memory(args.memory) if args.memory is not None else 4 * 10**9
    grid = tiles.parse_tiles(args.tiles)
    every = mesh_options(args)
    o = tiles.tiled_options(**{k: getattr(every, k) for k in tiles.TILED_OPTIONS})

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
        units = file_units(args.cloud, args.units)
        written = result.write(args.output, **write_options(args, units["units"]))
        stats = result.stats
        stats.units, stats.units_source = units["units"], units["units_source"]
        _add_written(stats, written)
        stats.stage_seconds["write"] = time.perf_counter() - t0
        stats.seconds = time.perf_counter() - t_start
        stats.input = os.path.abspath(args.cloud)
        stats.output = os.path.abspath(args.output)
        stats.parameters.update(tiles=args.tiles, memory=memory, scheduler=args.scheduler)
        stats.peak_memory_mb = peak_memory_mb()
        if args.json:
            write_json(args.json, stats.to_json())
    return finish(stats, args)
