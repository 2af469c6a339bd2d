"""Properties of one component's closed loop, certified with LMIs (hhv.control).

* ``hinf Comp.mode from w to y below gamma``: the bounded real lemma LMI
  (cvxpy + Clarabel, re-verified in numpy) and the Hamiltonian bisection
  must both put the norm below gamma. A frequency where the gain reaches gamma
  is a witness of violation.
* ``bounded Comp.mode given {...} P``: from the mode's equilibrium for the given
  inputs, under every disturbance signal in its bound (any measurable signal,
  the bound's interval hull), P holds for all time. Each linear constraint
  gets its own invariant ellipsoid (smallest along its direction); the margin
  is how far the ellipsoid's bound stays from the limit. Where that fails, the
  worst-case bang-bang disturbance is simulated exactly (piecewise constant,
  matrix exponentials): if it crosses the limit, that signal is the witness.
* ``stable_switching Comp {m1, m2}``: a common quadratic Lyapunov function proves
  stability under arbitrary switching; a mode that is not asymptotically stable,
  or a periodic switching signal with spectral radius above one, refutes it;
  otherwise the verdict is unknown, with the dwell time that multiple Lyapunov
  functions guarantee.

With ``linearised`` the loop is the Jacobian linearisation at the mode's
equilibrium (hhv.control.loop): every verdict then says it is about that model.
"""

from __future__ import annotations

import time

import mpmath
import numpy as np
from scipy.linalg import expm

from hhv.check.verdict import Result, Verdict
from hhv.check.witness import WITNESS_TOL
from hhv.control import lmi
from hhv.control.hinf import hinf_norm
from hhv.control.loop import Loop, LoopError, mode_loop
from hhv.model.expr import affine_form, variables
from hhv.model.property import Property, PropertyKind, conjuncts
from hhv.model.system import Model


def _result(model: Model, prop: Property, verdict: Verdict, start: float, method: str,
            message: str, margin=None, witness=None, certificate=None) -> Result:
    return Result(str(model.root), prop.system, prop.name, verdict, method,
                  time.perf_counter() - start, message, margin, witness, (), certificate)


def _method(base: str, loop: Loop | None, linearised: bool) -> str:
    if linearised and loop is not None and loop.linearised_at is not None:
        return f"{base} (linearised at the equilibrium)"
    return base


def _solver(certificate: lmi.Certificate) -> dict:
    return {"name": lmi.SOLVER.lower(), "status": certificate.solver_status,
            "solves": certificate.solves, "solve_time_s": round(certificate.solve_time_s, 6),
            "numpy_check": certificate.verified, "detail": certificate.reason}


def _short(name: str) -> str:
    return name.split(".", 1)[1]


def _loop(model: Model, prop: Property, needed: set[str], mode: str) -> Loop:
    query = prop.loop
    automaton = model.system(prop.system).component(query.component)
    given = {k: np.asarray(v, dtype=float) for k, v in query.given.items()}
    return mode_loop(automaton, mode, given, needed, query.linearised)


# ---------------------------------------------------------------------------------------


def check_hinf(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    query = prop.loop
    automaton = model.system(prop.system).component(query.component)
    method = "LMI (bounded real lemma) + Hamiltonian"
    output = affine_form(query.output)
    needed = {_short(v) for v in variables(query.output)}
    # inputs only move the equilibrium, not the transfer from w: hold the others at zero
    given = {p.name: np.zeros((p.dim, 1)) for p in automaton.signal_inputs}
    given.update({k: np.asarray(v, dtype=float) for k, v in query.given.items()})
    try:
        loop = mode_loop(automaton, query.modes[0], given, needed, query.linearised)
    except LoopError as error:
        return _result(model, prop, Verdict.UNKNOWN, start, method, str(error))
    method = _method(method, loop, query.linearised)
    C = loop.matrix(output)
    start_w, columns = 0, None
    for name, dim, _bound in loop.disturbances:
        if name == f"{query.component}.{query.disturbance}":
            columns = slice(start_w, start_w + dim)
        start_w += dim
    B = loop.E[:, columns]
    keep = lmi.relevant_states(loop.A, C)
    A, B, C = loop.A[np.ix_(keep, keep)], B[keep], C[:, keep]
    D = np.zeros((C.shape[0], B.shape[1]))
    gamma = query.gamma
    if float(np.max(np.linalg.eigvals(A).real)) >= 0:
        return _result(model, prop, Verdict.UNKNOWN, start, method, "the loop is not "
                       "asymptotically stable, so no bounded real certificate exists; its "
                       "H-infinity norm is infinite or undefined")
    norm = hinf_norm(A, B, C, D)
    certificate = lmi.bounded_real(A, B, C, D, gamma)
    details = {"solver": _solver(certificate), "hamiltonian_norm": norm, "gamma": gamma,
               "states": int(len(keep))}
    if "P" in certificate.matrices:
        details["P"] = certificate.matrices["P"].tolist()
    if norm >= gamma:
        frequency, gain = _peak(A, B, C, D)
        # the gain is a solve of j w I - A: it must pass gamma beyond that solve's error,
        # 8 n u cond(j w I - A) of it (an audit of 2026-12-22: a nearly singular loop's
        # gain 8166666.67096 at 0 rad/s in floats, exactly 8166666.66832 < gamma)
        error = 8 * A.shape[0] * np.finfo(float).eps / 2 * float(
            np.linalg.cond(1j * frequency * np.eye(A.shape[0]) - A))
        if np.isfinite(error) and gain >= gamma * (1.0 + error):
            return _result(model, prop, Verdict.VIOLATED, start, method, f"||T||_inf = "
                           f"{norm:.6g} >= {gamma:g}: at {frequency:.6g} rad/s the gain is "
                           f"{gain:.6g}", gamma - gain,
                           {"kind": "frequency", "frequency_rad_s": frequency, "gain": gain},
                           details)
        return _result(model, prop, Verdict.UNKNOWN, start, method, f"the Hamiltonian norm "
                       f"{norm:.6g} is not below {gamma:g}, but no frequency with a gain "
                       "above gamma beyond the rounding of its computation was found", None,
                       None, details)
    if not certificate.verified:
        return _result(model, prop, Verdict.UNKNOWN, start, method, f"||T||_inf = {norm:.6g} "
                       f"< {gamma:g} by the Hamiltonian method, but the LMI certificate is "
                       f"missing: {certificate.reason}", None, None, details)
    return _result(model, prop, Verdict.PROVED, start, method, f"||T||_inf < {gamma:g}: the "
                   f"bounded real lemma LMI holds (checked in numpy) and the Hamiltonian "
                   f"method gives {norm:.6g}", gamma - norm, None, details)


def _peak(A, B, C, D) -> tuple[float, float]:
    """The frequency of largest gain on a fine logarithmic grid around the poles."""
    poles = np.abs(np.linalg.eigvals(A))
    grid = np.concatenate([[0.0], np.geomspace(max(poles.min() * 1e-3, 1e-6),
                                               poles.max() * 1e3, 4000)])
    n = A.shape[0]
    gains = [float(np.linalg.norm(C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D, 2))
             for w in grid]
    k = int(np.argmax(gains))
    return float(grid[k]), gains[k]


# ---------------------------------------------------------------------------------------


def check_bounded(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    query = prop.loop
    constraints = conjuncts(prop.predicate)
    needed = {_short(v) for c in constraints for v in variables(c.lhs) | variables(c.rhs)}
    method = "LMI (invariant ellipsoids)"
    try:
        loop = _loop(model, prop, needed, query.modes[0])
    except LoopError as error:
        return _result(model, prop, Verdict.UNKNOWN, start, method, str(error))
    method = _method(method, loop, query.linearised)
    low, high = [], []
    for _name, dim, bound in loop.disturbances:
        for k in range(dim):
            axis = np.zeros(dim)
            axis[k] = 1.0
            high.append(bound.support_function(axis))
            low.append(-bound.support_function(-axis))
    w_center = (np.array(low) + np.array(high)) / 2
    half = (np.array(high) - np.array(low)) / 2
    if float(np.max(np.linalg.eigvals(loop.A).real)) >= 0:
        return _result(model, prop, Verdict.UNKNOWN, start, method, "the loop is not "
                       "asymptotically stable in this mode: no bounded invariant set exists "
                       "under persistent disturbances (for instance when a state integrates "
                       "a velocity)")
    x_exact = _equilibrium(loop.A, -(loop.c + loop.E @ w_center))
    x_e = np.array([float(v) for v in x_exact])
    rows, report, solver_runs, worst = [], [], [], None
    ellipsoids: dict[bytes, lmi.Certificate] = {}
    for constraint in constraints:
        for form, limit, strict in constraint.bounds():
            rows.append((constraint, loop.matrix(form)[0], limit, strict))
    for constraint, a, limit, strict in rows:
        centre = _at(a, x_exact)
        room = limit - centre
        entry = {"constraint": constraint.text, "limit": limit, "at_equilibrium": centre}
        if room < 0 or (strict and room == 0):
            entry.update(verdict="violated", margin=room)
            report.append(entry)
            continue
        if room == 0:  # a <= c met with equality at the equilibrium: no room for an ellipsoid
            entry.update(verdict="unknown", margin=None)
            report.append(entry)
            continue
        keep = lmi.relevant_states(loop.A, a[None, :])
        # the ellipsoid is symmetric about x_e and, for one direction, the smallest one
        # does not depend on the limit: a and -a (the two sides of abs(.) < c) share it
        sign = np.sign(a[np.flatnonzero(a)[0]]) if np.any(a) else 1.0
        key = (sign * a + 0.0).tobytes()   # + 0.0: -1 * 0.0 is -0.0, other bytes
        certificate = ellipsoids.get(key)
        if certificate is None:
            certificate = lmi.invariant_ellipsoid(loop.A[np.ix_(keep, keep)], loop.E[keep],
                                                  half, a[None, keep], [room])
            ellipsoids[key] = certificate
            solver_runs.append(certificate)
        reach = float(certificate.matrices.get("reach", [np.inf])[0])
        bound = centre + reach
        slack = 1e-9 * max(1.0, abs(limit))
        # a certificate that fails the numeric re-check bounds nothing: no bound reported
        entry.update(bound=bound if certificate.verified else None,
                     solver=_solver(certificate), states=int(len(keep)))
        if certificate.verified and bound < limit - slack:
            entry.update(verdict="proved", margin=limit - bound)
        else:
            entry.update(verdict="unknown", margin=None)
            witness = _worst_case(loop, a, keep, w_center, x_e, centre, limit, strict)
            if witness is not None:
                entry.update(verdict="violated", margin=limit - witness["value"])
                worst = worst or (constraint, witness)
        report.append(entry)
    details = {"equilibrium": x_e.tolist(), "disturbance_hull": {"low": low, "high": high},
               "constraints": report, "solve_time_s": round(
                   sum(c.solve_time_s for c in solver_runs), 6),
               "solver": lmi.SOLVER.lower()}
    verdicts = [e["verdict"] for e in report]
    if all(v == "proved" for v in verdicts):
        smallest = min(report, key=lambda e: e["margin"] / abs(e["limit"] or 1.0))
        return _result(model, prop, Verdict.PROVED, start, method, "holds for all time: "
                       f"every constraint has an invariant ellipsoid inside it; the smallest "
                       f"margin relative to its limit is {smallest['margin']:.4g} of "
                       f"{smallest['limit']:.4g} ({smallest['constraint']})",
                       smallest["margin"], None, details)
    if "violated" in verdicts:
        failed = next(e for e in report if e["verdict"] == "violated")
        if worst is None:  # violated at the equilibrium itself
            witness = {"kind": "equilibrium", "state": x_e.tolist()}
            message = f"{failed['constraint']} fails at the equilibrium itself"
        else:
            witness = worst[1]
            message = (f"{worst[0].text} fails at t = {witness['time_s']:.3g} s under the "
                       f"worst-case disturbance (value {witness['value']:.4g}, limit "
                       f"{witness['limit']:.4g}); the witness signal replays it")
        return _result(model, prop, Verdict.VIOLATED, start, method, message,
                       failed["margin"], witness, details)
    unsure = next(e for e in report if e["verdict"] == "unknown")
    bound = unsure.get("bound")
    found = ("no invariant ellipsoid passed the numeric re-check" if bound is None
             or not np.isfinite(bound) else
             f"the best invariant ellipsoid reaches {bound:.4g}")
    return _result(model, prop, Verdict.UNKNOWN, start, method, f"{unsure['constraint']}: "
                   f"{found} against the limit {unsure['limit']:.4g}, and the worst-case "
                   "disturbance found does not cross it; try a tighter method "
                   "(reachability)", None, None, details)


def _equilibrium(A: np.ndarray, b: np.ndarray) -> list:
    """x with A x = b, in 50-digit arithmetic (mpmath): the bounds are centred on the
    equilibrium, and a double-precision solve of an ill-conditioned loop (a state that
    a slow pole integrates, A near singular) can be off by orders of magnitude in the
    very components a constraint reads. Returns mpmath numbers."""
    with mpmath.workdps(50):
        return list(mpmath.lu_solve(mpmath.matrix(A.tolist()), mpmath.matrix(b.tolist())))


def _at(a: np.ndarray, x: list) -> float:
    """a'x for the mpmath vector x, summed in 50 digits and rounded once."""
    with mpmath.workdps(50):
        return float(mpmath.fsum(mpmath.mpf(float(c)) * v for c, v in zip(a, x) if c))


def _worst_case(loop: Loop, a: np.ndarray, keep: np.ndarray, w_center: np.ndarray,
                x_e: np.ndarray, centre: float, limit: float, strict: bool,
                horizon: float = 60.0, dt: float = 0.01) -> dict | None:
    """The bang-bang disturbance that maximises a'x(T) from the equilibrium x_e (where
    a'x is ``centre``, the disturbance at ``w_center``), simulated exactly for
    piecewise-constant inputs; a witness if a'x(T) passes the limit by WITNESS_TOL
    (relative to max(1, |limit|) and to the size of a'x's terms along the run): a value
    within that of the limit is no witness, whether the limit is strict or not. On
    each interval the disturbance is a support vector of its own set (an ellipsoid's
    point, not its box's corner: an audit of 2026-12-22 refuted a bound with w = (1, 1)
    from the unit disk)."""
    A, E = loop.A[np.ix_(keep, keep)], loop.E[keep]
    n, q = A.shape[0], E.shape[1]
    aug = np.zeros((n + q, n + q))
    aug[:n, :n], aug[:n, n:] = A * dt, E * dt
    step = expm(aug)
    Phi, Gamma = step[:n, :n], step[:n, n:]
    steps = int(round(horizon / dt))
    # g_k = a' Phi^k Gamma: the effect of the input held on the k-th interval before T
    g = np.zeros((steps, q))
    row = a[keep]
    for k in range(steps):
        g[k] = row @ Gamma
        row = row @ Phi
    best = np.array([_support_input(loop.disturbances, gk) for gk in g])   # steps x q
    cumulative = np.cumsum(np.einsum("kq,kq->k", g, best - w_center))
    values = centre + cumulative
    crossing = np.flatnonzero(values >= limit if strict else values > limit)
    if crossing.size == 0:
        return None
    count = int(crossing[0]) + 1          # T = count * dt
    inputs = best[:count][::-1]           # interval j (from t = j dt) gets g_{count-1-j}'s
    z = np.zeros(n)
    terms = 0.0          # the size of a'x's terms: the simulation's rounding scales with it
    for j in range(count):
        z = Phi @ z + Gamma @ (inputs[j] - w_center)
        terms = max(terms, float(np.abs(a[keep]) @ np.abs(z)))
    value = centre + float(a[keep] @ z)
    # past the limit by WITNESS_TOL of the terms, not only of the limit: an audit of
    # 2026-12-22 had x2 - x1 of states of 3e12 cross 1.0001 in floats, exactly 0.99946
    if value - limit < WITNESS_TOL * max(1.0, abs(limit), terms):
        return None
    segments = []
    for j in range(count):
        if not segments or np.any(inputs[j] != segments[-1][1]):
            segments.append((round(j * dt, 10), inputs[j]))
    return {"kind": "disturbance signal", "time_s": count * dt, "value": value,
            "limit": limit, "initial_state": x_e.tolist(),
            "disturbance": [{"from_s": t, "w": w.tolist()} for t, w in segments],
            "note": "piecewise constant; hold each value until the next 'from_s'"}


def _support_input(disturbances, g: np.ndarray) -> np.ndarray:
    """The disturbance that maximises g.w: a support vector of each disturbance's set
    along its part of g (its centre where that part is zero)."""
    parts, offset = [], 0
    for _name, dim, bound in disturbances:
        d = g[offset:offset + dim]
        point = bound.support_vector(d) if np.any(d) else bound.center
        parts.append(np.asarray(point, dtype=float).reshape(dim))
        offset += dim
    return np.concatenate(parts)


# ---------------------------------------------------------------------------------------


def check_switching(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    query = prop.loop
    automaton = model.system(prop.system).component(query.component)
    method = "LMI (common quadratic Lyapunov function)"
    given = {p.name: np.zeros((p.dim, 1)) for p in automaton.signal_inputs}
    needed = {s.name for s in automaton.states}
    loops = []
    try:
        for mode in query.modes:
            loops.append(mode_loop(automaton, mode, given, needed, query.linearised))
    except LoopError as error:
        return _result(model, prop, Verdict.UNKNOWN, start, method, str(error))
    if any(loop.linearised_at is not None for loop in loops):
        method += " (linearised at the equilibrium)"
    matrices = [loop.A for loop in loops]
    counterexample = lmi.switching_counterexample(matrices)
    undecided = None     # a mode whose eigenvalue rounding may have put at Re >= 0
    if counterexample is not None and counterexample["kind"] == "undecided":
        undecided, counterexample = counterexample, None
    if counterexample is not None:
        method = method.replace("LMI (common quadratic Lyapunov function)",
                                "switching counterexample (eigenvalues)")
        if counterexample["kind"] == "stay in one mode":
            mode = query.modes[counterexample["mode_index"]]
            counterexample["mode"] = mode
            message = (f"mode {mode} alone is not asymptotically stable (max Re eig = "
                       f"{counterexample['max_re_eig']:.3g}): the signal that stays in {mode} "
                       "does not bring the state to rest")
        else:
            counterexample["modes"] = list(query.modes[:2])
            message = (f"switching periodically, {query.modes[0]} for "
                       f"{counterexample['times_s'][0]:.4g} s then {query.modes[1]} for "
                       f"{counterexample['times_s'][1]:.4g} s, diverges (spectral radius "
                       f"{counterexample['spectral_radius']:.4g} per period)")
        return _result(model, prop, Verdict.VIOLATED, start, method, message, None,
                       counterexample)
    certificate = lmi.common_lyapunov(matrices)
    details = {"solver": _solver(certificate)}
    if certificate.verified:
        details["P"] = certificate.matrices["P"].tolist()
        return _result(model, prop, Verdict.PROVED, start, method, "stable under arbitrary "
                       "switching: a common quadratic Lyapunov function, checked in numpy",
                       None, None, details)
    if undecided is not None:
        mode = query.modes[undecided["mode_index"]]
        return _result(model, prop, Verdict.UNKNOWN, start, method, "no common quadratic "
                       f"Lyapunov function was found, and mode {mode} has a computed "
                       f"eigenvalue with Re = {undecided['max_re_eig']:.3g}, which rounding "
                       f"may have moved by {undecided['rounding_radius']:.3g} (nearly "
                       "dependent eigenvectors, Bauer-Fike): not a diverging signal either; "
                       "a model further from marginal stability can be decided", None, None,
                       {**details, "eigenvalue": undecided})
    dwell = lmi.dwell_time(matrices)
    details["dwell_time"] = dwell.values
    hint = (f"; switching is stable with a dwell time above {dwell.values['dwell_time_s']:.4g} s "
            "(multiple Lyapunov functions)") if dwell.verified else ""
    return _result(model, prop, Verdict.UNKNOWN, start, method, "no common quadratic "
                   f"Lyapunov function was found and no diverging switching signal{hint}",
                   None, None, details)


ANALYSES = {
    PropertyKind.HINF: check_hinf,
    PropertyKind.BOUNDED: check_bounded,
    PropertyKind.STABLE_SWITCHING: check_switching,
}
