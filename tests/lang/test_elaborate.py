"""Elaboration of valid specs: each construct ends up in the typed model as the paper's tuple says."""

import textwrap

import numpy as np
import pytest

from hhv.lang.loader import load
from hhv.model import DiscreteCondition, LinearConstraint, SetMembership
from hhv.model.expr import affine_form, evaluate
from hhv.model.property import And, ModePredicate, Not, Or
from hhv.sets import Box, Ellipsoid, Point, Zonotope

SPEC = """\
const k = 2;
const M = [1, 0; 0, 1] * k;
automaton A {
  state x (p [m], v [m/s]);
  state t [s];
  input event go : {fast, slow};
  input signal u[2];
  input disturbance d (d1 [m/s]) in ellipsoid([0], [[0.25]]);
  output event level : {hi, lo};
  output event where = mode;
  output signal y[2] = x;
  let speed = x.v * 2;
  mode m1 {
    flow { der(x.p) = x.v; der(x.v) = -x.p * 1 [1/s^2] + d * 1 [1/s]; der(t) = 1; }
    inv { -1 [m] <= x.p <= 1 [m]; abs(x.v) < 36 [km/h]; x in box([-5; -5], [5; 5]); }
    output { level = hi; }
  }
  mode m2 {
    flow { der(x) = M * x + u; der(t) = 0; }
    inv { go == fast; }
  }
  initial m1 { x in box([0; 0], [1; 2]); t in point(0); }
  initial m2 { x in zonotope([0; 0], [1, 0; 0, 1]); t in point(0); }
  edge m1 -> m2 on {fast, slow} when t >= 1 [min] and go != slow reset { x.v := -x.v; t := 0; };
  edge * -> m1 on slow;
}
automaton B {
  state z [m];
  input signal y[2];
  mode n { flow { der(z) = [1, 0] * y; } }
  initial n { z in point(0); }
}
system S = A || B;
property p on S: always (A in m1 or not B in n) and A.x.p < 1 [m] with { horizon = 2 [s]; };
property q on S: eventually A in {m1, m2} within 500 [ms];
"""


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "s.hhv"
    path.write_text(SPEC)
    return load(path)


def test_states_ports_and_sets(model):
    a = model.automaton("A")
    assert [(s.name, s.components) for s in a.states] == [("x", ("p", "v")), ("t", ("t",))]
    assert [p.name for p in a.event_inputs] == ["go"] and a.event_inputs[0].values == ("fast",
                                                                                          "slow")
    assert isinstance(a.disturbances[0].bound, Ellipsoid)
    assert isinstance(a.init[0].sets["x"], Box) and isinstance(a.init[0].sets["t"], Point)
    assert isinstance(a.init[1].sets["x"], Zonotope) and a.initial_modes == ("m1", "m2")
    assert [p.name for p in a.event_outputs] == ["level", "where"]
    assert a.event_outputs[1].is_mode and a.event_outputs[1].values == ("m1", "m2")


def test_outputs_per_mode(model):
    a = model.automaton("A")
    assert dict(a.modes["m1"].event_outputs) == {"level": "hi", "where": "m1"}
    assert dict(a.modes["m2"].event_outputs) == {"where": "m2"}  # sends no level in m2
    y = a.modes["m2"].signal_outputs["y"]
    assert np.array_equal(evaluate(y, {"x": [3, 4]}).ravel(), [3, 4])


def test_component_flows_form_one_affine_flow(model):
    form = model.automaton("A").modes["m1"].flows["x"].affine()
    assert np.array_equal(form.coefficient("x", 2), [[0, 1], [-1, 0]])
    assert np.array_equal(form.coefficient("d", 1), [[0], [1]])
    assert np.array_equal(model.automaton("A").modes["m2"].flows["x"].affine()
                          .coefficient("x", 2), 2 * np.eye(2))


def test_invariants_are_linear_and_in_si(model):
    atoms = model.automaton("A").modes["m1"].invariant.atoms
    assert [type(a) for a in atoms] == [LinearConstraint] * 4 + [SetMembership]
    speed_bound = atoms[2].rhs.value[0, 0]
    assert speed_bound == pytest.approx(10.0)  # 36 km/h
    inv2 = model.automaton("A").modes["m2"].invariant.atoms
    assert inv2 == (DiscreteCondition("go", frozenset({"fast"}), "go == fast", inv2[0].span),)


def test_edges_triggers_guards_resets(model):
    a = model.automaton("A")
    first = a.edges[0]
    assert (first.source, first.target, first.events) == ("m1", "m2", ("fast", "slow"))
    clock, port = first.guard.atoms
    assert clock.rhs.value[0, 0] == 60.0  # 1 min
    assert port.values == frozenset({"fast"})  # go != slow
    new_x = evaluate(first.reset["x"], {"x": [1.0, 2.0], "t": [5.0]}).ravel()
    assert np.array_equal(new_x, [1.0, -2.0])
    assert affine_form(first.reset["t"]).constant[0, 0] == 0
    wildcard = [(e.source, e.target) for e in a.edges[1:]]
    assert wildcard == [("m2", "m1")]  # `*` is every mode but the target


def test_system_connects_by_name(model):
    system = model.system("S")
    (link,) = system.connections
    assert (link.source, link.source_port, link.target, link.target_port) == ("A", "y", "B", "y")
    assert not link.explicit


def test_properties(model):
    p, q = model.properties
    assert isinstance(p.predicate, And) and isinstance(p.predicate.operands[0], Or)
    assert isinstance(p.predicate.operands[0].operands[1], Not)
    assert p.horizon == 2.0 and p.step is None
    assert isinstance(q.predicate, ModePredicate) and q.predicate.modes == {"m1", "m2"}
    assert q.within == pytest.approx(0.5)


def test_data_files_and_spec_imports(tmp_path):
    (tmp_path / "data.toml").write_text("K = [[1.0, 2.0], [3.0, 4.0]]\nv = [1.0, 2.0]\n"
                                        "s = 3\n")
    (tmp_path / "lib.hhv").write_text('from "data.toml" import K, v, s;\nconst Kv = K * v * s;\n')
    main = tmp_path / "main.hhv"
    main.write_text(textwrap.dedent("""\
        import "lib.hhv";
        automaton A {
          state x[2];
          mode m { flow { der(x) = 2 * Kv; } }
          initial m { x in point([0; 0]); }
        }
    """))
    model = load(main)
    flow = model.automaton("A").modes["m"].flows["x"].affine()
    assert np.array_equal(flow.constant.ravel(), [30.0, 66.0])  # 2 * K v s
    assert set(model.files) == {main, tmp_path / "lib.hhv"}


def test_import_root_can_be_widened(tmp_path):
    from hhv.errors import Code, SpecError

    (tmp_path / "shared.hhv").write_text("const g = 9.81 [m/s^2];\n")
    project = tmp_path / "project"
    project.mkdir()
    main = project / "main.hhv"
    main.write_text('import "../shared.hhv";\nconst two_g = 2 * g;\n')
    with pytest.raises(SpecError) as error:
        load(main)
    assert error.value.diagnostics[0].code == Code.IMPORT_OUTSIDE_ROOT
    assert load(main, import_root=tmp_path).root == main


def _load_text(tmp_path, text, name="main.hhv"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return load(path)


def test_membership_and_mode_predicates_in_properties(tmp_path):
    model = _load_text(tmp_path, """\
        automaton Car { state p[2]; mode m { flow { der(p) = 0; } }
                        initial m { p in point([0; 0]); } }
        automaton Clock { state t [s]; mode n { flow { der(t) = 1; } }
                          initial n { t in point(0); } }
        system W = Car || Clock;
        property a on W: always Car.p in box([-1; -3], [200; 3]);
        property b on W: always Car in m and not Clock in {n};
        property c on W: always Car in m implies Clock.t < 1 [s] or Clock.t > 2 [s];
    """)
    a, b, c = model.properties
    assert isinstance(a.predicate, SetMembership)
    assert isinstance(b.predicate.operands[0], ModePredicate)
    assert b.predicate.operands[1].operand.modes == {"n"}
    # `implies` binds loosest: not (Car in m) or (t < 1 or t > 2)
    premise, conclusion = c.predicate.operands
    assert isinstance(premise, Not) and premise.operand.modes == {"m"}
    assert isinstance(conclusion, Or) and len(conclusion.operands) == 2


def test_affine_forms_with_the_constant_on_the_right():
    from hhv.model import expr as E

    t = E.Var((1, 1), None, "t", E.VarKind.STATE, 1, 0)
    z = E.Var((2, 1), None, "z", E.VarKind.STATE, 2, None)
    column = E.Const((2, 1), None, [[1.0], [2.0]])
    scaled = E.affine_form(E.Mul((2, 1), None, t, column))
    assert np.array_equal(scaled.coefficient("t", 1), [[1.0], [2.0]])
    dot = E.affine_form(E.Mul((1, 1), None, E.Transpose((1, 2), None, z), column))
    assert np.array_equal(dot.coefficient("z", 2), [[1.0, 2.0]])


def test_inverse_unit_of_a_quotient_is_checked(tmp_path):
    from hhv.errors import Code, SpecError

    with pytest.raises(SpecError) as error:
        _load_text(tmp_path, "const T = 2 [s];\nconst f = 1 / T + 1 [m];\n")
    assert error.value.diagnostics[0].code == Code.UNIT_MISMATCH
    assert "1/s" in error.value.diagnostics[0].message


@pytest.mark.parametrize("files, text", [
    ({"a.hhv": "const g = 1;\n", "b.hhv": "const g = 2;\n"},
     'import "a.hhv";\nimport "b.hhv";\n'),
    ({"m.toml": "k = 1\n"}, 'from "m.toml" import k;\nconst k = 2;\n'),
    ({"m.toml": "k = 1\n"}, 'from "m.toml" import k, k;\n'),
])
def test_name_clashes_are_errors(tmp_path, files, text):
    from hhv.errors import Code, SpecError

    for name, content in files.items():
        (tmp_path / name).write_text(content)
    with pytest.raises(SpecError) as error:
        _load_text(tmp_path, text)
    assert [d.code for d in error.value.diagnostics] == [Code.DUPLICATE_NAME]


def test_a_huge_product_is_refused_before_it_is_computed(tmp_path):
    from hhv.errors import Code, SpecError

    with pytest.raises(SpecError) as error:
        _load_text(tmp_path, "const a = ones(100000, 1) * ones(1, 100000);\n")
    assert error.value.diagnostics[0].code == Code.TOO_LARGE


def test_long_sums_load(tmp_path):
    model = _load_text(tmp_path, "const a = " + "1 + " * 1000 + "1;\n")
    assert model.automata == ()


def test_a_matrix_with_no_entries_but_a_huge_side_is_refused(tmp_path):
    from hhv.errors import Code, SpecError

    with pytest.raises(SpecError) as error:
        _load_text(tmp_path, "const z = zeros(1e20, 0);\n")
    assert error.value.diagnostics[0].code == Code.TOO_LARGE


_ONE_STATE = """
automaton A {
  state x [m];
  mode m { flow { der(x) = -1 [1/s] * x; } }
  initial m { x in box(0, 1); }
}
automaton B { mode n { } initial n { } }
system S = A || B;
"""


@pytest.mark.parametrize("options", ["horizon = 10 [s]; step = 1e-9 [s];",
                                     "horizon = 1e300 [s]; step = 1e-300 [s];"])
def test_a_property_of_more_than_a_million_steps_is_refused_at_its_step(tmp_path, options):
    """horizon / step of 1e10 (a check that would never end) or of 1e600 (an overflow
    when the steps are counted) is HHV003 at the step's value."""
    from hhv.errors import Code, SpecError

    text = _ONE_STATE + f"property p on S: always A.x <= 5 [m] with {{ {options} }};\n"
    with pytest.raises(SpecError) as error:
        _load_text(tmp_path, text)
    (diagnostic,) = error.value.diagnostics
    assert diagnostic.code == Code.TOO_LARGE and "1,000,000 steps" in diagnostic.message
    line = text.splitlines()[diagnostic.span.line - 1]
    assert line[diagnostic.span.column - 1:].startswith(options.split("step = ")[1][:4])


def test_a_property_of_a_million_steps_loads(tmp_path):
    text = _ONE_STATE + ("property p on S: eventually A.x <= 0.5 [m] within 1000 [s] "
                         "with { step = 1 [ms]; };\n")
    (prop,) = _load_text(tmp_path, text).properties
    assert prop.within / prop.step == pytest.approx(1e6)
