r"""Conforming topology moves on the mesh arrays (the kernels of refine and optimise).

Every move also splits the triangle across every side it puts a new vertex
on, so the triangulation is conforming after every move (no T-junction, ever):

split_side (categories 3 and 5, and a pin that falls on a side): a new
vertex m on side a->b of t::

            c                       c
           / \                     /|\
          /   \                   / | \
         /  t  \                 /t1|t2\
        a-------b      ->       a---m---b
         \  n  /                 \n2|n1/
          \   /                   \ | /
            d                       d

cut_corner (categories 1, 2, 4): points C2 on S1->S2 and C1 on S3->S1 at the
same distance from S1 cut t into the corner K = (S1, C2, C1) and the
quadrilateral (C2, S2, S3, C1), which is split along its shorter diagonal.

insert_cavity (a pin, ours): Bowyer-Watson; the triangles around t whose
circumcircle holds the new vertex m are remade as a fan around m, so pinned
points grow well-shaped triangles as greedy insertion does.  Their points go
to the end of the point arrays (see core/mesh.py), the one move that does not
partition in place.

insert_star (a pin where the cavity is refused): a new vertex m cuts t into
(a, b, m), (b, c, m) and (c, a, m).

A move first partitions the affected point ranges and fits every child; it
is refused (nothing is changed) when a child would be smaller than the area
floor or a sliver (``fine``), or, with ``prm.strict`` (the paper's termination), would hold points it
cannot fit a plane to.

Kernels take the mesh arrays as one named tuple ``M`` (``core.mesh.MeshArrays``) and
the scratch rows of the children being built as ``S`` (``base.Scratch``). ``split``
holds the side splits and corner cuts, ``insert`` the pins, ``flip`` the flips,
``base`` what they share.
"""
