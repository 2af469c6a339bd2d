"""`eventually P within T` (UPPAAL's A<> with a time bound): proved only where P holds at
the start, violated by a simulated run that avoids P up to T or is time-locked before,
and unknown otherwise: never a false `proved`."""

import textwrap

import numpy as np
import pytest

from hhv.check.runner import check_file
from hhv.check.verdict import Verdict

# x is a clock. From a, the edge to b needs x >= 1 (taken at an invariant's bound only by
# the search); `stuck` has an invariant and no edge out; `wait` has neither.
SPEC = """\
automaton A {
  state x;
  input event e : {go, hold};
  mode a { flow { der(x) = 1; } inv { x <= 1; } }
  mode b { flow { der(x) = 0; } }
  mode stuck { flow { der(x) = 1; } inv { x <= 2; } }
  mode wait { flow { der(x) = 1; } }
  initial %(initial)s { x in point(0); }
  edge a -> b when x >= 1;
  edge a -> stuck on hold;
  edge wait -> b on go;
}
automaton Z { mode m { } initial m { } }
system S = A || Z;
"""


def check(tmp_path, prop: str, initial: str = "a"):
    path = tmp_path / "s.hhv"
    path.write_text(SPEC % {"initial": initial} + textwrap.dedent(prop))
    (result,) = check_file(path)
    return result


def test_a_goal_that_holds_at_the_start_is_proved(tmp_path):
    result = check(tmp_path, "property p on S: eventually A in {a, b} within 1;\n")
    assert result.verdict is Verdict.PROVED and "every initial mode" in result.message


def test_a_run_that_waits_is_a_counterexample(tmp_path):
    """In `wait` nothing forces the event go: the run that never gets it stays there."""
    result = check(tmp_path, "property p on S: eventually A in b within 3;\n", "wait")
    assert result.verdict is Verdict.VIOLATED
    witness = result.witness
    assert witness["ends"] == "horizon" and witness["time_s"] == 3.0
    assert [s["mode"] for s in witness["run"]] == ["(wait, m)"]


def test_a_time_lock_is_a_counterexample(tmp_path):
    """From `stuck` (x <= 2, no edge out) every run is time-locked at x = 2, 2 s in."""
    result = check(tmp_path, "property p on S: eventually A in b within 5;\n", "stuck")
    assert result.verdict is Verdict.VIOLATED and "time-locked" in result.message
    assert result.witness["ends"] == "time-lock"
    assert result.witness["time_s"] == pytest.approx(2.0, abs=1e-9)


def test_an_edge_that_waits_for_the_environment_can_be_refused(tmp_path):
    """At t = 1 the invariant ends w, and the only way on, into the goal, needs the
    external event go, which the environment may never send: the run is time-locked
    in w (it was unknown: the search took every enabled edge as one the run must
    take). Without the event, the same edge is taken by the system, and every run
    reaches g by t = 1."""
    spec = """\
automaton A {
  state t;
  input event e : {go};
  mode w { flow { der(t) = 1; } inv { t <= 1; } }
  mode g { flow { der(t) = 0; } }
  initial w { t in point(0); }
  edge w -> g TRIGGER;
}
automaton B { mode m { } initial m { } }
system S = A || B;
property ev on S: eventually A in g within 5;
"""
    path = tmp_path / "waits.hhv"
    path.write_text(spec.replace("TRIGGER", "on go when t >= 1"))
    (waits,) = check_file(path)
    assert waits.verdict is Verdict.VIOLATED and waits.witness["ends"] == "time-lock"
    assert "unless the environment sends" in waits.message
    assert waits.witness["time_s"] == pytest.approx(1.0, abs=1e-9)
    path.write_text(spec.replace("TRIGGER", "when t >= 1"))
    (forced,) = check_file(path)
    assert forced.verdict is Verdict.PROVED, forced.message


def test_the_search_takes_an_edge_that_avoids_the_goal(tmp_path):
    """From a, the invariant x <= 1 ends the mode at t = 1; there the run may jump to b
    (x >= 1) or, on the event hold, to `stuck`, which avoids b and is time-locked at
    x = 2: the counterexample goes a, stuck."""
    result = check(tmp_path, "property p on S: eventually A in b within 5;\n")
    assert result.verdict is Verdict.VIOLATED and result.witness["ends"] == "time-lock"
    run = [(s["mode"], s["from_s"]) for s in result.witness["run"]]
    assert run == [("(a, m)", 0.0), ("(stuck, m)", pytest.approx(1.0, abs=1e-9))]


def test_a_goal_every_run_reaches_but_no_clock_forces_is_unknown(tmp_path):
    """y falls at 1/s from [1, 2] while y >= 0; y <= 0 leads to b. Every run gets there by
    t = 2, but the bound y >= 0 is met at different times by different runs (not a clock
    row), which is where the proof's rule stops: unknown, not proved, and no
    counterexample (the simulated run enters b at t = 1.5)."""
    path = tmp_path / "fall.hhv"
    path.write_text(textwrap.dedent("""\
        automaton F {
          state y;
          mode fall { flow { der(y) = -1; } inv { y >= 0; } }
          mode b { flow { der(y) = 0; } }
          initial fall { y in box(1, 2); }
          edge fall -> b when y <= 0;
        }
        automaton Z { mode m { } initial m { } }
        system S = F || Z;
        property p on S: eventually F in b within 3;
        """))
    (result,) = check_file(path)
    assert result.verdict is Verdict.UNKNOWN
    assert "do not prove it" in result.message and "no clock row" in result.message


def test_the_mission_need_not_end(repo_root):
    """docs/examples/mission_findings.hhv: the mission may never start."""
    path = repo_root / "docs" / "examples" / "mission_findings.hhv"
    found = {r.property: r for r in check_file(path, import_root=repo_root)}
    result = found["mission_ends"]
    assert result.verdict is Verdict.VIOLATED
    assert [s["mode"] for s in result.witness["run"]] == ["(Start_s, Start_p, start)"]
    assert result.witness["time_s"] == 210.0


def test_every_kind_of_property_has_an_analysis():
    from hhv.check.runner import ANALYSES
    from hhv.model.property import PropertyKind

    assert set(ANALYSES) == set(PropertyKind)


def test_a_clock_that_forces_the_goal_proves_it(tmp_path):
    """From a, x <= 1 ends the visit at t = 1, where a -> b (x >= 1) is enabled from every
    state and a -> stuck (on hold) too: the goal {b, stuck} is entered by t = 1 on every
    run. Within 0.5 s it is not: some run is still in a."""
    result = check(tmp_path, "property p on S: eventually A in {b, stuck} within 2;\n")
    assert result.verdict is Verdict.PROVED and "every run enters it" in result.message
    result = check(tmp_path, "property p on S: eventually A in {b, stuck} within 0.5;\n")
    assert result.verdict is Verdict.VIOLATED and result.witness["ends"] == "horizon"


def test_a_strict_clock_bound_is_not_an_exit(tmp_path):
    """With x < 1 (strict) in a, the guard x >= 1 is never enabled while a run is in a:
    every run is blocked short of x = 1. That must not be proved."""
    path = tmp_path / "s.hhv"
    path.write_text(SPEC.replace("inv { x <= 1; }", "inv { x < 1; }") % {"initial": "a"}
                    + "property p on S: eventually A in {b, stuck} within 2;\n")
    (result,) = check_file(path)
    assert result.verdict is not Verdict.PROVED


CLIMB = """\
automaton C {
  state x;
  mode up { flow { der(x) = 1; } %(inv)s }
  initial up { x in box(0, 0.5); }
}
automaton Z { mode m { } initial m { } }
system S = C || Z;
"""


def test_a_region_every_run_enters(tmp_path):
    """x climbs at 1/s from [0, 0.5]: every run has x >= 2 by t = 2 (the sets lie in the
    region from then on): proved within 3 s. Within 1.5 s it is not: the run from the
    centre, 0.25, gets there at 1.75 s."""
    path = tmp_path / "c.hhv"
    path.write_text(CLIMB % {"inv": ""} + "property p on S: eventually C.x >= 2 within 3;\n"
                    "property q on S: eventually C.x >= 2 within 1.5;\n")
    found = {r.property: r for r in check_file(path)}
    assert found["p"].verdict is Verdict.PROVED
    assert found["q"].verdict is Verdict.VIOLATED
    assert found["q"].witness["ends"] == "horizon"


def test_a_region_behind_a_time_lock(tmp_path):
    """With x <= 1 and no edge, every run is time-locked at x = 1, short of x >= 2."""
    path = tmp_path / "c.hhv"
    path.write_text(CLIMB % {"inv": "inv { x <= 1; }"}
                    + "property p on S: eventually C.x >= 2 within 3;\n")
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED and result.witness["ends"] == "time-lock"
    assert result.witness["time_s"] == pytest.approx(0.75, abs=1e-9)


def test_eventually_is_never_proved_when_a_simulation_stays_out(tmp_path, planar):
    """Random stable planar systems with a disturbance, started in a small box, and a
    goal box around the origin: whenever a simulated run (random initial state, random
    piecewise-constant disturbance) stays out of the goal up to T, `eventually` is not
    proved. Both outcomes must occur among the draws."""
    rng = np.random.default_rng(5)
    proved = stayed_out = 0
    for trial in range(30):
        system = planar(rng, 0.3, lambda rng: rng.uniform(1, 2, size=2)
                        * rng.choice([-1, 1], size=2), 0.05, 0.1)
        r, T = rng.uniform(0.1, 0.5), rng.uniform(1.0, 6.0)
        path = tmp_path / f"e{trial}.hhv"
        path.write_text(system.spec() + f"""\
property home on S: eventually P.x.p > {-r:.6f} and P.x.p < {r:.6f}
    and P.x.q > {-r:.6f} and P.x.q < {r:.6f} within {T:.6f} [s]
    with {{ step = 0.01 [s]; }};
""")
        (result,) = check_file(path)
        entered = [bool(np.any(np.abs(y).max(axis=0) < r)) for y in system.runs(rng, T)]
        if not all(entered):
            stayed_out += 1
            assert result.verdict is not Verdict.PROVED, (trial, result.message)
        proved += result.verdict is Verdict.PROVED
    assert proved >= 5 and stayed_out >= 5, (proved, stayed_out)


def test_an_exit_that_needs_an_external_event_does_not_force_the_goal(tmp_path):
    """a ends at t = 1 and its only edge out needs go from the environment, which may
    never come: the run time-locked in a at t = 1 avoids b, so `eventually A in b` is
    not proved (found by an audit: it was, since the edge is enabled from every state)."""
    path = tmp_path / "external_exit.hhv"
    path.write_text("""\
automaton A {
  state t;
  input event g : {go};
  mode a { flow { der(t) = 1; } inv { t <= 1; } }
  mode b { flow { der(t) = 0; } }
  initial a { t in point(0); }
  edge a -> b on go when t >= 1;
}
automaton Z { mode z { } initial z { } }
system S = A || Z;
property ev on S: eventually A in b within 5;
""")
    (result,) = check_file(path)
    assert result.verdict is not Verdict.PROVED, result.message


ROTATION = """\
automaton A {
  state x;
  state y;
  mode m { flow { der(x) = y; der(y) = -x; } }
  initial m { x in point(0); y in point(1); }
}
automaton Z { mode z { } initial z { } }
system S = A || Z;
property inside on S: eventually A.x >= 0.999 within 3;
property touch on S: eventually A.x >= 1 within 3;
property beyond on S: eventually A.x >= 1.001 within 3;
"""


def test_a_short_visit_or_a_touch_of_the_goal_is_no_counterexample(tmp_path):
    """The only run is x = sin t: above 0.999 for 0.09 s around pi/2, shorter than the
    solver's steps (whose sign changes the goal's event looks for), and it touches
    x = 1 there. Neither is a run that stays out of the goal (both were `violated`);
    x >= 1.001 is never reached, and that run is a counterexample."""
    path = tmp_path / "rotation.hhv"
    path.write_text(ROTATION)
    inside, touch, beyond = check_file(path)
    assert inside.verdict is not Verdict.VIOLATED, inside.message
    assert touch.verdict is not Verdict.VIOLATED, touch.message
    assert beyond.verdict is Verdict.VIOLATED, beyond.message
    assert beyond.witness["ends"] == "horizon"


def test_a_counterexample_may_hold_the_disturbance_against_the_goal(tmp_path):
    """x' = 1 + w with w in [-0.5, 0.5] from x = 0: at the centre x reaches 5 at t = 5,
    held at w = -0.5 only at t = 10. So the goal is not reached by 6 or 9.5 s on every
    run, and is by 10.5 s. (Only the centre was tried: the first two were unknown; an
    audit of 2026-12-22.) The witness is checked from its disturbance alone."""
    path = tmp_path / "held.hhv"
    path.write_text(textwrap.dedent("""\
        automaton A {
          state x;
          input disturbance w in box(-0.5, 0.5);
          mode a0 { flow { der(x) = 1 + w; } }
          initial a0 { x in point(0); }
        }
        automaton B { mode n { } initial n { } }
        system S = A || B;
        property early on S: eventually A.x >= 5 within 6;
        property late on S: eventually A.x >= 5 within 9.5;
        property after on S: eventually A.x >= 5 within 10.5 with { horizon = 2; };
        """))
    found = {r.property: r for r in check_file(path)}
    for name, T in (("early", 6.0), ("late", 9.5)):
        result = found[name]
        assert result.verdict is Verdict.VIOLATED, result.message
        (segment,) = result.witness["disturbance"]
        w = 0.5 * segment["xi"][0]
        assert -0.5 <= w <= 0.5 and (1 + w) * T < 5
        assert result.witness["ends"] == "horizon"
    assert found["after"].verdict is Verdict.PROVED


def test_a_counterexample_may_start_with_a_chain_at_time_0(tmp_path):
    """B commands go at once, so A enters m0 at time 0 at x - 100, in [-40, -39]: x >= 50
    is never reached. The run starts from the centre of Init (x = 60.5, in pre) and
    names the chain. (Runs were searched only from modes no chain enters: unknown; an
    audit of 2026-12-22.)"""
    path = tmp_path / "chain.hhv"
    path.write_text(textwrap.dedent("""\
        automaton A {
          state x;
          input event cmd : {go};
          mode pre { flow { der(x) = 0; } }
          mode m0 { flow { der(x) = 0; } }
          initial pre { x in box(60, 61); }
          edge pre -> m0 on go reset { x := x - 100; };
        }
        automaton B {
          output event cmd : {go};
          mode n0 { output { cmd = go; } }
          initial n0 { }
        }
        system S = A || B;
        property high on S: eventually A.x >= 50 within 1 with { horizon = 2; };
        """))
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message
    chain = result.witness["initial_chain"]
    assert chain["from_state"] == [60.5] and result.witness["initial_state"] == [-39.5]
    assert chain["moves"] == [["A: pre -> m0 on go"]]


def test_a_counterexample_may_start_where_the_goal_is_furthest(tmp_path):
    """After the chain at time 0, x = x0 + 100 with x0 in [0, 1], cut by m's invariant
    x <= 100.5: x >= 100.7 is never reached. From the centre of Init the run starts on
    that invariant's bound (x = 100.5), where a forced jump may be due, so it was no
    counterexample (unknown; an audit of 2026-12-22). The run from x0 = 0, the point of
    Init furthest from the goal, is one."""
    path = tmp_path / "far.hhv"
    path.write_text(textwrap.dedent("""\
        automaton A {
          state x;
          input event cmd : {go};
          mode pre { flow { der(x) = 0; } }
          mode m { flow { der(x) = 0; } inv { x <= 100.5; } }
          initial pre { x in box(0, 1); }
          edge pre -> m on go reset { x := x + 100; };
        }
        automaton B {
          output event cmd : {go};
          mode n0 { output { cmd = go; } }
          initial n0 { }
        }
        system S = A || B;
        property high on S: eventually A.x >= 100.7 within 1 with { horizon = 2; };
        """))
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message
    assert "support point" in result.message
    assert result.witness["initial_chain"]["from_state"] == [0.0]
    assert result.witness["initial_state"] == [100.0]


NEAR_GUARD = """\
automaton P {
  state x;
  state y;
  state t;
  mode m1 { flow { der(x) = 0; der(y) = 0; der(t) = 1; } inv { t <= 1; } }
  mode goal { flow { der(x) = 0; der(y) = 0; der(t) = 1; } inv { y <= %(bound)s; } }
  initial m1 { x in point(%(x)s); y in point(0); t in point(0); }
  edge m1 -> goal when t >= 1 and x >= %(guard)s reset { y := x; };
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property reach_goal on S: eventually P in goal within 2 with { horizon = 2; step = 0.01; };
"""


@pytest.mark.parametrize("x, guard, bound", [
    ("0.9999999999995", "1", "10"),                  # the guard misses by 5e-13
    ("1000000000000.5", "0", "1000000000000"),       # the target's invariant by 0.5
    ("1.5", "1", "10")])                             # both hold: the goal is reached
def test_an_edge_enabled_within_rounding_is_not_enabled(tmp_path, x, guard, bound):
    """m1 ends at t = 1 (its clock invariant), where the edge to the goal needs x >= guard
    and, after y := x, the goal's invariant y <= bound. x is constant: where it misses the
    guard by 5e-13, or the invariant by 0.5 at 1e12, the run is time-locked at t = 1 and
    never reaches the goal, so `eventually` is false. The edge was taken as enabled
    within a slack of 1e-12 relative to the bound, meant for the clock row t >= 1 that
    the visit's end meets at its bound, and the property was proved (an audit of
    2026-12-22). Only rows that move with the clock get that slack now."""
    path = tmp_path / "near.hhv"
    path.write_text(NEAR_GUARD % {"x": x, "guard": guard, "bound": bound})
    (result,) = check_file(path)
    if x == "1.5":
        assert result.verdict is Verdict.PROVED, result.message
    else:
        assert result.verdict is not Verdict.PROVED, result.message
