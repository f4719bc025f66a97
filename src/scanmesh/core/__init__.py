"""What every stage shares: the mesh arrays, their layout, the tolerances, the predicates."""
