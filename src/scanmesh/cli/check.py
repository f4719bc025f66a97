"""``scanmesh check``: the referee's figures for any mesh against a cloud."""

import os

import numpy as np

from ..errors import ScanmeshError
from ..io.conventions import unit_label
from ..io.outputs import check_outputs
from ..stages import condition
from .args import check_before_reading, condition_options, load_options, parse_origin, write_json
from .summary import print_check


def cmd_check(args):
    from ..io.load import load, resolve_units
    from ..referee.check import check_files

    check_outputs({"--json": args.json}, [args.mesh, args.cloud, args.exclude])
    check_before_reading(args)
    if not (0 <= args.min_covered <= 1):
        raise ScanmeshError(f"--min-covered must be between 0 and 1, got {args.min_covered}")
    if args.precision is not None and not (args.precision > 0 and np.isfinite(args.precision)):
        raise ScanmeshError(f"--precision must be a positive number, got {args.precision}")
    points, meta = load(args.cloud, **load_options(args))
    cloud, _ = condition.apply(points, condition_options(args))
    raster = tuple(meta["pixel_size"]) if "raster_shape" in meta else None
    excluded = None
    if args.exclude is not None:
        from ..referee.check import exclude_points, read_excluded

        cloud, excluded = exclude_points(cloud, read_excluded(args.exclude))
    report = check_files(
        args.mesh,
        cloud,
        precision=args.precision,
        origin=parse_origin(args.origin),
        min_covered=args.min_covered,
        solid=args.solid,
        raster=raster,
        cloud_unit=unit_label(resolve_units(meta, args.units)["units"]),
    )
    report["cloud"] = os.path.abspath(args.cloud)
    if excluded is not None:
        report.update(points_excluded=excluded[0], exclude_unmatched=excluded[1], exclude=os.path.abspath(args.exclude))
    if args.json:
        write_json(args.json, report)
    if not args.quiet:
        print_check(report)
    return 0 if report["passed"] else 1
