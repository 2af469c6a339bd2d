"""The Fig. 10 mission: the time, peak memory and verdicts of its Inv_R properties.

Runs `hhv check --format json` on specs/helicopter/mission.hhv (flapping and the
discrete properties) and on the findings in docs/examples/ (above_ground, yaw_rate and
mission_ends; speed; attitude; tracking),
each file in its own process, as a user or a CI job runs it, and prints per file the
wall time (start-up and imports included) and the peak resident memory (of the largest
process: `hhv check` forks one worker per processor, `--jobs` of docs/cli.md, and the
kernel reports the largest of them); per property, the verdict, its time, and the
margin or the witness. ``--jobs N`` passes ``-j N`` to `hhv check` (to the baseline's
too when it has the option).

The machine's speed drifts by a factor of several from day to day, so a time is
comparable only with one taken in the same run: ``--baseline REV`` also runs the
files of git revision REV (exported to a temporary folder, its own code and specs) on
the same machine, alternating with the working tree's.

    python benchmarks/bench_mission.py [--repeat N] [--baseline REV] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import os
import io
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = [ROOT / "specs" / "helicopter" / "mission.hhv",
         ROOT / "docs" / "examples" / "mission_findings.hhv",
         ROOT / "docs" / "examples" / "mission_speed.hhv",
         ROOT / "docs" / "examples" / "mission_attitude.hhv",
         ROOT / "docs" / "examples" / "mission_tracking.hhv"]


def run(path: Path, root: Path = ROOT, jobs: int | None = None) -> tuple[float, float, list]:
    """(wall time in s, peak resident memory in MB, results) of one `hhv check` of the
    file ``path`` (relative to ROOT) with the code and specs under ``root``, with
    ``-j jobs`` when given and the code there has the option."""
    has_jobs = "--jobs" in (root / "hhv" / "cli.py").read_text(encoding="utf-8")
    option = ["-j", str(jobs)] if jobs is not None and has_jobs else []
    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "hhv", "check", *option, "--allow-unknown",
                              "--import-root", str(root), "--format", "json",
                              str(root / path.relative_to(ROOT))],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd=root,
                             env={**os.environ, "PYTHONPATH": str(root)})
    out = child.stdout.read()
    _pid, _status, usage = os.wait4(child.pid, 0)   # this child's own peak (ru_maxrss, KB)
    return time.perf_counter() - start, usage.ru_maxrss / 1024, json.loads(out)["results"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per file (best shown)")
    parser.add_argument("--baseline", metavar="REV",
                        help="also time the files of this git revision, in the same run")
    parser.add_argument("--jobs", type=int, help="pass -j N to hhv check (default: its own)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        baseline = _export(args.baseline, Path(folder)) if args.baseline else None
        for path in FILES:
            runs, before = [], []
            for _ in range(args.repeat):
                runs.append(run(path, jobs=args.jobs))
                if baseline is not None and (baseline / path.relative_to(ROOT)).exists():
                    before.append(run(path, baseline, args.jobs))
            wall, memory, results = min(runs, key=lambda r: r[0])
            print(f"{path.relative_to(ROOT)}: {wall:.2f} s (best of {args.repeat}), "
                  f"peak {memory:.0f} MB resident")
            if before:
                old, old_memory, _results = min(before, key=lambda r: r[0])
                print(f"  at {args.baseline}: {old:.2f} s, peak {old_memory:.0f} MB")
            _print(results)


def _export(revision: str, folder: Path) -> Path:
    """The files of ``revision`` under ``folder`` (git archive)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision],
                             capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    return folder


def _print(results: list) -> None:
    """Per property: the verdict, its time, and the margin or the witness."""
    for r in results:
        if not r["method"].startswith(("hybrid reachability", "simulated run")):
            continue
        witness = r.get("witness")
        if witness and "constraint" in witness:
            detail = (f"witness: {witness['constraint']} = {witness['value']:.4g} at "
                      f"t = {witness['time_s']:.4g} s in {witness['mode']}")
        elif witness:        # eventually: a run that avoids the goal
            detail = (f"witness: a run that ends ({witness['ends']}) at "
                      f"t = {witness['time_s']:.4g} s in {witness['mode']}")
        elif r.get("margin") is not None:
            detail = f"margin {r['margin']:.4g}"
        else:
            detail = r["message"][:110]
        print(f"  {r['property']:14s} {r['verdict']:9s} {r['time_s']:7.2f} s  {detail}")


if __name__ == "__main__":
    main()
