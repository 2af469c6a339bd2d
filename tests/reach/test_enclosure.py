"""The mission's flows as polynomials in sines and cosines, and the enclosure of their
remainder: exact at random states, and sound (every state in the assumed ranges has its
remainder in the box)."""

import numpy as np
import pytest

from hhv.check.reachability import _Linearised
from hhv.check.witness import _field
from hhv.compose.product import compose, composed_flows
from hhv.model.expr import atom_polynomial, evaluate


@pytest.fixture(scope="module")
def mission_product(mission):
    prop = next(p for p in mission.own_properties() if p.name == "flapping")
    linear = _Linearised(mission, prop)
    return linear, compose(linear.system, explain=False)


def test_atom_polynomials_equal_the_flows(mission_product):
    linear, product = mission_product
    rng = np.random.default_rng(1)
    checked = 0
    for mode in product.modes:
        for rhs in composed_flows(linear.system, mode).values():
            polynomial = atom_polynomial(rhs)
            assert polynomial is not None
            for _ in range(5):
                values = {v: rng.normal(size=(d, 1)) for v, d in linear.states.items()}
                values.update({v: rng.normal(size=(d, 1))
                               for v, (d, _b) in linear.disturbances.items()})
                assert np.allclose(polynomial.value(values), evaluate(rhs, values),
                                   atol=1e-12)
                checked += 1
    assert checked > 100


def _spec_flow(linear, flows, x):
    """The spec's flow at the stacked state x, each disturbance at its bound's centre."""
    values, start = {}, 0
    for name, dim in linear.states.items():
        values[name] = x[start:start + dim].reshape(-1, 1)
        start += dim
    for name, (_dim, bound) in linear.disturbances.items():
        values[name] = bound.interval_hull().center.reshape(-1, 1)
    out, start = np.zeros(linear.n), 0
    for name, dim in linear.states.items():
        if name in flows:
            out[start:start + dim] = evaluate(flows[name], values)[:, 0]
        start += dim
    return out


def test_the_simulated_field_is_the_spec_flow_in_every_mode(mission_product):
    """The field that simulations integrate (the enclosure's fused form) equals the
    spec's flow at random states, angles of several radians included."""
    linear, product = mission_product
    rng = np.random.default_rng(3)
    enclosed = 0
    for mode in product.modes:
        A, U, enclosure = linear.flow(mode)
        enclosed += enclosure is not None
        field = _field(A, U.c, enclosure)
        flows = composed_flows(linear.system, mode)
        for _ in range(20):
            x = rng.normal(scale=3.0, size=linear.n)
            exact = _spec_flow(linear, flows, x)
            assert np.allclose(field(x), exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max())
    assert enclosed >= 8


def test_the_remainder_box_contains_every_remainder(mission_product):
    """Draw ranges for the forms, then states whose forms lie in them: the exact
    nonlinear terms minus the linear part lie in the remainder box."""
    linear, product = mission_product
    mode = ("PathZ_s", "PathZ_p", "pc")
    A, U, enclosure = linear.flow(mode)
    rng = np.random.default_rng(2)
    n = linear.n
    flows = composed_flows(linear.system, mode)

    def exact(x):
        return _spec_flow(linear, flows, x)

    centre_state = np.zeros(n)
    spread = np.full(n, 0.3)
    # ranges of every form over the box centre +- spread (by interval bounds of a.x + b)
    forms = enclosure.forms()
    ranges = {f.key: (f.a @ centre_state + f.b - np.abs(f.a) @ spread,
                      f.a @ centre_state + f.b + np.abs(f.a) @ spread) for f in forms}
    centre = enclosure.centre(ranges)
    A_lin, c_lin = enclosure.linear_part(n, centre)
    low, high = enclosure.remainder(n, centre, ranges)
    field, terms = enclosure.field(A, U.c), enclosure.field(np.zeros((n, n)), np.zeros(n))
    for _ in range(500):
        x = centre_state + spread * rng.uniform(-1, 1, n)
        # the enclosed terms plus the affine part are the spec's flow (evaluate())
        assert np.allclose(field(x), exact(x), atol=1e-12)
        r = terms(x) - (A_lin @ x + c_lin)
        assert np.all(r >= low - 1e-12) and np.all(r <= high + 1e-12)
    # and the box is not vacuous: it is small for small angles
    assert np.max(high - low) < 2.0


_FLOW_DIGEST = """
import hashlib, sys
from pathlib import Path
from hhv.check.reachability import _Linearised
from hhv.compose.product import analysed_product
from hhv.lang.loader import load
model = load(Path(sys.argv[1]))
prop = next(p for p in model.own_properties() if p.name == "flapping")
linear = _Linearised(model, prop)
digest = hashlib.sha256()
for mode in analysed_product(linear.system).modes:
    A, U, enclosure = linear.flow(mode)
    for array in (A, U.c, U.G) + (() if enclosure is None else
                                  (enclosure._terms, enclosure._argument, enclosure._offset)):
        digest.update(array.tobytes())
print(digest.hexdigest())
"""


def test_the_flows_do_not_depend_on_the_hash_seed(specs_dir):
    """Two processes with different string hashes build the same flows, bit for bit
    (the order of a set once decided the order of the atoms and monomials, so reports
    differed in the last digits from run to run)."""
    import os
    import subprocess
    import sys

    digests = {subprocess.run([sys.executable, "-c", _FLOW_DIGEST, str(specs_dir / "mission.hhv")],
                              capture_output=True, text=True, check=True, timeout=600,
                              env={**os.environ, "PYTHONHASHSEED": seed}).stdout
               for seed in ("1", "2", "3")}
    assert len(digests) == 1


def test_a_functions_image_holds_its_true_values_at_300_bits():
    """mpmath's interval exp put the upper end of exp([-0.48750339565512, -0.48750339565500])
    4.8e-22 below the true exp(-0.48750339565500084) (not rounded outwards); the image is
    now widened by two units in the last place. Checked at both ends of random intervals
    of every function, against mpmath at 300 bits."""
    import mpmath

    from hhv.reach.enclosure import image

    cases = [("exp", -0.4875033956551249, -0.48750339565500084)]
    rng = np.random.default_rng(11)
    for function in ("sin", "cos", "tan", "exp", "sqrt"):
        for _ in range(300):
            low = float(rng.uniform(0.0, 1.4)) if function in ("tan", "sqrt") else \
                float(rng.uniform(-20, 20))
            cases.append((function, low, low + float(rng.choice([1e-13, 1e-6, 0.1]))))
    with mpmath.workprec(300):
        for function, low, high in cases:
            found = image(function, low, high)
            for x in (low, high):
                true = getattr(mpmath, function)(mpmath.mpf(x))
                assert mpmath.mpf(found.a) <= true <= mpmath.mpf(found.b), (function, x)
