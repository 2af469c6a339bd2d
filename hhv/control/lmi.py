"""LMI certificates for linear loops, solved with cvxpy and Clarabel, checked in numpy.

Every certificate is an SDP solution that is re-verified independently before
it counts: the LMI expressions are rebuilt in numpy from the returned matrices
and their eigenvalues must clear a tolerance that bounds the rounding error of
the check (:func:`negative_definite`). A solver status other than optimal, or a
failed check, gives no certificate: the caller reports ``unknown``.

* :func:`bounded_real`: ||C (sI - A)^-1 B + D||_inf < gamma iff some P > 0 has
  [[A'P + PA, PB, C'], [B'P, -gamma I, D'], [C, D, -gamma I]] < 0 (the bounded
  real lemma).
* :func:`invariant_ellipsoid`: for z' = A z + E d with |d_i| <= h_i (any
  measurable d), the ellipsoid {z : z' Q^-1 z <= 1} is invariant when, for some
  alpha > 0 and lambda >= 0, [[AQ + QA' + alpha Q, E], [E', -diag(lambda)]] <= 0
  and sum_i lambda_i h_i^2 <= alpha (S-procedure: V = z'Pz, P = Q^-1, has
  V' <= -alpha (V - 1) whenever the bounds hold, so V <= 1 is never left; see
  Boyd, El Ghaoui, Feron, Balakrishnan, *LMIs in System and Control Theory*,
  1994, section 6.1.3). alpha is found by a 1-D search.
* :func:`common_lyapunov`: P > 0 with A_i'P + PA_i < 0 for every mode proves
  stability under arbitrary switching.
* :func:`dwell_time`: from one Lyapunov function per mode, a dwell time that
  keeps switching stable (Liberzon, *Switching in Systems and Control*, 2003,
  section 3.2.1): tau > ln(mu) / lambda0.
* :func:`switching_counterexample`: a periodic switching signal whose monodromy
  matrix has spectral radius > 1 refutes stability under arbitrary switching.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.optimize import minimize_scalar

if TYPE_CHECKING:        # cvxpy takes about 1 s to import: only the solvers load it
    import cvxpy as cp

SOLVER = "CLARABEL"
EPS = np.finfo(float).eps


@dataclass
class Certificate:
    """What an LMI computation returned and whether numpy confirmed it.

    ``verified`` is the independent check; ``solver_status`` is cvxpy's status
    of the last solve; ``matrices`` hold the certificate (P, Q, ...).
    """

    verified: bool
    solver_status: str
    reason: str
    matrices: dict[str, np.ndarray] = field(default_factory=dict)
    values: dict[str, float] = field(default_factory=dict)
    solve_time_s: float = 0.0
    solves: int = 0


def negative_definite(M: np.ndarray, magnitude: np.ndarray | None = None) -> tuple[bool, float]:
    """Whether the symmetric M is negative definite beyond rounding, and the largest
    eigenvalue of its scaled form.

    M is scaled by congruence, S = D M D with D = diag(2^k_i) ~ diag(|M_ii|^-1/2)
    (powers of two, so the scaling is exact), which keeps its sign pattern and
    makes its diagonal about -1. The eigenvalues LAPACK computes for S are exact for
    S + dS with ||dS|| <= c n eps ||S||; ``magnitude`` (elementwise |terms| of the
    products that formed M) bounds the rounding error of forming M, (n + 2) eps times
    it. M counts as negative definite when S's largest eigenvalue is below minus
    the sum of both bounds, with a factor 100 on the first.
    """
    M = (M + M.T) / 2
    n = M.shape[0]
    diagonal = np.diag(M)
    if np.any(diagonal >= 0):
        return False, float(np.max(np.linalg.eigvalsh(M)))
    D = np.exp2(np.round(-0.5 * np.log2(-diagonal)))
    S = M * D[:, None] * D[None, :]
    top = float(np.max(np.linalg.eigvalsh(S)))
    bound = 100 * n * EPS * float(np.linalg.norm(S, 2))
    if magnitude is not None:
        scaled = np.abs(magnitude) * D[:, None] * D[None, :]
        bound += (n + 2) * EPS * float(np.linalg.norm(scaled, 2))
    return top < -bound, top


#: Clarabel's tolerances, tighter than its defaults (1e-8) so that the returned point
#: passes the numpy check more often; the check, not these, is what counts.
SETTINGS = {"tol_feas": 1e-9, "tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9}


def positive_definite(P: np.ndarray) -> bool:
    """Whether the symmetric P is positive definite beyond the rounding of eigvalsh."""
    return float(np.min(np.linalg.eigvalsh(P))) > 100 * P.shape[0] * EPS * np.linalg.norm(P, 2)


def _solve(problem: cp.Problem) -> tuple[str, float]:
    import cvxpy as cp

    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "inaccurate" statuses are reported, not warned
            problem.solve(solver=SOLVER, **SETTINGS)
    except cp.error.SolverError as error:
        return f"solver error: {error}", time.perf_counter() - start
    return str(problem.status), time.perf_counter() - start


def _least_trace(P, constraints: list):
    """(the symmetric part of P's value, the solver's status, solve time in s) for
    min trace(P) subject to ``constraints``, or the failed Certificate that says the
    solver's status."""
    import cvxpy as cp

    status, elapsed = _solve(cp.Problem(cp.Minimize(cp.trace(P)), constraints))
    if status != cp.OPTIMAL or P.value is None:
        return Certificate(False, status, f"the solver returned {status}", solve_time_s=elapsed,
                           solves=1)
    return (P.value + P.value.T) / 2, status, elapsed


def bounded_real(A, B, C, D, gamma: float) -> Certificate:
    """A certificate P of ||G||_inf < gamma (bounded real lemma), checked in numpy."""
    import cvxpy as cp

    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    lmi = cp.bmat([[A.T @ P + P @ A, P @ B, C.T],
                   [B.T @ P, -gamma * np.eye(m), D.T],
                   [C, D, -gamma * np.eye(p)]])
    # a margin relative to each block, so that the scaled numpy check has room
    relative = cp.bmat([[P, np.zeros((n, m + p))],
                        [np.zeros((m + p, n)), gamma * np.eye(m + p)]])
    solved = _least_trace(P, [P >> np.eye(n) * 1e-6, (lmi + lmi.T) / 2 + 1e-6 * relative << 0])
    if isinstance(solved, Certificate):
        return solved
    Pv, status, elapsed = solved
    M = np.block([[A.T @ Pv + Pv @ A, Pv @ B, C.T], [B.T @ Pv, -gamma * np.eye(m), D.T],
                  [C, D, -gamma * np.eye(p)]])
    absP = np.abs(Pv)
    magnitude = np.block([[np.abs(A.T) @ absP + absP @ np.abs(A), absP @ np.abs(B), np.abs(C.T)],
                          [np.abs(B.T) @ absP, gamma * np.eye(m), np.abs(D.T)],
                          [np.abs(C), np.abs(D), gamma * np.eye(p)]])
    ok, top = negative_definite(M, magnitude)
    positive = positive_definite(Pv)
    if not (ok and positive):
        return Certificate(False, status, f"the numpy check failed (largest eigenvalue of the "
                           f"LMI {top:.3g})", {"P": Pv}, {"lmi_max_eig": top}, elapsed, 1)
    return Certificate(True, status, "bounded real lemma LMI holds (checked in numpy)",
                       {"P": Pv}, {"lmi_max_eig": top}, elapsed, 1)


def relevant_states(A: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Indices of the states that the directions read, and of every state that their
    derivatives read, recursively: the smallest subsystem of z' = A z + E d that
    determines a_k'z. Dropping the other states changes no bound."""
    keep = set(np.flatnonzero(np.any(np.atleast_2d(directions) != 0, axis=0)))
    queue = list(keep)
    while queue:
        i = queue.pop()
        for j in np.flatnonzero(A[i] != 0):
            if j not in keep:
                keep.add(int(j))
                queue.append(int(j))
    return np.array(sorted(keep), dtype=int)


def invariant_ellipsoid(A, E, half_widths, directions, limits, x0=None,
                        alphas: int = 24) -> Certificate:
    """The smallest ellipsoid {z : z'Q^-1 z <= 1} invariant for z' = A z + E d, |d_i| <= h_i,
    measured by t = max_k a_k'Q a_k / l_k^2 over the directions a_k (rows of
    ``directions``) and limits l_k > 0; it contains ``x0`` (default 0).

    Returns the certificate with ``values['t']``: sup over the ellipsoid of a_k'z is
    sqrt(a_k'Q a_k) <= sqrt(t) l_k. alpha is chosen by a bounded scalar search on
    log(alpha) over (0, 2 min |Re eig A|), one SDP per trial.
    """
    import cvxpy as cp

    A, E = np.atleast_2d(np.asarray(A, dtype=float)), np.atleast_2d(np.asarray(E, dtype=float))
    h = np.asarray(half_widths, dtype=float).reshape(-1)
    a = np.atleast_2d(np.asarray(directions, dtype=float))
    limits = np.asarray(limits, dtype=float).reshape(-1)
    n, q = A.shape[0], E.shape[1]
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    rate = -float(np.max(np.linalg.eigvals(A).real))
    if rate <= 0:
        return Certificate(False, "not attempted", "the loop is not asymptotically stable "
                           f"(max Re eig = {-rate:.3g}): no bounded invariant set exists for "
                           "persistent disturbances")
    Q = cp.Variable((n, n), symmetric=True)
    lam = cp.Variable(q, nonneg=True)
    t = cp.Variable()
    alpha = cp.Parameter(nonneg=True)
    block = cp.bmat([[A @ Q + Q @ A.T + alpha * Q, E], [E.T, -cp.diag(lam)]])
    # a margin relative to each block, so that the scaled numpy check has room
    relative = cp.bmat([[Q, np.zeros((n, q))], [np.zeros((q, n)), cp.diag(lam)]])
    margin = cp.Parameter(nonneg=True, value=1e-4)
    constraints = [(block + block.T) / 2 + margin * relative << 0, Q >> 1e-9 * np.eye(n),
                   lam >= 1e-9, cp.sum(cp.multiply(lam, h**2)) <= alpha * (1 - 1e-7)]
    constraints += [cp.quad_form(a[k], Q) <= t * limits[k] ** 2 for k in range(a.shape[0])]
    if np.any(x0):
        constraints.append(cp.bmat([[np.ones((1, 1)), x0[None, :]], [x0[:, None], Q]]) >> 0)
    # a tiny weight on the size of Q keeps the ellipsoid bounded in directions the
    # objective does not see, which would otherwise grow without limit (ill-conditioned)
    size = cp.trace(Q) / float(np.sum(limits**2) * n)
    problem = cp.Problem(cp.Minimize(t + 1e-6 * size), constraints)
    record = {"solves": 0, "time": 0.0, "best": None}

    def trial(log_alpha: float) -> float:
        alpha.value = float(np.exp(log_alpha))
        status, elapsed = _solve(problem)
        record["solves"] += 1
        record["time"] += elapsed
        if status == cp.OPTIMAL_INACCURATE and t.value is not None:
            # a guide for the search, never a certificate: a penalty here sent the
            # bounded search away from the optimum for good, where one CPU's last bits
            # decided whether Clarabel reached its tolerance at one alpha
            return float(t.value)
        if status != cp.OPTIMAL or Q.value is None:
            return 1e12
        if record["best"] is None or t.value < record["best"][0]:
            record["best"] = (float(t.value), alpha.value, Q.value.copy(), lam.value.copy(),
                              status)
        return float(t.value)

    upper = np.log(2 * rate * 0.999)
    minimize_scalar(trial, bounds=(upper - np.log(1e4), upper), method="bounded",
                    options={"maxiter": alphas, "xatol": 1e-3})
    if record["best"] is None:
        return Certificate(False, "infeasible", "no alpha gave a feasible LMI",
                           solve_time_s=record["time"], solves=record["solves"])
    _t, alpha_value, Qv, lamv, status = record["best"]
    found = _check_ellipsoid(A, E, h, a, limits, x0, alpha_value, Qv, lamv, status,
                             record["time"], record["solves"])
    if not found.verified:
        # once more at the best alpha with a wider margin, which costs a little precision
        margin.value = 1e-2
        record["best"] = None
        trial(np.log(alpha_value))
        if record["best"] is not None:
            _t, alpha_value, Qv, lamv, status = record["best"]
            found = _check_ellipsoid(A, E, h, a, limits, x0, alpha_value, Qv, lamv, status,
                                     record["time"], record["solves"])
    return found


def _check_ellipsoid(A, E, h, a, limits, x0, alpha, Q, lam, status, elapsed, solves):
    """Re-verify the invariance LMI in numpy, and compute the bounds it proves."""
    Q = (Q + Q.T) / 2
    lam = np.maximum(lam, 0.0)
    budget = float(np.sum(lam * h**2))
    M = np.block([[A @ Q + Q @ A.T + alpha * Q, E], [E.T, -np.diag(lam)]])
    absQ = np.abs(Q)
    magnitude = np.block([[np.abs(A) @ absQ + absQ @ np.abs(A.T) + alpha * absQ, np.abs(E)],
                          [np.abs(E.T), np.diag(lam)]])
    ok, top = negative_definite(M, magnitude)
    positive = positive_definite(Q)
    inside = True
    if np.any(x0):
        inside = float(x0 @ np.linalg.solve(Q, x0)) <= 1.0
    reach = np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", a, Q, a), 0.0))
    values = {"alpha": float(alpha), "budget": budget, "lmi_max_eig": top,
              "t": float(np.max(reach**2 / limits**2))}
    matrices = {"Q": Q, "lambda": lam, "reach": reach}
    if budget > alpha or not (ok and positive and inside):
        return Certificate(False, status, f"the numpy check of the invariance LMI failed "
                           f"(largest eigenvalue {top:.3g}, multipliers {budget:.6g} of "
                           f"{alpha:.6g})", matrices, values, elapsed, solves)
    return Certificate(True, status, "invariance LMI holds (checked in numpy)", matrices,
                       values, elapsed, solves)


def common_lyapunov(matrices: list[np.ndarray]) -> Certificate:
    """P > 0 with A_i'P + PA_i < 0 for every A_i (P >= I, smallest trace)."""
    import cvxpy as cp

    n = matrices[0].shape[0]
    P = cp.Variable((n, n), symmetric=True)
    # a decay margin relative to P, so that the scaled numpy check has room
    margin = 1e-6 * max(1.0, max(float(np.linalg.norm(A, 2)) for A in matrices))
    constraints = [P >> np.eye(n), P << 1e6 * np.eye(n)]
    constraints += [(A.T @ P + P @ A + (A.T @ P + P @ A).T) / 2 + margin * P << 0
                    for A in matrices]
    solved = _least_trace(P, constraints)
    if isinstance(solved, Certificate):
        return solved
    Pv, status, elapsed = solved
    checks = [negative_definite(A.T @ Pv + Pv @ A, np.abs(A.T) @ np.abs(Pv)
                                + np.abs(Pv) @ np.abs(A)) for A in matrices]
    positive = positive_definite(Pv)
    top = max(c[1] for c in checks)
    if not (all(c[0] for c in checks) and positive):
        return Certificate(False, status, "no common quadratic Lyapunov function: the best "
                           f"candidate leaves max eig(A_i'P + PA_i) = {top:.3g}", {"P": Pv},
                           {"lmi_max_eig": top}, elapsed, 1)
    return Certificate(True, status, "common quadratic Lyapunov function (checked in numpy)",
                       {"P": Pv}, {"lmi_max_eig": top}, elapsed, 1)


def dwell_time(matrices: list[np.ndarray]) -> Certificate:
    """A dwell time tau* such that switching with dwell time > tau* is stable.

    For each mode, P_i solves (A_i + s_i I)'P_i + P_i(A_i + s_i I) = -I with s_i a
    fraction of the mode's decay rate, so V_i' <= -2 lambda_i V_i with lambda_i checked
    by eigenvalues; mu = max over pairs of the largest generalised eigenvalue of
    (P_j, P_i). Then tau* = ln(mu) / min_i 2 lambda_i. The fraction is searched on a grid.
    """
    best = None
    for fraction in (0.1, 0.25, 0.5, 0.75, 0.9):
        Ps, rates = [], []
        for A in matrices:
            rate = -float(np.max(np.linalg.eigvals(A).real))
            if rate <= 0:
                return Certificate(False, "not attempted", "a mode is not asymptotically "
                                   "stable: no dwell time makes switching stable")
            shifted = A + fraction * rate * np.eye(A.shape[0])
            P = solve_continuous_lyapunov(shifted.T, -np.eye(A.shape[0]))
            P = (P + P.T) / 2
            L = np.linalg.cholesky(P)
            Linv = np.linalg.inv(L)
            # V' = x'(A'P + PA)x <= -2 lambda x'Px with 2 lambda = min eig of L^-1 W L^-T
            W = -(A.T @ P + P @ A)
            decay = float(np.min(np.linalg.eigvalsh(Linv @ W @ Linv.T)))
            if decay <= 0:
                break
            Ps.append(P)
            rates.append(decay)
        else:
            mu = 1.0
            for i, Pi in enumerate(Ps):
                for j, Pj in enumerate(Ps):
                    if i != j:
                        Li = np.linalg.inv(np.linalg.cholesky(Pi))
                        mu = max(mu, float(np.max(np.linalg.eigvalsh(Li @ Pj @ Li.T))))
            tau = np.log(mu) / min(rates)
            if best is None or tau < best[0]:
                best = (tau, Ps, mu, min(rates))
    if best is None:
        return Certificate(False, "not attempted", "no Lyapunov functions with a decay rate")
    tau, Ps, mu, rate = best
    return Certificate(True, "lyapunov equations", f"dwell time {tau:.4g} s suffices "
                       f"(mu = {mu:.4g}, decay rate {rate:.4g} 1/s)",
                       {f"P{i}": P for i, P in enumerate(Ps)},
                       {"dwell_time_s": float(tau), "mu": mu, "decay": rate})


EIG_ROUNDING = 10.0
"""The backward error allowed for the computed eigenvalues and the matrix's own
rounding, in units of n u ||A||_2 (LAPACK's eig is backward stable: Anderson et al.,
LAPACK Users' Guide, 4.8)."""


def _unstable(A: np.ndarray, measure=np.real, scale: float = 1.0) -> tuple[float, float]:
    """(the largest ``measure`` (the real part, or with np.abs the modulus) of a computed
    eigenvalue of A, how far rounding may have moved it). The computed eigenvalues are
    exact for some A + E with ||E|| <= eps = EIG_ROUNDING n u ||A|| ``scale`` (``scale``
    counts the rounding of A itself, for a product of matrix exponentials); by Bauer and
    Fike (1960) each eigenvalue of A lies within r = cond(V) eps of one of them (V the
    computed eigenvectors), and a connected union of k such discs holds k of A's
    eigenvalues. The radius returned is the extent of the union that holds the largest
    measure, plus r (both measures move by at most the distance), so that top - radius
    > 0 means A has an eigenvalue in the open right half-plane (with np.abs, top - radius
    > 1: outside the unit circle). A defective A has cond(V) near 1/u, and then nothing
    is decided."""
    n = A.shape[0]
    values, V = np.linalg.eig(A)
    eps = EIG_ROUNDING * n * np.finfo(float).eps / 2 * np.linalg.norm(A, 2) * scale
    r = float(np.linalg.cond(V)) * eps if np.all(np.isfinite(V)) else math.inf
    sizes = measure(values)
    top = float(sizes.max())
    if not math.isfinite(r):
        return top, math.inf
    # the discs' connected union around the eigenvalue of largest measure
    members = {int(np.argmax(sizes))}
    grown = True
    while grown:
        grown = False
        for j in range(n):
            if j not in members and min(abs(values[j] - values[i]) for i in members) <= 2 * r:
                members.add(j)
                grown = True
    lowest = min(float(sizes[j]) for j in members)
    return top, float(top - lowest + r)


def switching_counterexample(matrices: list[np.ndarray], periods=None) -> dict | None:
    """A periodic switching signal that diverges: each mode for its time in turn, with
    spectral radius of exp(A_k t_k) ... exp(A_1 t_1) above 1 (+ margin). None if the
    grid search finds none; a mode with an eigenvalue in the open right half-plane
    beyond rounding (:func:`_unstable`) is its own counterexample (stay in it). A mode
    with a computed eigenvalue at Re >= 0 that rounding may have put there gives
    {"kind": "undecided", ...}: neither a counterexample nor a mode to prove stable."""
    undecided = None
    for index, A in enumerate(matrices):
        if np.any(~A.any(axis=0)) or np.any(~A.any(axis=1)):
            # a zero column (a state that moves nothing: A e_j = 0) or row (one that
            # nothing moves): the eigenvalue 0 exactly, with no rounding
            return {"kind": "stay in one mode", "mode_index": index, "max_re_eig": 0.0,
                    "rounding_radius": 0.0}
        top, radius = _unstable(A)
        if top - radius > 0:
            return {"kind": "stay in one mode", "mode_index": index, "max_re_eig": top,
                    "rounding_radius": radius}
        if top >= 0 and undecided is None:
            undecided = {"kind": "undecided", "mode_index": index, "max_re_eig": top,
                         "rounding_radius": radius}
    if undecided is not None:
        return undecided
    if len(matrices) < 2:
        return None
    grid = periods if periods is not None else np.geomspace(1e-3, 10.0, 40)
    best = None
    for t1 in grid:
        first = expm(matrices[0] * t1)
        for t2 in grid:
            monodromy = expm(matrices[1] * t2) @ first
            radius = float(np.max(np.abs(np.linalg.eigvals(monodromy))))
            if best is None or radius > best[0]:
                best = (radius, float(t1), float(t2), monodromy)
    if best is None or best[0] <= 1 + 1e-6:
        return None
    # the exponentials' rounding, relative to ||A t|| each (Higham 2005), and the
    # eigenvalues': the spectral radius must pass 1 beyond both
    radius, t1, t2, monodromy = best
    scale = 1.0 + np.linalg.norm(matrices[0], 2) * t1 + np.linalg.norm(matrices[1], 2) * t2
    top, moved = _unstable(monodromy, np.abs, scale)
    if top - moved <= 1:
        return None
    return {"kind": "periodic switching", "times_s": [t1, t2], "spectral_radius": radius,
            "rounding_radius": moved}
