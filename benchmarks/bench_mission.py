"""The Fig. 10 mission: the time, peak memory and verdicts of its Inv_R properties.

Runs `hhv check` on specs/helicopter/mission.hhv (attitude, flapping), on
docs/examples/mission_findings.hhv (above_ground, yaw_rate) and on
docs/examples/mission_speed.hhv (speed), each in a fresh process
state (the reachable sets are computed once per file and shared by its properties),
and prints, per property, the verdict, its time, the margin or the witness, and the
peak Python memory of the file (tracemalloc).

    python benchmarks/bench_mission.py
"""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

from hhv.check.runner import check_file

ROOT = Path(__file__).resolve().parents[1]
FILES = [ROOT / "specs" / "helicopter" / "mission.hhv",
         ROOT / "docs" / "examples" / "mission_findings.hhv",
         ROOT / "docs" / "examples" / "mission_speed.hhv"]


def main() -> None:
    for path in FILES:
        tracemalloc.start()
        start = time.perf_counter()
        results = check_file(path, import_root=ROOT)
        total = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"{path.relative_to(ROOT)}: {total:.2f} s in all, peak {peak / 2**20:.0f} MB")
        for r in results:
            if not r.method.startswith("hybrid reachability"):
                continue
            if r.witness:
                detail = (f"witness: {r.witness['constraint']} = {r.witness['value']:.4g} at "
                          f"t = {r.witness['time_s']:.4g} s in {r.witness['mode']}")
            elif r.margin is not None:
                detail = f"margin {r.margin:.4g}"
            else:
                detail = r.message[:110]
            print(f"  {r.property:14s} {r.verdict.value:9s} {r.time_s:7.2f} s  {detail}")


if __name__ == "__main__":
    main()
