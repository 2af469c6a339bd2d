"""Systems of linear constraints and the LP that decides whether one is empty.

A :class:`LinearSystem` is ``{x : A x <= b (some rows strict), E x = f}``.
Its emptiness is decided with scipy's HiGHS on the Chebyshev-style LP

    maximise t  subject to  a_i x + t <= b_i  (rows normalised, ||a_i|| = 1),
                            E x = f,  t <= 1,

which is always feasible when E x = f is. Its optimum t* is the radius of the
largest ball (within E x = f) that fits in the inequalities, negative when
they cannot all hold. The answer is three-valued, so that callers never drop
something that might be nonempty:

* ``NONEMPTY``: t* > 0 and the LP's point satisfies every row, strict ones
  strictly, when checked again in numpy; or t* = 0 with no strict rows and
  the point checked;
* ``EMPTY``: t* < -10 tol (tol = 1e-7 times the scale of b), or E x = f has no
  solution (least-squares residual above tol), or t* is about 0 and a Motzkin
  certificate (multipliers found by LP) checks in exact rational arithmetic;
* ``UNDECIDED``: everything else (touching strict rows, solver trouble).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from fractions import Fraction

import numpy as np


class Emptiness(str, Enum):
    NONEMPTY = "nonempty"
    EMPTY = "empty"
    UNDECIDED = "undecided"


@dataclass(frozen=True)
class Decision:
    """The answer, a point of the set when nonempty, and the LP optimum t*."""

    status: Emptiness
    point: np.ndarray | None
    margin: float | None
    reason: str


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """``A x <= b`` (``strict[i]`` makes row i ``<``) and ``E x = f`` over R^n."""

    A: np.ndarray
    b: np.ndarray
    strict: np.ndarray
    E: np.ndarray
    f: np.ndarray

    @staticmethod
    def of(n: int, rows=(), equalities=()) -> "LinearSystem":
        """From ``rows`` of (a, b, strict) and ``equalities`` of (e, f), with a, e in R^n."""
        rows, equalities = list(rows), list(equalities)
        A = np.array([r[0] for r in rows], dtype=float).reshape(len(rows), n)
        b = np.array([r[1] for r in rows], dtype=float)
        strict = np.array([bool(r[2]) for r in rows], dtype=bool)
        E = np.array([e[0] for e in equalities], dtype=float).reshape(len(equalities), n)
        f = np.array([e[1] for e in equalities], dtype=float)
        return LinearSystem(A, b, strict, E, f)

    @property
    def dim(self) -> int:
        return self.A.shape[1]

    def key(self) -> tuple:
        """The exact data of the system, to recognise one already decided."""
        return (self.A.shape, self.A.tobytes(), self.b.tobytes(), self.strict.tobytes(),
                self.E.shape, self.E.tobytes(), self.f.tobytes())

    def decide(self) -> Decision:
        """Is the set empty? See the module docstring for the rule."""
        n = self.dim
        norms = np.linalg.norm(self.A, axis=1)
        constant = norms == 0.0
        for b, strict in zip(self.b[constant], self.strict[constant]):
            if b < 0 or (strict and b <= 0):
                return Decision(Emptiness.EMPTY, None, None,
                                f"a constraint reduces to 0 {'<' if strict else '<='} {b:g}")
        A = self.A[~constant] / norms[~constant, None]
        b = self.b[~constant] / norms[~constant]
        strict = self.strict[~constant]
        scale = max(1.0, float(np.max(np.abs(b), initial=0.0)),
                    float(np.max(np.abs(self.f), initial=0.0)))
        tol = 1e-7 * scale
        if A.shape[0] == 0 and self.E.shape[0] == 0:
            return Decision(Emptiness.NONEMPTY, np.zeros(n), None, "no constraints")
        objective = np.zeros(n + 1)
        objective[-1] = -1.0
        A_ub = np.hstack([A, np.ones((A.shape[0], 1))]) if A.shape[0] else None
        A_eq = np.hstack([self.E, np.zeros((self.E.shape[0], 1))]) if self.E.shape[0] else None
        bounds = [(None, None)] * n + [(None, 1.0)]
        from scipy.optimize import linprog   # here: `hhv show` needs no LP (hhv/cli.py)
        result = linprog(objective, A_ub=A_ub, b_ub=b if A.shape[0] else None,
                         A_eq=A_eq, b_eq=self.f if self.E.shape[0] else None,
                         bounds=bounds, method="highs")
        if result.status == 2:  # infeasible: only E x = f can make it so
            solution = np.linalg.lstsq(self.E, self.f, rcond=None)[0]
            residual = float(np.max(np.abs(self.E @ solution - self.f)))
            if residual > tol:
                return Decision(Emptiness.EMPTY, None, None,
                                f"the equalities have no solution (residual {residual:.3g})")
            return Decision(Emptiness.UNDECIDED, None, None,
                            "the LP solver reports infeasible equalities that least squares "
                            "solves")
        if result.status != 0:
            return Decision(Emptiness.UNDECIDED, None, None,
                            f"the LP solver stopped: {result.message}")
        x, t = result.x[:n], float(result.x[-1])
        if t < -10 * tol:
            return Decision(Emptiness.EMPTY, None, t,
                            f"no point satisfies all constraints (LP margin {t:.3g})")
        if t > tol and self._holds(x, interior=True):
            return Decision(Emptiness.NONEMPTY, x, t, "the LP found an interior point")
        if not np.any(self.strict) and self._holds(x, interior=False, slack=tol):
            return Decision(Emptiness.NONEMPTY, x, t, "the LP found a boundary point")
        if self._motzkin_certificate():
            return Decision(Emptiness.EMPTY, None, t, "the constraints only touch, and a "
                            "Motzkin certificate checked in exact arithmetic shows the strict "
                            "ones cannot all hold")
        return Decision(Emptiness.UNDECIDED, x, t,
                        f"the constraints only touch (LP margin {t:.3g}); kept")

    def _motzkin_certificate(self) -> bool:
        """Multipliers y >= 0 (rows), z (equalities) with A'y + E'z = 0, b'y + f'z <= 0 and
        y > 0 on some strict row prove the set empty (Motzkin's transposition theorem).
        They are found by LP, rounded to fractions and checked exactly."""
        strict = np.flatnonzero(self.strict)
        m, p = self.A.shape[0], self.E.shape[0]
        if strict.size == 0:
            return False
        A_eq = np.hstack([self.A.T, self.E.T])
        normalise = np.zeros((1, m + p))
        normalise[0, strict] = 1.0
        from scipy.optimize import linprog
        result = linprog(np.zeros(m + p),
                         A_ub=np.concatenate([self.b, self.f])[None, :], b_ub=[0.0],
                         A_eq=np.vstack([A_eq, normalise]),
                         b_eq=np.append(np.zeros(self.dim), 1.0),
                         bounds=[(0, None)] * m + [(None, None)] * p, method="highs")
        if result.status != 0:
            return False
        y = [Fraction(v).limit_denominator(10**6) for v in result.x]
        y = [max(v, Fraction(0)) if k < m else v for k, v in enumerate(y)]
        rows = [[Fraction(float(a)) for a in row] for row in np.vstack([self.A, self.E])]
        bounds = [Fraction(float(v)) for v in np.concatenate([self.b, self.f])]
        for column in range(self.dim):
            if sum(y[k] * rows[k][column] for k in range(m + p)) != 0:
                return False
        return (sum(y[k] * bounds[k] for k in range(m + p)) <= 0
                and any(y[k] > 0 for k in strict))

    def holds_exactly(self, x: np.ndarray) -> bool:
        """Whether the float point x satisfies every row in exact rational arithmetic
        (:func:`rows_hold_exactly`): the closed rows with no slack, the strict ones
        strictly, the equalities up to 1e-12 (relative; an LP's point meets them only up
        to rounding). A point that :meth:`decide` accepts as a boundary point (up to
        1e-7) may not: right for keeping a mode, not for a witness (x = 1 does not take
        a guard x >= 1.00000005: an audit of 2026-12-22; nor a = 1 + 2^-30, b = 1 a guard
        1e15 a - 1e15 b >= 931322.6, which floats evaluate to 931322.625: a second)."""
        if not rows_hold_exactly(self.A, self.b, self.strict, x):
            return False
        return not self.E.shape[0] or float(np.max(np.abs(self.E @ x - self.f))) <= 1e-12 * max(
            1.0, float(np.max(np.abs(self.f))))

    def _holds(self, x: np.ndarray, interior: bool, slack: float = 0.0) -> bool:
        """Whether ``x`` satisfies every row: strictly if ``interior``, else up to ``slack``."""
        values = self.A @ x - self.b
        if interior:
            if np.any(values >= 0.0):
                return False
        elif np.any(values > slack * np.maximum(1.0, np.abs(self.b))):
            return False
        if self.E.shape[0]:
            return float(np.max(np.abs(self.E @ x - self.f))) <= 1e-7 * max(
                1.0, float(np.max(np.abs(self.f))))
        return True


def rows_hold_exactly(H: np.ndarray, b: np.ndarray, strict: np.ndarray, x: np.ndarray) -> bool:
    """Whether every row of H x <= b (strict ones <) holds at the float point x, each
    product and sum in exact rational arithmetic on the floats (no rounding decides)."""
    H, b, x = np.atleast_2d(H), np.asarray(b, dtype=float), np.asarray(x, dtype=float)
    point = [Fraction(float(v)) for v in x]
    for h, bound, open_ in zip(H, b, np.asarray(strict, dtype=bool)):
        value = sum((Fraction(float(c)) * v for c, v in zip(h, point) if c != 0),
                    Fraction(0)) - Fraction(float(bound))
        if value > 0 or (open_ and value == 0):
            return False
    return True
