"""A witness is a run of the model: it starts in Init, keeps every disturbance in its
bound, every invariant between the solver's steps and every guard it jumps by, exactly
(not up to 1e-9 of a large bound), its record replays it, and it fails where the run
first passes the limit. Each case is a false verdict, a record that does not replay or
a violation missed, that an audit of 2026-12-22 found (an independent replayer with
exact exponentials on a 1e-4 s grid; the last two, a replayer of the mission's
witnesses), reduced to a few lines; each fails on the code before its fix."""

import math

import numpy as np
import pytest

from hhv.check.runner import check_file
from hhv.check.verdict import Verdict

TAIL = "automaton B { mode n { } initial n { } }\nsystem S = A || B;\n"


def verdicts(tmp_path, spec: str) -> dict:
    path = tmp_path / "s.hhv"
    path.write_text(spec)
    return {r.property: r for r in check_file(path)}


def test_a_run_that_breaks_the_invariant_for_a_millisecond_is_no_run(tmp_path):
    """x = sin t breaks x <= 0.9999999 for about 1 ms around pi/2, between two samples
    of the dense output: every run is time-locked there, before t >= 3 lets it jump, so
    m2 is never reached and y stays above 0.04. (EF was proved, always and never were
    violated, by runs that went on past the time-lock.)"""
    found = verdicts(tmp_path, """\
automaton A {
  state x; state y; state t;
  mode m1 { flow { der(x) = y; der(y) = -x; der(t) = 1; } inv { x <= 0.9999999; } }
  mode m2 { flow { der(x) = 0; der(y) = 0; der(t) = 0; } }
  initial m1 { x in point(0); y in point(1); t in point(0); }
  edge m1 -> m2 when t >= 3;
}
""" + TAIL + """\
property reach_m2 on S: ctl EF A in m2;
property y_low on S: always A.y >= -0.5 with { horizon = 4; };
property never_low on S: never A.y <= -0.5 with { horizon = 4; };
property ends on S: eventually A in m2 within 4;
""")
    assert found["reach_m2"].verdict is not Verdict.PROVED, found["reach_m2"].message
    assert found["y_low"].verdict is not Verdict.VIOLATED, found["y_low"].message
    assert found["never_low"].verdict is not Verdict.VIOLATED, found["never_low"].message
    ends = found["ends"]        # violated is right (a time-lock), not by "horizon"
    assert ends.verdict is not Verdict.PROVED
    assert ends.witness is None or ends.witness["ends"] == "time-lock"


@pytest.mark.parametrize("x, needed", [("1000000", "1000000.0005"), ("1", "1.0000000005")])
def test_a_guard_missed_by_less_than_1e_9_of_its_bound_is_not_taken(tmp_path, x, needed):
    """x stays at its initial value, and the edge needs a little more: every run is
    time-locked at t = 1. (1e-9 of |b| was taken as rounding: 1e-3 at 1e6, so the edge
    was taken, and both properties proved.)"""
    found = verdicts(tmp_path, f"""\
automaton A {{
  state x; state t;
  mode m0 {{ flow {{ der(x) = 0; der(t) = 1; }} inv {{ t <= 1; }} }}
  mode m1 {{ flow {{ der(x) = 0; der(t) = 1; }} }}
  initial m0 {{ x in point({x}); t in point(0); }}
  edge m0 -> m1 when t >= 1 and x >= {needed};
}}
""" + TAIL + """\
property ends on S: eventually A in m1 within 2;
property reach on S: ctl EF A in m1;
""")
    assert found["ends"].verdict is not Verdict.PROVED, found["ends"].message
    assert found["reach"].verdict is not Verdict.PROVED, found["reach"].message


def test_a_zero_time_witness_needs_a_point_that_takes_the_guard(tmp_path):
    """Init is x = 1 and the guard needs x >= 1.00000005: the LP's boundary point (up
    to 1e-7, right for keeping the mode in the product) is not a witness. (EF was
    proved and AG violated by a zero-time run from x = 1.)"""
    found = verdicts(tmp_path, """\
automaton A {
  state x;
  mode m0 { flow { der(x) = 0; } }
  mode m1 { flow { der(x) = 0; } }
  initial m0 { x in point(1); }
  edge m0 -> m1 when x >= 1.00000005;
}
""" + TAIL + """\
property reach on S: ctl EF A in m1;
property safe on S: ctl AG not A in m1;
""")
    assert found["reach"].verdict is not Verdict.PROVED, found["reach"].message
    assert found["safe"].verdict is not Verdict.VIOLATED, found["safe"].message


@pytest.mark.parametrize("init, disturbance", [
    ("ellipsoid([0; 0], 0.01 * eye(2))", "point([0; 0])"),
    ("point([0; 0])", "ellipsoid([0; 0], 0.01 * eye(2))")])
def test_a_witness_keeps_init_and_the_disturbance_in_their_sets(tmp_path, init,
                                                                  disturbance):
    """A disc of radius 0.1 as Init (p still) or as the bound of p' = d (over 1 s): a + b
    stays below 0.1414 < 0.15. The sets read the disc through its interval hull, and
    the witnesses used its corner (0.1, 0.1), outside it (both were violated)."""
    found = verdicts(tmp_path, f"""\
automaton A {{
  state p (a, b); state t;
  input disturbance d (d1, d2) in {disturbance};
  mode m0 {{ flow {{ der(p) = d; der(t) = 1; }} }}
  initial m0 {{ p in {init}; t in point(0); }}
}}
""" + TAIL + """\
property diag on S: always A.p.a + A.p.b <= 0.15 with { horizon = 1; };
property corner on S: never A.p.a + A.p.b >= 0.15 with { horizon = 1; };
""")
    assert found["diag"].verdict is not Verdict.VIOLATED, found["diag"].message
    assert found["corner"].verdict is not Verdict.VIOLATED, found["corner"].message


def test_a_witness_starts_and_stays_on_the_discs_themselves(tmp_path):
    """Init a disc of radius 0.05 and the disturbance of x' = -x + w a disc of radius
    0.1: a + b reaches 0.05 sqrt 2 at t = 0 and tends to 0.1 sqrt 2 = 0.1414, so both
    limits are passed. The witnesses start at the support point of the Init disc along
    (1, 1) and hold w at the disturbance disc's (0.0707, 0.0707), not at the corners of
    the hulls (which were no runs: both verdicts were unknown). Checked here from the
    witness alone: x(t) = e^-t x0 + (1 - e^-t) w for a constant w."""
    found = verdicts(tmp_path, """\
automaton A {
  state x (a, b);
  input disturbance w (w1, w2) in ellipsoid([0; 0], 0.01 * eye(2));
  mode m { flow { der(x) = -x + w; } }
  initial m { x in ellipsoid([0; 0], 0.0025 * eye(2)); }
}
""" + TAIL + """\
property sum on S: always A.x.a + A.x.b < 0.138 with { horizon = 5; step = 0.01; };
property start on S: always A.x.a + A.x.b < 0.07 with { horizon = 0.01; step = 0.001; };
""")
    for name, limit in (("sum", 0.138), ("start", 0.07)):
        result = found[name]
        assert result.verdict is Verdict.VIOLATED, result.message
        x0 = np.array(result.witness["initial_state"])
        assert x0 @ x0 <= 0.05 ** 2 * (1 + 1e-9)
        ws = [0.1 * np.array(s["xi"]) for s in result.witness["disturbance"]]
        assert all(w @ w <= 0.1 ** 2 * (1 + 1e-9) for w in ws)
        assert all(np.allclose(w, ws[0]) for w in ws)
        t = result.witness["time_s"]
        x = np.exp(-t) * x0 + (1 - np.exp(-t)) * ws[0]
        assert x.sum() >= limit


CHAIN_AT_START = """\
automaton A {
  state x;
  input event cmd : {go};
  mode pre { flow { der(x) = 0; } inv { x >= %s; } }
  mode m0 { flow { der(x) = 1; } }
  initial pre { x in box(-1, 0); }
  edge pre -> m0 on go reset { x := x + 100; };
}
automaton B {
  output event cmd : {go};
  mode n0 { output { cmd = go; } }
  initial n0 { }
}
system S = A || B;
"""


def test_a_witness_may_start_with_a_chain_of_urgent_edges_at_time_0(tmp_path):
    """B commands go at once, so A leaves pre at time 0 and enters m0 at x + 100, in
    [99, 100]. The witnesses start in Init (x in [-1, 0], in pre) and name the chain;
    checked here from the witness alone. (No witness was searched after a chain at
    time 0: all four were unknown; an audit of 2026-12-22.)"""
    found = verdicts(tmp_path, CHAIN_AT_START % "-1" + """\
property low on S: always A.x >= 99.5 with { horizon = 1; };
property high on S: always A.x <= 100.5 with { horizon = 1; };
property below on S: never A.x <= 99.5 with { horizon = 1; };
property holds on S: always A.x >= 98.9 with { horizon = 1; };
""")
    for name in ("low", "high", "below"):
        result = found[name]
        assert result.verdict is Verdict.VIOLATED, result.message
        chain = result.witness["initial_chain"]
        assert chain["from_mode"] == "(pre, n0)" and chain["to_mode"] == "(m0, n0)"
        assert chain["moves"] == [["A: pre -> m0 on go"]]
        (p,) = chain["from_state"]
        assert -1 <= p <= 0 and result.witness["initial_state"] == [p + 100]
        x = p + 100 + result.witness["time_s"]
        assert x >= 100.5 if name == "high" else x <= 99.5
    assert found["holds"].verdict is Verdict.PROVED


def test_a_chain_start_keeps_the_invariant_of_the_mode_it_leaves(tmp_path):
    """pre's invariant x >= -0.5 keeps Init's x in [-0.5, 0], so x >= 99.5 after the
    chain: the corner x = -1 of Init is no run and gives no witness, and the sets,
    cut by that invariant before the chain's reset, prove the bound (it was unknown).
    x >= 99.6 fails from x = -0.5, the lowest start that keeps the invariant, where the
    witness starts (an LP over Init cut by the invariant; it was unknown)."""
    found = verdicts(tmp_path, CHAIN_AT_START % "-0.5" + """\
property low on S: always A.x >= 99.4 with { horizon = 1; };
property lower on S: always A.x >= 99.6 with { horizon = 1; };
""")
    assert found["low"].verdict is Verdict.PROVED, found["low"].message
    assert found["low"].margin == pytest.approx(0.1)
    lower = found["lower"]
    assert lower.verdict is Verdict.VIOLATED, lower.message
    (p,) = lower.witness["initial_chain"]["from_state"]
    assert -0.5 <= p <= 0 and p + 100 + lower.witness["time_s"] <= 99.6


def test_no_time_lock_where_an_edge_is_enabled_by_less_than_rounding(tmp_path):
    """At t = 1 the edge into m1 is enabled: t = 1 keeps m1's t < 1 + 1e-13. Its strict
    reading (1e-12 inside) refuses it, the reading for taking an edge; the claim that
    no edge can be taken needs the other reading. (A time-lock was claimed.)"""
    found = verdicts(tmp_path, """\
automaton A {
  state x; state t;
  mode m0 { flow { der(x) = 0; der(t) = 1; } inv { t <= 1; } }
  mode m1 { flow { der(x) = 0; der(t) = 1; } inv { t < 1.0000000000001; } }
  initial m0 { x in point(0); t in point(0); }
  edge m0 -> m1 when t >= 1;
}
""" + TAIL + "property p on S: eventually A in m1 within 2;\n")
    assert found["p"].verdict is not Verdict.VIOLATED, found["p"].message


def test_a_run_does_not_start_on_a_strict_bound(tmp_path):
    """Init is [0, 2] within x < 1; the centre of its box, x = 1, is on the strict bound,
    not in the invariant: no run starts there."""
    found = verdicts(tmp_path, """\
automaton A {
  state x;
  mode m0 { flow { der(x) = -1; } inv { x < 1; } }
  initial m0 { x in box(0, 2); }
}
""" + TAIL + "property low on S: eventually A.x <= -5 within 1;\n")
    result = found["low"]
    if result.witness is not None:
        assert result.witness["initial_state"][0] < 1.0


def test_a_run_forced_into_the_goal_at_the_horizon_does_not_avoid_it(tmp_path):
    """x reaches 2 at t = 2, where the invariant x <= 2 forces the jump into m2: every
    run is in m2 at t = 2, within the bound. The simulated run entered m1 one rounding
    error late, reached T at x just below 2, and was taken as staying out (a false
    `violated`, an audit of 2026-12-22); at an invariant's bound at T it is not."""
    found = verdicts(tmp_path, """\
automaton A {
  state x; state t;
  mode m0 { flow { der(x) = 0; der(t) = 1; } inv { t <= 1; } }
  mode m1 { flow { der(x) = 1; der(t) = 1; } inv { x <= 2; } }
  mode m2 { flow { der(x) = 0; der(t) = 1; } }
  initial m0 { x in point(1); t in point(0); }
  edge m0 -> m1 when t >= 1;
  edge m1 -> m2 when x >= 2;
}
""" + TAIL + "property s9 on S: eventually A in m2 within 2;\n")
    assert found["s9"].verdict is not Verdict.VIOLATED, found["s9"].message


def test_a_witness_records_the_disturbance_of_a_visit_that_waits_for_its_guard(tmp_path):
    """The sets let m be left at once (their entry set passes x >= 1.05), so the plan
    gives m no time and no disturbance; the run, entering m at x = 1, flows on until
    its guard holds, with d = 0, but the record kept the disturbance of w (d = 0.5)
    held through m, and a replay of the record left m 0.017 s early (an audit of
    2026-12-22). Replayed here in closed form: each flow is x' or y' = 1 + d."""
    found = verdicts(tmp_path, """\
automaton A {
  state x; state y;
  input disturbance d in box([-0.5], [0.5]);
  mode w { flow { der(x) = 1 + d; der(y) = 0; } inv { x <= 1; } }
  mode m { flow { der(x) = 1 + d; der(y) = 0; } inv { x <= 1.05; } }
  mode c { flow { der(x) = 0; der(y) = 1 + d; } }
  initial w { x in point(0); y in point(0); }
  edge w -> m when x >= 1;
  edge m -> c when x >= 1.05;
}
""" + TAIL + """\
property p on S: always A.y <= 0.5 with { horizon = 4; step = 0.1; };
""")
    witness = found["p"].witness
    assert found["p"].verdict is Verdict.VIOLATED and witness is not None
    cells = [(c["from_s"], 0.5 * c["xi"][0]) for c in witness["disturbance"]]

    def reach(t: float, value: float, goal: float) -> float:
        """The time at which z' = 1 + d(t) takes z from ``value`` at t to ``goal``."""
        while True:
            d = next(d for s, d in reversed(cells) if s <= t + 1e-12)
            end = min([s for s, _d in cells if s > t + 1e-12], default=math.inf)
            if value + (1 + d) * (end - t) >= goal:
                return t + (goal - value) / (1 + d)
            value, t = value + (1 + d) * (end - t), end

    enter_m = reach(0.0, 0.0, 1.0)
    enter_c = reach(enter_m, 1.0, 1.05)
    run = [v["from_s"] for v in witness["run"]]
    assert run == pytest.approx([0.0, enter_m, enter_c], abs=1e-6)
    assert witness["time_s"] == pytest.approx(reach(enter_c, 0.0, 0.5), abs=1e-5)


@pytest.mark.parametrize("limit", [0.9999, 0.99999])
def test_a_witness_passes_its_limit_where_it_first_does_within_a_solver_step(tmp_path,
                                                                             limit):
    """x = sin t passes 0.9999 for 28 ms around pi/2 (0.99999: 9 ms), within one step
    of the solver: the crossing was looked for at the solver's steps only, none of them
    past the limit, and no witness was found (unknown, where the sets and this run
    show the violation). The first instant past the limit (by WITNESS_TOL) is
    asin(limit + 1e-6)."""
    found = verdicts(tmp_path, """\
automaton A {
  state x; state y;
  mode m { flow { der(x) = y; der(y) = -x; } }
  initial m { x in point(0); y in point(1); }
}
""" + TAIL + f"""\
property p on S: always A.x < {limit} with {{ horizon = 10; }};
""")
    result = found["p"]
    assert result.verdict is Verdict.VIOLATED, result.message
    assert result.witness["time_s"] == pytest.approx(np.arcsin(limit + 1e-6), abs=1e-7)


APPROACH = """\
automaton P {
  state x;
  state t;
  mode m1 { flow { der(x) = A - x; der(t) = 1; } }
  mode m2 { flow { der(x) = 0; der(t) = 1; } }
  initial m1 { x in point(0); t in point(0); }
  edge m1 -> m2 when x >= 1;
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property nv on S: never P in m2 with { horizon = 60; step = 0.5; };
property ag on S: ctl AG not P in m2;
property ef on S: ctl EF P in m2;
"""


@pytest.mark.parametrize("a", ["0.9999999998835846781730651855", "1"],
                         ids=["1 - 2^-33", "1"])
def test_a_run_that_only_approaches_a_guard_does_not_take_it(tmp_path, a):
    """x' = a - x from 0: x = a (1 - e^-t) < 1 for every t, so m2 is never reached. The
    solver's error put x at 1 + 3.9e-9 after 83 s (a = 1 - 2^-33) and at 1 - 5.9e-15,
    within the guard's rounding slack (a = 1): `EF` was proved and `AG not`, and for
    a = 1 `never`, refuted by those runs (a fifth audit of 2026-12-22). A located guard
    is now taken only where the flow goes on past it by WITNESS_TOL."""
    path = tmp_path / "approach.hhv"
    path.write_text(APPROACH.replace("A - x", f"{a} - x"))
    found = {r.property: r for r in check_file(path)}
    assert found["ef"].verdict is not Verdict.PROVED, found["ef"].message
    for name in ("nv", "ag"):
        assert found[name].verdict is not Verdict.VIOLATED, found[name].message


SPIRAL = """\
automaton P {
  state x;
  state y;
  state t;
  mode m1 {
    flow { der(x) = 0.000000000005 * x + 10 * y; der(y) = -10 * x + 0.000000000005 * y; der(t) = 1; }
    inv { x <= 1.000000001; }
  }
  mode m2 { flow { der(x) = 0; der(y) = 0; der(t) = 1; } }
  initial m1 { x in point(0); y in point(1); t in point(0); }
  edge m1 -> m2 when GUARD;
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property ef on S: ctl EF P in m2;
property ag on S: ctl AG not P in m2;
property nv on S: never P in m2 with { horizon = 420; step = 0.5; };
property alw on S: always P.t <= 410 with { horizon = 420; step = 0.5; };
property ev on S: eventually P in m2 within 420 with { step = 0.5; };
property alw1 on S: always P in m1 implies P.t <= 300 with { horizon = 420; step = 0.5; };
"""


@pytest.mark.parametrize("guard, true", [
    ("t >= 400", {"ag", "nv", "alw", "alw1"}),
    ("x >= 1.000000001", {"ev", "alw1"})], ids=["clock", "forced"])
def test_a_run_that_keeps_an_invariant_only_within_the_solvers_error_is_no_witness(
        tmp_path, guard, true):
    """x = e^(5e-12 t) sin(10 t) first reaches the invariant's bound 1 + 1e-9 at t =
    200.59 s, rising (exactly: closed form in 50 digits, a sixth audit of 2026-12-22):
    with the jump at t >= 400 the run is stuck there and m2 is never reached; with the
    jump at x >= 1 + 1e-9 it must jump then. The solver (rtol 1e-10) loses 1.1e-12 of
    amplitude per radian and its run stays below the bound to t = 400: `EF` was proved
    and `AG not`, `never`, `always` refuted (clock), `eventually` and `always` refuted
    (forced), by that run. The properties named are true, and the `EF` is false: none
    may get the opposite verdict."""
    path = tmp_path / "spiral.hhv"
    path.write_text(SPIRAL.replace("GUARD", guard))
    found = {r.property: r for r in check_file(path)}
    for name in true:
        assert found[name].verdict is not Verdict.VIOLATED, (name, found[name].message)
    if guard == "t >= 400":
        assert found["ef"].verdict is not Verdict.PROVED, found["ef"].message
