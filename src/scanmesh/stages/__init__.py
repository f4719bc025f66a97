"""The stages of the line, in order: condition, cells, grid, fit (lsq), subdivide, refine (pins,
moves), trim, optimise, quality."""
