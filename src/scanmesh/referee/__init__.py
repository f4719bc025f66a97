"""``scanmesh check``: the independent referee (it imports only io/ and the tolerances)."""
