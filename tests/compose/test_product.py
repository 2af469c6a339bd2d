"""The composition operator (Definition 3.2) on a hand-made example worked out below, and
on the case study: input substitution, pruning with reasons, urgency and collapse, the
counting hook, and the full product."""

import itertools

import networkx as nx
import numpy as np
import pytest

from hhv.compose.product import (
    Composer,
    compose,
    composed_flows,
    composed_invariant,
    full_product,
    full_product_size,
)
from hhv.lang.loader import load
from hhv.model.expr import affine_form

# A controller C and a plant P. C sends the level cmd (go in push, stop in rest, nothing in
# wait) and the signal u; P sends y = x back.
#
# Worked out by hand, from (wait, idle):
#   (wait, idle) --start--> (push, idle)           C moves; P has no command yet
#   (push, idle) --go-->    (push, run)            transient: P's idle -> run is urgent
#   (push, run)  --c >= 5 or halt--> (rest, run)   two edges of C; P's run -> run on go is
#                                                  an identity self-loop, the same as staying
#   (rest, run)  --stop-->  (rest, idle)           transient
#   (rest, idle) --start--> (push, idle)
# (wait, run) is never reached. In (push, run): x' = -x + u with u = c, and c' = 1; in
# (rest, run): x' = -x (u = 0) and c' = -y = -x.
EXAMPLE = """\
automaton C {
  state c;
  input signal y;
  input event ext : {start, halt};
  output signal u;
  output event cmd : {go, stop};
  mode wait { flow { der(c) = 0; } output { u = 0; } }
  mode push { flow { der(c) = 1; } inv { c %(push_inv)s 5; } output { cmd = go; u = c; } }
  mode rest { flow { der(c) = -y; } %(rest_inv)s output { cmd = stop; u = %(rest_u)s; } }
  initial wait { c in point(0); }
  edge wait -> push on start;
  edge push -> rest when c >= 5;
  edge push -> rest on halt;
  edge rest -> push on start reset { c := 0; };
}
automaton P {
  state x;
  input signal u;
  input event cmd : {go, stop};
  output signal y = x;
  mode idle { flow { der(x) = 0; } }
  mode run { flow { der(x) = -x + u; } inv { x <= 10; } }
  initial idle { x in point(0); }
  edge idle -> run on go;
  edge run -> idle on stop%(stop_guard)s;
  edge run -> run on go;
}
system S = C || P;
"""


def example(tmp_path, push_inv="<=", rest_inv="", stop_guard="", rest_u="0"):
    path = tmp_path / "example.hhv"
    path.write_text(EXAMPLE % {"push_inv": push_inv, "rest_inv": rest_inv,
                               "stop_guard": stop_guard, "rest_u": rest_u})
    return load(path).system("S")


def pairs(product):
    return sorted((e.source, e.target) for e in product.edges)


def test_product_modes_and_edges_as_worked_out(tmp_path):
    product = compose(example(tmp_path), collapse=False)
    assert product.initial == [("wait", "idle")]
    assert set(product.modes) == {("wait", "idle"), ("push", "idle"), ("push", "run"),
                                  ("rest", "run"), ("rest", "idle")}
    transient = {m for m, urgent in product.modes.items() if urgent is not None}
    assert transient == {("push", "idle"), ("rest", "run")}
    assert pairs(product) == sorted([
        (("wait", "idle"), ("push", "idle")), (("push", "idle"), ("push", "run")),
        (("push", "run"), ("rest", "run")), (("push", "run"), ("rest", "run")),
        (("rest", "run"), ("rest", "idle")), (("rest", "idle"), ("push", "idle"))])
    assert product.full_size == 6 == full_product_size(product.system)
    # the urgent move reads the command of the source mode (Def. 3.2: h_21(v_2, x_2))
    step = next(e for e in product.edges if e.source == ("push", "idle"))
    assert [m.text for m in step.moves] == ["P: idle -> run on go"]


def test_collapse_joins_chains_through_transient_modes(tmp_path):
    product = compose(example(tmp_path))
    assert set(product.modes) == {("wait", "idle"), ("push", "run"), ("rest", "idle")}
    assert pairs(product) == sorted([
        (("wait", "idle"), ("push", "run")), (("push", "run"), ("rest", "idle")),
        (("push", "run"), ("rest", "idle")), (("rest", "idle"), ("push", "run"))])
    first = next(e for e in product.edges if e.source == ("wait", "idle"))
    assert first.events == ("start", "go") and first.via == (("push", "idle"),)
    # every dropped item has one reason: 2 transient modes, and the disabled edges
    assert product.dropped_counts["mode"] == 2
    assert len(product.dropped) == sum(product.dropped_counts.values())
    assert len({(d.kind, d.item) for d in product.dropped}) == len(product.dropped)


def test_inputs_are_replaced_by_the_other_components_outputs(tmp_path):
    system = example(tmp_path)
    flows = composed_flows(system, ("push", "run"))
    x = affine_form(flows["P.x"])
    assert x.coefficient("P.x", 1)[0, 0] == -1.0 and x.coefficient("C.c", 1)[0, 0] == 1.0
    assert x.constant[0, 0] == 0.0 and set(x.coefficients) == {"P.x", "C.c"}
    c = affine_form(flows["C.c"])
    assert c.constant[0, 0] == 1.0 and not any(np.any(v) for v in c.coefficients.values())
    rest = composed_flows(system, ("rest", "run"))
    assert affine_form(rest["P.x"]).coefficient("C.c", 1)[0, 0] == 0.0   # u = 0
    c = affine_form(rest["C.c"])                                           # c' = -y = -x
    assert c.coefficient("P.x", 1)[0, 0] == -1.0 and c.coefficient("C.c", 1)[0, 0] == 0.0
    invariant = composed_invariant(system, ("push", "run"))
    assert sorted(atom.text for _component, atom, _lhs, _rhs in invariant) == [
        "c <= 5", "x <= 10"]


def test_empty_guard_is_pruned_with_its_reason(tmp_path):
    # with c < 5 in push, the guard c >= 5 of push -> rest can never hold
    product = compose(example(tmp_path, push_inv="<"), collapse=False)
    kept = [e for e in product.edges if e.source == ("push", "run")]
    assert [m.text for e in kept for m in e.moves] == ["C: push -> rest on halt"]
    reasons = [d for d in product.dropped if "push -> rest when c >= 5" in d.item]
    assert len(reasons) == 1 and reasons[0].kind == "edge"
    assert "guard empty" in reasons[0].reason


def test_guard_empty_only_after_substitution_is_pruned(tmp_path):
    # P's guard reads its input u, which is C's output map: u = 0 in rest, so u >= 100
    # never holds there; only replacing u by the output map decides it.
    product = compose(example(tmp_path, stop_guard=" when u >= 100"), collapse=False)
    assert ("rest", "idle") not in product.modes
    assert any("guard empty" in d.reason for d in product.dropped
               if "run -> idle" in d.item)


def test_mode_with_empty_invariant_is_dropped(tmp_path):
    # rest requires y >= 20, i.e. x >= 20, while run requires x <= 10
    product = compose(example(tmp_path, rest_inv="inv { y >= 20; }"), collapse=False)
    assert ("rest", "run") not in product.modes
    dropped = [d for d in product.dropped if d.kind == "mode"]
    assert [d.item for d in dropped] == ["(rest, run)"]
    assert "invariant empty" in dropped[0].reason


def test_guards_nonlinear_after_substitution_are_kept_and_marked(tmp_path):
    # u >= 2 is linear in P, but u = sin(c) in rest: the LP cannot decide it
    product = compose(example(tmp_path, stop_guard=" when u >= 2", rest_u="sin(c)"),
                      collapse=False)
    edge = next(e for e in product.edges if e.moves[0].component == "P"
                and e.source == ("rest", "run"))
    assert edge.decision.status.value == "undecided"
    assert "not decided" in edge.decision.reason


def test_counting_hook_sees_only_reachable_modes(tmp_path, formation, mission):
    for system in (example(tmp_path), formation.system("Formation"),
                   mission.system("Mission")):
        constructed = []
        product = Composer(system, on_mode=constructed.append).build()
        assert len(constructed) == len(set(constructed)) == len(product.modes)
        graph = product.graph()
        reachable = set().union(*(nx.descendants(graph, m) | {m} for m in product.initial))
        assert set(constructed) == reachable
        assert len(constructed) < product.full_size


def test_pruned_product_is_a_subgraph_of_the_full_product(tmp_path, formation):
    for system in (example(tmp_path), formation.system("Formation")):
        full = full_product(system)
        assert len(full.modes) == full.full_size
        pruned = compose(system, collapse=False)
        assert set(pruned.modes) <= set(full.modes)
        assert set(pairs(pruned)) <= set(pairs(full))


def _stable_sequences(product, start, length):
    """Sequences of ``length`` stable modes along paths from ``start`` (transient modes,
    where no time passes, left out)."""
    graph = product.graph()
    found = set()
    stack = [((start,), start)]
    while stack:
        sequence, mode = stack.pop()
        if len(sequence) == length:
            found.add(sequence)
            continue
        for _u, target in graph.out_edges(mode):
            if product.modes[target] is None:
                stack.append((sequence + (target,), target))
            else:
                stack.append((sequence, target))
    return found


def test_collapse_keeps_every_behaviour(tmp_path, formation, mission):
    """The runs of the collapsed product are those of the product, seen at the modes
    where time passes: the same sequences of stable modes, edge for edge."""
    for system in (example(tmp_path), formation.system("Formation"),
                   mission.system("Mission")):
        raw = compose(system, collapse=False)
        collapsed = raw.collapsed()
        assert all(raw.modes[m] is None for m in raw.initial)  # the examples start stable
        for start, length in itertools.product(raw.initial, (2, 3, 4)):
            assert _stable_sequences(raw, start, length) == \
                _stable_sequences(collapsed, start, length)


def test_formation_is_figure_14(formation):
    product = compose(formation.system("Formation"))
    assert set(product.modes) == {
        ("Start_s", "Start_p", "start"), ("Hover_s", "Hover_p", "vc"),
        ("ReachFormation_s", "ReachFormation_p", "pc"),
        ("KeepFormation_s", "KeepFormation_p", "pc"),
        ("CollisionAvoidance_s", "CollisionAvoidance_p", "pc"), ("End_s", "Hover_p", "vc")}
    for _s, planner, regulation in product.modes:
        assert (planner == "Hover_p") == (regulation == "vc") or planner == "Start_p"
    assert len(product.edges) == 9 and product.full_size == 90


def test_mission_has_one_stable_mode_per_task(mission):
    product = compose(mission.system("Mission"))
    assert [m[0] for m in product.modes] == [
        "Start_s", "Ascend_s", "Emergency_s", "Hover1_s", "PathZ_s", "Vel_s", "PathC_s",
        "Hover2_s", "Descend_s", "Hover3_s"]
    assert product.full_size == 240 and not product.notes


def test_the_operator_does_not_depend_on_the_order_of_components(specs_dir):
    """A || B || C and C || B || A give the same product, up to the order in the tuples."""
    text = (specs_dir / "formation.hhv").read_text().replace(
        "system Formation = FormationSupervisor || FormationPlanner || Regulation",
        "system Formation = Regulation || FormationPlanner || FormationSupervisor")
    permuted = load(specs_dir / "formation_permuted.hhv", text=text).system("Formation")
    for collapse in (False, True):
        forward = compose(load(specs_dir / "formation.hhv").system("Formation"),
                          collapse=collapse)
        backward = compose(permuted, collapse=collapse)
        assert {m[::-1] for m in backward.modes} == set(forward.modes)
        assert sorted((s[::-1], t[::-1]) for s, t in pairs(backward)) == pairs(forward)


# A leader and two followers that share no variable (two clusters). The leader's go = g
# takes both through a1 / b1 at once, and go = h back to a0 / b0. b2's invariant
# (x2 >= 0) fails for part of b0's: a possible time-lock that only F2's cluster shows.
# On the way back b0's invariant (|x2| <= 1) holds only after the reset x2 := 0.
TEAM = """\
automaton L {
  input event ext : {start};
  output event go : {g, h};
  mode idle { }
  mode sent { output { go = g; } }
  mode back { output { go = h; } }
  initial idle { }
  edge idle -> sent on start;
  edge sent -> back on start;
  edge back -> idle on start;
}
automaton F1 {
  state x1;
  input event go : {g, h};
  mode a0 { flow { der(x1) = 1; } inv { x1 >= 0; } }
  mode a1 { flow { der(x1) = 0; } inv { x1 >= 1; } }
  mode a2 { flow { der(x1) = 0; } inv { x1 >= 0; } }
  initial a0 { x1 in point(2); }
  edge a0 -> a1 on g;
  edge a1 -> a2 on g;
  edge a2 -> a0 on h;
}
automaton F2 {
  state x2;
  input event go : {g, h};
  mode b0 { flow { der(x2) = 1; } inv { x2 >= -1; x2 <= 1; } }
  mode b1 { flow { der(x2) = 0; } inv { x2 >= -1; x2 <= 1; } }
  mode b2 { flow { der(x2) = 0; } inv { x2 >= 0; } }
  initial b0 { x2 in point(0); }
  edge b0 -> b1 on g;
  edge b1 -> b2 on g;
  edge b2 -> b0 on h reset { x2 := 0; };
}
system Team = L || F1 || F2;
"""


# Two edges from s0 into the transient s1, the same modes with other moves: after p (which
# resets y to 0) the urgent s1 -> s2 is enabled from every state, after q not (y < 0).
TWO_ENTRIES = """\
automaton D {
  output event tick : {t};
  mode on { output { tick = t; } }
  initial on { }
}
automaton G {
  state y;
  input event ext : {p, q};
  input event tick : {t};
  mode s0 { flow { der(y) = 0; } inv { y >= -1; y <= 1; } }
  mode s1 { flow { der(y) = 0; } inv { y >= -1; y <= 1; } }
  mode s2 { flow { der(y) = 0; } inv { y >= 0; } }
  initial s0 { y in point(0); }
  edge s0 -> s1 on p reset { y := 0; };
  edge s0 -> s1 on q;
  edge s1 -> s2 on t;
  edge s2 -> s0 on p;
}
system T = D || G;
"""


def test_collapse_decides_time_locks_per_moved_cluster_as_on_the_whole_product(
        tmp_path, monkeypatch, formation):
    """The collapse's time-lock checks read only the clusters a path moves and decide
    each local situation once (hhv.compose.product.enabled_after); on the formation,
    TWO_ENTRIES and TEAM, the collapsed product is the one the whole-product check gives,
    edge for edge and note for note, with the one time-lock of each hand-made system."""
    from hhv.compose import product as P
    from hhv.compose.export import product_json

    def whole(system, entry, chains, only_at_start):
        if only_at_start:
            return checked(system, entry, chains, only_at_start)
        return P._covered([P._path_rows(system, entry.source, None, [entry, *chain], entry=1)
                           for chain in chains])

    (tmp_path / "team.hhv").write_text(TEAM)
    (tmp_path / "two.hhv").write_text(TWO_ENTRIES)
    team = load(tmp_path / "team.hhv").system("Team")
    two = load(tmp_path / "two.hhv").system("T")
    checked = P.enabled_after
    for system in (formation.system("Formation"), two, team):
        fast = Composer(system, explain=True).build().collapsed()
        monkeypatch.setattr(P, "enabled_after", whole)
        reference = Composer(system, explain=True).build().collapsed()
        monkeypatch.setattr(P, "enabled_after", checked)
        assert ({**product_json(fast), "time_s": 0} ==
                {**product_json(reference), "time_s": 0})
        assert fast.edges
        found = [d.split(" after ")[0] for d in fast.dead_ends]
        if system is two:         # after q only
            assert found == ["a possible time-lock in (on, s1)"]
    # b0 -> b1 -> b2 needs x2 >= 0; the way back is enabled from every state
    assert found == ["a possible time-lock in (sent, a0, b0)"]


def test_a_product_past_MAX_PRODUCT_MODES_is_HHV003_at_the_system(tmp_path, monkeypatch):
    """Seven cycles of eight modes (2 KB of spec) have 8^7 reachable product modes: the
    product grew without a limit (1.4 GB after a minute); it stops at the limit."""
    from hhv.compose import product
    from hhv.errors import Code, SpecError

    cycles = "".join(
        f"automaton A{i} {{ " + " ".join(f"mode m{i}_{j} {{ }}" for j in range(8))
        + f" initial m{i}_0 {{ }} "
        + " ".join(f"edge m{i}_{j} -> m{i}_{(j + 1) % 8};" for j in range(8))
        + " }\n" for i in range(7))
    path = tmp_path / "wide.hhv"
    path.write_text(cycles + "system S = " + " || ".join(f"A{i}" for i in range(7)) + ";\n")
    system = load(path).system("S")
    monkeypatch.setattr(product, "MAX_PRODUCT_MODES", 1000)
    with pytest.raises(SpecError) as error:
        compose(system)
    (diagnostic,) = error.value.diagnostics
    assert diagnostic.code is Code.TOO_LARGE and "more than 1,000 reachable modes" in \
        diagnostic.message
    assert diagnostic.span.line == 8 and diagnostic.span.column == 1
