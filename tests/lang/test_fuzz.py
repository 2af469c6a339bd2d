"""Fuzzing the front end: mutated bundled specs meet a diagnostic, never a traceback.

Each case deletes, duplicates or swaps tokens of one bundled spec and loads it
(its imports are read from disk as usual). The only acceptable outcomes are a
model or a SpecError whose diagnostics all render.
"""

import re
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hhv.errors import SpecError, render
from hhv.lang.loader import load

SPECS = Path(__file__).resolve().parents[2] / "specs" / "helicopter"
FILES = sorted(SPECS.glob("*.hhv"))
TEXTS = {path: path.read_text() for path in FILES}
TOKEN = re.compile(r"\s+|//[^\n]*|[A-Za-z_][A-Za-z0-9_]*|[0-9.]+(?:[eE][-+]?[0-9]+)?"
                   r"|\"[^\"]*\"|:=|->|\|\||[<>=!]=|.", re.DOTALL)
TOKENS = {path: TOKEN.findall(text) for path, text in TEXTS.items()}


@st.composite
def mutated_spec(draw):
    path = draw(st.sampled_from(FILES))
    tokens = list(TOKENS[path])
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "duplicate", "swap"]))
        i = draw(st.integers(0, len(tokens) - 1))
        if kind == "delete":
            del tokens[i]
        elif kind == "duplicate":
            tokens.insert(i, tokens[i])
        else:
            j = draw(st.integers(0, len(tokens) - 1))
            tokens[i], tokens[j] = tokens[j], tokens[i]
    return path, "".join(tokens)


@settings(max_examples=2000, deadline=5000, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutated_spec())
def test_mutated_specs_get_diagnostics_not_tracebacks(case):
    path, text = case
    try:
        load(path, text=text)
    except SpecError as error:
        assert error.diagnostics
        for diagnostic in error.diagnostics:
            assert diagnostic.code.value.startswith("HHV")
            assert render(diagnostic, text if diagnostic.span.path == path else None)
