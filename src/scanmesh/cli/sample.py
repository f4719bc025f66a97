"""``scanmesh sample``: the synthetic benchmark clouds."""

import numpy as np

from ..errors import ScanmeshError
from ..io.outputs import check_outputs


def cmd_sample(args):
    from ..tools.samples import sample, write_cloud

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
