"""Linear reachability on SpaceEx/ARCH instances: time, peak memory and the bound obtained.

Reads the models in place from the SpaceEx benchmark folder (default
../shared/benchmarks/spaceex beside the checkout) with the small reader in
benchmarks/spaceex.py, and runs hhv's support-function (LGG09) and zonotope
(GLGM06) flowpipes, sound in dense time with time-varying inputs:

- helicopter28: T = 30, bound on x8 at steps 0.01 and 0.1 (for the whole horizon);
- building48 (BLDF01): T = 1 and T = 20, bound on y = x25; BDS01 asks x25 <= 5.1e-3;
- iss270 (ISSF01): T = 20, bound on y3; ISS01 asks |y3| <= 7e-4.

Peak memory is the largest allocation tracemalloc sees during the run.

With ``--peers`` the same instances also run in Hylaa, in the same run, from a virtual
environment the script creates (benchmarks/.peers-venv: hylaa from PyPI with
swiglpk 5.0.10, the version whose array conversion works; see
../shared/research/peer_runs.md). Hylaa's default mode is simulation-equivalent: exact
at the time steps, not a dense-time bound.

With ``--corapy DIR`` (or CORAPY=DIR), DIR a CORApy tree (the folder holding
cora_python/, e.g. ``git archive HEAD cora_python`` of Floriannue/CORApy; it is not on
PyPI), CORApy's linearSys.reach also runs on helicopter28 and building48 (zonotopes,
'standard', the same step, taylorTerms 4, zonotopeOrder 20) and its verify on ISS
(reachavoid:supportFunc, its own steps; a verdict, no bound), from a virtual environment
the script creates (benchmarks/.corapy-venv, with the versions of CORApy's lock file),
by benchmarks/peers/corapy_run.py with PYTHONPATH=DIR. Its time is the reach call's;
its peak memory is tracemalloc's, as for hhv; its range is over the time-interval sets.

    python benchmarks/bench_linear.py [--spaceex DIR] [--repeat 3] [--peers] [--corapy DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import hhv._blas  # noqa: F401  (before numpy: one BLAS thread, as the hhv command)
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import spaceex  # noqa: E402  (the reader next to this script)

from hhv.reach.linear import reach_support, reach_zonotope  # noqa: E402
from hhv.sets import Box  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "spaceex"
PEERS_VENV = Path(__file__).resolve().parent / ".peers-venv"
CORAPY_VENV = Path(__file__).resolve().parent / ".corapy-venv"
#: CORApy's dependencies at the versions of its poetry.lock (its verify needs numpy < 2.4),
#: without torch/onnx (only its neural-network part uses them).
CORAPY_PACKAGES = ["numpy==2.3.1", "scipy==1.16.0", "cvxpy==1.6.6", "clarabel==0.11.1",
                   "matplotlib", "cvxopt", "ecos", "shapely", "sympy"]
#: The instances CORApy's reach runs on. On ISS it runs its verify instead (CORApy-SF:
#: reachavoid:supportFunc, its ARCH method, with its own steps), on |y3| <= limit.
CORAPY_RUNS = ("helicopter28 x8", "helicopter28 x8, 0.1", "building48 x25, T=1",
               "building48 x25, T=20")
CORAPY_VERIFY = ("iss270 y3, T=20",)

#: (name, model, scenario, horizon, step, output: ("x", index) or ("y", row), limit, algorithms)
#: Hylaa runs each instance at the same step, except ISS: at 0.002 it takes more than ten
#: minutes here, so it runs at 0.1 as in ARCH-COMP (PEER_STEP).
PEER_STEP = {"iss270 y3, T=20": 0.1}
INSTANCES = [
    ("helicopter28 x8", "helicopter28/heli.xml", "helicopter28/x8_over_time.cfg", 30.0, 0.01,
     ("x", 7), None, ("support", "zonotope")),
    ("helicopter28 x8, 0.1", "helicopter28/heli.xml", "helicopter28/x8_over_time.cfg", 30.0,
     0.1, ("x", 7), None, ("support", "zonotope")),
    ("building48 x25, T=1", "building48/BLDF01.xml", "building48/BLDF01-BDS01.cfg", 1.0,
     0.0025, ("y", 0), 5.1e-3, ("support", "zonotope")),
    ("building48 x25, T=20", "building48/BLDF01.xml", "building48/BLDF01-BDS01.cfg", 20.0,
     0.0025, ("y", 0), 5.1e-3, ("support",)),
    ("iss270 y3, T=20", "iss270/iss_270.xml", "iss270/iss_270.cfg", 20.0, 0.002, ("y", 2),
     7e-4, ("support",)),
]


def run(model, algorithm: str, horizon: float, step: float, direction) -> tuple[float, float]:
    n = len(model.states)
    X0 = Box(model.x_low, model.x_high)
    U = Box(model.u_low, model.u_high).linear_map(model.B) if model.B.size else \
        Box(np.zeros(n), np.zeros(n))
    steps = int(round(horizon / step))
    if algorithm == "support":
        flowpipe = reach_support(model.A, X0, U, step, steps)
    else:
        flowpipe = reach_zonotope(model.A, X0, U, step, steps, keep_sets=False)
    below, above = flowpipe.bounds(np.vstack([-direction, direction]))
    return -below, above


def peers_python() -> Path:
    """The peers' interpreter, creating its virtual environment the first time."""
    python = PEERS_VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(PEERS_VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", "hylaa==2.0.2",
                        "swiglpk==5.0.10"], check=True)
    return python


def run_hylaa(python: Path, model, horizon, step, direction, limit, approx) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        instance = Path(scratch) / "instance.npz"
        np.savez(instance, A=model.A, B=model.B, c=direction, x_low=model.x_low,
                 x_high=model.x_high, u_low=model.u_low, u_high=model.u_high, step=step,
                 horizon=horizon, limit=limit)
        out = subprocess.run([str(python), str(Path(__file__).parent / "peers" / "hylaa_run.py"),
                              str(instance), approx], capture_output=True, text=True,
                             timeout=1800, cwd=scratch)
    if out.returncode != 0:
        return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1][:80]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def corapy_python() -> Path:
    """CORApy's interpreter, creating its virtual environment the first time."""
    python = CORAPY_VENV / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(CORAPY_VENV)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", *CORAPY_PACKAGES],
                       check=True)
    return python


def run_corapy(python: Path, tree: Path, model, horizon, step, direction, limit, repeat,
               verify=False) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        instance = Path(scratch) / "instance.npz"
        np.savez(instance, A=model.A, B=model.B, c=direction, x_low=model.x_low,
                 x_high=model.x_high, u_low=model.u_low, u_high=model.u_high, step=step,
                 horizon=horizon, limit=np.nan if limit is None else limit)
        env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
        out = subprocess.run([str(python), str(Path(__file__).parent / "peers" / "corapy_run.py"),
                              str(instance), "--repeat", str(repeat)] + ["--verify"] * verify,
                             capture_output=True, text=True, timeout=1800, cwd=scratch, env=env)
    if out.returncode != 0:
        return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1][:80]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spaceex", type=Path, default=DEFAULT)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--peers", action="store_true", help="also run Hylaa (see above)")
    parser.add_argument("--corapy", type=Path, default=os.environ.get("CORAPY"),
                        metavar="DIR", help="also run CORApy from this tree (see above)")
    args = parser.parse_args()
    python = peers_python() if args.peers else None
    corapy = None
    if args.corapy is None:
        print("CORApy skipped: no CORApy tree given (--corapy DIR or CORAPY=DIR, the folder "
              "holding cora_python/; it is not on PyPI)")
    elif not (args.corapy / "cora_python").is_dir():
        print(f"CORApy skipped: {args.corapy} holds no cora_python/")
    else:
        corapy = corapy_python()
    print(f"{'instance':24s} {'algorithm':9s} {'step':>7s} {'time (s)':>9s} {'peak MB':>8s}"
          f"  {'range of the output':28s} verdict")
    for name, model_file, scenario, horizon, step, output, limit, algorithms in INSTANCES:
        model = spaceex.read(args.spaceex / model_file, args.spaceex / scenario)
        kind, index = output
        direction = np.eye(len(model.states))[index] if kind == "x" else model.C[index]
        for algorithm in algorithms:
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                low, high = run(model, algorithm, horizon, step, direction)
                times.append(time.perf_counter() - start)
            tracemalloc.start()
            run(model, algorithm, horizon, step, direction)
            peak = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
            verdict = ""
            if limit is not None:
                worst = max(high, -low) if "iss" in name else high
                verdict = (f"<= {limit:g}: proved" if worst <= limit else
                           f"<= {limit:g}: not proved at this step")
            print(f"{name:24s} {algorithm:9s} {step:7.4f} {min(times):9.3f} {peak:8.1f}  "
                  f"[{low:11.4e}, {high:11.4e}]   {verdict}")
        if python is not None and limit is not None:
            peer_step = PEER_STEP.get(name, step)
            for approx, label in (("none", "Hylaa"), ("lgg", "Hylaa-LGG")):
                found = run_hylaa(python, model, horizon, peer_step, direction, limit, approx)
                if "error" in found:
                    print(f"{name:24s} {label:9s} {peer_step:7.4f} {'-':>9s} {'-':>8s}  "
                          f"failed: {found['error']}")
                    continue
                answer = "error reachable" if found["error_reachable"] else "safe"
                print(f"{name:24s} {label:9s} {peer_step:7.4f} {found['time_s']:9.3f} "
                      f"{'-':>8s}  {'(no bound; checks the limit)':28s} <= {limit:g}: {answer}")
        if corapy is not None and name in CORAPY_VERIFY:
            found = run_corapy(corapy, args.corapy.resolve(), model, horizon, step, direction,
                               limit, args.repeat, verify=True)
            if "error" in found:
                print(f"{name:24s} {'CORApy-SF':9s} {'-':>7s} {'-':>9s} {'-':>8s}  "
                      f"failed: {found['error']}")
            else:
                answer = "proved" if found["verified"] else "not proved"
                print(f"{name:24s} {'CORApy-SF':9s} {'-':>7s} {found['time_s']:9.3f} "
                      f"{found['peak_mb']:8.1f}  {'(no bound; checks |y| <= limit)':28s} "
                      f"<= {limit:g}: {answer}")
        if corapy is not None and name in CORAPY_RUNS:
            found = run_corapy(corapy, args.corapy.resolve(), model, horizon, step, direction,
                               limit, args.repeat)
            if "error" in found:
                print(f"{name:24s} {'CORApy':9s} {step:7.4f} {'-':>9s} {'-':>8s}  "
                      f"failed: {found['error']}")
                continue
            low, high = found["low"], found["high"]
            verdict = ""
            if limit is not None:
                verdict = (f"<= {limit:g}: proved" if high <= limit else
                           f"<= {limit:g}: not proved at this step")
            print(f"{name:24s} {'CORApy':9s} {step:7.4f} {found['time_s']:9.3f} "
                  f"{found['peak_mb']:8.1f}  [{low:11.4e}, {high:11.4e}]   {verdict}")


if __name__ == "__main__":
    main()
