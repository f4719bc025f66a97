"""``scanmesh toolpath``: G-code over a mesh."""

import os
import time

from ..errors import InputError, require_extra
from ..io.outputs import check_outputs, staged_outputs
from .args import parse_origin, write_json
from .summary import StageProgress, print_toolpath


def in_millimetres(path, facets, origin, unit):
    """The mesh in millimetres, G-code's G21 unit and the tool's (a mesh in feet or metres is scaled;
    a unit we cannot convert is refused)."""
    from ..io.conventions import METRES

    if unit == "mm":
        return facets, origin, unit
    if unit not in METRES:
        raise InputError(f"{path}: its unit {unit!r} cannot be converted to millimetres for G-code")
    k = METRES[unit] / METRES["mm"]
    return facets * k, tuple(float(o) * k for o in origin), "mm"


def cmd_toolpath(args):
    from ..io.meshes import open_mesh
    from ..tools import toolpath as tp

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
    facets, _, origin, mesh_unit, _ = open_mesh(args.mesh, parse_origin(args.origin), finite=True)
    facets, origin, unit = in_millimetres(args.mesh, facets, origin, mesh_unit or "mm")
    progress = StageProgress(args.quiet)
    try:
        job = tp.plan(facets, opts, origin=origin, unit=unit, progress=progress)
    finally:
        progress.stop()
    from ..io.outputs import atomic_write

    figures = dict(job.figures(opts), mesh=os.path.abspath(args.mesh), output=os.path.abspath(args.output))
    figures.update(facets=int(len(facets)), origin=list(origin), unit=unit, seconds=time.perf_counter() - t0)
    figures.update(mesh_unit=mesh_unit or "mm")  # the program is in mm (G21) whatever the mesh's unit
    with staged_outputs():
        atomic_write(args.output, lambda fh: fh.write(job.program.text.encode("ascii")))
        if args.preview:
            title = f"{os.path.basename(args.mesh)}: {opts.tool}, {opts.strategy}"
            tp.preview(args.preview, facets, job.finishing, title, unit=unit, roughing_passes=job.roughing)
        if args.json:
            write_json(args.json, figures)
    if not args.quiet:
        print_toolpath(figures)
    return 0
