"""Time parsing and elaborating every bundled helicopter spec.

Prints, per file and in total, the best and median wall-clock time of a cold load
(parse cache cleared, so each load parses and elaborates the file and its imports).

    python benchmarks/bench_frontend.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from hhv.lang import loader

SPECS = Path(__file__).resolve().parents[1] / "specs" / "helicopter"


def time_load(path: Path, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        loader._PARSE_CACHE.clear()
        start = time.perf_counter()
        loader.load(path)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args()
    files = sorted(SPECS.glob("*.hhv"))
    loader.load(files[0])  # build the LALR parser once, as any run does
    print(f"{'file':28s} {'best (ms)':>10s} {'median (ms)':>12s}")
    for path in files:
        times = time_load(path, args.repeat)
        print(f"{path.name:28s} {1e3 * min(times):10.2f} {1e3 * statistics.median(times):12.2f}")
    totals = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        for path in files:
            loader._PARSE_CACHE.clear()
            loader.load(path)
        totals.append(time.perf_counter() - start)
    print(f"all {len(files)} files, cold: best {1e3 * min(totals):.1f} ms, "
          f"median {1e3 * statistics.median(totals):.1f} ms")
    start = time.perf_counter()
    import lark  # noqa: F401 - the one-off cost of building the parser, for reference

    from hhv.lang.parser import _parser
    _parser.cache_clear()
    _parser()
    print(f"the LALR parser of grammars/hhv.lark (once per process; lark loads it from its "
          f"cache in ~/.cache/hhv once a process has built it): "
          f"{1e3 * (time.perf_counter() - start):.1f} ms")


if __name__ == "__main__":
    main()
