"""Runs through chains of urgent edges (docs/composition.md, rules 3, 5 and 6), as every
analysis must read them: the invariants of the transient modes on the way hold at the
instant of the chain (strict ones strictly, with their disturbances), and the external
inputs keep the values the first step needs until time can pass again. Each test is a
fault an audit of 2026-12-17 found, and fails on the code before its fix."""

import pytest

from hhv.check.runner import check_file
from hhv.check.verdict import Verdict

# D sends k for ever: A's edges on k are urgent, so A's mode a is transient.
LEADER = """\
automaton D {
  output event o : {k};
  mode d { output { o = k; } }
  initial d { }
}
"""

# At t = 1 the clock row of w ends the visit; the only way on is w -> a -> b at once,
# through the transient a whose invariant is A_INVARIANT.
CLOCKED = LEADER + """\
automaton A {
  state s;
  state t;
  input event i : {k};
  input disturbance q in box(-1, 1);
  mode w { flow { der(s) = 0; der(t) = 1; } inv { t <= 1; } }
  mode a { flow { der(s) = 0; der(t) = 0; } inv { A_INVARIANT; } }
  mode b { flow { der(s) = 0; der(t) = 0; } }
  initial w { s in point(S0); t in point(0); }
  edge w -> a when t >= 1;
  edge a -> b on k;
}
system S = D || A { connect D.o -> A.i; }
"""


def _check(tmp_path, text: str) -> dict:
    path = tmp_path / "chain.hhv"
    path.write_text(text)
    return {r.property.split(".")[-1]: r for r in check_file(path)}


@pytest.mark.parametrize("invariant, s0", [("s < 1", "1"), ("s + q <= 1", "3")],
                         ids=["strict", "disturbance"])
def test_a_chain_through_a_transient_invariant_that_fails_is_not_a_run(tmp_path,
                                                                      invariant, s0):
    """s = 1 fails a's strict invariant s < 1; s = 3 fails s + q <= 1 for every q. The
    run is time-locked at t = 1 in w and never reaches b. Both were proved: the chain's
    exact guard took the invariant closed, or left the disturbance's atom out."""
    results = _check(tmp_path, CLOCKED.replace("A_INVARIANT", invariant).replace("S0", s0)
                     + "property ev on S: eventually A in b within 2;\n"
                     + "property ef on S: ctl EF A in b;\n"
                     + "property ag on S: ctl AG not A in b;\n")
    assert results["ev"].verdict is not Verdict.PROVED, results["ev"].message
    assert results["ef"].verdict is not Verdict.PROVED, results["ef"].message
    assert results["ag"].verdict is not Verdict.VIOLATED, results["ag"].message


def test_an_always_witness_keeps_the_invariants_on_the_way(tmp_path):
    """The sets reach b with s = 2 (they do not cut with a's invariant s <= 1), but no
    run enters b: a's invariant fails on the way. The witness used to jump through a
    and report a violation at t = 1 in b."""
    results = _check(tmp_path, CLOCKED.replace("A_INVARIANT", "s <= 1").replace("S0", "2")
                     + "property low on S: always A in b implies A.s < 1.5 "
                       "with { horizon = 2; };\n")
    assert results["low"].verdict is not Verdict.VIOLATED, results["low"].message


def test_a_start_mode_with_a_self_loop_is_not_checked_on_init_alone(tmp_path):
    """w's self-loop takes s from [0, 1] to [10, 11], where neither edge out of w is
    enabled: a deadlock. Deadlock freedom was proved on Init, as if nothing entered w."""
    results = _check(tmp_path, """\
automaton A {
  state s;
  mode w { flow { der(s) = 0; } }
  mode c { flow { der(s) = 0; } }
  initial w { s in box(0, 1); }
  edge w -> w when s <= 1 reset { s := s + 10; };
  edge w -> c when s <= 1;
}
automaton B { mode m { } initial m { } }
system S = A || B;
property dl on S: deadlock_free except A in c;
""")
    assert results["dl"].verdict is not Verdict.PROVED, results["dl"].message


def test_an_external_value_holds_through_the_chain(tmp_path):
    """w -> a is taken on go; b's invariant needs e == stop at the same instant, which
    the environment cannot give before time passes: the run is time-locked in a. And
    w -> c on stop into c, whose invariant needs e == go, can never be taken. Both
    deadlock-freedom properties were proved."""
    chain = _check(tmp_path, LEADER + """\
automaton A {
  input event i : {k};
  input event e : {go, stop};
  mode w { }
  mode a { }
  mode b { inv { e == stop; } }
  mode c { }
  initial w { }
  edge w -> a on go;
  edge w -> c on stop;
  edge a -> b on k;
}
system S = D || A { connect D.o -> A.i; }
property dl on S: deadlock_free except A in b or A in c;
""")
    assert chain["dl"].verdict is Verdict.UNKNOWN, chain["dl"].message
    assert "possible time-lock in (d, a)" in chain["dl"].message
    plain = _check(tmp_path, """\
automaton A {
  input event e : {go, stop};
  mode w { }
  mode c { inv { e == go; } }
  initial w { }
  edge w -> c on stop;
}
automaton B { mode m { } initial m { } }
system S = A || B;
property dl on S: deadlock_free except A in c;
""")
    assert plain["dl"].verdict is Verdict.VIOLATED, plain["dl"].message


def test_a_deadlock_counterexample_does_not_stand_on_a_zero_time_cycle(tmp_path):
    """After go, A loops a -> b -> a at one instant for ever (Zeno): w is left, so it is
    no deadlock. The collapse drops the cycle, so (d, w) had no edge, and its replayed
    run was taken as the witness of a deadlock (a second audit of 2026-12-17)."""
    results = _check(tmp_path, LEADER + """\
automaton A {
  input event i : {k};
  input event e : {go, stop};
  mode w { }
  mode a { }
  mode b { }
  initial w { }
  edge w -> a on go;
  edge a -> b on k;
  edge b -> a on k;
}
system S = D || A { connect D.o -> A.i; }
property dl on S: deadlock_free;
""")
    assert results["dl"].verdict is Verdict.UNKNOWN, results["dl"].message


@pytest.mark.parametrize("edges, invariants, false", [
    ("edge w -> a on {go, stop}; edge a -> c on k;", {"a": "", "b": "", "c": "e == go;"},
     ("ev", "dl", "ag")),
    ("edge w -> a when t >= 1; edge a -> b on k; edge b -> c on k;",
     {"a": "e == go;", "b": "e == stop;", "c": ""}, ("ev", "dl", "ag")),
    ("edge w -> a when t >= 1; edge a -> c on k;", {"a": "e == go;", "b": "", "c": ""},
     ("ev", "dl")),
], ids=["set trigger", "two values on the way", "a value on the way"])
def test_external_values_on_the_way(tmp_path, edges, invariants, false):
    """On stop (the set trigger's other value), c's invariant e == go fails at the
    instant of the chain; where a needs go and b stop at one instant, the chain cannot
    finish: the run is time-locked in a transient mode. Where a needs go and the
    environment holds stop or sends nothing at t = 1, it is time-locked in w (AG still
    holds there). Each gave false proofs of deadlock freedom, AG or
    `eventually`."""
    results = _check(tmp_path, LEADER + f"""\
automaton A {{
  state t;
  input event i : {{k}};
  input event e : {{go, stop}};
  mode w {{ flow {{ der(t) = 1; }} inv {{ t <= 1; }} }}
  mode a {{ flow {{ der(t) = 0; }} inv {{ {invariants['a']} }} }}
  mode b {{ flow {{ der(t) = 0; }} inv {{ {invariants['b']} }} }}
  mode c {{ flow {{ der(t) = 0; }} inv {{ {invariants['c']} }} }}
  initial w {{ t in point(0); }}
  {edges}
}}
system S = D || A {{ connect D.o -> A.i; }}
property ev on S: eventually A in c within 2;
property dl on S: deadlock_free except A in c;
property ag on S: ctl AG (A in w or A in c);
""")
    for name in false:
        assert results[name].verdict is not Verdict.PROVED, (name, results[name].message)


def test_an_initial_chain_keeps_one_external_value(tmp_path):
    """A starts in the transient a (inv e == stop) and must go on to b (inv e == go) at
    once: no value of e allows both, so the system has no run. EF A in b was proved by
    a run at time 0, and deadlock freedom too (a third audit of 2026-12-17)."""
    results = _check(tmp_path, LEADER + """\
automaton A {
  input event i : {k};
  input event e : {go, stop};
  mode a { inv { e == stop; } }
  mode b { inv { e == go; } }
  initial a { }
  edge a -> b on k;
}
system S = D || A { connect D.o -> A.i; }
property ef on S: ctl EF A in b;
property dl on S: deadlock_free;
""")
    for name in ("ef", "dl"):
        assert results[name].verdict is Verdict.UNKNOWN, (name, results[name].message)


def test_the_source_invariant_holds_at_the_instant_of_the_jump(tmp_path):
    """w's invariant needs e == go; its only edge is taken on stop, at an instant where
    e holds stop: it is never taken, and A stays in w. EF A in c and deadlock freedom
    were proved (a fourth audit of 2026-12-17)."""
    results = _check(tmp_path, """\
automaton A {
  input event e : {go, stop};
  mode w { inv { e == go; } }
  mode c { }
  initial w { }
  edge w -> c on stop;
}
automaton B { mode m { } initial m { } }
system S = A || B;
property ef on S: ctl EF A in c;
property dl on S: deadlock_free except A in c;
""")
    assert results["ef"].verdict is Verdict.VIOLATED, results["ef"].message
    assert results["dl"].verdict is Verdict.VIOLATED, results["dl"].message


def test_deadlock_freedom_reads_the_reachable_modes_only(tmp_path):
    """The chain from a to b is dropped (a needs e == stop, b go, at one instant), so b
    is a mode of the product that no run reaches; deadlock freedom stopped with an
    internal error on it (a fourth audit of 2026-12-17). Every run starts in c."""
    results = _check(tmp_path, LEADER + """\
automaton A {
  input event i : {k};
  input event e : {go, stop};
  mode a { inv { e == stop; } }
  mode b { inv { e == go; } }
  mode c { }
  initial a { }
  edge a -> b on k;
  edge a -> c on k;
}
system S = D || A { connect D.o -> A.i; }
property dl on S: deadlock_free except A in c;
""")
    assert results["dl"].verdict is Verdict.PROVED, results["dl"].message
