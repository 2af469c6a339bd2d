"""Definition 3.1: components with clashing outputs, modes or states, or reading their own
output, are not composable; the diagnostic points at both declarations."""

import subprocess
import sys
import textwrap

import pytest

from hhv.errors import Code, SpecError, render
from hhv.lang.loader import load

TWO = """\
automaton A {
  state x;
  input signal u;
  output signal y = x;
  mode a1 { flow { der(x) = -x + u; } }
  initial a1 { x in point(0); }
}
automaton B {
  state %(state)s;
  output signal %(output)s = %(state)s;
  mode %(mode)s { flow { der(%(state)s) = -%(state)s; } }
  initial %(mode)s { %(state)s in point(0); }
}
system S = A || B%(body)s
"""


def spec(tmp_path, state="z", output="u", mode="b1", body=";"):
    path = tmp_path / "two.hhv"
    path.write_text(TWO % {"state": state, "output": output, "mode": mode, "body": body})
    return path


def errors(path):
    with pytest.raises(SpecError) as info:
        load(path)
    return info.value.diagnostics


def test_the_base_example_composes(tmp_path):
    system = load(spec(tmp_path)).system("S")
    assert [c.name for c in system.components] == ["A", "B"]


@pytest.mark.parametrize("kind, change, line, other_line", [
    ("state", {"state": "x"}, 9, 2),
    ("mode", {"mode": "a1"}, 11, 5),
    ("output", {"output": "y"}, 10, 4),
])
def test_clash_points_at_both_declarations(tmp_path, kind, change, line, other_line):
    diagnostics = [d for d in errors(spec(tmp_path, **change)) if d.code is Code.NOT_COMPOSABLE]
    assert len(diagnostics) == 1, diagnostics
    found = diagnostics[0]
    assert f"{kind} '" in found.message and "Definition 3.1" in found.message
    assert found.span.line == line
    (note, note_span), = found.notes
    assert note_span.line == other_line and "'A'" in note
    text = render(found)
    assert f"two.hhv:{line}:" in text and f"two.hhv:{other_line}:" in text and "note:" in text


def test_reading_its_own_output_is_a_causality_error(tmp_path):
    body = " {\n  connect A.y -> A.u;\n}"
    found, = errors(spec(tmp_path, output="v", body=body))
    assert found.code is Code.READS_OWN_OUTPUT and found.span.line == 15
    assert found.notes[0][1].line == 4  # the output's declaration


def test_output_maps_read_only_states(tmp_path):
    path = tmp_path / "h.hhv"
    path.write_text(textwrap.dedent("""\
        automaton A {
          state x;
          input signal u;
          output signal y;
          mode a1 { flow { der(x) = -x; } output { y = x + u; } }
          initial a1 { x in point(0); }
        }
        """))
    found, = errors(path)
    assert found.code is Code.WRONG_KIND and "reads only states" in found.message
    assert found.span.line == 5


def test_cli_exits_2_and_shows_both_places(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hhv", "compose", str(spec(tmp_path, mode="a1"))],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stdout == ""
    assert "error[HHV037]" in out.stderr and "note: 'A' declares mode 'a1' here" in out.stderr
    assert "Traceback" not in out.stderr
