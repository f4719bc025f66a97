"""Facets welded into shared vertices: check's and solid's common first step (their own module, so
neither imports the other)."""

from __future__ import annotations

import numpy as np


def weld(facets):
    """Unique vertices (V, 3) and facet indices (T, 3) from exact coordinates."""
    flat = facets.reshape(-1, 3)
    verts, inverse = np.unique(flat, axis=0, return_inverse=True)
    return verts, inverse.reshape(-1, 3)
