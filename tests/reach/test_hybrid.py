"""Hybrid reachability: a thermostat and a bouncing ball, against simulations with event
detection (scipy solve_ivp), and the jump bound."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hhv.reach.hybrid import LinearEdge, LinearMode, reach_hybrid
from hhv.sets import Box, Point, Zonotope

ONE = np.array([1.0])

# heat on: x' = -x + 2 while x <= 1.5; off: x' = -x while x >= 0.5
THERMOSTAT = (
    [LinearMode("on", np.array([[-1.0]]), Point([2.0]), ((ONE, 1.5),)),
     LinearMode("off", np.array([[-1.0]]), Point([0.0]), ((-ONE, -0.5),))],
    [LinearEdge("on", "off", ((-ONE, -1.5),), np.eye(1), np.zeros(1)),
     LinearEdge("off", "on", ((ONE, 0.5),), np.eye(1), np.zeros(1))],
)


def simulate_thermostat(x0, horizon):
    t, x, mode, samples = 0.0, x0, "on", []
    while t < horizon:
        rate = 2.0 if mode == "on" else 0.0
        level = 1.5 if mode == "on" else 0.5

        def event(_t, y, level=level):
            return y[0] - level
        event.terminal = True
        solution = solve_ivp(lambda _t, y, rate=rate: -y + rate, (t, horizon), [x],
                             events=event, max_step=0.01, rtol=1e-10, atol=1e-12)
        samples.extend(zip(solution.t, solution.y[0], [mode] * len(solution.t)))
        t, x = solution.t[-1], solution.y[0, -1]
        mode = "off" if mode == "on" else "on"
    return samples


def test_thermostat_bounds_and_simulations():
    modes, edges = THERMOSTAT
    result = reach_hybrid(modes, edges, [("on", Box([0.6], [0.7]))], 5.0, 0.01)
    assert result.complete and result.modes_reached() == {"on", "off"}
    assert 1.5 <= result.bound([1.0]) <= 1.5 + 0.05        # the invariant caps x
    assert -result.bound([-1.0]) >= 0.5 - 0.05
    for x0 in (0.6, 0.65, 0.7):
        for t, x, mode in simulate_thermostat(x0, 5.0):
            assert x <= result.bound([1.0], t, t, mode) + 1e-6
            assert -x <= result.bound([-1.0], t, t, mode) + 1e-6


# a ball: x' = v, v' = -9.81 while x >= 0; at x <= 0 with v <= 0, v := -0.75 v
BALL = (
    [LinearMode("fall", np.array([[0.0, 1.0], [0.0, 0.0]]), Point([0.0, -9.81]),
                ((np.array([-1.0, 0.0]), 0.0),))],
    [LinearEdge("fall", "fall", ((np.array([1.0, 0.0]), 0.0), (np.array([0.0, 1.0]), 0.0)),
                np.diag([1.0, -0.75]), np.zeros(2))],
)


def test_bouncing_ball_against_its_exact_trajectory():
    modes, edges = BALL
    result = reach_hybrid(modes, edges, [("fall", Box([10.0, 0.0], [10.2, 0.0]))], 3.0,
                          0.005, max_jumps=5)
    assert result.complete
    assert 10.2 <= result.bound([1.0, 0.0]) <= 10.3     # never above the start
    for h in (10.0, 10.1, 10.2):
        t, x, v = 0.0, h, 0.0
        for _bounce in range(3):                         # exact parabolas between bounces
            fall = (v + np.sqrt(v * v + 2 * 9.81 * x)) / 9.81
            for s in np.linspace(0, fall, 50):
                if t + s > 3.0:
                    break
                height, speed = x + v * s - 4.905 * s * s, v - 9.81 * s
                window = (t + s, t + s)
                assert height <= result.bound([1.0, 0.0], *window) + 1e-6
                assert speed <= result.bound([0.0, 1.0], *window) + 1e-6
                assert -speed <= result.bound([0.0, -1.0], *window) + 1e-6
            impact = v - 9.81 * fall
            t, x, v = t + fall, 0.0, -0.75 * impact


def test_jump_bound_makes_the_result_incomplete():
    modes, edges = BALL
    result = reach_hybrid(modes, edges, [("fall", Box([10.0, 0.0], [10.2, 0.0]))], 6.0,
                          0.01, max_jumps=1)
    assert not result.complete and "jump bound" in result.reason


def test_a_clock_guard_is_taken_at_its_instant_from_the_time_point_set():
    """x' = -x with a clock c' = 1: the mode is left at exactly c = 1 (invariant c <= 1,
    guard c >= 1). The target starts at exactly t = 1 (no widening), from a set that
    contains e^{-1} x0 and is not the hull over a time step."""
    A = np.array([[-1.0, 0.0], [0.0, 0.0]])
    clock = np.array([0.0, 1.0])
    modes = [LinearMode("a", A, Point([0.0, 1.0]), ((clock, 1.0),)),
             LinearMode("b", A, Point([0.0, 1.0]))]
    edges = [LinearEdge("a", "b", ((-clock, -1.0),), np.eye(2), np.zeros(2))]
    result = reach_hybrid(modes, edges, [("a", Box([1.0, 0.0], [2.0, 0.0]))], 3.0, 0.03)
    second = next(p for p in result.pieces if p.mode == "b")
    assert second.start_low == pytest.approx(1.0, abs=1e-12)
    assert second.start_high == pytest.approx(1.0, abs=1e-12)
    start = second.sets[0].interval_hull()
    # x(1) in [e^-1, 2 e^-1]; the first set of b covers [1, 1 + delta] only
    assert start.low[0] <= np.exp(-1) and start.high[0] >= 2 * np.exp(-1)
    assert start.high[0] <= 2 * np.exp(-1) * 1.001
    first = next(p for p in result.pieces if p.mode == "a")
    assert len(first.sets) * first.delta == pytest.approx(1.0)


@pytest.mark.parametrize("offset, reached", [(0.0, False), (1e6, True)])
def test_a_guard_within_the_rounding_allowance_is_taken(offset, reached):
    """a - z = 1.41379 cos t reaches 1.41379 at most and the guard is a - z >= 1.4138:
    the sets miss it by 1e-5. About z = 0 that is far beyond their rounding, and the
    edge is never taken. About z = 1e6 the rounding of 10^4 steps may reach it
    (ROUNDING_STEPS: 2.2e-5 per unit of a row's 1-norm; the cut's own margin, 1e-12 of
    the terms, is 2e-6): the search widens the guard by the allowance and takes the
    edge, an over-approximation, so that no behaviour is lost to rounding (an audit of
    2026-12-22 found bounds 9e-4 below the truth about z = 1e10)."""
    A = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    U = Point([0.0, 0.0, 0.0])
    modes = [LinearMode("m", A, U), LinearMode("bad", np.zeros((3, 3)), U)]
    guard = ((np.array([-1.0, 0.0, 1.0]), -1.4138),)
    edges = [LinearEdge("m", "bad", guard, np.eye(3), np.zeros(3))]
    start = Point([offset + 1.41379, 0.0, offset])
    result = reach_hybrid(modes, edges, [("m", start)], 10.0, 0.001)
    assert any(p.mode == "bad" for p in result.pieces) is reached


def test_cut_keeps_every_point_of_the_intersection():
    """Points of a random zonotope that satisfy every half-space (found by sampling its
    factors) lie in the cut zonotope; a half-space that excludes the zonotope gives None."""
    from hhv.reach.hybrid import _cut, _rows

    rng = np.random.default_rng(4)
    for _ in range(50):
        n, m = int(rng.integers(2, 5)), int(rng.integers(2, 8))
        Z = Zonotope(rng.normal(size=n), rng.normal(size=(n, m)))
        rows = [(rng.normal(size=n), float(rng.normal())) for _ in range(3)]
        cut = _cut(Z, _rows(rows, n))
        points = Z.c[:, None] + Z.G @ rng.uniform(-1, 1, size=(m, 400))
        inside = np.all([a @ points <= b for a, b in rows], axis=0)
        if cut is None:
            assert not inside.any()
            continue
        for x in points[:, inside].T:
            assert cut.contains(x, tol=1e-9)
    a = np.ones(2)
    assert _cut(Zonotope(np.zeros(2), np.eye(2)), _rows([(a, -3.0)], 2)) is None


def test_a_tilted_guard_is_met_by_a_tight_start_set():
    """Sets along a band tilted by 30 degrees, each reaching a little past both sides of
    it, meet the guard g.x >= 0.9 of a mode whose invariant is g.x <= 1: the start set
    of the next mode holds every point of the sets that meets both rows, spans the band
    along g (0.1, not the sets' 0.24), and is smaller than the interval hull; rows that
    no point meets give no start."""
    from hhv.reach.hybrid import _enclosure, _hull

    rng = np.random.default_rng(8)
    g = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    along = np.array([-g[1], g[0]])
    regions = [Zonotope(0.95 * g + s * along, np.column_stack([0.12 * g, 0.05 * along,
                                                                0.02 * rng.normal(size=2)]))
               for s in np.linspace(-1, 1, 9)]
    rows = [(-g, -0.9), (g, 1.0)]
    start = _enclosure(regions, [-g], rows)
    for Z in regions:
        points = Z.c[:, None] + Z.G @ rng.uniform(-1, 1, size=(Z.G.shape[1], 300))
        meets = np.all([a @ points <= b for a, b in rows], axis=0)
        for x in points[:, meets].T:
            assert start.contains(x, tol=1e-9)
    assert start.support_function(g) + start.support_function(-g) <= 0.1 + 1e-6
    hull = _hull(regions)
    assert 4 * abs(np.linalg.det(start.G)) < np.prod(hull.high - hull.low) / 2   # areas
    assert _enclosure(regions, [-g], [(-g, -1.2), (g, 1.0)]) is None


def test_a_stiff_visit_starts_with_a_lead_in():
    """x1' = -100 (x1 - x2) + u follows x2 in [0.9, 1.1] within a few hundredths of a
    second; x3 is a slow filter of x1. At a step of 0.05 s (delta rho(|A|) = 5) the
    visit starts with sub-steps of 0.005 s, and its sets cover their own times: every
    simulated state (random start, random piecewise-constant u) lies in the set whose
    span holds its time. The bound of x1 over the first step is near the truth (1.11);
    one set over the whole step gives 1.88."""
    A = np.array([[-100.0, 100.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, -1.0]])
    modes = [LinearMode("m", A, Zonotope(np.zeros(3), np.array([[1.0], [0.0], [0.0]])))]
    result = reach_hybrid(modes, [], [("m", Box([-0.1, 0.9, 0.0], [0.1, 1.1, 0.0]))],
                          1.0, 0.05)
    (piece,) = result.pieces
    starts, ends = piece.starts_ends()
    assert starts[0] == 0 and ends[-1] == pytest.approx(1.0) and np.all(ends > starts)
    assert ends[0] == pytest.approx(0.005) and ends[10] == pytest.approx(0.1)
    assert 1.11 <= result.bound(np.array([1.0, 0.0, 0.0]), 0.0, 0.05) <= 1.25
    rng = np.random.default_rng(3)
    for _run in range(10):
        x = rng.uniform([-0.1, 0.9, 0.0], [0.1, 1.1, 0.0])
        for t0 in np.arange(0.0, 1.0, 0.02):
            u = rng.uniform(-1, 1)
            sol = solve_ivp(lambda _t, y, u=u: A @ y + np.array([u, 0.0, 0.0]),
                            (t0, t0 + 0.02), x, dense_output=True, rtol=1e-10, atol=1e-12)
            for t in np.linspace(t0, t0 + 0.02, 9):
                k = min(int(np.searchsorted(starts, t, side="right")) - 1, len(starts) - 1)
                assert piece.sets[k].contains(sol.sol(t), tol=1e-9), (t, k)
            x = sol.y[:, -1]


# a task that turns the state around the unit circle (period 4 s), and an unguarded edge
# (a Fault) to a stiff stable focus under a small disturbance: the target is entered
# from every set of the circle, and their interval hull is the square [-1, 1]^2
TURN = 2 * np.pi / 4
FOCUS = np.array([[-20.0, 20.0], [-20.0, -20.0]])    # delta rho(|A|) = 2: a lead-in
FAULT = (
    [LinearMode("task", np.array([[0.0, TURN], [-TURN, 0.0]]), Point([0.0, 0.0])),
     LinearMode("safe", FOCUS, Box([-0.1, -0.1], [0.1, 0.1]))],
    [LinearEdge("task", "safe", (), np.eye(2), np.zeros(2))],
)
DIAGONAL = np.array([1.0, 1.0]) / np.sqrt(2)


def test_a_joined_start_is_bounded_by_the_union_of_its_sets():
    """Along the diagonal the circle reaches 1 and the square sqrt(2): the target's
    bound is the union's (about 1, plus the disturbance), not the hull's, and it
    holds every simulated run (random start, random fault time, random
    piecewise-constant disturbance)."""
    modes, edges = FAULT
    start = Box([0.98, -0.02], [1.02, 0.02])
    result = reach_hybrid(modes, edges, [("task", start)], 4.0, 0.05)
    safe = next(p for p in result.pieces if p.mode == "safe")
    assert safe.joined is not None
    hull_bound = max(z.support_function(DIAGONAL) for z in safe.sets)
    bound = result.bound(DIAGONAL, mode="safe")
    assert hull_bound > 1.4 and 1.02 <= bound < 1.1
    rng = np.random.default_rng(7)
    for _run in range(20):
        fault = rng.uniform(0, 3.5)
        x = solve_ivp(lambda _t, y: modes[0].A @ y, (0, fault), rng.uniform(start.low,
                      start.high), rtol=1e-10, atol=1e-12).y[:, -1]
        for t0 in np.arange(fault, 4.0, 0.02):
            w = rng.uniform(-0.1, 0.1, size=2)
            sol = solve_ivp(lambda _t, y, w=w: FOCUS @ y + w, (t0, t0 + 0.02), x,
                            dense_output=True, rtol=1e-10, atol=1e-12)
            for t in np.linspace(t0, t0 + 0.02, 5):
                assert DIAGONAL @ sol.sol(t) <= bound + 1e-9
            x = sol.y[:, -1]


def test_the_union_flowpipe_holds_each_members_trajectory_in_dense_time():
    """Members that are points, no disturbance: the union's bound of each set is at
    least the largest d.x(t) of the members' exact trajectories over the set's time
    (a fine grid of exact matrix exponentials), and close to it, in the lead-in's
    sub-steps and after them."""
    from scipy.linalg import expm

    from hhv.reach.hybrid import _flowpipe
    from hhv.reach.linear import UnionFlowpipe, reduce_members

    rng = np.random.default_rng(5)
    points = rng.uniform(-1, 1, size=(30, 2))
    members = [Zonotope(p, np.zeros((2, 0))) for p in points]
    cover = Zonotope(np.zeros(2), np.eye(2))
    sets, spans, _end, parts = _flowpipe(FOCUS, cover, Zonotope(np.zeros(2), np.zeros((2, 0))),
                                         0.05, 10, (4.0, 2.0))
    assert len(parts) == 2 and spans is not None
    union = UnionFlowpipe(reduce_members(members), parts)
    for d in (DIAGONAL, np.array([1.0, 0.0]), np.array([-0.3, 1.0])):
        bounds = union.supports(d, np.arange(len(sets)))
        for k in range(len(sets)):
            times = np.linspace(spans[k], spans[k + 1], 41)
            true = max(float((d @ expm(FOCUS * t) @ points.T).max()) for t in times)
            assert true - 1e-9 <= bounds[k] <= true + 0.05 * np.abs(d).sum()


def test_the_union_flowpipes_largest_member_support_is_the_brute_force_maximum():
    """The members skipped by the hull test never hold the maximum: over random
    members of two shapes (two blocks) and many directions, the union's value is the
    largest support of any member, computed member by member."""
    from hhv.reach.linear import UnionFlowpipe, reduce_members

    rng = np.random.default_rng(11)
    n = 4
    members = [Zonotope(rng.normal(size=n) * rng.uniform(0.1, 5),
                        rng.normal(size=(n, int(rng.choice([3, 7])))) * rng.uniform(0, 2))
               for _ in range(700)]
    union = UnionFlowpipe(reduce_members(members), [])
    D = rng.normal(size=(60, n))
    brute = np.array([[float(c @ d + np.abs(d @ G).sum()) for d in D]
                      for block in reduce_members(members) for c, G in zip(*block)]).max(axis=0)
    assert np.allclose(union._members(D), brute, rtol=1e-13, atol=1e-13)


def test_a_very_stiff_lead_in_has_at_most_LEAD_SETS_sub_steps():
    """x' = -1e7 (x - 1) from x = 0 over one step of 0.1 s: delta rho = 1e6 would ask for
    2e6 sub-steps (minutes and gigabytes); the lead-in stops at LEAD_SETS, whose sets are
    coarser but still hold the run x(t) = 1 - exp(-1e7 t) over their spans."""
    from hhv.reach.hybrid import LEAD_SETS, _flowpipe

    A = np.array([[-1e7]])
    U = Zonotope(np.array([1e7]), np.zeros((1, 0)))
    start = Zonotope(np.zeros(1), np.zeros((1, 0)))
    sets, spans, _end, _parts = _flowpipe(A, start, U, 0.1, 1, (4.0, 4.0))
    assert len(sets) == LEAD_SETS and spans[-1] == pytest.approx(0.1)
    for z, low, high in zip(sets, spans[:-1], spans[1:]):
        x = -np.expm1(-1e7 * np.linspace(low, high, 5))
        assert -z.support_function([-1.0]) - 1e-9 <= x.min() <= x.max() <= \
            z.support_function([1.0]) + 1e-9, low
