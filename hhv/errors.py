"""The one error hierarchy of hhv, and the diagnostics shown to users.

Every error a user can cause by writing a spec is a :class:`Diagnostic` with
a code ``HHVnnn``, a message and a source span. They are collected and raised
together in a :class:`SpecError`, so that independent errors in one file are
all reported. :func:`render` prints each one as::

    path:line:col: error[HHV010]: unknown name 'Foo'
       12 |     der(x) = Foo * x;
          |              ^~~
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from hhv.lang.ast import Span


class Code(str, Enum):
    """Diagnostic codes; docs/language.md lists them with an example each."""

    SYNTAX = "HHV001"
    BAD_CHARACTER = "HHV002"
    TOO_LARGE = "HHV003"
    TOO_DEEP = "HHV004"
    FILE_NOT_FOUND = "HHV005"
    IMPORT_CYCLE = "HHV006"
    IMPORT_OUTSIDE_ROOT = "HHV007"
    DATA_FILE = "HHV008"
    UNKNOWN_NAME = "HHV010"
    DUPLICATE_NAME = "HHV011"
    DUPLICATE_MODE = "HHV012"
    UNKNOWN_MODE = "HHV013"
    DIMENSION_MISMATCH = "HHV014"
    BAD_MATRIX_SHAPE = "HHV015"
    NON_NUMERIC = "HHV016"
    UNIT_MISMATCH = "HHV017"
    UNKNOWN_UNIT = "HHV018"
    OUTPUT_DRIVEN_TWICE = "HHV019"
    FLOW_TWICE = "HHV020"
    MISSING_FLOW = "HHV021"
    MISSING_INITIAL_SET = "HHV022"
    UNKNOWN_EVENT = "HHV023"
    NOT_LINEAR = "HHV024"
    SINGULAR_MATRIX = "HHV025"
    BAD_SET = "HHV026"
    WRONG_KIND = "HHV027"
    UNKNOWN_COMPONENT = "HHV028"
    CONNECTION_MISMATCH = "HHV029"
    INPUT_DRIVEN_TWICE = "HHV030"
    BAD_ARGUMENTS = "HHV031"
    NO_INITIAL_MODE = "HHV032"
    NON_FINITE = "HHV033"
    MISSING_OUTPUT = "HHV034"
    BAD_OPTION = "HHV035"
    NOT_CONSTANT = "HHV036"
    NOT_COMPOSABLE = "HHV037"
    READS_OWN_OUTPUT = "HHV038"
    BAD_TEMPORAL = "HHV039"


@dataclass(frozen=True)
class Diagnostic:
    """One error in a spec: code, message, where, an optional hint, and notes.

    ``notes`` are (message, span) pairs that point at related declarations,
    such as the other side of a name clash.
    """

    code: Code
    message: str
    span: Span
    hint: str | None = None
    notes: tuple[tuple[str, Span], ...] = ()

    def sort_key(self) -> tuple:
        return (str(self.span.path), self.span.line, self.span.column, self.code.value)


class HHVError(Exception):
    """Base class of every error hhv raises on purpose."""


class SpecError(HHVError, ValueError):
    """A spec (or a file it imports) is not valid; carries every diagnostic found."""

    def __init__(self, diagnostics: list[Diagnostic]):
        self.diagnostics = sorted(set(diagnostics), key=Diagnostic.sort_key)
        first = self.diagnostics[0]
        super().__init__(f"{_location(first.span)}: {first.message}")

    def __reduce__(self):        # picklable (a worker process of hhv check -j passes it on)
        return SpecError, (self.diagnostics,)


class UsageError(HHVError, ValueError):
    """The command line asks for something that cannot be done."""


def _location(span: Span) -> str:
    return f"{span.path}:{span.line}:{span.column}"


def render(diagnostic: Diagnostic, source: str | None = None) -> str:
    """Format a diagnostic with its source line and a caret under the span.

    Parameters
    ----------
    diagnostic : Diagnostic
        The error to show.
    source : str, optional
        The text of the file; read from ``diagnostic.span.path`` when omitted.
    """
    span = diagnostic.span
    lines = [f"{_location(span)}: error[{diagnostic.code.value}]: {diagnostic.message}"]
    lines.extend(_excerpt(span, source if source is not None else _read_quietly(span.path)))
    for message, note_span in diagnostic.notes:
        lines.append(f"{_location(note_span)}: note: {message}")
        text = source if source is not None and note_span.path == span.path \
            else _read_quietly(note_span.path)
        lines.extend(_excerpt(note_span, text))
    if diagnostic.hint:
        lines.append(f"      = hint: {diagnostic.hint}")
    return "\n".join(lines)


EXCERPT_WIDTH = 200   # characters of a source line shown; a longer one is cut around the span


def _excerpt(span: Span, text: str | None) -> list[str]:
    """The source line of ``span`` and a caret line under it (none if unreadable). Lines
    are split at newlines only, as the parser counts them (a form feed or U+2028 is not a
    line break there); a line longer than EXCERPT_WIDTH is cut around the span."""
    if text is None:
        return []
    source_lines = text.split("\n")
    if not 1 <= span.line <= len(source_lines):
        return []
    line_text = source_lines[span.line - 1].rstrip("\r").expandtabs(1)
    column = span.column
    if len(line_text) > EXCERPT_WIDTH:
        first = max(0, min(column - 1 - EXCERPT_WIDTH // 2, len(line_text) - EXCERPT_WIDTH))
        head = "... " if first else ""
        tail = " ..." if first + EXCERPT_WIDTH < len(line_text) else ""
        line_text = head + line_text[first:first + EXCERPT_WIDTH] + tail
        column += len(head) - first
    gutter = f"{span.line:5d} | "
    width = 1
    if span.end_line == span.line and span.end_column > span.column:
        width = span.end_column - span.column
    width = max(1, min(width, max(1, len(line_text) - column + 1)))
    caret = " " * (column - 1) + "^" + "~" * (width - 1)
    return [gutter + line_text, " " * (len(gutter) - 2) + "| " + caret]


def _read_quietly(path: Path) -> str | None:
    try:
        return Path(path).read_text(encoding="utf-8", errors="replace").removeprefix("\ufeff")
    except OSError:
        return None
