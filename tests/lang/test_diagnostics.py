"""Bad-input tests: every diagnostic a user can trigger, with its code and position.

Each test writes a small spec into ``tmp_path``, loads it, and checks the
diagnostic's code, line, column and a fragment of its message. Lines and
columns are 1-based; the spec texts are written so that the offending token is
easy to find (the error is usually on line 2 of a two-line file).
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest

import hhv.errors
import hhv.lang.loader
import hhv.lang.parser
from hhv.errors import Code, Diagnostic, SpecError
from hhv.lang.loader import load

# ---------------------------------------------------------------- helpers


def write(directory: Path, name: str, text: str) -> Path:
    """Write ``text`` (dedented) to ``directory / name`` and return the path."""
    path = directory / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def load_error(tmp_path: Path, text: str, name: str = "main.hhv",
               files: dict[str, str] | None = None) -> SpecError:
    """Write the spec ``name`` (and ``files``, name -> text) and load it; return the error."""
    for other, content in (files or {}).items():
        write(tmp_path, other, content)
    path = write(tmp_path, name, text)
    with pytest.raises(SpecError) as info:
        load(path)
    return info.value


def single(tmp_path: Path, text: str, name: str = "main.hhv",
           files: dict[str, str] | None = None) -> Diagnostic:
    """The one diagnostic of a spec with exactly one error."""
    error = load_error(tmp_path, text, name, files)
    assert len(error.diagnostics) == 1, _listing(error)
    return error.diagnostics[0]


def expect(diagnostic: Diagnostic, code: Code, line: int, column: int, fragment: str,
           file: str | None = None) -> None:
    """Assert code, position, message fragment and (optionally) the file name."""
    found = (diagnostic.code, diagnostic.span.line, diagnostic.span.column)
    assert found == (code, line, column), _describe(diagnostic)
    assert fragment in diagnostic.message, _describe(diagnostic)
    if file is not None:
        assert diagnostic.span.path.name == file, _describe(diagnostic)


def _describe(d: Diagnostic) -> str:
    return f"{d.code.name} at {d.span.path.name}:{d.span.line}:{d.span.column}: {d.message}"


def _listing(error: SpecError) -> str:
    return "diagnostics:\n" + "\n".join(_describe(d) for d in error.diagnostics)


# ---------------------------------------------------------------- parser


@pytest.mark.parametrize("text, line, column, fragment", [
    ("const a = 1;\nconst b = ;\n", 2, 11, "unexpected ';'"),
    ("automaton A {\n  state x [m];\n", 3, 1, "unexpected end of file"),
    ("const a = 1;\nconst b = 1 [2/s];\n", 2, 14, "may start with '1' only"),
], ids=["token", "end-of-file", "unit-start"])
def test_syntax(tmp_path, text, line, column, fragment):
    expect(single(tmp_path, text), Code.SYNTAX, line, column, fragment)


@pytest.mark.parametrize("text, line, column, fragment", [
    ("const a = 1;\nconst b = 2 @ 3;\n", 2, 13, "unexpected character '@'"),
    ('const a = 1;\nimport "abc;\n', 2, 8, "unexpected character '\"'"),
], ids=["at-sign", "unterminated-string"])
def test_bad_character(tmp_path, text, line, column, fragment):
    expect(single(tmp_path, text), Code.BAD_CHARACTER, line, column, fragment)


def test_too_large(tmp_path, monkeypatch):
    monkeypatch.setattr(hhv.lang.parser, "MAX_FILE_BYTES", 20)
    d = single(tmp_path, "const a = 1;\n// this line makes the file longer than 20 bytes\n")
    expect(d, Code.TOO_LARGE, 1, 1, "larger than 20 bytes")


def test_too_deep(tmp_path):
    # 70 nested brackets; the 65th, one deeper than MAX_NESTING = 64, is at column 10 + 65
    text = "const a = 1;\nconst b = " + "(" * 70 + "1" + ")" * 70 + ";\n"
    expect(single(tmp_path, text), Code.TOO_DEEP, 2, 75, "nested deeper than 64")


def test_too_deep_imports(tmp_path, monkeypatch):
    monkeypatch.setattr(hhv.lang.loader, "MAX_IMPORT_DEPTH", 3)
    for i in range(1, 5):
        write(tmp_path, f"f{i}.hhv", f'import "f{i + 1}.hhv";\n')
    write(tmp_path, "f5.hhv", "const z = 1;\n")
    # f0 -> f1 -> f2 is three files deep: f2's import is refused
    d = single(tmp_path, 'import "f1.hhv";\n', name="f0.hhv")
    expect(d, Code.TOO_DEEP, 1, 8, "deeper than 3 files", file="f2.hhv")


def test_too_deep_unary(tmp_path):
    # 70 minus signs from column 11; the 65th is at column 10 + 65
    text = "const a = 1;\nconst b = " + "-" * 70 + "1;\n"
    expect(single(tmp_path, text), Code.TOO_DEEP, 2, 75, "more than 64 unary operators")


def test_too_deep_not_triggered_by_a_comment_rule(tmp_path):
    # a separator comment of 70 dashes is not 70 unary minus signs
    path = write(tmp_path, "main.hhv", "// " + "-" * 70 + "\nconst a = 1;\n")
    load(path)


@pytest.mark.parametrize("prefix", [
    "/* a comment */ ",
    'import "some_file.hhv"; ',
], ids=["block-comment", "string"])
def test_too_deep_column_after_comment_or_string(tmp_path, prefix):
    # the 65th bracket follows the prefix and "const b = " and 64 brackets
    text = prefix + "const b = " + "(" * 70 + "1" + ")" * 70 + ";\n"
    column = len(prefix) + len("const b = ") + 65
    expect(single(tmp_path, text), Code.TOO_DEEP, 1, column, "nested deeper than 64")


# ---------------------------------------------------------------- imports and data files


@pytest.mark.parametrize("text, column, fragment", [
    ('const a = 1;\nimport "missing.hhv";\n', 8, "cannot import 'missing.hhv'"),
    ('const a = 1;\nfrom "missing.toml" import M;\n', 6, "cannot import 'missing.toml'"),
], ids=["spec", "data"])
def test_file_not_found(tmp_path, text, column, fragment):
    expect(single(tmp_path, text), Code.FILE_NOT_FOUND, 2, column, fragment)


def test_import_cycle(tmp_path):
    d = single(tmp_path, 'import "b.hhv";\n', name="a.hhv",
               files={"b.hhv": 'const q = 1;\nimport "a.hhv";\n'})
    expect(d, Code.IMPORT_CYCLE, 2, 8, "import cycle: a.hhv -> b.hhv -> a.hhv", file="b.hhv")


def test_import_outside_root(tmp_path):
    write(tmp_path, "x.hhv", "const x = 1;\n")  # it exists, but outside the root
    d = single(tmp_path, 'const a = 1;\nimport "../x.hhv";\n', name="root/main.hhv")
    expect(d, Code.IMPORT_OUTSIDE_ROOT, 2, 8, "'../x.hhv' is outside the import root")


def data_error(tmp_path: Path, toml: str) -> Diagnostic:
    """The one diagnostic of importing ``M`` from a data file ``d.toml`` holding ``toml``."""
    return single(tmp_path, 'from "d.toml" import M;\n', files={"d.toml": toml})


def test_data_file(tmp_path):
    d = data_error(tmp_path, "a = 1\nM = = 2\n")
    expect(d, Code.DATA_FILE, 2, 5, "invalid TOML", file="d.toml")


def test_data_file_error_at_end_of_document(tmp_path):
    # tomllib says "(at end of document)": the caret goes just after "M = [1, 2", not at 1:1
    d = data_error(tmp_path, "a = 1\nM = [1, 2\n")
    expect(d, Code.DATA_FILE, 2, 10, "Unclosed array", file="d.toml")
    assert "end of document" not in d.message


def test_bad_matrix_shape_in_data_file(tmp_path):
    d = data_error(tmp_path, "a = 1\nM = [[1, 2], [3]]\n")
    expect(d, Code.BAD_MATRIX_SHAPE, 2, 1, "row 2 of 'M'", file="d.toml")


def test_non_numeric_in_data_file(tmp_path):
    d = data_error(tmp_path, 'a = 1\nM = [[1, "a"], [3, 4]]\n')
    expect(d, Code.NON_NUMERIC, 2, 1, "holds the string 'a'", file="d.toml")


def test_wrong_kind_data_table_points_at_its_header(tmp_path):
    d = data_error(tmp_path, "a = 1\n[M]\nq = 1\n")
    assert (d.code, d.span.line) == (Code.WRONG_KIND, 2), _describe(d)
    assert d.span.column in (1, 2), _describe(d)
    assert "'M' is a table" in d.message


def test_unknown_name_data_key(tmp_path):
    d = single(tmp_path, 'const a = 1;\nfrom "d.toml" import M, N;\n', files={"d.toml": "M = 1\n"})
    expect(d, Code.UNKNOWN_NAME, 2, 25, "has no key 'N'")


def test_error_in_imported_file_names_that_file(tmp_path):
    d = single(tmp_path, 'import "b.hhv";\n', files={"b.hhv": "const a = 1;\nconst b = a + c;\n"})
    expect(d, Code.UNKNOWN_NAME, 2, 15, "unknown name 'c'", file="b.hhv")


# ---------------------------------------------------------------- names


def test_unknown_name(tmp_path):
    d = single(tmp_path, "const a = 1;\nconst b = a + c;\n")
    expect(d, Code.UNKNOWN_NAME, 2, 15, "unknown name 'c'")


def test_duplicate_name(tmp_path):
    d = single(tmp_path, "const a = 1;\nconst a = 2;\n")
    expect(d, Code.DUPLICATE_NAME, 2, 7, "'a' is already declared at line 1")


def test_duplicate_mode(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.DUPLICATE_MODE, 4, 8, "mode 'm' is already declared at line 3")


@pytest.mark.parametrize("line5, column, fragment", [
    ("  edge m -> n;", 13, "edge to unknown mode 'n'"),
    ("  edge n -> m;", 8, "edge from unknown mode 'n'"),
], ids=["to", "from"])
def test_unknown_mode(tmp_path, line5, column, fragment):
    d = single(tmp_path, f"""\
        automaton A {{
          state x [m];
          mode m {{ flow {{ der(x) = 0; }} }}
          initial m {{ x in point(0 [m]); }}
        {line5}
        }}
        """)
    expect(d, Code.UNKNOWN_MODE, 5, column, fragment)


def test_unknown_mode_initial(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
          initial q { x in point(0 [m]); }
        }
        """)
    expect(d, Code.UNKNOWN_MODE, 4, 11, "unknown mode 'q'")


# ---------------------------------------------------------------- shapes and values


def test_dimension_mismatch(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [2];
          mode m {
            flow { der(x) = [1; 2; 3]; }
          }
          initial m { x in point([0; 0]); }
        }
        """)
    expect(d, Code.DIMENSION_MISMATCH, 4, 21, "der(x) is 2x1 but the right-hand side is 3x1")


@pytest.mark.parametrize("value, column, fragment", [
    ("[1, 2; 3]", 18, "rows must have the same width: 2 and 1"),
    ("[[1; 2], 3]", 20, "blocks in one row must have the same height: 2 and 1"),
], ids=["width", "height"])
def test_bad_matrix_shape(tmp_path, value, column, fragment):
    d = single(tmp_path, f"const a = 1;\nconst M = {value};\n")
    expect(d, Code.BAD_MATRIX_SHAPE, 2, column, fragment)


def test_non_numeric(tmp_path):
    d = single(tmp_path, 'const a = 1;\nconst b = 1 + "two";\n')
    expect(d, Code.NON_NUMERIC, 2, 15, 'found the string "two"')


@pytest.mark.parametrize("value, column, fragment", [
    ("1e308 * 1e308", 11, "product is not finite"),
    ("1 / 0", 15, "division by zero"),
    ("1e400", 11, "number 1e400 is too large"),
], ids=["overflow", "division-by-zero", "literal"])
def test_non_finite(tmp_path, value, column, fragment):
    d = single(tmp_path, f"const a = 1;\nconst b = {value};\n")
    expect(d, Code.NON_FINITE, 2, column, fragment)


def test_non_finite_product_emits_no_runtime_warning(tmp_path):
    # the diagnostic is the whole report: numpy's overflow warning must not leak
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = single(tmp_path, "const a = 1;\nconst b = 1e308 * 1e308;\n")
    expect(d, Code.NON_FINITE, 2, 11, "product is not finite")
    assert [str(w.message) for w in caught] == []


def test_singular_matrix(tmp_path):
    d = single(tmp_path, "const a = 1;\nconst b = inv(zeros(2, 2));\n")
    expect(d, Code.SINGULAR_MATRIX, 2, 15, "singular")


def test_dimension_mismatch_inverse_of_empty_matrix(tmp_path):
    # a diagnostic, not numpy's LinAlgError
    d = single(tmp_path, "const a = 1;\nconst b = inv(zeros(0, 0));\n")
    expect(d, Code.DIMENSION_MISMATCH, 2, 15, "inv() of an empty matrix")


@pytest.mark.parametrize("state, initial, fragment", [
    ("[1]", "box(1, 0)", "lower bound exceeds its upper bound"),
    ("[2]", "ellipsoid([0; 0], [1, 0; 0, -1])", "not positive semidefinite"),
], ids=["box", "ellipsoid"])
def test_bad_set(tmp_path, state, initial, fragment):
    d = single(tmp_path, f"""\
        automaton A {{
          state x {state};
          mode m {{ flow {{ der(x) = 0; }} }}
          initial m {{ x in {initial}; }}
        }}
        """)
    expect(d, Code.BAD_SET, 4, 20, fragment)


def test_bad_arguments(tmp_path):
    d = single(tmp_path, "const a = 1;\nconst b = zeros(1, 2, 3);\n")
    expect(d, Code.BAD_ARGUMENTS, 2, 11, "zeros() takes 1 or 2 arguments, got 3")


# ---------------------------------------------------------------- units


def test_unit_mismatch(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m {
            flow { der(x) = 0; }
            inv { x < 3 [rad]; }
          }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.UNIT_MISMATCH, 5, 11, "'m' against 'rad'")


def test_unit_mismatch_initial_set(tmp_path):
    # a set written with explicit units must agree with the state it bounds
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
          initial m { x in point(5 [s]); }
        }
        """)
    assert (d.code, d.span.line) == (Code.UNIT_MISMATCH, 4), _describe(d)
    assert 20 <= d.span.column <= 26, _describe(d)  # on point(...) or on 5 [s]


def test_a_zero_flow_keeps_its_unit(tmp_path):
    # `der(x) = 0` fits any state, but a zero written with a unit is checked like any
    # other right-hand side (it was broadcast without its unit, and accepted)
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0 [kg]; } }
          initial m { x in point(0 [m]); }
        }
        """)
    assert (d.code, d.span.line, d.span.column) == (Code.UNIT_MISMATCH, 3, 28), _describe(d)


def test_unit_mismatch_disturbance_bound(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          input disturbance w [m/s] in box(-1 [m], 1 [m]);
          mode m { flow { der(x) = w; } }
          initial m { x in point(0 [m]); }
        }
        """)
    assert (d.code, d.span.line) == (Code.UNIT_MISMATCH, 3), _describe(d)
    assert 32 <= d.span.column <= 37, _describe(d)  # on box(...) or on -1 [m]


def test_unknown_unit(tmp_path):
    d = single(tmp_path, "const a = 1;\nconst b = 2 [furlong];\n")
    expect(d, Code.UNKNOWN_UNIT, 2, 14, "unknown unit 'furlong'")


def test_unknown_unit_power_out_of_range(tmp_path):
    # (1000 m)^400 would overflow a float: a diagnostic, not an OverflowError
    d = single(tmp_path, "const a = 1;\nconst b = 1 [km^400];\n")
    expect(d, Code.UNKNOWN_UNIT, 2, 14, "unit power 400 is out of range")


# ---------------------------------------------------------------- modes: flows, outputs, init


def test_output_driven_twice(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          output signal y [m];
          mode m {
            flow { der(x) = 0; }
            output { y = x; y = x; }
          }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.OUTPUT_DRIVEN_TWICE, 6, 21, "output 'y' is already set at line 6")


def test_flow_twice(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m {
            flow { der(x) = 0; der(x) = 1 [m/s]; }
          }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.FLOW_TWICE, 4, 24, "the flow of 'x' is already given at line 4")


def test_missing_flow(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          state z [m];
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); z in point(0 [m]); }
        }
        """)
    expect(d, Code.MISSING_FLOW, 4, 8, "mode 'm' gives no flow for state 'z'")


def test_missing_initial_set(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          state z [m];
          mode m { flow { der(x) = 0; der(z) = 0; } }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.MISSING_INITIAL_SET, 5, 11, "no initial set for z in mode 'm'")


def test_missing_output(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          output signal y [m];
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.MISSING_OUTPUT, 4, 8, "mode 'm' sets no value for output 'y'")


def test_no_initial_mode(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
        }
        """)
    expect(d, Code.NO_INITIAL_MODE, 1, 11, "automaton 'A' has no initial mode")


def test_wrong_kind(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          input signal u [m/s];
          mode m {
            flow { der(x) = u; der(u) = 0; }
          }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.WRONG_KIND, 5, 28, "'u' is not a state")


# ---------------------------------------------------------------- edges


def test_unknown_event(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          input event e : {go};
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
          edge m -> m on stop;
        }
        """)
    expect(d, Code.UNKNOWN_EVENT, 6, 18, "'stop' is not a value of any discrete input")


def test_not_linear(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
          edge m -> m when x*x < 1;
        }
        """)
    expect(d, Code.NOT_LINEAR, 5, 20, "must be linear")


# ---------------------------------------------------------------- systems


def test_unknown_component(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
        }
        system S = A || B;
        """)
    expect(d, Code.UNKNOWN_COMPONENT, 6, 17, "unknown automaton 'B'")


@pytest.mark.parametrize("input_, fragment", [
    ("input event u : {go};", "connects a discrete port to a continuous one"),
    ("input signal u [3];", "output has dimension 1, input 3"),
], ids=["signal-to-event", "dimensions"])
def test_connection_mismatch(tmp_path, input_, fragment):
    d = single(tmp_path, f"""\
        automaton A {{ state x [1]; output signal y [1] = x;
                       mode m {{ flow {{ der(x) = 0; }} }} initial m {{ x in point(0); }} }}
        automaton B {{ state z [1]; {input_}
                       mode n {{ flow {{ der(z) = 0; }} }} initial n {{ z in point(0); }} }}
        system S = A || B {{
          connect A.y -> B.u;
        }}
        """)
    expect(d, Code.CONNECTION_MISMATCH, 6, 3, fragment)


def test_connection_mismatch_is_reported_once(tmp_path):
    # the failed explicit connection must not be retried as a by-name connection of B.y
    d = single(tmp_path, """\
        automaton A { state x [1]; output signal y [1] = x;
                      mode m { flow { der(x) = 0; } } initial m { x in point(0); } }
        automaton B { state z [1]; input signal y [3];
                      mode n { flow { der(z) = 0; } } initial n { z in point(0); } }
        system S = A || B {
          connect A.y -> B.y;
        }
        """)
    expect(d, Code.CONNECTION_MISMATCH, 6, 3, "output has dimension 1, input 3")


def test_input_driven_twice(tmp_path):
    d = single(tmp_path, """\
        automaton A { state x [m]; output signal y [m] = x; output signal w [m] = x;
                      mode m { flow { der(x) = 0; } } initial m { x in point(0 [m]); } }
        automaton B { state z [m]; input signal u [m];
                      mode n { flow { der(z) = 0; } } initial n { z in point(0 [m]); } }
        system S = A || B {
          connect A.y -> B.u;
          connect A.w -> B.u;
        }
        """)
    expect(d, Code.INPUT_DRIVEN_TWICE, 7, 3, "input 'B.u' is already connected at line 6")


# ---------------------------------------------------------------- properties

TWO_AUTOMATA = """\
automaton A { state x [m]; mode m { flow { der(x) = 0; } } initial m { x in point(0 [m]); } }
automaton B { state z [m]; mode n { flow { der(z) = 0; } } initial n { z in point(0 [m]); } }
system S = A || B;
"""


def property_error(tmp_path: Path, options: str) -> Diagnostic:
    """The one diagnostic of a property on line 4 whose options start at column 44."""
    line4 = f"property p on S: always A.x < 1 [m] with {{ {options} }};\n"
    return single(tmp_path, TWO_AUTOMATA + line4)


def test_bad_option(tmp_path):
    d = property_error(tmp_path, "foo = 1 [s];")
    expect(d, Code.BAD_OPTION, 4, 44, "unknown option 'foo'")


def test_bad_option_not_positive(tmp_path):
    d = property_error(tmp_path, "step = -1 [s];")
    expect(d, Code.BAD_OPTION, 4, 51, "step must be positive")


@pytest.mark.parametrize("value, message", [
    ("-1", "falsify must be a whole number, 0 or more"),
    ("2.5", "falsify must be a whole number, 0 or more"),
    ("3 [s]", "unit mismatch in falsify"),
])
def test_bad_falsify(tmp_path, value, message):
    d = property_error(tmp_path, f"falsify = {value};")
    expect(d, Code.BAD_OPTION if "whole" in message else Code.UNIT_MISMATCH, 4, 54, message)


def test_falsify_only_on_always(tmp_path):
    d = single(tmp_path, TWO_AUTOMATA + "property p on S: never A.x > 1 [m] "
               "with { falsify = 3; };\n")
    expect(d, Code.BAD_OPTION, 4, 43, "'falsify' is an option of 'always' properties")


def test_falsify_is_read(tmp_path):
    path = tmp_path / "f.hhv"
    path.write_text(TWO_AUTOMATA + "property p on S: always A.x < 1 [m] "
                    "with { horizon = 1 [s]; falsify = 7; };\n")
    (prop,) = load(path).own_properties()
    assert prop.falsify == 7


def test_not_constant(tmp_path):
    d = property_error(tmp_path, "horizon = A.x;")
    # the caret is on the state 'x' of 'A.x'
    expect(d, Code.NOT_CONSTANT, 4, 56, "'x' is a state, not a constant")


def test_not_constant_set_bound(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          input disturbance w [m] in box(0 [m], x);
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
        }
        """)
    expect(d, Code.NOT_CONSTANT, 3, 41, "'x' is a state, not a constant")


# ---------------------------------------------------------------- many errors


def test_all_independent_errors_are_reported(tmp_path):
    error = load_error(tmp_path, """\
        const a = b;
        const c = 1 [furlong];
        const d = zeros(1, 2, 3);
        """)
    found = [(d.code, d.span.line, d.span.column) for d in error.diagnostics]
    assert found == [(Code.UNKNOWN_NAME, 1, 11), (Code.UNKNOWN_UNIT, 2, 14),
                     (Code.BAD_ARGUMENTS, 3, 11)], _listing(error)


def test_all_independent_errors_in_one_automaton_are_reported(tmp_path):
    error = load_error(tmp_path, """\
        automaton A {
          state x [m];
          mode m {
            flow { der(x) = q; }
            inv { x < 3 [rad]; }
          }
          initial m { x in point(0 [m]); }
          edge m -> m on stop;
        }
        """)
    found = [(d.code, d.span.line, d.span.column) for d in error.diagnostics]
    assert found == [(Code.UNKNOWN_NAME, 4, 21), (Code.UNIT_MISMATCH, 5, 11),
                     (Code.UNKNOWN_EVENT, 8, 18)], _listing(error)


@pytest.mark.parametrize("declaration, use, code, column", [
    ("state x (p [furlong]);", "der(x) = 0;", Code.UNKNOWN_UNIT, 15),
    ("state x [deg];", "der(x) = 0;", Code.UNIT_MISMATCH, 12),
    ("state x [0];", "der(x) = 0;", Code.DIMENSION_MISMATCH, 11),
], ids=["unknown-unit", "incoherent-unit", "empty-vector"])
def test_failed_state_declaration_is_reported_once(tmp_path, declaration, use, code, column):
    # later uses of a state whose declaration failed must not add "unknown state" errors
    d = single(tmp_path, f"""\
        automaton A {{
          {declaration}
          mode m {{ flow {{ {use} }} }}
          initial m {{ x in point(0); }}
        }}
        """)
    assert (d.code, d.span.line, d.span.column) == (code, 2, column), _describe(d)


@pytest.mark.parametrize("declaration, use, code, column", [
    ("input signal u (a [furlong]);", "flow { der(x) = u; }", Code.UNKNOWN_UNIT, 22),
    ("output signal y [0];", "flow { der(x) = 0; } output { y = x; }", Code.DIMENSION_MISMATCH,
     19),
], ids=["input-signal", "output-signal"])
def test_failed_port_declaration_is_reported_once(tmp_path, declaration, use, code, column):
    d = single(tmp_path, f"""\
        automaton A {{
          state x [m];
          {declaration}
          mode m {{ {use} }}
          initial m {{ x in point(0 [m]); }}
        }}
        """)
    assert (d.code, d.span.line, d.span.column) == (code, 3, column), _describe(d)


def test_failed_event_declaration_is_reported_once(tmp_path):
    d = single(tmp_path, """\
        automaton A {
          state x [m];
          input event e : {go, go};
          mode m { flow { der(x) = 0; } }
          initial m { x in point(0 [m]); }
          edge m -> m on go;
        }
        """)
    expect(d, Code.DUPLICATE_NAME, 3, 24, "value 'go' is listed twice")


# ---------------------------------------------------------------- command line

BAD_SPEC = "const a = 1;\nconst b = a + c;\n"


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hhv", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def _assert_rendered(stderr: str, path: Path) -> None:
    assert f"{path}:2:15: error[HHV010]:" in stderr, stderr
    assert "2 | const b = a + c;" in stderr, stderr
    assert re.search(r"^\s*\|\s*\^\s*$", stderr, flags=re.MULTILINE), stderr
    assert "Traceback" not in stderr, stderr
    assert stderr.count("error[HHV") == 1, stderr  # reported once


def test_cli_check_bad_spec(tmp_path):
    path = write(tmp_path, "bad.hhv", BAD_SPEC)
    result = _run("check", str(path), cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    _assert_rendered(result.stderr, path)


def test_cli_show_bad_spec(tmp_path):
    path = write(tmp_path, "bad.hhv", BAD_SPEC)
    result = _run("show", str(path), cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    _assert_rendered(result.stderr, path)
    assert result.stdout == ""


def test_cli_show_bad_spec_writes_no_output_file(tmp_path):
    path = write(tmp_path, "bad.hhv", BAD_SPEC)
    out = tmp_path / "out.json"
    result = _run("show", str(path), "--format", "json", "-o", str(out), cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    _assert_rendered(result.stderr, path)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.hhv"]


def _caret_column(rendered: str) -> tuple[str, int]:
    """The excerpt line of a rendered diagnostic (after its gutter) and the 1-based
    column in it that the caret points at."""
    source, caret = rendered.splitlines()[1:3]
    start = source.index("| ") + 2
    return source[start:], caret.index("^") - start + 1


@pytest.mark.parametrize("breaker", ["\f", "\v", "\x1c", "\x85", "\u2028", "\u2029"])
def test_the_excerpt_splits_lines_where_the_parser_does(tmp_path, breaker):
    """A form feed (whitespace to the grammar) or U+2028 (in a comment) is no line break
    for the parser's line count; str.splitlines broke there and showed another line."""
    text = f"const a = 1; // {breaker} x\nconst b = foo;\n"
    with pytest.raises(SpecError) as error:
        load(write(tmp_path, "s.hhv", text))
    (diagnostic,) = error.value.diagnostics
    source, column = _caret_column(hhv.errors.render(diagnostic))
    assert source == "const b = foo;" and source[column - 1:].startswith("foo")


def test_a_long_lines_excerpt_is_cut_around_the_error(tmp_path):
    text = "const a = " + "1 + " * 100 + "foo;\n"
    with pytest.raises(SpecError) as error:
        load(write(tmp_path, "s.hhv", text))
    (diagnostic,) = error.value.diagnostics
    assert diagnostic.span.column == 411
    source, column = _caret_column(hhv.errors.render(diagnostic))
    assert len(source) <= hhv.errors.EXCERPT_WIDTH + 8 and source.startswith("... ")
    assert source[column - 1:].startswith("foo")


def test_a_file_that_is_not_utf8_is_one_error_result_at_its_first_bad_byte(tmp_path):
    """It ended `hhv check` with a bare usage error: no location, no code, and no report
    for the other files."""
    (tmp_path / "good.hhv").write_text("const a = 1;\n")
    (tmp_path / "latin1.hhv").write_bytes(b"const a = 1;\r\nconst b = 2; // caf\xe9\n")
    result = _run("check", "--format", "json", str(tmp_path), cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"{tmp_path / 'latin1.hhv'}:2:20: error[HHV005]: not UTF-8 text (byte 0xe9)" \
        in result.stderr
    source, column = _caret_column(result.stderr)
    assert source[column - 1] == "\ufffd"
    import json
    files = [r["file"] for r in json.loads(result.stdout)["results"]]
    assert sorted(Path(f).name for f in files) == ["latin1.hhv"]   # good.hhv: no property


def test_a_byte_order_mark_is_read_as_nothing(tmp_path):
    path = tmp_path / "bom.hhv"
    path.write_bytes(b"\xef\xbb\xbfconst a = 1;\nconst b = foo;\n")
    with pytest.raises(SpecError) as error:
        load(path)
    (diagnostic,) = error.value.diagnostics
    assert (diagnostic.code, diagnostic.span.line, diagnostic.span.column) == \
        (Code.UNKNOWN_NAME, 2, 11)


def test_an_import_through_a_symbolic_link_names_the_file_it_read(tmp_path):
    """link -> real/sub; link/a.hhv imports "../b.hhv", which is real/b.hhv (the
    importer's folder is real/sub). The diagnostic named b.hhv, another file, and quoted
    its line."""
    write(tmp_path, "real/b.hhv", "const ok = 1;\nconst bad = undefined_b;\n")
    write(tmp_path, "b.hhv", "const decoy = 1;\nconst decoy2 = 2;\n")
    write(tmp_path, "real/sub/a.hhv", 'import "../b.hhv";\n')
    (tmp_path / "link").symlink_to(tmp_path / "real" / "sub", target_is_directory=True)
    with pytest.raises(SpecError) as error:
        load(tmp_path / "link" / "a.hhv", import_root=tmp_path)
    (diagnostic,) = error.value.diagnostics
    assert Path(diagnostic.span.path).resolve() == (tmp_path / "real" / "b.hhv").resolve()
    assert "const bad = undefined_b;" in hhv.errors.render(diagnostic)


@pytest.mark.parametrize("terms", [3000, 20000])   # too deep for elaboration; for parsing
def test_a_sum_too_long_is_HHV004_at_its_declaration(tmp_path, terms):
    """It was reported at 1:1, on whatever declaration stood there."""
    text = "const ok = ----1;\n\n\nconst d = " + "1 - " * terms + "1;\n"
    with pytest.raises(SpecError) as error:
        load(write(tmp_path, "s.hhv", text))
    (diagnostic,) = error.value.diagnostics
    assert (diagnostic.code, diagnostic.span.line, diagnostic.span.column) == \
        (Code.TOO_DEEP, 4, 1)
