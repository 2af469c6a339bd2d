"""Run Hylaa on one linear instance and print a JSON line (run by the peers' venv).

    python hylaa_run.py INSTANCE.npz APPROX

The .npz holds A, B, the output row c, the initial box (x_low, x_high), the input
box (u_low, u_high), the step, the horizon and the limit of c.x <= limit. APPROX is
"none" (Hylaa's simulation-equivalent, discrete-time semantics) or "lgg" (its
dense-time mode). Prints {"time_s", "error_reachable"}.
"""

import json
import sys
import time

import numpy as np
from scipy.sparse import csc_matrix, csr_matrix

from hylaa import lputil
from hylaa.core import Core
from hylaa.hybrid_automaton import HybridAutomaton
from hylaa.settings import HylaaSettings, PlotSettings
from hylaa.stateset import StateSet


def main() -> None:
    data = np.load(sys.argv[1])
    approx = {"none": HylaaSettings.APPROX_NONE, "lgg": HylaaSettings.APPROX_LGG}[sys.argv[2]]
    automaton = HybridAutomaton()
    mode = automaton.new_mode("mode")
    mode.set_dynamics(csr_matrix(data["A"], dtype=float))
    inputs = data["u_low"].size
    if inputs:
        # u_low <= u <= u_high as [I; -I] u <= [u_high; -u_low]
        constraints = np.vstack([np.eye(inputs), -np.eye(inputs)])
        bounds = np.concatenate([data["u_high"], -data["u_low"]])
        mode.set_inputs(csc_matrix(data["B"], dtype=float), constraints, bounds)
    error = automaton.new_mode("error")
    transition = automaton.new_transition(mode, error)
    # error when c.x >= limit, i.e. -c.x <= -limit
    transition.set_guard(csr_matrix(-data["c"][None, :], dtype=float),
                         np.array([-float(data["limit"])]))
    box = list(zip(data["x_low"].tolist(), data["x_high"].tolist()))
    initial = [StateSet(lputil.from_box(box, mode), mode)]
    settings = HylaaSettings(float(data["step"]), float(data["horizon"]))
    settings.stdout = HylaaSettings.STDOUT_NONE
    settings.plot.plot_mode = PlotSettings.PLOT_NONE
    settings.approx_model = approx
    settings.stop_on_aggregated_error = False
    settings.make_counterexample = False
    start = time.perf_counter()
    result = Core(automaton, settings).run(initial)
    print(json.dumps({"time_s": time.perf_counter() - start,
                      "error_reachable": bool(result.has_concrete_error
                                              or result.has_aggregated_error)}))


if __name__ == "__main__":
    main()
