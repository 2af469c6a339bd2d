"""The paper's H-infinity design reproduced, and the solve time of each LMI.

Part 1 recomputes Section 3.2.1 on the substitute plant (specs/helicopter/plant.toml):
gamma* of each subsystem by bisection on eq. (9), the gain F1 of eq. (8) at
gamma* + 0.01 against the paper's F1, and ||T1||_inf with the paper's F1.

Part 2 times every LMI that `hhv check` solves for the case study, with Clarabel:
the bounded real lemma for T1, one invariant-ellipsoid SDP (a single alpha) on the
whole 11-state vc loop and on the whole 15-state pc loop (linearised at hover), the
full alpha search for one constraint, and the common Lyapunov function for vc/pc.
Times are the best of --repeat runs.

    python benchmarks/bench_lmi.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
import tomllib
from pathlib import Path

import cvxpy as cp
import numpy as np

from hhv.control import lmi
from hhv.control.hinf import design, gamma_star, hinf_norm
from hhv.control.loop import mode_loop
from hhv.lang.loader import load

SPECS = Path(__file__).resolve().parents[1] / "specs" / "helicopter"
WIND = [3.0, 3.0, 1.0]  # half-widths of the wind box of regulation.hhv (m/s)


def best(function, repeat: int):
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return min(times), value


def one_sdp(A, E, direction, alpha):
    """One invariant-ellipsoid SDP at a fixed alpha on the whole loop (no reduction)."""
    n, q = A.shape[0], E.shape[1]
    Q, lam, t = cp.Variable((n, n), symmetric=True), cp.Variable(q, nonneg=True), cp.Variable()
    block = cp.bmat([[A @ Q + Q @ A.T + alpha * Q, E], [E.T, -cp.diag(lam)]])
    relative = cp.bmat([[Q, np.zeros((n, q))], [np.zeros((q, n)), cp.diag(lam)]])
    problem = cp.Problem(cp.Minimize(t + 1e-6 * cp.trace(Q) / n), [
        (block + block.T) / 2 + 1e-4 * relative << 0, Q >> 1e-9 * np.eye(n),
        cp.sum(cp.multiply(lam, np.array(WIND) ** 2)) <= alpha * (1 - 1e-7),
        cp.quad_form(direction, Q) <= t])
    problem.solve(solver=lmi.SOLVER, **lmi.SETTINGS)
    return problem.status


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    data = tomllib.loads((SPECS / "plant.toml").read_text())
    m = {k: np.array(v) for k, v in data.items() if isinstance(v, list)}

    print("Part 1: the H-infinity design of Section 3.2.1 on the substitute plant")
    seconds, g1 = best(lambda: gamma_star(m["A1"], m["B1"], m["E1"], m["C12"], m["D12"]),
                       args.repeat)
    ours = design(m["A1"], m["B1"], m["E1"], m["C12"], m["D12"], g1 + 0.01)
    paper_norm = hinf_norm(m["A1"] + m["B1"] @ m["F1"], m["E1"],
                           m["C12"] + m["D12"] @ m["F1"], np.zeros((5, 1)))
    g2 = gamma_star(m["A2"], m["B2"], m["E2"], m["C22"], m["D22"])
    print(f"  gamma1* = {g1:.5f} (heli_model.md: 1.6306 on unrounded matrices; the paper's "
          f"1.4516 is for the NUS plant)  [{seconds * 1e3:.0f} ms]")
    print(f"  F1 at gamma = gamma1* + 0.01 = {g1 + 0.01:.4f}:\n{np.array2string(ours.F, precision=4)}")
    print(f"  paper's F1:\n{np.array2string(m['F1'], precision=4)}")
    print(f"  largest entry difference |F1 - F1_paper| = {np.max(np.abs(ours.F - m['F1'])):.4f};"
          f" relative (Frobenius) {np.linalg.norm(ours.F - m['F1']) / np.linalg.norm(m['F1']):.3f}")
    print(f"  ||T1||_inf: re-synthesised F1 {ours.closed_loop_norm:.4f}, paper's F1 "
          f"{paper_norm:.4f}")
    print(f"  gamma2* = {g2:.4f} (with the chosen C22, D22; heli_model.md: 0.4711)")

    print("\nPart 2: LMI solve times with Clarabel (best of "
          f"{args.repeat})")
    regulation = load(SPECS / "mission.hhv").automaton("Regulation")
    hover = {"r": np.zeros((4, 1))}
    vc = mode_loop(regulation, "vc", hover, {"x_in"})
    pc = mode_loop(regulation, "pc", hover, {"x_in"}, linearise=True)
    C1 = np.hstack([np.zeros((5, 8)), m["C12"] + m["D12"] @ m["F1"]])
    rows = []
    keep = lmi.relevant_states(vc.A, C1)
    seconds, cert = best(lambda: lmi.bounded_real(vc.A[np.ix_(keep, keep)], vc.E[keep],
                                                  C1[:, keep], np.zeros((5, 3)), 1.6408),
                         args.repeat)
    rows.append(("bounded real lemma, T1 (3 states)", seconds, cert.solver_status,
                 cert.verified))
    seconds, cert = best(lambda: lmi.bounded_real(vc.A, vc.E, C1, np.zeros((5, 3)), 1.6408),
                         args.repeat)
    rows.append(("bounded real lemma, T1 on all 11 states", seconds, cert.solver_status,
                 cert.verified))
    for name, loop in (("invariant ellipsoid, one SDP, vc (11 states)", vc),
                       ("invariant ellipsoid, one SDP, pc (15 states)", pc)):
        alpha = 0.5 * -float(np.max(np.linalg.eigvals(loop.A).real))
        seconds, status = best(lambda loop=loop, alpha=alpha: one_sdp(
            loop.A, loop.E, np.eye(loop.n)[0], alpha), args.repeat)
        rows.append((name, seconds, status, None))
    for name, loop, index in (("invariant ellipsoid, alpha search, vc Vx", vc, 0),
                              ("invariant ellipsoid, alpha search, pc Vx", pc, 0)):
        a = np.eye(loop.n)[[index]]
        keep = lmi.relevant_states(loop.A, a)
        seconds, cert = best(lambda loop=loop, keep=keep, a=a: lmi.invariant_ellipsoid(
            loop.A[np.ix_(keep, keep)], loop.E[keep], WIND, a[:, keep], [3.5]), args.repeat)
        rows.append((f"{name} ({len(keep)} states, {cert.solves} SDPs)", seconds,
                     cert.solver_status, cert.verified))
    vc_full = mode_loop(regulation, "vc", hover, {"x_in", "x_out"}, linearise=True)
    seconds, cert = best(lambda: lmi.common_lyapunov([vc_full.A, pc.A]), args.repeat)
    rows.append(("common Lyapunov function, vc and pc (15 states)", seconds,
                 cert.solver_status, cert.verified))
    width = max(len(r[0]) for r in rows)
    print(f"  {'LMI':{width}s}  {'time (s)':>9s}  status          certified")
    for name, seconds, status, verified in rows:
        mark = "-" if verified is None else ("yes" if verified else "no")
        print(f"  {name:{width}s}  {seconds:9.3f}  {status:15s} {mark}")


if __name__ == "__main__":
    main()
