"""Discrete properties on the untimed product: verdicts only where the abstraction is
sound, witnesses that replay, and no false `proved` when timing decides."""

import textwrap

import numpy as np
import pytest

from hhv.check.runner import check_file
from hhv.check.verdict import Verdict
from hhv.errors import Code, SpecError
from hhv.lang.loader import load

# A clock x runs in `a`; `b` is entered by an external event, `c` only when x >= 5, and
# `d` (a dead end) by an event from `b`. Init: x = 0.
SYSTEM = """\
automaton M {
  state x;
  input event e : {go, jump, stuck};
  mode a { flow { der(x) = 1; } %(a_inv)s }
  mode b { flow { der(x) = 0; } edge_b_placeholder }
  mode c { flow { der(x) = 0; } }
  mode d { flow { der(x) = 0; } }
  initial a { x in point(0); }
  edge a -> b on go;
  edge b -> a on go;
  edge a -> c when x >= 5;
  edge b -> d on stuck;
}
automaton N {
  input event v : {a, b, c, d};
  mode n1 { }
  mode n2 { }
  initial n1 { }
  edge n1 -> n2 on {c};
}
system S = M || N {
  connect M.v_M -> N.v;
}
"""


def results(tmp_path, properties: str, a_inv: str = "", edges: str = ""):
    text = SYSTEM.replace("edge_b_placeholder", "") % {"a_inv": a_inv}
    text = text.replace("  edge a -> b on go;\n", "  edge a -> b on go;\n" + edges)
    # M sends its mode to N
    text = text.replace("  input event e : {go, jump, stuck};",
                        "  input event e : {go, jump, stuck};\n  output event v_M = mode;")
    path = tmp_path / "s.hhv"
    path.write_text(text + textwrap.dedent(properties))
    return {r.property: r for r in check_file(path)}


def test_existential_witness_at_time_zero_is_proved_and_replays(tmp_path):
    found = results(tmp_path, "property reach_b on S: ctl EF M in b;\n")["reach_b"]
    assert found.verdict is Verdict.PROVED and "untimed abstraction" in found.message
    witness = found.witness
    assert witness["kind"] == "zero-time run"
    assert witness["initial_values"]["M.x"] == [0.0]
    steps = witness["steps"]
    assert [(s["from"]["M"], s["to"]["M"]) for s in steps] == [("a", "b")]
    assert all(s["time_s"] == 0.0 for s in steps) and steps[0]["events"] == ["go"]


def test_a_witness_that_needs_time_is_a_simulated_run(tmp_path):
    # c needs x >= 5, and x = 0 at time 0: no zero-time run, but the clock gets there
    found = results(tmp_path, "property reach_c on S: ctl EF M in c;\n")["reach_c"]
    assert found.verdict is Verdict.PROVED and "simulated" in found.method
    witness = found.witness
    assert witness["kind"] == "simulated run"
    assert [s["mode"] for s in witness["run"]] == ["(a, n1)", "(c, n2)"]
    assert witness["run"][1]["from_s"] == pytest.approx(5.0, abs=1e-9)
    # the universal dual has the same run as its counterexample
    found = results(tmp_path, "property never_c on S: ctl AG not M in c;\n")["never_c"]
    assert found.verdict is Verdict.VIOLATED
    assert found.witness["run"][1]["from_s"] == pytest.approx(5.0, abs=1e-9)


TIMED = """\
automaton T {
  state x;
  state y;
  state n;
  mode a { flow { der(x) = 1; der(y) = 2; der(n) = 0; } inv { y <= 1; } }
  mode b { flow { der(x) = 1; der(y) = 0; der(n) = 0; } inv { x <= 1; } }
  mode c { flow { der(x) = 0; der(y) = 0; der(n) = 0; } }
  initial a { x in point(0); y in point(0); n in point(0); }
  edge a -> c when x >= 1;
  edge a -> b when y >= 1 reset { x := 0; };
  edge b -> b when x >= 1 reset { x := 0; n := n + 1; };
  edge b -> c when n >= 3;
}
"""


SMALL = "automaton T2 { mode m { } initial m { } }\nsystem S = T || T2;\n"


def test_a_path_that_no_run_takes_stays_unknown(tmp_path):
    """a -> c needs x >= 1, but the invariant y <= 1 ends a at t = 0.5 with x = 0.5: the
    untimed path a -> c (the shortest) exists, no run takes it, and it must not be
    proved. (c is reached through b, which the search does not try: unknown.) The path
    to b is a run, with the jump at t = 0.5."""
    path = tmp_path / "t.hhv"
    path.write_text(TIMED + SMALL + "property direct on S: ctl EF T in c;\n"
                    "property to_b on S: ctl E[ not T in c U T in b ];\n")
    found = {r.property: r for r in check_file(path)}
    assert found["direct"].verdict is Verdict.UNKNOWN
    assert "only timing can tell" in found["direct"].message
    assert found["to_b"].verdict is Verdict.PROVED
    assert [s["from_s"] for s in found["to_b"].witness["run"]] == pytest.approx([0.0, 0.5])


def test_a_self_loop_carries_the_run_where_the_invariant_ends(tmp_path):
    """b's invariant x <= 1 ends each pass; the loop b -> b (x := 0, n := n + 1) is taken
    there, three times, before b -> c (n >= 3): the zigzag's legs, in small."""
    path = tmp_path / "t.hhv"
    path.write_text(TIMED.replace("edge a -> c when x >= 1;\n", "") + SMALL +
                    "property reach_c on S: ctl EF T in c;\n")
    (found,) = check_file(path)
    assert found.verdict is Verdict.PROVED
    run = found.witness["run"]
    assert [s["mode"] for s in run] == ["(a, m)"] + ["(b, m)"] * 4 + ["(c, m)"]
    assert [s["from_s"] for s in run] == pytest.approx([0, 0.5, 1.5, 2.5, 3.5, 3.5])


def test_a_guard_that_holds_at_one_instant_is_taken_there(tmp_path):
    """x >= 1 and y <= 1 with x = y = t holds at t = 1 only: the largest excess of the two
    rows, |1 - t|, touches 0 there without crossing it, so the run's event must wait
    for the row that fails (x >= 1) and check the other at its instant (the mission's
    last zigzag leg ends as its task does)."""
    path = tmp_path / "t.hhv"
    path.write_text("""\
automaton T {
  state x;
  state y;
  mode a { flow { der(x) = 1; der(y) = 1; } }
  mode c { flow { der(x) = 0; der(y) = 0; } }
  initial a { x in point(0); y in point(0); }
  edge a -> c when x >= 1 and y <= 1;
}
""" + SMALL + "property reach_c on S: ctl EF T in c;\n")
    (found,) = check_file(path)
    assert found.verdict is Verdict.PROVED, found.message
    assert [s["from_s"] for s in found.witness["run"]] == pytest.approx([0.0, 1.0])


def test_unreachable_in_the_abstraction_is_violated(tmp_path):
    # the invariant x <= 1 of a makes a -> c (x >= 5) empty: c cannot be reached at all
    found = results(tmp_path, "property reach_c on S: ctl EF M in c;\n",
                    a_inv="inv { x <= 1; }")["reach_c"]
    assert found.verdict is Verdict.VIOLATED
    assert "exhaustive" in found.message


def test_universal_property_proved_and_refuted(tmp_path):
    found = results(tmp_path, """\
        property never_n2 on S: ctl AG not N in n2;
        property safe on S: ctl AG not M in d;
        property order on S: ctl not E[ not M in b U M in d ];
        """)
    # N moves to n2 only when M is in c, which needs x >= 5: no zero-time run, but a
    # simulated one (the clock reaches 5) is the counterexample
    assert found["never_n2"].verdict is Verdict.VIOLATED
    last = found["never_n2"].witness["run"][-1]
    assert last["mode"] == "(c, n2)" and last["from_s"] == pytest.approx(5.0)
    # d is reached at time 0 by go, stuck: a replayable counterexample
    assert found["safe"].verdict is Verdict.VIOLATED
    assert [s["to"]["M"] for s in found["safe"].witness["steps"]] == ["b", "d"]
    # d is only entered from b: proved on every path
    assert found["order"].verdict is Verdict.PROVED


def test_mixed_quantifiers_are_unknown(tmp_path):
    found = results(tmp_path, "property mixed on S: ctl AG EF M in a;\n")["mixed"]
    assert found.verdict is Verdict.UNKNOWN and "mixes" in found.message


def test_liveness_that_needs_time_is_unknown(tmp_path):
    # the abstraction may stay in a forever (time passes there)
    found = results(tmp_path, "property leaves on S: ctl AF M in b;\n")["leaves"]
    assert found.verdict is Verdict.UNKNOWN


def test_deadlock_found_with_a_replayable_witness(tmp_path):
    found = results(tmp_path, """\
        property dl on S: deadlock_free;
        property dl_except on S: deadlock_free except M in {c, d};
        """)
    assert found["dl"].verdict is Verdict.VIOLATED
    assert found["dl"].witness["steps"][-1]["to"]["M"] in ("d",)
    # without d and c, every mode has an event edge (b -> a on go, a -> b on go)
    assert found["dl_except"].verdict is Verdict.PROVED


def test_a_deadlock_that_needs_time_is_reached_by_a_simulated_run(tmp_path):
    """Only c (x >= 5) is a dead end outside the exception: no zero-time run reaches it,
    the clock does, at t = 5."""
    found = results(tmp_path, "property dl on S: deadlock_free except M in d;\n")["dl"]
    assert found.verdict is Verdict.VIOLATED and "simulated" in found.method
    last = found.witness["run"][-1]
    assert last["mode"] == "(c, n2)" and last["from_s"] == pytest.approx(5.0)


def test_entering_by_the_edge_that_lacks_the_event(tmp_path):
    """a -> b on go (the required event) and a -> b on jump once x >= 5: the violation
    is the second edge, at t = 5, not the first one at time 0, which carries go."""
    found = results(tmp_path, "property b_on_go on S: entering M in b requires go;\n",
                    edges="  edge a -> b on jump when x >= 5;\n")["b_on_go"]
    assert found.verdict is Verdict.VIOLATED and "simulated" in found.method
    assert found.witness["run"][-1]["from_s"] == pytest.approx(5.0)


def test_entering_requires(tmp_path):
    found = results(tmp_path, """\
        property d_on_stuck on S: entering M in d requires stuck;
        property b_on_jump on S: entering M in b requires {jump};
        """)
    assert found["d_on_stuck"].verdict is Verdict.PROVED
    assert found["b_on_jump"].verdict is Verdict.VIOLATED
    assert found["b_on_jump"].witness["steps"][0]["events"] == ["go"]


def test_case_study_properties(mission, formation, specs_dir):
    verdicts = {r.property: r for r in check_file(specs_dir / "mission.hhv")}
    assert verdicts["emergency_only_on_fault"].verdict is Verdict.PROVED
    assert verdicts["emergency_reachable"].verdict is Verdict.PROVED
    steps = verdicts["emergency_reachable"].witness["steps"]
    assert "Fault" in steps[0]["events"] and steps[-1]["to"]["MissionSupervisor"] == \
        "Emergency_s"
    values = verdicts["emergency_reachable"].witness["initial_values"]
    assert np.allclose(values["Regulation.x_in"], 0) and values["MissionSupervisor.ts"] == [0]
    assert verdicts["task_order"].verdict is Verdict.PROVED
    # the nominal mission (no wind) is the witness: Hover3 at 16 + 15 + 60 + 35 + 42 + 20
    # + 16 s, the zigzag's six legs each a visit
    reached = verdicts["tasks_reachable"]
    assert reached.verdict is Verdict.PROVED
    entries = [(s["mode"], s["from_s"]) for s in reached.witness["run"]]
    assert entries[-1][0].startswith("(Hover3_s") and entries[-1][1] == pytest.approx(204)
    assert sum(m.startswith("(PathZ_s") for m, _t in entries) == 6
    assert verdicts["no_deadlock"].verdict is Verdict.PROVED
    verdicts = {r.property: r for r in check_file(specs_dir / "formation.hhv")}
    assert verdicts["consistent"].verdict is Verdict.PROVED
    assert verdicts["no_deadlock"].verdict is Verdict.PROVED
    for result in verdicts.values():
        assert result.method != "" and result.message


PASSING = """\
automaton A {
  state x;
  input event b : {n1, n2};
  output event a = mode;
  mode m1 { flow { der(x) = 0; } }
  mode m2 { flow { der(x) = 0; } }
  mode m3 { flow { der(x) = 0; } }
  initial m1 { x in point(0); }
  edge m1 -> m2 when x <= 1;
  edge m2 -> m3 on n2;
}
automaton B {
  input event a : {m1, m2, m3};
  output event b = mode;
  mode n1 { }
  mode n2 { }
  initial n1 { }
  edge n1 -> n2 on m2;
}
system S = A || B;
property ag on S: ctl AG not A in m2;
property ef on S: ctl EF A in m2;
property ag_stable on S: ctl AG not (A in m3 and B in n1);
"""


def test_a_mode_passed_through_at_an_instant_is_named_where_the_readings_differ(tmp_path):
    """A is in m2 only for an instant, while B reacts and A reacts to B. The verdicts are
    about the modes where time passes (AG not m2 proved, EF m2 violated); UPPAAL counts
    the instant as a state (a committed location), and the message says that its
    reading gives the other verdict, with the path through (m2, n1). Where both
    readings agree, nothing is added."""
    path = tmp_path / "passing.hhv"
    path.write_text(PASSING)
    found = {r.property: r for r in check_file(path)}
    assert found["ag"].verdict is Verdict.PROVED
    assert "not at every instant" in found["ag"].message
    assert "(m2, n1, at once)" in found["ag"].message
    assert found["ef"].verdict is Verdict.VIOLATED
    assert "count as states (by (m1, n1) -> (m2, n1, at once))" in found["ef"].message
    assert found["ag_stable"].verdict is Verdict.PROVED
    assert "instant" not in found["ag_stable"].message


TWO_STARTS = """\
automaton A {
  state x;
  input event ext : {go};
  mode a0 { flow { der(x) = 0; } }
  mode a1 { flow { der(x) = 0; } }
  mode a2 { flow { der(x) = 0; } }
  initial a0 { x in box(0, 1); }
  initial a1 { x in point(0); }
  edge a0 -> a1 on go when x <= 0.1;
  edge a0 -> a2 on go when x >= 0.9;
}
automaton B { mode n { } initial n { } }
system S = A || B;
property reach_a2 on S: ctl EF A in a2;
property start_a1 on S: ctl EF A in a1;
property both on S: ctl EF A in a2 and EF A in a1;
property one_only on S: ctl AG not A in a2 or AG not A in a1;
"""


def test_an_existential_formula_needs_one_initial_state_not_every_one(tmp_path):
    """Two initial modes: a2 is reached only from a0 (on go, with x >= 0.9), a1 is one
    of them. EF a2 and EF a1 hold (UPPAAL's E<>: some run from some initial state);
    they were violated because one initial mode failed. A conjunction needs one state
    from which each part holds: from x in [0, 1], constant, no state reaches both a1 and
    a2, so the two zero-time runs (from x = 0 and x = 1) prove nothing (it was proved),
    and are no counterexample to its dual from a0. (Audits of 2026-12-22.)"""
    path = tmp_path / "starts.hhv"
    path.write_text(TWO_STARTS)
    found = {r.property: r for r in check_file(path)}
    assert found["reach_a2"].verdict is Verdict.PROVED, found["reach_a2"].message
    assert found["start_a1"].verdict is Verdict.PROVED, found["start_a1"].message
    assert found["both"].verdict is not Verdict.PROVED, found["both"].message
    assert "different initial states" in found["both"].message
    assert found["one_only"].verdict is not Verdict.VIOLATED, found["one_only"].message


def test_a_chain_at_time_0_that_enters_on_the_required_event_keeps_entering(tmp_path):
    """B commands go at once and A's step into m0 is taken on it: m0 is entered on go,
    and the run starts in pre, outside it (it was violated: 'starts in (m0, n0)')."""
    path = tmp_path / "enter.hhv"
    path.write_text("""\
automaton A {
  input event cmd : {go};
  mode pre { }
  mode m0 { }
  initial pre { }
  edge pre -> m0 on go;
}
automaton B {
  output event cmd : {go};
  mode n0 { output { cmd = go; } }
  initial n0 { }
}
system S = A || B;
property on_go on S: entering A in m0 requires go;
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.PROVED, result.message


@pytest.mark.parametrize("text, code", [
    ("property p on S: ctl EF M.x >= 1;\n", Code.BAD_TEMPORAL),
    ("property p on S: entering M in b requires {nope};\n", Code.UNKNOWN_EVENT),
    ("property p on S: ctl EF M in q;\n", Code.UNKNOWN_MODE),
])
def test_bad_discrete_properties(tmp_path, text, code):
    with pytest.raises(SpecError) as info:
        path = tmp_path / "s.hhv"
        base = SYSTEM.replace("edge_b_placeholder", "") % {"a_inv": ""}
        base = base.replace("  input event e : {go, jump, stuck};",
                            "  input event e : {go, jump, stuck};\n  output event v_M = mode;")
        path.write_text(base + text)
        load(path)
    assert info.value.diagnostics[0].code is code


# Found by an audit of the discrete properties: each was proved.
EXTERNAL_AND_CONNECTED = """\
automaton A {
  input event g : {go};
  input event c : {x};
  mode a1 { }
  mode a2 { }
  initial a1 { }
  edge a1 -> a2 on go when c == x;
}
automaton B {
  output event c : {x};
  mode b1 { output { c = x; } }
  initial b1 { }
}
system S = A || B;
property p1 on S: ctl AG A in a2;
property p2 on S: ctl AG not A in a1;
"""

TIME_LOCK = """\
automaton A {
  input event g : {go};
  output event e : {s, t};
  mode a1 { output { e = s; } }
  mode a2 { output { e = t; } }
  initial a1 { }
  edge a1 -> a2 on go;
}
automaton B {
  state x;
  input event e : {s, t};
  mode b1 { flow { der(x) = 0; } inv { x >= 0; } }
  mode b2 { flow { der(x) = 0; } inv { x <= -1; } }
  initial b1 { x in point(0); }
  edge b1 -> b2 on t;
}
system S = A || B;
property never_a2 on S: ctl AG not A in a2;
property low on S: always B.x <= 1 with { horizon = 2; };
"""

ZERO_TIME_CYCLE = """\
automaton A {
  output event e : {k};
  mode a1 { output { e = k; } }
  initial a1 { }
}
automaton B {
  input event e : {k};
  mode b1 { }
  mode b2 { }
  initial b1 { }
  edge b1 -> b2 on k;
  edge b2 -> b1 on k;
}
system S = A || B;
property p1 on S: ctl AG not A in a1;
property p2 on S: ctl A in a1 and not A in a1;
property p3 on S: entering A in a1 requires k;
"""


def test_an_edge_that_needs_an_external_event_is_not_forced(tmp_path):
    """A's edge needs go from the environment as well as B's x: it is spontaneous, and
    the run where go never comes stays in a1."""
    path = tmp_path / "external.hhv"
    path.write_text(EXTERNAL_AND_CONNECTED)
    for result in check_file(path):
        assert result.verdict is Verdict.VIOLATED, (result.property, result.message)


@pytest.mark.parametrize("spec", [TIME_LOCK, ZERO_TIME_CYCLE], ids=["time-lock", "zeno"])
def test_runs_that_end_where_time_cannot_pass_are_not_left_out(tmp_path, spec):
    """After go, B's urgent edge leads only to an empty invariant: the run is
    time-locked in (a2, b1), which the collapsed product has no mode for; B's urgent
    edges on A's constant output loop at time 0 for ever, and the collapsed product
    is empty. Nothing is proved (universal properties were proved vacuously; `low`
    holds, but the sets do not cover the time-locked run either, so it is unknown)."""
    path = tmp_path / "dead_end.hhv"
    path.write_text(spec)
    for result in check_file(path):
        assert result.verdict is Verdict.UNKNOWN, (result.property, result.message)
        assert "time cannot pass" in result.message


def test_a_condition_on_a_connected_input_in_an_invariant_is_kept(tmp_path):
    """b2's invariant needs e = x, and A sends y for ever: b2 cannot be entered, so
    `EF B in b2` is not proved by a run that enters it, and B, stuck in b1, deadlocks
    (found by an audit: the condition was left out of every decision)."""
    path = tmp_path / "discrete_invariant.hhv"
    path.write_text("""\
automaton A { output event e : {x, y}; mode a1 { output { e = y; } } initial a1 { } }
automaton B {
  input event e : {x, y};
  input event go : {go};
  mode b1 { }
  mode b2 { inv { e == x; } }
  initial b1 { }
  edge b1 -> b2 on go;
  edge b2 -> b1 on go;
}
system S = A || B;
property reach_b2 on S: ctl EF B in b2;
property dl on S: deadlock_free;
""")
    results = {r.property.split(".")[-1]: r for r in check_file(path)}
    assert results["reach_b2"].verdict is Verdict.VIOLATED, results["reach_b2"].message
    assert results["dl"].verdict is Verdict.VIOLATED, results["dl"].message


def test_a_system_with_no_run_proves_nothing(tmp_path):
    """Init (x = 5) lies outside the invariant x <= 1: the system has no run, and every
    property would hold vacuously; each is unknown and says so (an existential one
    raised an internal error)."""
    path = tmp_path / "no_run.hhv"
    path.write_text("""\
automaton A {
  state x;
  mode a { flow { der(x) = 0; } inv { x <= 1; } }
  initial a { x in point(5); }
}
automaton Z { mode z { } initial z { } }
system S = A || Z;
property ef on S: ctl EF A in a;
property ag on S: ctl AG A in a;
property dl on S: deadlock_free;
property low on S: always A.x <= 0 with { horizon = 1; };
property ev on S: eventually A.x <= 0 within 1;
""")
    for result in check_file(path):
        assert result.verdict is Verdict.UNKNOWN, (result.property, result.message)
        assert "no run" in result.message, result.message


@pytest.mark.parametrize("spec", [
    # the environment may take the edge on go
    """\
automaton Sup {
  input event ext : {go, fault};
  mode Idle { }
  mode Safe { }
  initial Idle { }
  edge Idle -> Safe on {go, fault};
}
automaton C { mode c1 { } initial c1 { } }
system S = Sup || C;
property p on S: entering Sup in Safe requires fault;
""",
    # Safe is entered on go; fault is Act's reaction, later in the chain of the instant
    """\
automaton Sup {
  input event ext : {go};
  output event cmd : {fault, none};
  mode Idle { output { cmd = none; } }
  mode Safe { output { cmd = fault; } }
  initial Idle { }
  edge Idle -> Safe on go;
}
automaton Act {
  input event cmd : {fault, none};
  mode off { }
  mode on_ { }
  initial off { }
  edge off -> on_ on fault;
}
system S = Sup || Act;
property p on S: entering Sup in Safe requires fault;
"""], ids=["set trigger", "later in the chain"])
def test_entering_requires_the_event_on_the_step_that_enters(tmp_path, spec):
    """Found by an audit: both were proved, the event counted when it was one of the
    trigger's values, or anywhere in the chain of edges of the instant."""
    path = tmp_path / "entering.hhv"
    path.write_text(spec)
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message


def test_an_edge_that_needs_two_values_of_one_external_port_is_never_taken(tmp_path):
    """`on go when p == stop` on the one port p: it holds one value at a time, so b2 is
    not reachable (found by an audit: EF was proved by a zero-time run that sent both)."""
    path = tmp_path / "two_values.hhv"
    path.write_text("""\
automaton B {
  input event p : {go, stop};
  mode b1 { }
  mode b2 { }
  initial b1 { }
  edge b1 -> b2 on go when p == stop;
}
automaton C { mode c1 { } initial c1 { } }
system S = B || C;
property reach_b2 on S: ctl EF B in b2;
""")
    (result,) = check_file(path)
    assert result.verdict is Verdict.VIOLATED, result.message


# D sends k for ever: A's edges on k are urgent.
LEADER = """\
automaton D {
  output event o : {k};
  mode d { output { o = k; } }
  initial d { }
}
"""


def test_a_time_lock_at_time_0_that_depends_on_the_state_is_not_left_out(tmp_path):
    """(d, a) is transient: A's urgent edge reacts to D's k at once, but b's invariant
    (s <= 0) fails for s = 2, so the run is time-locked in (d, a) at time 0. Nothing is
    proved (found by an audit: AG, deadlock freedom and `always A.s < 1` were)."""
    path = tmp_path / "state_time_lock.hhv"
    path.write_text(LEADER + """\
automaton A {
  state s;
  input event i : {k};
  mode a { flow { der(s) = 0; } }
  mode b { flow { der(s) = 0; } inv { s <= 0; } }
  initial a { s in box(0, 2); }
  edge a -> b on k;
}
system S = D || A { connect D.o -> A.i; }
property ag on S: ctl AG A in b;
property dl on S: deadlock_free except A in b;
property low on S: always A.s < 1 with { horizon = 1; };
""")
    for result in check_file(path):
        assert result.verdict is Verdict.UNKNOWN, (result.property, result.message)


def test_a_simulated_witness_keeps_the_invariants_of_the_modes_on_the_way(tmp_path):
    """From s = 2, a -> b needs s >= 0, but b's invariant s <= 1 fails: the run cannot
    enter b, so neither c. A simulated witness once went (d, a) -> (d, c) at time 0
    through b; now nothing is violated or proved."""
    path = tmp_path / "via_invariant.hhv"
    path.write_text(LEADER + """\
automaton A {
  state s;
  input event i : {k};
  mode a { flow { der(s) = 0; } }
  mode b { flow { der(s) = 0; } inv { s <= 1; } }
  mode c { flow { der(s) = 0; } }
  initial a { s in point(2); }
  edge a -> b on k when s >= 0;
  edge b -> c on k;
}
system S = D || A { connect D.o -> A.i; }
property ag on S: ctl AG not A in c;
property ef on S: ctl EF A in c;
""")
    results = {r.property.split(".")[-1]: r for r in check_file(path)}
    assert results["ag"].verdict is not Verdict.VIOLATED, results["ag"].message
    assert results["ef"].verdict is not Verdict.PROVED, results["ef"].message


# From w, the external go leads to the transient a, where A reacts to D's k at once; b's
# invariant s <= BOUND decides whether every state that arrives can get out.
LATER_LOCK = LEADER + """\
automaton A {
  state s;
  input event i : {k};
  input event e : {go, stop};
  mode w { flow { der(s) = 0; } }
  mode a { flow { der(s) = 0; } }
  mode b { flow { der(s) = 0; } inv { s <= BOUND; } }
  mode c { flow { der(s) = 0; } }
  initial w { s in box(0, 2); }
  edge w -> a on go;
  edge w -> c on stop;
  edge a -> b on k;
  REENTRY
}
system S = D || A { connect D.o -> A.i; }
property dl on S: deadlock_free except A in b or A in c;
"""


def _later_lock(tmp_path, bound: str, reentry: str = "", more: str = ""):
    path = tmp_path / "later_lock.hhv"
    path.write_text(LATER_LOCK.replace("BOUND", bound).replace("REENTRY", reentry) + more)
    result, *others = check_file(path)
    return (result, *others) if more else result


def test_a_time_lock_later_in_a_run_that_depends_on_the_state_is_not_left_out(tmp_path):
    """After go from s in (0, 2], b's invariant s <= 0 fails: the run is time-locked in
    (d, a). Deadlock freedom was proved (the collapsed edge simply is not taken there,
    and w -> c is always enabled); now it is unknown, with the reason."""
    result = _later_lock(tmp_path, "0")
    assert result.verdict is Verdict.UNKNOWN, result.message
    assert "possible time-lock in (d, a) after (d, w) -> (d, a)" in result.message


def test_a_later_chain_is_checked_on_init_where_nothing_moves_before_it(tmp_path):
    """b's invariant s <= 2 holds for every s of Init, and s keeps its initial value in
    w, which is entered only at the start: the chain is enabled, deadlock freedom is
    proved. With an edge back into w, its states are bounded by its invariant only
    (none here): the check cannot tell, and says so."""
    assert _later_lock(tmp_path, "2").verdict is Verdict.PROVED
    result = _later_lock(tmp_path, "2", "edge c -> w on go;")
    assert result.verdict is Verdict.UNKNOWN, result.message
    assert "bounded by its invariant only" in result.message


def test_a_dead_end_leaves_verdicts_with_a_witness_standing(tmp_path):
    """With the possible time-lock in (d, a): s = 2 at time 0 breaks `never A.s > 1.5`,
    and the witness replays it; c is reachable by stop, and the witness run shows it.
    `EF A in a` fails on the collapsed product (a is transient), but a time-locked run
    ends in a: with no witness either way, that refutation is unknown."""
    _dl, never, ef, efa = _later_lock(tmp_path, "0", more="""\
property high on S: never A.s > 1.5 with { horizon = 1; };
property reach_c on S: ctl EF A in c;
property reach_a on S: ctl EF A in a;
""")
    assert never.verdict is Verdict.VIOLATED and never.witness is not None, never.message
    assert ef.verdict is Verdict.PROVED and ef.witness is not None, ef.message
    assert efa.verdict is Verdict.UNKNOWN, efa.message
    assert "on it the analysis found: violated" in efa.message


TWO_CHAINS = LEADER + """\
automaton A {
  state s;
  input event i : {k};
  input event e : {go, stop};
  mode w { flow { der(s) = 0; } }
  mode a { flow { der(s) = 0; } }
  mode b { flow { der(s) = 0; } inv { s LOW_OP 1; } }
  mode b2 { flow { der(s) = 0; } inv { s HIGH_OP HIGH; } }
  mode c { flow { der(s) = 0; } }
  initial w { s in box(0, 2); }
  edge w -> a on go;
  edge w -> c on stop;
  edge a -> b on k;
  edge a -> b2 on k;
  REENTRY
}
system S = D || A { connect D.o -> A.i; }
property dl on S: deadlock_free except A in b or A in b2 or A in c;
"""


@pytest.mark.parametrize("low_op, high_op, high, reentry, covered", [
    ("<=", ">=", "1", "", True),        # s <= 1 or s >= 1: every s of Init
    ("<=", ">", "1", "", True),         # s <= 1 or s > 1
    ("<", ">", "1", "", False),         # s = 1 enables neither
    ("<=", ">=", "1.5", "", False),     # s in (1, 1.5) enables neither
    ("<=", ">=", "1", "edge c -> w on go;", True),   # on w's invariant (none): all s
    ("<=", ">=", "1.5", "edge c -> w on go;", False),
])
def test_two_chains_that_each_cover_part_of_the_states_count_together(
        tmp_path, low_op, high_op, high, reentry, covered):
    """From a, the chain into b needs s below 1 and the one into b2 s above HIGH; when
    every state that go brings (s in Init, or any s once w is entered again) enables
    one of them, no run is time-locked in a and deadlock freedom is proved. It was
    unknown: the check asked for one chain enabled at every state. Where a state
    enables neither (s = 1 with both rows strict, or s between 1 and 1.5), it stays
    unknown."""
    path = tmp_path / "two_chains.hhv"
    path.write_text(TWO_CHAINS.replace("LOW_OP", low_op).replace("HIGH_OP", high_op)
                    .replace("HIGH;", high + ";").replace("REENTRY", reentry))
    (result,) = check_file(path)
    if covered:
        assert result.verdict is Verdict.PROVED, result.message
    else:
        assert result.verdict is Verdict.UNKNOWN, result.message
        assert "possible time-lock in (d, a) after (d, w) -> (d, a)" in result.message


@pytest.mark.parametrize("high, covered", [("1", True), ("1.5", False)])
def test_two_chains_at_time_0_count_together(tmp_path, high, covered):
    """The initial mode a is transient (D sends k at once); from s <= 1 the run goes on
    into b, from s >= HIGH into b2. With HIGH = 1 each initial state has its chain and
    deadlock freedom is proved (it was unknown: one chain had to hold on all of
    Init); with 1.5 the states in (1, 1.5) are time-locked at time 0."""
    spec = TWO_CHAINS.replace("initial w {", "initial a {").replace(
        "LOW_OP", "<=").replace("HIGH_OP", ">=").replace("HIGH;", high + ";").replace(
        "REENTRY", "")
    path = tmp_path / f"two_chains_at_0_{high}.hhv"
    path.write_text(spec)
    (result,) = check_file(path)
    if covered:
        assert result.verdict is Verdict.PROVED, result.message
    else:
        assert result.verdict is Verdict.UNKNOWN, result.message
        assert "possible time-lock at time 0 in (d, a)" in result.message


def test_two_edges_that_each_cover_part_of_init_count_together(tmp_path):
    """A start mode where nothing moves and nothing enters: its states are Init's, and
    deadlock freedom needs an enabled edge at each of them. s <= 1 enables one edge,
    s >= 1 the other; together they cover Init [0, 2] (the check took one edge at a
    time, and could not prove it). With s >= 1.5, s in (1, 1.5) has none: the run
    there is a deadlock."""
    spec = LEADER + """\
automaton A {
  state s;
  mode w { flow { der(s) = 0; } }
  mode b { flow { der(s) = 0; } }
  mode c { flow { der(s) = 0; } }
  initial w { s in box(0, 2); }
  edge w -> b when s <= 1;
  edge w -> c when s >= HIGH;
}
system S = D || A;
property dl on S: deadlock_free except A in b or A in c;
"""
    for high, verdicts in (("1", {Verdict.PROVED}),
                           ("1.5", {Verdict.VIOLATED, Verdict.UNKNOWN})):
        path = tmp_path / f"two_edges_{high}.hhv"
        path.write_text(spec.replace("HIGH", high))
        (result,) = check_file(path)
        assert result.verdict in verdicts, (high, result.message)


def test_a_domain_atom_that_gives_no_row_only_enlarges_it(tmp_path):
    """An unrelated component's ellipsoidal disturbance bound gives no LP row; the later
    chain is still checked, on a larger domain, and deadlock freedom is proved (it was
    unknown: an audit of 2026-12-17)."""
    path = tmp_path / "ellipsoid.hhv"
    path.write_text(LATER_LOCK.replace("BOUND", "2").replace("REENTRY", "").replace(
        "system S = D || A {", """\
automaton N {
  state z (z1, z2);
  input disturbance q (q1, q2) in ellipsoid([0; 0], eye(2));
  mode n { flow { der(z) = -1 * z + q; } }
  initial n { z in point([0; 0]); }
}
system S = D || A || N {"""))
    (result,) = check_file(path)
    assert result.verdict is Verdict.PROVED, result.message


PASS_THROUGH = """\
automaton Sup {
  input event ext : {go};
  output event cmd : {run};
  mode Idle { }
  mode Busy { output { cmd = run; } }
  initial Idle { }
  edge Idle -> Busy on go;
}
automaton Act {
  input event cmd : {run};
  mode off { }
  mode g { }
  mode on_ { }
  initial off { }
  edge off -> g on run;
  edge g -> on_ on run;
}
system S = Sup || Act;
property on_go on S: entering Act in g requires go;
property on_run on S: entering Act in g requires run;
"""


def test_a_chain_that_passes_through_the_modes_enters_them(tmp_path):
    """Act enters g on run and leaves it at once (g -> on_ is urgent): the collapsed edge
    ends in on_, but its chain enters g on run, not on go (`requires go` was proved:
    an audit of 2026-12-22). A system that starts in such a transient g starts in it."""
    path = tmp_path / "through.hhv"
    path.write_text(PASS_THROUGH)
    found = {r.property: r for r in check_file(path)}
    assert found["on_go"].verdict is Verdict.VIOLATED, found["on_go"].message
    assert found["on_run"].verdict is Verdict.PROVED, found["on_run"].message
    path.write_text(PASS_THROUGH.replace("mode Idle { }\n", "")
                    .replace("initial Idle { }", "initial Busy { }")
                    .replace("  edge Idle -> Busy on go;\n", "")
                    .replace("initial off { }", "initial g { }"))
    found = {r.property: r for r in check_file(path)}
    assert found["on_run"].verdict is Verdict.VIOLATED, found["on_run"].message
    assert "(Busy, g)" in found["on_run"].message


def test_a_simulated_ctl_witness_may_start_with_a_chain_at_time_0(tmp_path):
    """B commands go at once; A then needs 2 s in m0 before m1. The run that shows EF m1
    (and refutes AG not m1) starts in pre, through the chain (both were unknown: runs
    were simulated only from initial modes that no chain enters)."""
    path = tmp_path / "later.hhv"
    path.write_text("""\
automaton A {
  state x; state t;
  input event cmd : {go};
  mode pre { flow { der(x) = 0; der(t) = 0; } }
  mode m0 { flow { der(x) = 1; der(t) = 1; } }
  mode m1 { flow { der(x) = 0; der(t) = 0; } }
  initial pre { x in box(0, 1); t in point(0); }
  edge pre -> m0 on go reset { t := 0; };
  edge m0 -> m1 when t >= 2;
}
automaton B {
  output event cmd : {go};
  mode n0 { output { cmd = go; } }
  initial n0 { }
}
system S = A || B;
property reach on S: ctl EF A in m1;
property never_m1 on S: ctl AG not A in m1;
""")
    found = {r.property: r for r in check_file(path)}
    assert found["reach"].verdict is Verdict.PROVED, found["reach"].message
    assert found["never_m1"].verdict is Verdict.VIOLATED, found["never_m1"].message
    for result in found.values():
        chain = result.witness["initial_chain"]
        assert chain["from_mode"] == "(pre, n0)" and chain["from_state"] == [0.5, 0.0]
        assert result.witness["run"][-1]["from_s"] == pytest.approx(2.0)


BOTH_MOVE = """\
automaton A {
  input event cmd : {run};
  input event ext : {start, go};
  output event ack : {go};
  mode idle { }
  mode pre { output { ack = go; } }
  mode m0 { }
  mode m1 { }
  initial idle { }
  edge idle -> pre on start;
  edge pre -> m0 on run;
  edge idle -> m1 when ext == go;
}
automaton B {
  input event ack : {go};
  output event cmd : {run};
  mode n0 { output { cmd = run; } }
  mode n1 { }
  initial n0 { }
  edge n0 -> n1 on go;
}
system S = A || B;
property m0_on_go on S: entering A in m0 requires go;
property m0_on_run on S: entering A in m0 requires run;
property m1_on_go on S: entering A in m1 requires go;
"""


def test_entering_reads_the_move_into_the_predicate_and_its_when_condition(tmp_path):
    """After start, A in pre sends go and B sends run: in one step A moves into m0 on run
    while B moves on go. The move into m0 is A's, so `requires go` fails and `requires
    run` holds (both were proved: any move of the step counted). A enters m1 only while
    ext holds go, written `when ext == go`: that is taken on go (it was violated: a
    `when` condition counted as no event). (Audit of 2026-12-22.)"""
    path = tmp_path / "both.hhv"
    path.write_text(BOTH_MOVE)
    found = {r.property: r for r in check_file(path)}
    assert found["m0_on_go"].verdict is Verdict.VIOLATED, found["m0_on_go"].message
    assert found["m0_on_run"].verdict is Verdict.PROVED, found["m0_on_run"].message
    assert found["m1_on_go"].verdict is Verdict.PROVED, found["m1_on_go"].message


def test_a_disjunction_is_witnessed_by_whichever_part_has_a_finite_witness(tmp_path):
    """EG needs a run that stays forever, which no finite witness shows; EF a1 has one.
    `EG m or EF a1` was unknown and `EF a1 or EG m` proved: the first disjunct that held
    on the graph was taken, witness or not (audit of 2026-12-22). The same for a
    counterexample to `AF not m and AG not a1`."""
    path = tmp_path / "or.hhv"
    path.write_text("""\
automaton A {
  input event ext : {e1};
  mode m { }
  mode a1 { }
  initial m { }
  edge m -> a1 on e1;
}
automaton B { mode n { } initial n { } }
system S = A || B;
property first on S: ctl EG A in m or EF A in a1;
property second on S: ctl EF A in a1 or EG A in m;
property dual on S: ctl AF not A in m and AG not A in a1;
""")
    found = {r.property: r for r in check_file(path)}
    assert found["first"].verdict is Verdict.PROVED, found["first"].message
    assert found["second"].verdict is Verdict.PROVED, found["second"].message
    assert found["dual"].verdict is Verdict.VIOLATED, found["dual"].message


FLOAT_GUARD = """\
automaton P {
  state x (a, b);
  mode m1 { flow { der(x) = 0; } }
  mode m2 { flow { der(x) = 0; } }
  initial m1 { x in point([%s; %s]); }
  edge m1 -> m2 when %s;
}
automaton Q { mode n { } initial n { } }
system S = P || Q;
property reach on S: ctl EF P in m2;
property avoid on S: ctl AG not P in m2;
property miss on S: never P in m2 with { horizon = 1; step = 0.01; };
"""


@pytest.mark.parametrize("a, b, guard, reachable", [
    # 1e15 a - 1e15 b is exactly 931322.57, floats give 931322.625
    ("1.000000000931322574615478515625", "1",
     "1000000000000000 * x.a - 1000000000000000 * x.b >= 931322.6", False),
    # 1e12 - 0.5 is within 1e-12 |b| of the bound 1e12
    ("999999999999.5", "0", "x.a >= 1000000000000", False),
    ("1000000000000", "0", "x.a >= 1000000000000", True)])
def test_a_guard_is_taken_only_where_it_holds_exactly(tmp_path, a, b, guard, reachable):
    """Constant states and one edge: m2 is reachable only if the guard holds at the
    initial point. A second audit of 2026-12-22 had EF proved and AG not and never
    refuted by runs that took a guard that holds in floats only, or within a slack of
    1e-12 |b| (0.5 at 1e12). A guard at a state that no event located is now decided in
    exact rational arithmetic; where it holds, the witnesses stand."""
    path = tmp_path / "guard.hhv"
    path.write_text(FLOAT_GUARD % (a, b, guard))
    found = {r.property: r for r in check_file(path)}
    if reachable:
        assert found["reach"].verdict is Verdict.PROVED
        assert found["avoid"].verdict is Verdict.VIOLATED
        assert found["miss"].verdict is Verdict.VIOLATED
    else:
        assert found["reach"].verdict is not Verdict.PROVED, found["reach"].message
        for name in ("avoid", "miss"):
            assert found[name].verdict is not Verdict.VIOLATED, found[name].message


TWO_EVENTS_AT_ONE_INSTANT = """\
automaton A {
  state t;
  input event ext : {go, stop};
  mode a0 { flow { der(t) = 1; } }
  mode a1 { flow { der(t) = 1; } inv { t <= 0; } }
  mode a2 { flow { der(t) = 1; } }
  initial a0 { t in point(0); }
  edge a0 -> a1 on go when t <= 0;
  edge a1 -> a2 on stop;
}
automaton K {
  state k;
  mode r { flow { der(k) = 1; } }
  initial r { k in point(0); }
}
system S = A || K;
property reach on S: ctl EF A in a2;
property never_there on S: ctl AG not A in a2;
"""


def test_an_open_event_port_may_change_between_the_steps_of_one_instant(tmp_path):
    """Superdense time (docs/language.md 11): a1 holds at t = 0 only, so a2 is reached
    only if the environment sends go and then stop at that instant, a value at each
    step. Both verdicts follow that reading, with the same zero-time run."""
    path = tmp_path / "two_events.hhv"
    path.write_text(TWO_EVENTS_AT_ONE_INSTANT)
    found = {r.property: r for r in check_file(path)}
    assert found["reach"].verdict is Verdict.PROVED
    assert found["never_there"].verdict is Verdict.VIOLATED
    for result in found.values():
        steps = result.witness["steps"]
        assert [s["events"] for s in steps] == [["go"], ["stop"]]
        assert all(s["time_s"] == 0.0 for s in steps)
        assert result.witness["initial_values"]["A.t"] == [0.0]


VALUE_ACROSS_A_JUMP = """\
automaton A {
  state t;
  input event ext : {go, stop};
  mode a0 { flow { der(t) = 1; } inv { ext == go; t <= 1; } }
  mode a1 { flow { der(t) = 1; } inv { ext == stop; } }
  initial a0 { t in point(0); }
  edge a0 -> a1 when t >= 1;
}
automaton K {
  state k;
  mode r { flow { der(k) = 1; } }
  initial r { k in point(0); }
}
system S = A || K;
property ef on S: ctl EF A in a1;
property ag on S: ctl AG not A in a1;
property nv on S: never A in a1 with { horizon = 3; step = 0.1; };
"""


def test_an_open_input_keeps_its_value_across_a_jump(tmp_path):
    """The jump at t = 1 reads one value of ext: go for a0's invariant before it, stop for
    a1's after it, so no run takes it (docs/language.md 11: the environment changes an
    input between moves, not within one; an audit of 2026-12-22 read it the other way).
    a1 is unreachable, whichever analysis says so."""
    path = tmp_path / "across.hhv"
    path.write_text(VALUE_ACROSS_A_JUMP)
    found = {r.property: r for r in check_file(path)}
    assert found["ef"].verdict is Verdict.VIOLATED
    assert found["ag"].verdict is Verdict.PROVED
    assert found["nv"].verdict is Verdict.PROVED
