"""Data files: matrices and constants in TOML, read without executing anything.

A top-level key holds a number (a 1x1 constant), an array of numbers (a column
vector) or an array of equal-length arrays of numbers (a matrix, row by row).
Tables and strings may appear for documentation; importing one is an error.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hhv.errors import Code, Diagnostic
from hhv.lang.ast import Span

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: Largest data file accepted, in bytes.
MAX_DATA_BYTES = 20_000_000
#: Largest number of entries in one matrix.
MAX_ELEMENTS = 1_000_000


@dataclass(frozen=True)
class DataFile:
    """The parsed file: raw TOML values and the text, to locate keys."""

    path: Path
    values: dict
    text: str

    def key_span(self, name: str) -> Span:
        match = re.search(rf"^[ \t]*{re.escape(name)}[ \t]*=", self.text, flags=re.MULTILINE) \
            or re.search(rf"^[ \t]*\[[ \t]*{re.escape(name)}[ \t]*\]", self.text, flags=re.MULTILINE)
        if match is None:
            return Span(self.path, 1, 1, 1, 2)
        start = match.start() + len(match.group(0)) - len(match.group(0).lstrip())
        if self.text[start] == "[":
            start = self.text.index(name, start)
        line = self.text.count("\n", 0, start) + 1
        column = start - (self.text.rfind("\n", 0, start) + 1) + 1
        return Span(self.path, line, column, line, column + len(name))


def read_data_file(path: Path, display: Path) -> DataFile | Diagnostic:
    """Read and parse a TOML data file; a diagnostic describes any failure."""
    try:
        size = path.stat().st_size
        if size > MAX_DATA_BYTES:
            return Diagnostic(Code.TOO_LARGE, f"data file is larger than {MAX_DATA_BYTES} bytes",
                              Span(display, 1, 1, 1, 2))
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return Diagnostic(Code.DATA_FILE, "data file is not UTF-8 text", Span(display, 1, 1, 1, 2))
    except OSError as error:
        return Diagnostic(Code.FILE_NOT_FOUND, f"cannot read data file: {(error.strerror or str(error)).lower()}",
                          Span(display, 1, 1, 1, 2))
    try:
        values = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        found = re.search(r"\(at line (\d+), column (\d+)\)", message)
        if found:
            line, column = int(found.group(1)), int(found.group(2))
        else:  # "(at end of document)"
            line = text.count("\n") + (0 if text.endswith("\n") else 1)
            column = len(text.rstrip("\n").rsplit("\n", 1)[-1]) + 1
        message = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", message)
        return Diagnostic(Code.DATA_FILE, f"invalid TOML: {message}",
                          Span(display, line, column, line, column + 1))
    except RecursionError:
        return Diagnostic(Code.TOO_DEEP, "data file is nested too deeply", Span(display, 1, 1, 1, 2))
    return DataFile(display, values, text)


def data_value(data: DataFile, name: str) -> np.ndarray | Diagnostic:
    """The matrix stored under top-level key ``name``, as a 2-D float array."""
    span = data.key_span(name)
    if name not in data.values:
        known = ", ".join(sorted(data.values)) or "none"
        return Diagnostic(Code.UNKNOWN_NAME, f"data file {data.path} has no key '{name}'", span,
                          hint=f"its keys are: {known}")
    raw = data.values[name]
    if isinstance(raw, dict):
        return Diagnostic(Code.WRONG_KIND, f"'{name}' is a table, not a number or matrix", span)
    if _is_number(raw):
        rows = [[raw]]
    elif isinstance(raw, list) and all(_is_number(v) for v in raw):
        rows = [[v] for v in raw]
    elif isinstance(raw, list) and all(isinstance(r, list) for r in raw):
        rows = raw
    else:
        return Diagnostic(Code.NON_NUMERIC, f"'{name}' must hold numbers, found {_kind(raw)}", span)
    if not rows or not rows[0]:
        return Diagnostic(Code.BAD_MATRIX_SHAPE, f"'{name}' is empty", span)
    width = len(rows[0])
    if len(rows) * width > MAX_ELEMENTS:
        return Diagnostic(Code.TOO_LARGE, f"'{name}' has more than {MAX_ELEMENTS} entries", span)
    for number, row in enumerate(rows, start=1):
        if len(row) != width:
            return Diagnostic(Code.BAD_MATRIX_SHAPE,
                              f"row {number} of '{name}' has {len(row)} entries, row 1 has {width}",
                              span)
        for value in row:
            if not _is_number(value):
                return Diagnostic(Code.NON_NUMERIC,
                                  f"row {number} of '{name}' holds {_kind(value)}, not a number",
                                  span)
    matrix = np.array(rows, dtype=float)
    if not np.all(np.isfinite(matrix)):
        return Diagnostic(Code.NON_FINITE, f"'{name}' has a non-finite entry", span)
    return matrix


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _kind(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return "a nested or mixed array"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__
