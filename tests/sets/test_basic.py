"""Point, box, zonotope and ellipsoid: answers worked out by hand."""

import numpy as np
import pytest

from hhv.sets import Box, CartesianProduct, Ellipsoid, Point, Zonotope


def test_box_support_function_and_vector():
    box = Box([-1, 0], [3, 2])
    assert box.support_function([1, 0]) == 3
    assert box.support_function([-1, -1]) == 1  # at (-1, 0)
    assert np.array_equal(box.support_vector([1, -1]), [3, 0])
    assert box.dim == 2 and np.array_equal(box.center, [1, 1])


def test_box_membership_and_degenerate_box():
    box = Box([0, 0], [1, 1])
    assert box.contains([1, 0.5]) and not box.contains([1.1, 0.5])
    flat = Box([2], [2])
    assert flat.contains([2]) and flat.support_function([-1]) == -2


def test_zonotope_support_function():
    # c = (1, 0), generators (1, 0) and (1, 1): support in (0, 1) is 0 + |0| + |1| = 1
    z = Zonotope([1, 0], [[1, 1], [0, 1]])
    assert z.support_function([0, 1]) == 1
    assert z.support_function([1, 0]) == 3
    assert np.array_equal(z.support_vector([1, 1]), [3, 1])
    assert z.contains([3, 1]) and not z.contains([1, 1.5])


def test_point_is_a_zonotope_without_generators():
    p = Point([1, 2])
    assert p.support_function([1, 1]) == 3
    assert p.contains([1, 2]) and not p.contains([1, 2.1])


def test_ellipsoid_support_function_and_membership():
    # Q = diag(4, 1): semi-axes 2 and 1
    e = Ellipsoid([0, 0], [[4, 0], [0, 1]])
    assert e.support_function([1, 0]) == pytest.approx(2)
    assert e.support_function([0, -1]) == pytest.approx(1)
    assert np.allclose(e.support_vector([1, 0]), [2, 0])
    assert e.contains([2, 0]) and e.contains([0, -1]) and not e.contains([1.5, 0.8])


def test_degenerate_ellipsoid_is_a_segment():
    e = Ellipsoid([0, 0], [[1, 0], [0, 0]])
    assert e.contains([0.5, 0]) and not e.contains([0, 0.1])


def test_linear_maps_are_exact():
    box = Box([-1, -1], [1, 1])
    image = box.linear_map([[2, 0], [0, 3]])
    assert image.support_function([1, 1]) == pytest.approx(5)
    e = Ellipsoid([1, 0], np.eye(2)).linear_map([[0, 1], [1, 0]])
    assert np.allclose(e.center, [0, 1])


@pytest.mark.parametrize("make", [
    lambda: Box([1], [0]),
    lambda: Box([0, 0], [1]),
    lambda: Zonotope([0, 0], [[1, 0, 0]]),
    lambda: Ellipsoid([0, 0], [[1, 2], [2, 1]]),
    lambda: Ellipsoid([0, 0], [[1, 1], [0, 1]]),
    lambda: Box([0], [np.inf]),
])
def test_invalid_sets_are_rejected(make):
    with pytest.raises(ValueError):
        make()


def test_support_function_against_sampling():
    rng = np.random.default_rng(7)
    z = Zonotope(rng.normal(size=3), rng.normal(size=(3, 5)))
    for _ in range(20):
        d = rng.normal(size=3)
        samples = z.c + (z.G @ rng.uniform(-1, 1, size=(5, 2000))).T
        assert (samples @ d).max() <= z.support_function(d) + 1e-12
        assert z.contains(z.support_vector(d))


def test_cartesian_product_block_by_block():
    """A disc of radius 0.1, the interval [1, 2] and the point 3, worked out by hand."""
    P = CartesianProduct([Ellipsoid([0, 0], 0.01 * np.eye(2)), Box([1], [2]), Point([3])])
    assert P.dim == 4 and np.allclose(P.center, [0, 0, 1.5, 3])
    assert P.support_function([1, 1, 1, 1]) == pytest.approx(0.1 * np.sqrt(2) + 2 + 3)
    assert np.allclose(P.support_vector([1, 1, -1, 0]), [0.1 / np.sqrt(2)] * 2 + [1, 3])
    assert P.contains([0.07, 0.07, 1.5, 3]) and not P.contains([0.1, 0.1, 1.5, 3])
    hull = P.interval_hull()
    assert np.allclose(hull.low, [-0.1, -0.1, 1, 3]) and np.allclose(hull.high, [0.1, 0.1, 2, 3])
    with pytest.raises(TypeError):
        P.linear_map(np.eye(4))
    Z = CartesianProduct([Box([0, 0], [1, 2]), Zonotope([1], [[1, 1]])])
    image = Z.linear_map([[1, 1, 1]])          # x + y + z over [0, 1] x [0, 2] x [-1, 3]
    assert image.support_function([1]) == pytest.approx(6)
    assert -image.support_function([-1]) == pytest.approx(-1)


def test_cartesian_product_against_sampling():
    rng = np.random.default_rng(11)
    E = Ellipsoid(rng.normal(size=2), np.array([[2.0, 0.5], [0.5, 1.0]]))
    Z = Zonotope(rng.normal(size=2), rng.normal(size=(2, 3)))
    P = CartesianProduct([E, Z])
    u = rng.normal(size=(2, 4000))
    disc = u / np.linalg.norm(u, axis=0) * np.sqrt(rng.uniform(size=4000))
    samples = np.vstack([E.c[:, None] + np.linalg.cholesky(E.Q) @ disc,
                         Z.c[:, None] + Z.G @ rng.uniform(-1, 1, size=(3, 4000))]).T
    for _ in range(20):
        d = rng.normal(size=4)
        assert (samples @ d).max() <= P.support_function(d) + 1e-12
        assert P.contains(P.support_vector(d))
        assert P.support_vector(d) @ d == pytest.approx(P.support_function(d))
