"""Bounded convex sets with one small vocabulary.

Every set answers ``dim``, ``center``, ``support_function(d)``,
``support_vector(d)``, ``contains(x)`` and ``linear_map(M)``. The spec
language uses them for initial sets and disturbance bounds.
"""

from hhv.sets.basic import Box, ConvexSet, Ellipsoid, Point, Zonotope

__all__ = ["Box", "ConvexSet", "Ellipsoid", "Point", "Zonotope"]
