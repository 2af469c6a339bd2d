"""The Fig. 10 mission: the time, peak memory and verdicts of its Inv_R properties.

Runs `hhv check --format json` on specs/helicopter/mission.hhv (attitude, flapping)
and on the findings in docs/examples/ (above_ground, yaw_rate and mission_ends; speed;
tracking),
each file in its own process, as a user or a CI job runs it, and prints per file the
wall time (start-up and imports included) and the peak resident memory of that
process; per property, the verdict, its time, and the margin or the witness.

    python benchmarks/bench_mission.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILES = [ROOT / "specs" / "helicopter" / "mission.hhv",
         ROOT / "docs" / "examples" / "mission_findings.hhv",
         ROOT / "docs" / "examples" / "mission_speed.hhv",
         ROOT / "docs" / "examples" / "mission_tracking.hhv"]


def run(path: Path) -> tuple[float, float, list]:
    """(wall time in s, peak resident memory in MB, results) of one `hhv check`."""
    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "hhv", "check", "--allow-unknown",
                              "--import-root", str(ROOT), "--format", "json", str(path)],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    out = child.stdout.read()
    _pid, _status, usage = os.wait4(child.pid, 0)   # this child's own peak (ru_maxrss, KB)
    return time.perf_counter() - start, usage.ru_maxrss / 1024, json.loads(out)["results"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per file (best shown)")
    args = parser.parse_args()
    for path in FILES:
        runs = [run(path) for _ in range(args.repeat)]
        wall, memory, results = min(runs, key=lambda r: r[0])
        print(f"{path.relative_to(ROOT)}: {wall:.2f} s (best of {args.repeat}), "
              f"peak {memory:.0f} MB resident")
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
