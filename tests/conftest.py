"""Shared fixtures of the suite."""

import numpy as np


def plane_cloud(n=20000, seed=0, size=(40.0, 20.0)):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, size[0], n)
    y = rng.uniform(0, size[1], n)
    return np.column_stack([x, y, 0.3 * x - 0.2 * y + 5.0])
