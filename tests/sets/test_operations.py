"""Set operations: answers by hand, and property tests against brute force (sampling, LP)."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from hhv.sets import Box, Ellipsoid, HalfSpace, Point, Polyhedron, Zonotope, intersect_each


def test_by_hand():
    Z = Zonotope([0, 0], [[1, 0, 1], [0, 1, 1]])
    assert Z.interval_hull().high.tolist() == [2, 2]
    assert np.array_equal(Z.reduce(1.0).G, np.diag([2.0, 2.0]))     # all boxed
    cut = Z.intersect_halfspace([1, 0], -1)                          # x1 = xi1 + xi3 <= -1
    assert cut.c == pytest.approx([-1.0, -0.5], abs=1e-11)   # xi1, xi3 in [-1, 0]
    assert 0.0 <= cut.support_function([1, 0]) < 1e-10  # x1 up to 0 (xi1 = xi3 = 0) >= -1
    assert Z.intersect_halfspace([1, 0], -3) is None                 # min x1 is -2
    assert Box([0, 0], [1, 1]).minkowski_sum(Box([1, 1], [2, 3])).high.tolist() == [3, 4]
    assert Point([1, 2]).minkowski_sum(Box([0, 0], [1, 1])).low.tolist() == [1, 2]
    moved = Ellipsoid([0, 0], np.eye(2)).minkowski_sum(Point([1, 0]))
    assert moved.support_function([1, 0]) == pytest.approx(2.0)
    with pytest.raises(TypeError):
        Ellipsoid([0, 0], np.eye(2)).minkowski_sum(Box([0, 0], [1, 1]))
    triangle = Polyhedron([[1, 0], [0, 1], [-1, -1]], [1, 1, 0])
    assert triangle.support_function([1, 1]) == pytest.approx(2.0)
    assert triangle.support_function([-1, 0]) == pytest.approx(1.0)
    assert triangle.contains([0.5, 0.5]) and not triangle.contains([-1, -1])
    assert HalfSpace([1, 0], 2).support_function([0, 1]) == np.inf
    with pytest.raises(ValueError):
        HalfSpace([1, 0], 2).interval_hull()


zonotopes = st.integers(1, 4).flatmap(lambda n: st.tuples(
    st.lists(st.floats(-3, 3), min_size=n, max_size=n),
    st.integers(1, 8).flatmap(lambda m: st.lists(
        st.lists(st.floats(-2, 2), min_size=m, max_size=m), min_size=n, max_size=n))))


def _zonotope(drawn):
    c, G = drawn
    return Zonotope(c, np.array(G))


@settings(max_examples=150, deadline=None)
@given(zonotopes, st.floats(1.0, 3.0), st.integers(0, 2**32 - 1))
def test_reduction_encloses(drawn, order, seed):
    Z = _zonotope(drawn)
    order = max(order, 1.0)
    R = Z.reduce(order)
    assert R.G.shape[1] <= int(order * Z.dim) or R is Z
    rng = np.random.default_rng(seed)
    for d in rng.normal(size=(20, Z.dim)):
        assert R.support_function(d) >= Z.support_function(d) - 1e-9


@settings(max_examples=150, deadline=None)
@given(zonotopes, st.integers(0, 2**32 - 1))
@example(([0.0, 0.0, 0.0], [[0.0, 0.5, 0.0], [2.0, 1.0, 1e-06], [0.25, 1e-06, 0.0]]), 0)
def test_halfspace_cut_encloses_the_intersection(drawn, seed):
    Z = _zonotope(drawn)
    rng = np.random.default_rng(seed)
    a = rng.normal(size=Z.dim)
    b = float(a @ Z.c + rng.normal())
    cut = Z.intersect_halfspace(a, b)
    xi = rng.uniform(-1, 1, size=(400, Z.G.shape[1]))
    points = Z.c + xi @ Z.G.T
    inside = points[points @ a <= b]
    if cut is None:
        # empty: the LP min of a.x over Z exceeds b
        m = Z.G.shape[1]
        result = linprog(a @ Z.G, bounds=[(-1, 1)] * m, method="highs")
        assert a @ Z.c + result.fun > b - 1e-9
        assert inside.size == 0
        return
    for x in inside[:40]:
        assert cut.contains(x, tol=1e-7)


def test_rounding_never_cuts_the_boundary_of_a_box():
    # a box cut by a row along one of its axes: the cut is exact, so without a margin
    # the rounding of its division put the new face past the row's boundary in about a
    # quarter of these cases (by an ulp or so). The face is compared with the boundary
    # b / a_i in exact rational arithmetic.
    rng = np.random.default_rng(7)
    for _ in range(3000):
        n = int(rng.integers(1, 5))
        c = rng.normal(size=n) * 10 ** rng.uniform(-3, 3)
        r = rng.uniform(0.1, 3, size=n) * 10 ** rng.uniform(-3, 3)
        i, sign = int(rng.integers(n)), float(rng.choice([-1.0, 1.0]))
        a = np.zeros(n)
        a[i] = sign * rng.uniform(0.2, 5)
        low, high = a @ c - abs(a[i]) * r[i], a @ c + abs(a[i]) * r[i]
        b = low + rng.uniform(0.01, 0.99) * (high - low)
        cut = Zonotope(c, np.diag(r)).intersect_halfspaces(a[None], np.array([b]))
        (j,) = np.flatnonzero(cut.G[i])                 # the box's generator along axis i
        face = Fraction(cut.c[i]) + Fraction(sign) * abs(Fraction(cut.G[i, j]))
        boundary = Fraction(b) / Fraction(a[i])
        assert face >= boundary if sign > 0 else face <= boundary


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_cut_of_many_sets_together_encloses_each_intersection(seed):
    # sets of 1 to 5 generators, cut together by three rows: each cut holds its own
    # set's sampled points of the intersection, and each None is empty by LP
    rng = np.random.default_rng(seed)
    sets = [Zonotope(rng.normal(size=3), rng.normal(size=(3, rng.integers(1, 6))))
            for _ in range(12)]
    H = rng.normal(size=(3, 3))
    b = H @ sets[0].c + rng.normal(size=3)
    for Z, cut in zip(sets, intersect_each(sets, H, b)):
        xi = rng.uniform(-1, 1, size=(400, Z.G.shape[1]))
        points = Z.c + xi @ Z.G.T
        inside = points[np.all(points @ H.T <= b, axis=1)]
        if cut is None:
            m = Z.G.shape[1]
            result = linprog(np.zeros(m), A_ub=H @ Z.G, b_ub=b - H @ Z.c,
                             bounds=[(-1, 1)] * m, method="highs")
            assert result.status == 2           # infeasible: no point of Z meets H x <= b
            assert inside.size == 0
            continue
        if np.all(Z.c @ H.T + np.abs(H @ Z.G).sum(axis=1) <= b):
            assert cut is Z                     # inside every row: the set itself
        for x in inside[:10]:
            assert cut.contains(x, tol=1e-7)


@settings(max_examples=100, deadline=None)
@given(zonotopes, zonotopes, st.integers(0, 2**32 - 1))
def test_minkowski_sum_adds_support_functions(first, second, seed):
    Z1, Z2 = _zonotope(first), _zonotope(second)
    if Z1.dim != Z2.dim:
        return
    S = Z1.minkowski_sum(Z2)
    for d in np.random.default_rng(seed).normal(size=(10, Z1.dim)):
        assert S.support_function(d) == pytest.approx(
            Z1.support_function(d) + Z2.support_function(d), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 3), st.integers(0, 2**32 - 1))
def test_polyhedron_support_against_vertices(n, seed):
    """A random polytope given by vertices: its H-representation from the box it is
    clipped by must have support values no larger than the box's, and at least the
    vertices'."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, n))
    b = np.abs(rng.normal(size=6)) + 0.5
    box = np.vstack([np.eye(n), -np.eye(n)])
    P = Polyhedron(np.vstack([A, box]), np.concatenate([b, 3 * np.ones(2 * n)]))
    samples = rng.uniform(-3, 3, size=(4000, n))
    feasible = samples[np.all(samples @ P.A.T <= P.b, axis=1)]
    for d in rng.normal(size=(5, n)):
        value = P.support_function(d)
        assert value <= 3 * np.abs(d).sum() + 1e-9
        if feasible.size:
            assert value >= float(np.max(feasible @ d)) - 1e-9
        assert P.contains(P.support_vector(d), tol=1e-7)
