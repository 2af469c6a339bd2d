"""Verdicts with their evidence, and the report of one ``hhv check`` run."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from hhv.errors import Diagnostic


class Verdict(str, Enum):
    """The outcome for one property.

    ``proved`` comes with a certificate and a margin, ``violated`` with a
    witness that replays the violation, ``unknown`` with the reason; ``error``
    means the spec could not be analysed at all.
    """

    PROVED = "proved"
    VIOLATED = "violated"
    UNKNOWN = "unknown"
    ERROR = "error"


@dataclass(frozen=True)
class Result:
    """One line of the report: a property of a system in a file, and its verdict."""

    file: str
    system: str | None
    property: str | None
    verdict: Verdict
    method: str
    time_s: float
    message: str
    margin: float | None = None
    witness: Any = None
    diagnostics: tuple[Diagnostic, ...] = ()  # why the spec is invalid (verdict error)
    certificate: Any = None  # what the analysis computed: for proved, the evidence (solver,
    #                          matrices, sets, margins); for unknown, what it found, labelled
    approximation: str | None = None  # the named approximation the verdict is about
    #                                   (the property's `linearised`), None: the model itself

    def as_json(self) -> dict:
        data = {
            "file": self.file, "system": self.system, "property": self.property,
            "verdict": self.verdict.value, "method": self.method,
            "time_s": round(self.time_s, 6), "margin": self.margin,
            "message": self.message, "witness": self.witness,
            "certificate": self.certificate, "approximation": self.approximation,
        }
        if self.diagnostics:
            data["diagnostics"] = [{
                "code": d.code.value, "path": str(d.span.path), "line": d.span.line,
                "column": d.span.column, "message": d.message,
            } for d in self.diagnostics]
        return data


#: Exit codes of ``hhv check``; docs/cli.md is the contract.
EXIT_PROVED, EXIT_VIOLATED, EXIT_INVALID, EXIT_UNKNOWN, EXIT_INTERNAL = 0, 1, 2, 3, 4


@dataclass
class Report:
    """All results of one run, in the order the files and properties were met."""

    results: list[Result] = field(default_factory=list)
    files: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, int]:
        """Results per verdict, and ``approximate``: how many of the proved and violated
        ones are about a named approximation rather than the model."""
        counts = {v.value: 0 for v in Verdict}
        counts["approximate"] = 0
        for result in self.results:
            counts[result.verdict.value] += 1
            if result.approximation and result.verdict in (Verdict.PROVED, Verdict.VIOLATED):
                counts["approximate"] += 1
        return counts

    def exit_code(self, allow_unknown: bool = False) -> int:
        """2 if any input was invalid, else 1 if any property is violated, else 3
        if any is unknown (0 with ``allow_unknown``), else 0."""
        counts = self.summary()
        if counts["error"]:
            return EXIT_INVALID
        if counts["violated"]:
            return EXIT_VIOLATED
        if counts["unknown"] and not allow_unknown:
            return EXIT_UNKNOWN
        return EXIT_PROVED
