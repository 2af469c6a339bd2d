"""Point, box, zonotope and ellipsoid, the sets a spec can write down."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np


def _vector(values, name: str) -> np.ndarray:
    array = np.array(values, dtype=float, copy=True).reshape(-1)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has a non-finite entry")
    array.setflags(write=False)
    return array


class ConvexSet(ABC):
    """A nonempty compact convex set in R^n."""

    @property
    @abstractmethod
    def dim(self) -> int:
        """Dimension n of the ambient space."""

    @property
    @abstractmethod
    def center(self) -> np.ndarray:
        """A point of the set about which it is (for these types) symmetric."""

    @abstractmethod
    def support_function(self, direction) -> float:
        """max over x in the set of direction . x."""

    @abstractmethod
    def support_vector(self, direction) -> np.ndarray:
        """A point x of the set where direction . x is largest."""

    @abstractmethod
    def contains(self, x, tol: float = 1e-9) -> bool:
        """Whether x lies in the set, up to ``tol`` in the set's own scale."""

    @abstractmethod
    def linear_map(self, matrix) -> "ConvexSet":
        """The exact image {M x : x in the set}."""

    def _direction(self, direction) -> np.ndarray:
        d = np.asarray(direction, dtype=float).reshape(-1)
        if d.shape[0] != self.dim:
            raise ValueError(f"direction has dimension {d.shape[0]}, the set {self.dim}")
        return d


@dataclass(frozen=True, eq=False)
class Zonotope(ConvexSet):
    """{c + G a : a in [-1, 1]^m}, centre c (n) and generator matrix G (n x m)."""

    c: np.ndarray
    G: np.ndarray = field(default=None)

    def __post_init__(self):
        c = _vector(self.c, "zonotope centre")
        G = np.zeros((c.shape[0], 0)) if self.G is None else np.array(self.G, dtype=float)
        if G.ndim != 2 or G.shape[0] != c.shape[0]:
            raise ValueError(f"generator matrix has shape {G.shape}, expected ({c.shape[0]}, m)")
        if not np.all(np.isfinite(G)):
            raise ValueError("generator matrix has a non-finite entry")
        G.setflags(write=False)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "G", G)

    @property
    def dim(self) -> int:
        return self.c.shape[0]

    @property
    def center(self) -> np.ndarray:
        return self.c

    def support_function(self, direction) -> float:
        d = self._direction(direction)
        return float(d @ self.c + np.abs(d @ self.G).sum())

    def support_vector(self, direction) -> np.ndarray:
        d = self._direction(direction)
        return self.c + self.G @ np.sign(d @ self.G)

    def contains(self, x, tol: float = 1e-9) -> bool:
        from scipy.optimize import linprog

        x = self._direction(x)
        m = self.G.shape[1]
        if m == 0:
            return bool(np.allclose(x, self.c, atol=tol))
        result = linprog(np.zeros(m), A_eq=self.G, b_eq=x - self.c,
                         bounds=[(-1 - tol, 1 + tol)] * m, method="highs")
        return result.status == 0

    def linear_map(self, matrix) -> "Zonotope":
        M = np.asarray(matrix, dtype=float)
        return Zonotope(M @ self.c, M @ self.G)


class Point(Zonotope):
    """The single point c."""

    def __init__(self, c):
        super().__init__(c, None)


@dataclass(frozen=True, eq=False)
class Box(ConvexSet):
    """The axis-aligned box {x : low <= x <= high}."""

    low: np.ndarray
    high: np.ndarray

    def __post_init__(self):
        low, high = _vector(self.low, "box lower bound"), _vector(self.high, "box upper bound")
        if low.shape != high.shape:
            raise ValueError(f"box bounds have dimensions {low.shape[0]} and {high.shape[0]}")
        if np.any(low > high):
            raise ValueError("box lower bound exceeds its upper bound")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @property
    def dim(self) -> int:
        return self.low.shape[0]

    @property
    def center(self) -> np.ndarray:
        return (self.low + self.high) / 2

    @property
    def radius(self) -> np.ndarray:
        return (self.high - self.low) / 2

    def support_function(self, direction) -> float:
        d = self._direction(direction)
        return float(d @ self.center + np.abs(d) @ self.radius)

    def support_vector(self, direction) -> np.ndarray:
        d = self._direction(direction)
        return np.where(d >= 0, self.high, self.low)

    def contains(self, x, tol: float = 1e-9) -> bool:
        x = self._direction(x)
        return bool(np.all(x >= self.low - tol) and np.all(x <= self.high + tol))

    def linear_map(self, matrix) -> Zonotope:
        return Zonotope(self.center, np.diag(self.radius)).linear_map(matrix)


@dataclass(frozen=True, eq=False)
class Ellipsoid(ConvexSet):
    """{x : (x - c)' Q^-1 (x - c) <= 1}, centre c and symmetric PSD shape matrix Q."""

    c: np.ndarray
    Q: np.ndarray

    def __post_init__(self):
        c = _vector(self.c, "ellipsoid centre")
        Q = np.array(self.Q, dtype=float)
        if Q.shape != (c.shape[0], c.shape[0]):
            raise ValueError(f"shape matrix is {Q.shape}, expected {(c.shape[0],) * 2}")
        if not np.all(np.isfinite(Q)):
            raise ValueError("shape matrix has a non-finite entry")
        scale = max(1.0, float(np.abs(Q).max(initial=0.0)))
        if not np.allclose(Q, Q.T, atol=1e-12 * scale):
            raise ValueError("shape matrix is not symmetric")
        if c.shape[0] and np.linalg.eigvalsh(Q).min() < -1e-12 * scale:
            raise ValueError("shape matrix is not positive semidefinite")
        Q = (Q + Q.T) / 2
        Q.setflags(write=False)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "Q", Q)

    @property
    def dim(self) -> int:
        return self.c.shape[0]

    @property
    def center(self) -> np.ndarray:
        return self.c

    def support_function(self, direction) -> float:
        d = self._direction(direction)
        return float(d @ self.c + np.sqrt(max(0.0, d @ self.Q @ d)))

    def support_vector(self, direction) -> np.ndarray:
        d = self._direction(direction)
        norm = np.sqrt(max(0.0, d @ self.Q @ d))
        return self.c.copy() if norm == 0 else self.c + self.Q @ d / norm

    def contains(self, x, tol: float = 1e-9) -> bool:
        x = self._direction(x) - self.c
        # x in E iff d.x <= sqrt(d'Qd) for all d; solve Q y = x in the least-squares sense
        y, *_ = np.linalg.lstsq(self.Q, x, rcond=None)
        if not np.allclose(self.Q @ y, x, atol=tol * max(1.0, np.abs(x).max(initial=0))):
            return False
        return float(x @ y) <= 1 + tol

    def linear_map(self, matrix) -> "Ellipsoid":
        M = np.asarray(matrix, dtype=float)
        return Ellipsoid(M @ self.c, M @ self.Q @ M.T)
