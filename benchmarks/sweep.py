"""A random sweep of the guarantee: many random trimmed clouds, each mesh checked by the referee.

    python benchmarks/sweep.py [--cases 150] [--seed 2026]

Each case draws a random surface (tests/test_invariants.random_surface: 1-40 k
points, 0-3 holes), a precision of 0.2-0.005, Nseg 1-15 and sometimes 0.01 of
noise, triangulates it with the defaults, and prints the cases where the
referee does not find a valid mesh within the precision covering 99.9% of the
points (a miss with named points and noise above the precision is the honest
answer there; anything else is a defect).
"""

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

import scanmesh  # noqa: E402
from helpers import referee  # noqa: E402
from test_invariants import random_surface  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=150)
    ap.add_argument("--seed", type=int, default=2026)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    bad = 0
    for _ in range(a.cases):
        seed, n, holes = int(rng.integers(0, 10**6)), int(rng.integers(1000, 40000)), int(rng.integers(0, 4))
        p, ns = float(rng.choice([0.2, 0.05, 0.02, 0.005])), int(rng.integers(1, 16))
        noise = float(rng.choice([0.0, 0.0, 0.01]))
        cloud = random_surface(seed, n, holes)
        if noise:
            cloud[:, 2] += np.random.default_rng(seed).normal(0, noise, len(cloud))
        r = scanmesh.triangulate(cloud, precision=p, nseg=(ns, ns))
        rep, s = referee(r, cloud, p), r.stats
        if not (rep["valid"] and rep["max_error"] <= p and rep["covered_fraction"] >= 0.999 and s.precision_met):
            bad += 1
            print(
                json.dumps(
                    dict(
                        seed=seed,
                        n=n,
                        holes=holes,
                        precision=p,
                        nseg=ns,
                        noise=noise,
                        error=rep["max_error"],
                        valid=rep["valid"],
                        covered=rep["covered_fraction"],
                        named=s.non_height_field_points + s.outlier_points,
                        unreachable=s.unreachable_triangles,
                        below_noise=s.precision_below_noise,
                    )
                ),
                flush=True,
            )
    print(f"{bad} of {a.cases} cases missed", flush=True)
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
