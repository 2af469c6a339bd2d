"""H-infinity state feedback (the paper's eqs. 8 and 9) and the H-infinity norm.

For x' = A x + B u + E w and the controlled output h = C x + D u (D'D invertible:
a regular problem, as the paper's Section 3.2.1 says), the state feedback
u = F x with

    F = -(D'D)^-1 (D'C + B'P)                                         (8)

where P >= 0 is the stabilising solution of

    A'P + PA + C'C + P E E' P / gamma^2
        - (PB + C'D)(D'D)^-1 (D'C + B'P) = 0                          (9)

keeps the H-infinity norm from w to h below gamma. Eq. (9) is solved with
scipy's ``solve_continuous_are`` (a Schur method on the Hamiltonian), written
with the indefinite weight R = blkdiag(D'D, -gamma^2 I) on [u; w]. gamma* is the
infimum of the gamma for which that solution exists, found by bisection.

The norm of a stable closed loop G(s) = C (sI - A)^-1 B + D is computed by the
bisection of Boyd, Balakrishnan and Bruinsma (1989): gamma > ||G|| exactly when
the Hamiltonian H(gamma) has no eigenvalue on the imaginary axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from scipy.linalg import LinAlgError, solve_continuous_are


@dataclass(frozen=True)
class Design:
    """An H-infinity state-feedback design at level ``gamma``."""

    gamma: float
    F: np.ndarray
    P: np.ndarray
    closed_loop_norm: float


def riccati(A, B, E, C, D, gamma: float) -> np.ndarray | None:
    """The stabilising solution P >= 0 of eq. (9), or None if there is none at ``gamma``."""
    A, B, E, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, E, C, D))
    n, m, q = A.shape[0], B.shape[1], E.shape[1]
    R = np.block([[D.T @ D, np.zeros((m, q))], [np.zeros((q, m)), -gamma**2 * np.eye(q)]])
    S = np.hstack([C.T @ D, np.zeros((n, q))])
    try:
        P = solve_continuous_are(A, np.hstack([B, E]), C.T @ C, R, s=S)
    except (LinAlgError, ValueError):
        return None
    P = (P + P.T) / 2
    if not np.all(np.isfinite(P)) or np.min(np.linalg.eigvalsh(P)) < -1e-9 * max(
            1.0, float(np.max(np.abs(P)))):
        return None
    # below gamma* the solver may return a matrix that does not solve eq. (9): check it
    DD = D.T @ D
    cross = P @ B + C.T @ D
    terms = [A.T @ P, C.T @ C, P @ E @ E.T @ P / gamma**2, cross @ np.linalg.solve(DD, cross.T)]
    residual = terms[0] + terms[0].T + terms[1] + terms[2] - terms[3]
    if np.max(np.abs(residual)) > 1e-8 * max(1.0, *(float(np.max(np.abs(t))) for t in terms)):
        return None
    F = gain(B, C, D, P)
    closed = A + B @ F + E @ E.T @ P / gamma**2
    if np.max(np.linalg.eigvals(closed).real) >= 0:
        return None
    return P


def gain(B, C, D, P) -> np.ndarray:
    """Eq. (8): F = -(D'D)^-1 (D'C + B'P)."""
    B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (B, C, D))
    return -np.linalg.solve(D.T @ D, D.T @ C + B.T @ P)


def gamma_star(A, B, E, C, D, tol: float = 1e-6, high: float = 1.0) -> float:
    """The optimal level gamma*, by bisection on the existence of eq. (9)'s solution.

    Returns the smallest gamma found feasible; the true gamma* lies within
    ``tol`` (relative) below it.
    """
    while riccati(A, B, E, C, D, high) is None:
        high *= 2.0
        if high > 1e8:
            raise ValueError("no H-infinity state feedback exists up to gamma = 1e8")
    low = 0.0
    while high - low > tol * high:
        middle = (low + high) / 2
        if riccati(A, B, E, C, D, middle) is None:
            low = middle
        else:
            high = middle
    return high


def design(A, B, E, C, D, gamma: float) -> Design:
    """F of eq. (8) at ``gamma``, and the norm of the closed loop from w to h it gives."""
    P = riccati(A, B, E, C, D, gamma)
    if P is None:
        raise ValueError(f"eq. (9) has no stabilising solution at gamma = {gamma}")
    F = gain(B, C, D, P)
    A, B, E, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, E, C, D))
    norm = hinf_norm(A + B @ F, E, C + D @ F, np.zeros((C.shape[0], E.shape[1])))
    return Design(gamma, F, P, norm)


NORM_CEILING = 1e150
"""Above this level the Hamiltonian test is not taken further (gamma^2 would overflow):
the norm is reported as infinite."""


def hinf_norm(A, B, C, D, tol: float = 1e-8) -> float:
    """||C (sI - A)^-1 B + D||_inf of a Hurwitz A, to relative tolerance ``tol``.

    Raises ValueError when A is not Hurwitz (the norm is then infinite).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, D))
    poles = np.linalg.eigvals(A)
    if np.max(poles.real) >= 0:
        raise ValueError("the system is not stable: its H-infinity norm is infinite")
    # a lower bound: the largest singular value at 0, at infinity and at the poles' frequencies
    frequencies = [0.0] + [abs(p.imag) for p in poles] + [abs(p) for p in poles]
    low = max([_sigma_max(A, B, C, D, w) for w in frequencies]
              + [float(np.linalg.norm(D, 2))])
    if low == 0 and not np.any(D) and not any(
            np.any(C @ np.linalg.matrix_power(A, k) @ B) for k in range(A.shape[0])):
        return 0.0               # every Markov parameter is zero: the transfer is zero
    high = max(2 * low, 1e-12)
    while _has_imaginary_eigenvalue(A, B, C, D, high):
        high *= 2.0
        if high > NORM_CEILING:
            return math.inf      # numerically unbounded (a nearly singular loop)
    while high - low > tol * high:
        middle = (low + high) / 2
        if _has_imaginary_eigenvalue(A, B, C, D, middle):
            low = middle
        else:
            high = middle
    return high


def _sigma_max(A, B, C, D, omega: float) -> float:
    n = A.shape[0]
    G = C @ np.linalg.solve(1j * omega * np.eye(n) - A, B) + D
    return float(np.linalg.norm(G, 2))


def _has_imaginary_eigenvalue(A, B, C, D, gamma: float) -> bool:
    """Whether the Hamiltonian of level gamma has an eigenvalue on the imaginary axis."""
    q = B.shape[1]
    p = C.shape[0]
    R = D.T @ D - gamma**2 * np.eye(q)
    if np.max(np.linalg.eigvalsh(R)) >= 0:
        return True  # gamma <= sigma_max(D)
    S = D.T @ D - gamma**2 * np.eye(q)
    Rinv = np.linalg.inv(S)
    H = np.block([
        [A - B @ Rinv @ D.T @ C, -gamma * B @ Rinv @ B.T],
        [gamma * C.T @ np.linalg.solve(D @ D.T - gamma**2 * np.eye(p), C),
         -(A - B @ Rinv @ D.T @ C).T],
    ])
    if not np.all(np.isfinite(H)):
        return True  # gamma too small to form H: take it as below the norm (high grows)
    eigenvalues = np.linalg.eigvals(H)
    scale = max(1.0, float(np.max(np.abs(eigenvalues))))
    return bool(np.any(np.abs(eigenvalues.real) < 1e-9 * scale))
