"""Run the analyses on every property of every spec file under some paths.

Each property kind is dispatched to the analysis registered for it in
:data:`ANALYSES` (every kind has one).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

from hhv.check.certificates import ANALYSES as CERTIFICATE_ANALYSES
from hhv.check.discrete import ANALYSES as DISCRETE_ANALYSES
from hhv.check.reachability import ANALYSES as REACHABILITY_ANALYSES
from hhv.check.verdict import Report, Result, Verdict
from hhv.compose.product import analysed_product
from hhv.errors import SpecError, UsageError
from hhv.lang.loader import load
from hhv.model.property import Property, PropertyKind
from hhv.model.system import Model

#: An analysis takes the loaded model and one of its properties and returns a result.
Analysis = Callable[[Model, Property], Result]

#: The analysis for each property kind.
ANALYSES: dict[PropertyKind, Analysis] = {**DISCRETE_ANALYSES, **CERTIFICATE_ANALYSES,
                                          **REACHABILITY_ANALYSES}


def collect_spec_files(paths: list[str]) -> list[Path]:
    """Every ``.hhv`` file given, or found under the given folders, sorted per folder."""
    found: list[Path] = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            found.extend(sorted(p for p in path.rglob("*.hhv") if p.is_file()))
        elif path.is_file():
            if path.suffix != ".hhv":
                raise UsageError(f"{path}: not a spec file (expected the suffix .hhv)")
            found.append(path)
        else:
            raise UsageError(f"{path}: no such file or folder")
    unique: dict[Path, None] = {}
    for path in found:
        unique.setdefault(path, None)
    return list(unique)


def check_file(path: Path, import_root: Path | None = None) -> list[Result]:
    """Load one spec file and check each property it declares."""
    start = time.perf_counter()
    try:
        model = load(path, import_root=import_root)
    except SpecError as error:
        first = error.diagnostics[0]
        count = len(error.diagnostics)
        message = f"{first.span.path}:{first.span.line}:{first.span.column}: {first.message}"
        if count > 1:
            message += f" (and {count - 1} more)"
        return [Result(str(path), None, None, Verdict.ERROR, "elaboration",
                       time.perf_counter() - start, message,
                       diagnostics=tuple(error.diagnostics))]
    return [covering(model, prop, ANALYSES[prop.kind](model, prop))
            for prop in model.own_properties()]


def covering(model: Model, prop: Property, result: Result) -> Result:
    """``result``, or unknown where it rests on the collapsed product covering every run
    and it does not.

    The discrete and reachability analyses read the collapsed product. When some run
    ends at an instant where time cannot pass (Product.dead_ends: a time-lock or a
    zero-time cycle), the collapsed product has no mode for its last state, so a
    verdict drawn from all of its paths or sets (a proof, or the refutation of an
    existential property) may be false. A verdict with a witness is a run of the
    collapsed product replayed on the model, which is a run of the system either way,
    and stands, unless it also claims that no edge can be taken at its end (a deadlock,
    or a time-lock that ends an `eventually` counterexample): the edge into the dead end
    is missing from the collapsed product, so that claim rests on all of its edges. The
    LMI certificates are about one component's loop and stand too.
    """
    if prop.kind in CERTIFICATE_ANALYSES or result.verdict not in (Verdict.PROVED,
                                                                   Verdict.VIOLATED):
        return result
    witness = result.witness if isinstance(result.witness, dict) else {}
    claims_no_edge = prop.kind is PropertyKind.DEADLOCK_FREE or witness.get("ends") == \
        "time-lock"
    if result.witness is not None and not claims_no_edge:
        return result
    dead_ends = analysed_product(model.system(prop.system)).dead_ends
    if not dead_ends:
        return result
    return replace(result, verdict=Verdict.UNKNOWN, margin=None, message=(
        f"some run ends at an instant where time cannot pass ({dead_ends[0]}), which the "
        f"collapsed product does not represent; on it the analysis found: "
        f"{result.verdict.value}: {result.message}"))


def check_paths(paths: list[str], import_root: Path | None = None) -> Report:
    """Check every spec file under ``paths``; raises UsageError on a missing path."""
    report = Report()
    for path in collect_spec_files(paths):
        report.files.append(str(path))
        report.results.extend(check_file(path, import_root))
    return report
