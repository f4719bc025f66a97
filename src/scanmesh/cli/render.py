"""``scanmesh render``: pictures of a mesh."""

import os

import numpy as np

from ..errors import ScanmeshError, require_extra
from ..io.outputs import check_outputs
from .args import check_before_reading, load_options, parse_origin


def cmd_render(args):
    from ..io.axes import to_up
    from ..io.load import read_cloud
    from ..io.meshes import open_mesh
    from ..tools.render import picture_format, render

    check_outputs({"-o": args.output}, [args.mesh, args.cloud])
    check_before_reading(args)
    if args.precision is not None and not (np.isfinite(args.precision) and args.precision > 0):
        raise ScanmeshError(f"--precision must be a positive number, got {args.precision}")
    picture_format(args.output)
    require_extra("matplotlib", "pictures", "scanmesh render")
    mesh = open_mesh(args.mesh, parse_origin(args.origin), finite=True)
    facets = mesh.facets + np.asarray(mesh.origin, dtype=np.float64)
    verts, idx = np.unique(facets.reshape(-1, 3), axis=0, return_inverse=True)
    cloud = None
    if args.cloud:
        cloud = to_up(read_cloud(args.cloud, **load_options(args)), args.up)
        cloud = cloud[np.isfinite(cloud).all(axis=1)]
    title = os.path.basename(args.mesh)
    unit = mesh.unit or "mm"
    render(verts, idx.reshape(-1, 3), args.output, cloud=cloud, precision=args.precision, title=title, unit=unit)
    return 0
