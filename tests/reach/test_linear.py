"""Linear reachability: answers worked out by hand, and soundness and precision on 200 random
systems against an independent high-accuracy computation of the true supremum."""

import mpmath
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import expm

from hhv.reach.linear import (Discretisation, _sampled_chord, exp_nonnegative, reach_support,
                              reach_zonotope)
from hhv.sets import Box, Point

ALGORITHMS = (reach_zonotope, reach_support)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_first_order_lag_by_hand(algorithm):
    # x' = -x + u, u = 1, x(0) = 0: x(t) = 1 - e^-t, largest value on [0, 3] is 1 - e^-3
    flowpipe = algorithm([[-1.0]], Point([0.0]), Point([1.0]), 0.003, 1000)
    exact = 1 - np.exp(-3.0)
    assert exact <= flowpipe.bound([1.0]) <= exact + 5e-3
    assert flowpipe.bound([-1.0]) >= 0.0 >= flowpipe.bound([-1.0]) - 5e-3   # min is 0 at t = 0
    # a window: on [1, 2] the largest value is 1 - e^-2
    assert 1 - np.exp(-2.0) <= flowpipe.bound([1.0], 1.0, 2.0) <= 1 - np.exp(-2.0) + 5e-3


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_rotation_by_hand(algorithm):
    # x' = [0 1; -1 0] x from (1, 0): a unit circle, x2 reaches -1 at t = pi/2
    flowpipe = algorithm([[0.0, 1.0], [-1.0, 0.0]], Point([1.0, 0.0]), Point([0.0, 0.0]),
                         np.pi / 1000, 1000)
    assert 1.0 <= flowpipe.bound([0.0, -1.0]) <= 1.0 + 1e-2
    assert 1.0 <= flowpipe.bound([1.0, 0.0]) <= 1.0 + 1e-2


def test_time_varying_inputs_are_covered():
    """A bang-bang input (not constant on the steps) stays inside the flowpipe."""
    A = np.array([[-0.2, 2.0], [-2.0, -0.2]])
    U = Box([-1.0, -0.5], [1.0, 0.5])
    flowpipe = reach_support(A, Point([0.0, 0.0]), U, 0.01, 500)
    direction = np.array([1.0, 0.3])
    dt = 0.0005
    x, worst = np.zeros(2), -np.inf
    for k in range(10000):
        t = k * dt
        costate = expm(A.T * (5.0 - t)) @ direction
        u = np.where(costate >= 0, U.high, U.low)   # maximises direction . x(5)
        x = x + dt * (A @ x + u)
        worst = max(worst, direction @ x)
    assert worst <= flowpipe.bound(direction) + 1e-3


def test_error_terms_vanish_without_dynamics():
    disc = Discretisation.of(np.zeros((2, 2)), Box([0, 0], [1, 1]), Point([0, 0]), 0.1)
    assert not np.any(disc.first) and not np.any(disc.step)
    assert np.array_equal(disc.Phi, np.eye(2))


def test_first_box_contains_every_trajectory_of_the_first_step():
    """For constant inputs u = u_c + u0 (u0 at the corners of U0) and x0 at the corners of
    X0, x(t) - ((1 - l) x0 + l (Phi x0 + drift + delta u0)), l = t/delta, lies in the
    first box of the Discretisation, on steps below STIFF (where the Phi2(|A|) box
    decides, without the sampled flow); exact exponentials on a fine grid."""
    rng = np.random.default_rng(5)
    for _ in range(30):
        n = int(rng.integers(1, 4))
        A = rng.normal(size=(n, n)) * 3.0
        delta = 0.4 / max(1.0, float(np.max(np.abs(np.linalg.eigvals(np.abs(A))))))
        c0, r0 = rng.normal(size=n), rng.uniform(0.0, 1.0, n)
        cu, ru = rng.normal(size=n), rng.uniform(0.0, 1.0, n)
        X0, U = Box(c0 - r0, c0 + r0), Box(cu - ru, cu + ru)
        disc = Discretisation.of(A, X0, U, delta)
        low, high = disc.first_centre - disc.first, disc.first_centre + disc.first
        worst = 0.0
        for corner in range(2 ** n):
            signs = np.array([1.0 if corner >> i & 1 else -1.0 for i in range(n)])
            x0, u = c0 + signs * r0, cu + signs[::-1] * ru
            block = np.zeros((n + 1, n + 1))
            block[:n, :n], block[:n, n] = A, u
            chord_end = disc.Phi @ x0 + disc.drift + delta * (u - cu)
            for t in np.linspace(0, delta, 101):
                x = (expm(block * t) @ np.append(x0, 1.0))[:n]
                distance = x - (x0 + t / delta * (chord_end - x0))
                assert np.all(distance >= low - 1e-12) and np.all(distance <= high + 1e-12)
                worst = max(worst, float(np.max(np.abs(distance) / np.maximum(disc.first, 1e-300))))
        assert worst > 0.05              # the box is not loose by orders of magnitude


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_window_is_within_the_flowpipe_and_an_instant_on_a_step_boundary_counts(algorithm):
    """x' = 1 from 0 over [0, 1] at a step of 0.1: a window past t = 1 is an error (it
    was cut to [0.5, 1] silently); an instant window works wherever it falls (t = 0.5
    raised, since 0.5/0.1 divides exactly, while 0.3 did not) and bounds x(t) = t."""
    flowpipe = algorithm([[0.0]], Point([0.0]), Point([1.0]), 0.1, 10)
    with pytest.raises(ValueError, match="not within"):
        flowpipe.bound([1.0], 0.5, 3.0)
    for t in (0.0, 0.3, 0.5, 1.0):          # (rounding of the sums of steps: 1e-12)
        assert t - 1e-12 <= flowpipe.bound([1.0], t, t) <= t + 0.2
        assert -t - 1e-12 <= flowpipe.bound([-1.0], t, t)


def test_exp_nonnegative_bounds_each_entry_relative_to_itself():
    """e^N for N >= 0 with a fast part (e^200) beside a slow one that does not see it:
    every entry, the slow ones included, is bounded above to 1e-9 of itself (mpmath at
    50 digits), and structural zeros stay zero. scipy's expm is accurate only relative
    to the norm there: its slow entries were off by their own size, some negative (an
    audit of 2026-12-17)."""
    mpmath.mp.dps = 50
    for N, within in ((np.array([[200.0, 200.0], [0.0, 0.0]]), 1e-9),
                      (np.array([[200.0, 200.0, 0.0], [0.0, 0.1, 0.2], [0.0, 0.3, 0.1]]), 1e-9),
                      (np.array([[0.5, 0.0], [1e-8, 0.25]]), 1e-9),
                      (np.zeros((2, 2)), 1e-9),
                      # a norm of 1e5 (19 squarings, each doubling the relative rounding)
                      (np.array([[1e-3, 1e5, 0.0], [0.0, 1e-3, 1e-3], [1e-9, 0.0, 1e-3]]), 1e-6),
                      # a gain of 1e15 between two slow states: balanced, 3 squarings
                      (np.array([[0.1, 1e15], [0.0, 0.1]]), 1e-9)):
        exact = np.array(mpmath.expm(mpmath.matrix(N.tolist())).tolist(), dtype=float)
        bound = exp_nonnegative(N)
        assert np.all(bound >= exact), (N, bound - exact)
        assert np.all(bound <= exact * (1 + within)), (N, bound / np.maximum(exact, 1e-300))


def test_exp_nonnegative_is_never_below_the_exponential_on_random_matrices():
    """60 random nonnegative matrices (1 to 5 states, sparse or dense, entries spread over
    24 orders of magnitude, norms up to 500): no entry below mpmath's e^N at 80 digits,
    and each within 1e-4 of it or 1e-12 of its row's largest (the Taylor tail, 1e-30
    where the series reaches, grows by the balancing's scale ratios)."""
    mpmath.mp.dps = 80
    rng = np.random.default_rng(7)
    for _ in range(60):
        n = int(rng.integers(1, 6))
        N = rng.uniform(0, 1, (n, n)) * (rng.uniform(size=(n, n)) < rng.uniform(0.2, 1.0))
        N *= 10.0 ** rng.uniform(-12, 12, (n, n)) if rng.uniform() < 0.5 else 10.0 ** rng.uniform(-3, 2)
        if N.max(initial=0.0) > 500:
            N *= 500 / N.max()
        exact = np.array(mpmath.expm(mpmath.matrix(N.tolist())).tolist(), dtype=float)
        bound = exp_nonnegative(N)
        assert np.all(bound >= exact), (N, bound - exact)
        slack = 1e-4 * exact + 1e-12 * exact.max(axis=1, keepdims=True)
        assert np.all(bound <= exact + slack), (N, bound - exact)


def test_stiff_steps_with_a_slow_part_stay_above_the_truth():
    """Steps where delta rho(|A|) is 50 to 166 and a slow part does not see the fast one:
    the Phi2(|A|) box came out negative, and the bounds fell below the truth (an audit
    of 2026-12-17). Truths in closed form or from the support formula with quadrature."""
    # a lag x1' = 100 (x2 - x1) behind x2' = u, |u| <= 1, from 0: sup x1 = 5 - 0.01 (1 -
    # e^-500) at t = 5 (u = 1 throughout; no input does better)
    A = np.array([[-100.0, 100.0], [0.0, 0.0]])
    X0, U = Point([0.0, 0.0]), Box([0.0, -1.0], [0.0, 1.0])
    truth = 5 - 0.01 * (1 - np.exp(-500))
    assert np.all(Discretisation.of(A, X0, U, 0.5).step >= 0)
    for algorithm in ALGORITHMS:
        assert truth <= algorithm(A, X0, U, 0.5, 10).bound([1.0, 0.0]) <= truth + 0.5
    # eigenvalues -1e4 and -1e-3 at a step of 0.01: sup x1 over [0, 10] is at t = 10
    A = np.array([[-1e4, 1e4], [0.0, -1e-3]])
    X0, U = Box([0.9, 0.9], [1.1, 1.1]), Box([-1.0, -1.0], [1.0, 1.0])
    d = np.array([1.0, 0.0])
    integral = quad(lambda s: np.abs(expm(A.T * s) @ d).sum(), 0.0, 10.0, limit=400,
                    points=[1e-4, 1e-3])[0]
    truth = X0.support_function(expm(A.T * 10.0) @ d) + integral
    assert truth <= reach_support(A, X0, U, 0.01, 1000).bound(d) <= truth + 0.1
    # one stiff step of 1 s: a fast lag of a slow 2-D system, a bang-bang input
    A = np.array([[-165.85196769205, -229.37267736890308, 31.955014470414078],
                  [0.0, -4.289233958980004, -5.133796683232868],
                  [0.0, -0.3102775694612545, -0.6467221236555905]])
    x0 = np.array([-0.8569380047560353, 0.5650966100004803, -0.3220601965563923])
    r = 0.6458448360810671
    d = np.array([0.4192402922545969, -0.7292581412251484, 0.022768187643605994])
    truth = d @ expm(A) @ x0 + quad(lambda s: r * abs((expm(A.T * s) @ d)[2]), 0, 1,
                                    limit=200)[0]          # at t = 1, the largest
    for algorithm in ALGORITHMS:
        assert truth <= algorithm(A, Point(x0), Box([0, 0, -r], [0, 0, r]), 1.0, 1).bound(d)


def test_zonotope_sets_enclose_the_bounds():
    A = np.array([[-1.0, 3.0], [-3.0, -1.0]])
    flowpipe = reach_zonotope(A, Box([0.5, -0.1], [0.7, 0.1]), Box([-0.1, -0.1], [0.1, 0.1]),
                              0.01, 300, order=5)
    for k in (0, 100, 299):
        assert flowpipe.sets[k].order <= 5 + 5  # reduced homogeneous and input parts
        for d in ([1.0, 0.0], [0.0, 1.0], [1.0, -1.0]):
            # the explicit (reduced) set is looser than the exact bound, never tighter
            assert flowpipe.sets[k].support_function(d) >= flowpipe.support(d)[k] - 1e-12


def _true_supremum(A, X0: Box, U: Box, direction, horizon, grid=4000):
    """sup over t in [0, T] of rho(e^{A't} l, X0) + int_0^t rho(e^{A's} l, U) ds, on a fine
    grid with Simpson's rule: an independent computation (no error terms, no sets)."""
    h = horizon / grid
    half = expm(A.T * h / 2)
    ells = [np.asarray(direction, dtype=float)]
    for _ in range(2 * grid):
        ells.append(half @ ells[-1])
    ells = np.array(ells)
    rho_x0 = ells[::2] @ X0.center + np.abs(ells[::2]) @ X0.radius
    rho_u = ells @ U.center + np.abs(ells) @ U.radius
    pieces = h / 6 * (rho_u[0:-1:2] + 4 * rho_u[1::2] + rho_u[2::2])
    integral = np.concatenate([[0.0], np.cumsum(pieces)])
    return float(np.max(rho_x0 + integral))


def _random_system(rng):
    n = int(rng.integers(2, 11))
    M = rng.normal(size=(n, n))
    A = M - (max(np.linalg.eigvals(M).real) + rng.uniform(0.1, 1.0)) * np.eye(n)
    c0, r0 = rng.normal(size=n), rng.uniform(0.0, 0.5, n)
    cu, ru = 0.3 * rng.normal(size=n), rng.uniform(0.0, 0.3, n)
    return A, Box(c0 - r0, c0 + r0), Box(cu - ru, cu + ru), rng.normal(size=n), \
        float(rng.uniform(1.0, 5.0))


def test_200_random_systems_sound_and_precise():
    rng = np.random.default_rng(20261212)
    worst_gap = 0.0
    for _ in range(200):
        A, X0, U, direction, horizon = _random_system(rng)
        truth = _true_supremum(A, X0, U, direction, horizon)
        scale = abs(truth) + X0.support_function(direction) + X0.support_function(-direction)
        steps = 1000  # the default step: horizon / 1000
        zonotope = reach_zonotope(A, X0, U, horizon / steps, steps,
                                  keep_sets=False).bound(direction)
        support = reach_support(A, X0, U, horizon / steps, steps).bound(direction)
        # sound: never below the supremum (up to the quadrature's own error)
        assert zonotope >= truth - 1e-9 * scale and support >= truth - 1e-9 * scale
        # precise: the zonotope algorithm at the default step is within 10 %
        worst_gap = max(worst_gap, (zonotope - truth) / scale)
        assert zonotope - truth <= 0.1 * scale
    assert worst_gap > 0  # the comparison is not vacuous


@pytest.mark.parametrize("order", [10.0, 1.5])
def test_random_simulations_stay_inside_the_flowpipes(order):
    """Random initial states in X0 and random piecewise-constant inputs in U (simulated with
    scipy's solve_ivp): every simulated state lies in the zonotope of its time interval,
    and below both algorithms' bounds in random directions. At order 1.5 both the first
    set Omega_0 (5n + 1 generators) and the input part are reduced."""
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(7)
    for _ in range(10 if order == 10.0 else 4):
        A, X0, U, _direction, horizon = _random_system(rng)
        n, steps = A.shape[0], 200
        delta = horizon / steps
        zonotopes = reach_zonotope(A, X0, U, delta, steps, order=order)
        assert all(z.order <= 2 * order for z in zonotopes.sets)
        supports = reach_support(A, X0, U, delta, steps)
        directions = rng.normal(size=(4, n))
        for _run in range(3):
            x0 = rng.uniform(X0.low, X0.high)
            switch = np.sort(rng.uniform(0, horizon, size=8))
            inputs = rng.uniform(U.low, U.high, size=(9, n))

            def field(t, x, switch=switch, inputs=inputs, A=A):
                return A @ x + inputs[np.searchsorted(switch, t)]

            times = np.linspace(0, horizon * (1 - 1e-9), 60)
            solution = solve_ivp(field, (0, horizon), x0, t_eval=times, rtol=1e-10,
                                 atol=1e-12, max_step=delta)
            for t, x in zip(solution.t, solution.y.T):
                k = min(int(t / delta), steps - 1)
                assert zonotopes.sets[k].contains(x, tol=1e-7)
                for d in directions:
                    assert d @ x <= supports.support(d)[k] + 1e-7
                    assert d @ x <= zonotopes.support(d)[k] + 1e-7


def _stiff_system(rng):
    """A stable A with eigenvalues from -0.3 to about -100 in a random basis, so that a
    step of 0.1 s has delta rho(|A|) near 10: the Phi2 series of the first set explodes."""
    n = int(rng.integers(2, 9))
    basis = np.eye(n) + 0.5 * rng.normal(size=(n, n)) / np.sqrt(n)
    rates = -np.sort(rng.uniform(0.3, 100.0, n))
    rates[0] = -100.0
    A = basis @ np.diag(rates) @ np.linalg.inv(basis)
    c0, r0 = rng.normal(size=n), rng.uniform(0.0, 0.5, n)
    cu, ru = rng.normal(size=n), rng.uniform(0.0, 0.3, n)
    return A, Box(c0 - r0, c0 + r0), Box(cu - ru, cu + ru), rng.normal(size=n)


def test_sampled_chord_contains_the_distance_from_the_chord():
    """x(t) - ((1 - l) x0 + l (Phi x0 + Phi1 u)) for random x0 in X0 and t on a fine grid
    (exact matrix exponentials) lies in the box of _sampled_chord."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        A, X0, U, _d = _stiff_system(rng)
        n, delta, u = A.shape[0], 0.1, U.center
        low, high, _W = _sampled_chord(A, u, delta, X0)
        block = np.zeros((n + 1, n + 1))
        block[:n, :n], block[:n, n] = A, u
        end = expm(block * delta)
        for _run in range(20):
            x0 = np.append(rng.uniform(X0.low, X0.high), 1.0)
            chord_end = end @ x0
            for t in np.linspace(0, delta, 201):
                distance = (expm(block * t) @ x0 - (x0 + t / delta * (chord_end - x0)))[:n]
                assert np.all(distance >= low - 1e-9) and np.all(distance <= high + 1e-9)


def test_stiff_steps_stay_sound_and_useful():
    """At delta rho(|A|) near 10 the bounds stay above the true supremum and within the
    size of the reachable set (the Phi2 box alone gave bounds of 1e3 to 1e29 on these)."""
    rng = np.random.default_rng(11)
    for _ in range(30):
        A, X0, U, direction = _stiff_system(rng)
        horizon, delta = 3.0, 0.1
        truth = _true_supremum(A, X0, U, direction, horizon, grid=30000)
        scale = abs(truth) + X0.support_function(direction) + X0.support_function(-direction)
        for bound in (reach_support(A, X0, U, delta, 30).bound(direction),
                      reach_zonotope(A, X0, U, delta, 30, keep_sets=False).bound(direction)):
            assert truth - 1e-9 * scale <= bound <= truth + 3 * scale


def test_the_carried_rounding_covers_the_exponentials_own_error():
    """One step from an equilibrium x (A x + u = 0, |x| up to 1e6) of 60 non-normal 3x3
    matrices (entries up to 375): the error of Phi x + drift, computed in doubles, against
    the block's exponential in 40-digit mpmath, lies within the box the step carries
    (reach_zonotope's ``extent``). The box of the products alone was passed 6.3 times over
    (a fourth audit of 2026-12-22): scipy's expm is not accurate to a product's error on
    such matrices, so the step measures it (hhv.reach.rounding.exponential_error)."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(60):
        A = np.round(rng.normal(size=(3, 3)) * 4) / 4
        A[np.triu_indices(3, 1)] *= rng.choice([1, 30, 300])
        A -= np.eye(3) * rng.choice([0.5, 1, 3])
        x = rng.normal(size=3) * rng.choice([1, 1e3, 1e6])
        u = -A @ x
        delta = float(rng.choice([0.01, 0.1, 0.5]))
        flowpipe = reach_zonotope(A, Point(x), Point(u), delta, 1, extent=np.abs(x))
        disc = flowpipe.discretisation
        with mpmath.workdps(40):
            mpf = mpmath.mpf
            block = mpmath.matrix(4, 4)
            for i in range(3):
                for j in range(3):
                    block[i, j] = mpf(A[i, j]) * mpf(delta)
                block[i, 3] = mpf(u[i]) * mpf(delta)
            exact = mpmath.expm(block)
            for i in range(3):
                error = abs(sum((mpf(disc.Phi[i, j]) - exact[i, j]) * mpf(x[j])
                                for j in range(3)) + mpf(disc.drift[i]) - exact[i, 3])
                worst = max(worst, float(error) / disc.carried[i])
    assert worst <= 1.0
