"""Bounded convex sets with one small vocabulary.

Every set answers ``dim``, ``center``, ``support_function(d)``,
``support_vector(d)``, ``contains(x)``, ``linear_map(M)``, ``minkowski_sum(S)``
(where the result is representable) and ``interval_hull()``. Zonotopes also
reduce their order (Girard's method) and enclose their intersection with a
half-space. The spec language uses them for initial sets and disturbance
bounds; the reachability algorithms of :mod:`hhv.reach` for flowpipes.
"""

from hhv.sets.basic import (
    Box,
    CartesianProduct,
    ConvexSet,
    Ellipsoid,
    HalfSpace,
    NotFinite,
    Point,
    Polyhedron,
    Zonotope,
    intersect_each,
    to_zonotope,
)

__all__ = ["Box", "CartesianProduct", "ConvexSet", "Ellipsoid", "HalfSpace", "NotFinite", "Point", "Polyhedron", "Zonotope",
           "intersect_each", "to_zonotope"]
