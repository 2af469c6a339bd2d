"""Run the analyses on every property of every spec file under some paths.

Each property kind is dispatched to the analysis registered for it in
:data:`ANALYSES` (every kind has one).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from hhv.check.certificates import ANALYSES as CERTIFICATE_ANALYSES
from hhv.check.discrete import ANALYSES as DISCRETE_ANALYSES
from hhv.check.reachability import ANALYSES as REACHABILITY_ANALYSES
from hhv.check.verdict import Report, Result, Verdict
from hhv.compose.product import analysed_product
from hhv.errors import HHVError, SpecError, UsageError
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
    loaded = _load(path, import_root)
    if isinstance(loaded, Result):
        return [loaded]
    return _check(loaded, list(range(len(loaded.own_properties()))))


def _load(path: Path, import_root: Path | None) -> Model | Result:
    """The file's model, or the error result that says why it is invalid."""
    start = time.perf_counter()
    try:
        return load(path, import_root=import_root)
    except SpecError as error:
        first = error.diagnostics[0]
        count = len(error.diagnostics)
        message = f"{first.span.path}:{first.span.line}:{first.span.column}: {first.message}"
        if count > 1:
            message += f" (and {count - 1} more)"
        return Result(str(path), None, None, Verdict.ERROR, "elaboration",
                      time.perf_counter() - start, message,
                      diagnostics=tuple(error.diagnostics))


def _check(model: Model, chosen: list[int]) -> list[Result]:
    """The results of the model's properties ``chosen`` (indices in own_properties)."""
    props = model.own_properties()
    return [_about(props[i], covering(model, props[i], _analysed(model, props[i])))
            for i in chosen]


def _analysed(model: Model, prop: Property) -> Result:
    """The analysis's result, or `unknown` where its arithmetic failed: numbers out of
    the range of doubles (an overflow, a matrix that linear algebra rejects, a solver
    refusing infinite data) are a limit of the analysis, not a verdict."""
    start = time.perf_counter()
    try:
        return ANALYSES[prop.kind](model, prop)
    except Exception as error:  # noqa: BLE001 - only numerical failures are kept
        if not _numerical(error):
            raise
        return Result(str(model.root), prop.system, prop.name, Verdict.UNKNOWN,
                      prop.kind.value, time.perf_counter() - start,
                      f"the analysis's arithmetic failed ({type(error).__name__}: {error}): "
                      "numbers far from 1 (near 1e150 or 1e-150) leave the range of "
                      "doubles; rescale the model's units (with moderate numbers, this is a "
                      "bug of hhv: please report it)")


def _numerical(error: Exception) -> bool:
    """Whether ``error`` is a failure of floating-point arithmetic: a result out of the
    range of doubles (OverflowError, FloatingPointError) or numpy's LinAlgError, anywhere;
    a ZeroDivisionError or ValueError only where numpy, scipy or cvxpy raise it (on
    infinite or NaN data). Raised by hhv's own code, those two are bugs and stay exit 4."""
    if isinstance(error, (OverflowError, FloatingPointError, np.linalg.LinAlgError)):
        return True
    if not isinstance(error, (ZeroDivisionError, ValueError)) or \
            isinstance(error, HHVError) or error.__traceback__ is None:
        return False
    frame = error.__traceback__
    while frame.tb_next is not None:
        frame = frame.tb_next
    module = str(frame.tb_frame.f_globals.get("__name__", ""))
    return module.split(".")[0] in ("numpy", "scipy", "cvxpy")


def _about(prop: Property, result: Result) -> Result:
    """``result``, marked as about the named approximation the property asked for."""
    asked = prop.linearised or (prop.loop is not None and prop.loop.linearised)
    if not asked or result.verdict is Verdict.ERROR:
        return result
    return replace(result, approximation="linearised (the small-angle model)"
                   if prop.kind is PropertyKind.ALWAYS else
                   "linearised (the Jacobian linearisation at the equilibrium)")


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


def check_paths(paths: list[str], import_root: Path | None = None, jobs: int = 1) -> Report:
    """Check every spec file under ``paths``; raises UsageError on a missing path.

    With ``jobs`` > 1 the properties are checked in up to that many processes, forked
    from this one after every file is loaded (where the platform can fork); the report
    is the same, in the same order. The properties that read one reachability run
    (:func:`_tasks`) stay in one process, which computes that run once."""
    report = Report()
    files = collect_spec_files(paths)
    loaded = [_load(path, import_root) for path in files]
    tasks = [(shared, f, chosen) for f, model in enumerate(loaded)
             if isinstance(model, Model) for shared, chosen in _tasks(model)]
    tasks.sort(key=lambda task: not task[0])      # the long ones first (a stable sort)
    found: dict[tuple[int, int], Result] = {}
    workers = min(jobs, len(tasks))
    if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
        # forked, the workers receive the models without pickling (initargs)
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                   initializer=_receive, initargs=(loaded,))
        try:
            for (_shared, f, chosen), results in zip(tasks, pool.map(_run, tasks)):
                found.update({(f, i): r for i, r in zip(chosen, results)})
        finally:
            pool.shutdown(cancel_futures=True)
    else:
        for _shared, f, chosen in tasks:
            found.update({(f, i): r for i, r in zip(chosen, _check(loaded[f], chosen))})
    for f, (path, model) in enumerate(zip(files, loaded)):
        report.files.append(str(path))
        if isinstance(model, Result):
            report.results.append(model)
        else:
            report.results.extend(found[f, i] for i in range(len(model.own_properties())))
    return report


def _tasks(model: Model) -> list[tuple[bool, list[int]]]:
    """The model's properties (indices in own_properties) in groups, each checked in one
    process, and whether the group's properties share a reachability run: the
    reachability properties (`always`, `never`, `eventually`) of one system, horizon,
    step and model (the spec's or the small-angle one) read one run
    (:func:`hhv.check.reachability._reach` keeps it), so they go together; every other
    property alone."""
    shared: dict[tuple, list[int]] = {}
    alone = []
    for i, prop in enumerate(model.own_properties()):
        if prop.kind in REACHABILITY_ANALYSES:
            shared.setdefault((prop.system, prop.horizon, prop.step, prop.linearised),
                              []).append(i)
        else:
            alone.append((False, [i]))
    return [(True, group) for group in shared.values()] + alone


_LOADED: list = []
"""In a worker process of :func:`check_paths`: the loaded models (set by _receive)."""


def _receive(loaded: list) -> None:
    global _LOADED
    _LOADED = loaded
    # Ctrl-C reaches the whole process group: the parent stops the pool, the workers
    # ignore it (or each would print its own traceback)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class WorkerError(Exception):
    """An exception of a worker process of :func:`check_paths` that cannot be passed to
    this process as it is (pickled); the message is its type and text."""


def _run(task: tuple[bool, int, list[int]]) -> list[Result]:
    _shared, f, chosen = task
    try:
        return _check(_LOADED[f], chosen)
    except Exception as error:
        try:
            pickle.loads(pickle.dumps(error))
        except Exception:       # noqa: BLE001 - any failure to pass it on
            raise WorkerError(f"{type(error).__name__}: {error}") from None
        raise


def usable_cpus() -> int:
    """The processors this process may run on (its affinity), fewer where its cgroup's
    CPU quota allows fewer (a container started with --cpus sees every processor of the
    host, and a worker per processor would multiply the memory for nothing)."""
    if hasattr(os, "sched_getaffinity"):
        count = len(os.sched_getaffinity(0))
    else:
        count = os.cpu_count() or 1
    quota = cgroup_cpu_quota()
    if quota is not None:
        count = min(count, math.floor(quota))
    return max(1, count)


CGROUP = Path("/sys/fs/cgroup")


def cgroup_cpu_quota(root: Path = CGROUP) -> float | None:
    """The CPU quota of the cgroup at ``root``, in processors: cgroup v2's ``cpu.max``
    ("quota period", or "max"), else v1's ``cpu/cpu.cfs_quota_us`` over
    ``cpu.cfs_period_us`` (-1: none); None when there is none or it cannot be read."""
    try:
        quota, period = (root / "cpu.max").read_text(encoding="ascii").split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        pass
    try:
        quota = int((root / "cpu" / "cpu.cfs_quota_us").read_text(encoding="ascii"))
        period = int((root / "cpu" / "cpu.cfs_period_us").read_text(encoding="ascii"))
    except (OSError, ValueError):
        return None
    return quota / period if quota > 0 and period > 0 else None
