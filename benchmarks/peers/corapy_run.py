"""Run CORApy's linearSys.reach on one linear instance and print a JSON line.

Run by bench_linear.py in benchmarks/.corapy-venv, with PYTHONPATH set to a CORApy
tree (the folder holding cora_python/; CORApy is not on PyPI):

    python corapy_run.py INSTANCE.npz [--repeat N] [--states | --verify]

The .npz holds A, B, the output row c, the initial box (x_low, x_high), the input
box (u_low, u_high), the step and the horizon. Zonotopes, linAlg 'standard' (Girard's
scheme, sound in dense time with time-varying inputs), taylorTerms 4, zonotopeOrder 20.
c is given to CORApy as the output matrix, so its reach keeps the one-dimensional
output sets; with --states it keeps the state sets (C = I) and c is applied after.

Prints {"time_s", "times_s", "peak_mb", "rss_mb", "low", "high", "sets"}: time_s
is the shortest of the N timed reach calls (the call only); peak_mb is the largest
allocation tracemalloc sees during one more reach call (as bench_linear.py measures
hhv); rss_mb is this process's peak resident size, imports included; [low, high] is
the range of c.x over all time-interval sets, i.e. over [0, T].

With --verify it calls linearSys.verify (reachavoid:supportFunc, CORApy's ARCH ISS
method, which picks its own steps) on |c.x| <= limit (the .npz's limit) instead, and
prints {"time_s", "times_s", "peak_mb", "rss_mb", "verified"}.
"""

import argparse
import json
import resource
import time
import tracemalloc
import warnings

import numpy as np

warnings.filterwarnings("ignore")

from cora_python.contDynamics.linearSys import LinearSys  # noqa: E402
from cora_python.contSet.interval import Interval  # noqa: E402
from cora_python.contSet.polytope import Polytope  # noqa: E402
from cora_python.contSet.zonotope import Zonotope  # noqa: E402
from cora_python.specification.specification import Specification  # noqa: E402


def setup(data, states: bool):
    c = np.asarray(data["c"], dtype=float).reshape(1, -1)
    n = c.shape[1]
    B = np.asarray(data["B"], dtype=float).reshape(n, -1)
    u_low = np.asarray(data["u_low"], dtype=float).reshape(-1)
    u_high = np.asarray(data["u_high"], dtype=float).reshape(-1)
    if B.shape[1] == 0:  # no inputs: one input fixed at 0
        B, u_low, u_high = np.zeros((n, 1)), np.zeros(1), np.zeros(1)
    system = LinearSys("instance", np.asarray(data["A"], dtype=float), B, None,
                       None if states else c)
    x_low = np.asarray(data["x_low"], dtype=float).reshape(-1, 1)
    x_high = np.asarray(data["x_high"], dtype=float).reshape(-1, 1)
    R0 = Zonotope(Interval(x_low, x_high))
    U = Zonotope(Interval(u_low.reshape(-1, 1), u_high.reshape(-1, 1)))
    params = {"tFinal": float(data["horizon"]), "R0": R0, "U": U}
    options = {"timeStep": float(data["step"]), "taylorTerms": 4, "zonotopeOrder": 20,
               "linAlg": "standard"}
    return system, params, options, c


def reach(data, states: bool):
    system, params, options, c = setup(data, states)
    start = time.perf_counter()
    R = system.reach(params, options)
    return time.perf_counter() - start, R, c


def verify(data):
    """|c.x| <= limit: the unsafe sets are c.x <= -limit and c.x >= limit."""
    system, params, _, _ = setup(data, False)
    limit = float(data["limit"])
    spec = Specification([Polytope(np.array([[1.0]]), np.array([[-limit]])),
                          Polytope(np.array([[-1.0]]), np.array([[-limit]]))], "unsafeSet")
    start = time.perf_counter()
    verified = system.verify(params, {"verifyAlg": "reachavoid:supportFunc"}, spec)[0]
    return time.perf_counter() - start, bool(verified)


def output_range(R, c, states: bool) -> tuple[float, float]:
    low, high = np.inf, -np.inf
    for Z in R.timeInterval["set"]:
        center = np.asarray(Z.c, dtype=float).reshape(-1)
        G = np.asarray(Z.G, dtype=float).reshape(center.size, -1)
        if states:
            center, G = c @ center, c @ G
        radius = float(np.abs(G).sum())
        mid = float(np.asarray(center).reshape(-1)[0])
        low, high = min(low, mid - radius), max(high, mid + radius)
    return low, high


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("instance")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--states", action="store_true",
                        help="keep the state sets (C = I) instead of the output sets")
    parser.add_argument("--verify", action="store_true",
                        help="linearSys.verify of |c.x| <= limit instead of reach")
    args = parser.parse_args()
    data = dict(np.load(args.instance))
    times = []
    if args.verify:
        for _ in range(max(args.repeat, 1)):
            elapsed, verified = verify(data)
            times.append(elapsed)
        tracemalloc.start()
        verify(data)
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(json.dumps({"time_s": min(times), "times_s": times, "peak_mb": peak,
                          "rss_mb": rss, "verified": verified}))
        return
    for _ in range(max(args.repeat, 1)):
        elapsed, R, c = reach(data, args.states)
        times.append(elapsed)
        low, high = output_range(R, c, args.states)
        sets = len(R.timeInterval["set"])
        del R
    tracemalloc.start()
    reach(data, args.states)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"time_s": min(times), "times_s": times, "peak_mb": peak, "rss_mb": rss,
                      "low": low, "high": high, "sets": sets}))


if __name__ == "__main__":
    main()
