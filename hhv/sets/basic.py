"""Point, box, zonotope and ellipsoid, the sets a spec can write down, and the half-space
and polyhedron that guards and invariants define."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np


class NotFinite(ValueError):
    """A set with an infinite or NaN entry: a computation that overflowed, not a set."""


def _vector(values, name: str) -> np.ndarray:
    array = np.array(values, dtype=float, copy=True).reshape(-1)
    if not np.all(np.isfinite(array)):
        raise NotFinite(f"{name} has a non-finite entry")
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

    def interval_hull(self) -> "Box":
        """The smallest box that contains the set (raises ValueError when unbounded)."""
        eye = np.eye(self.dim)
        high = np.array([self.support_function(e) for e in eye])
        low = np.array([-self.support_function(-e) for e in eye])
        if not (np.all(np.isfinite(high)) and np.all(np.isfinite(low))):
            raise ValueError("the set is unbounded: it has no interval hull")
        return Box(low, high)

    def minkowski_sum(self, other: "ConvexSet") -> "ConvexSet":
        """The exact sum {x + y}: zonotopes, boxes and points sum to a zonotope; a point
        shifts any set. Other pairs are not closed in these representations."""
        if isinstance(other, Zonotope) and other.G.shape[1] == 0:
            return self._shifted(other.c)
        if isinstance(self, Zonotope) and self.G.shape[1] == 0:
            return other._shifted(self.c)
        left, right = to_zonotope(self), to_zonotope(other)
        if left is None or right is None:
            raise TypeError(f"the sum of a {type(self).__name__} and a {type(other).__name__} "
                            "is not one of hhv's sets; take the interval hull or a zonotope first")
        return Zonotope(left.c + right.c, np.hstack([left.G, right.G]))

    def _shifted(self, offset: np.ndarray) -> "ConvexSet":
        raise TypeError(f"a {type(self).__name__} cannot be shifted")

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
            raise NotFinite("generator matrix has a non-finite entry")
        G.setflags(write=False)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "G", G)

    @classmethod
    def trusted(cls, c: np.ndarray, G: np.ndarray) -> "Zonotope":
        """A zonotope from a float centre (n,) and generators (n, m) that the caller
        has already checked: no copy, no validation (the reachability loops)."""
        z = object.__new__(cls)
        object.__setattr__(z, "c", c)
        object.__setattr__(z, "G", G)
        return z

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
        # the least residual |G xi - (x - c)|_inf over the box, an LP that is always
        # feasible (an equality-constrained one fails on badly scaled generators). HiGHS's
        # default tolerances (1e-7) stop short of the optimum where a generator is small:
        # with one of 1e-6 it left a residual of 1.5e-7 at a point of the zonotope
        # (hypothesis, 2026-12-22), so they are tightened to 1e-10
        d = x - self.c
        ones = np.ones((self.dim, 1))
        result = linprog(np.append(np.zeros(m), 1.0),
                         A_ub=np.block([[self.G, -ones], [-self.G, -ones]]),
                         b_ub=np.concatenate([d, -d]),
                         bounds=[(-1 - tol, 1 + tol)] * m + [(0, None)], method="highs",
                         options={"primal_feasibility_tolerance": 1e-10,
                                  "dual_feasibility_tolerance": 1e-10})
        return result.status == 0 and result.fun <= tol * max(1.0, float(np.abs(d).max()))

    def linear_map(self, matrix) -> "Zonotope":
        M = np.asarray(matrix, dtype=float)
        if M.ndim == 2 and M.shape[1] == self.dim:
            return Zonotope.trusted(M @ self.c, M @ self.G)
        return Zonotope(M @ self.c, M @ self.G)

    def interval_hull(self) -> "Box":
        radius = np.abs(self.G).sum(axis=1)
        return Box(self.c - radius, self.c + radius)

    def _shifted(self, offset) -> "Zonotope":
        return Zonotope(self.c + offset, self.G)

    @property
    def order(self) -> float:
        """Generators per dimension."""
        return self.G.shape[1] / max(self.dim, 1)

    def reduce(self, order: float) -> "Zonotope":
        """An enclosing zonotope with at most ``order * n`` generators (Girard, HSCC 2005;
        :func:`girard_generators`)."""
        n, m = self.dim, self.G.shape[1]
        limit = int(np.floor(order * n))
        if m <= limit:
            return self
        if limit < n:
            raise ValueError(f"order {order} leaves fewer than n = {n} generators")
        return Zonotope.trusted(self.c, girard_generators(self.G, limit))

    def intersect_halfspace(self, a, b: float) -> "Zonotope | None":
        """An enclosing zonotope of {x in Z : a.x <= b}, or None when that is empty
        (:meth:`intersect_halfspaces` with one row; exact interval propagation)."""
        return self.intersect_halfspaces(self._direction(a)[None, :], np.array([float(b)]))

    def intersect_halfspaces(self, H: np.ndarray, b: np.ndarray) -> "Zonotope | None":
        """An enclosing zonotope of {x in Z : H x <= b}, or None when it is empty; the
        same object when Z lies inside every half-space (:func:`intersect_each`)."""
        return intersect_each([self], H, b)[0]


def girard_generators(G: np.ndarray, limit: int) -> np.ndarray:
    """Generators (n x limit, n <= limit < m) of a zonotope that contains <0, G>
    (Girard, HSCC 2005): the m - limit + n generators with the smallest
    ||g||_1 - ||g||_inf (the most box-like) are replaced by the box diag(sum |g|) that
    contains their sum, an over-approximation, exact for the generators kept (in
    their order of score, the box's n columns last)."""
    n, m = G.shape
    boxed = m - limit + n
    size = np.abs(G)
    score = size.sum(axis=0)
    score -= size.max(axis=0)
    order = np.argsort(score, kind="stable")
    chosen = np.zeros(m)
    chosen[order[:boxed]] = 1.0
    out = np.zeros((n, limit))
    out[:, :limit - n] = G[:, order[boxed:]]
    np.fill_diagonal(out[:, limit - n:], size @ chosen)
    return out


CUT_BATCH = 128
"""Zonotopes narrowed together by :func:`intersect_each`."""
CUT_MARGIN = 1e-12
"""Relative outward margin of :func:`intersect_each` against rounding."""


def intersect_each(zonotopes: list[Zonotope], H: np.ndarray, b: np.ndarray
                   ) -> list[Zonotope | None]:
    """For each zonotope Z, an enclosing zonotope of {x in Z : H x <= b}, or None when
    that is empty; Z itself when it lies inside every half-space.

    In the generator space, h_i.x = h_i.c + sum_j w_ij xi_j with xi in [-1, 1]^m.
    Each row that Z crosses narrows the interval of every xi_j (interval
    propagation: w_ij xi_j <= b_i - h_i.c - sum_{k != j} min w_ik xi_k, exact for
    one row), one row after the other on the narrowed box; the zonotope over the
    final box contains every point of the intersection. The zonotopes with the same
    number of generators are narrowed together, as one array of at most CUT_BATCH of
    them (a visit's sets can be hundreds of MB: one copy at a time would double that).

    Rounding never cuts a point of the intersection: each row's slack is moved outwards
    by CUT_MARGIN times the magnitude of the terms it sums (more than the rounding of
    sums of a few thousand terms), and each narrowed interval by CUT_MARGIN, which
    covers the rounding of the new centre and generators.
    """
    H, b = np.atleast_2d(np.asarray(H, dtype=float)), np.asarray(b, dtype=float).reshape(-1)
    found: list[Zonotope | None] = list(zonotopes)
    groups: dict[int, list[int]] = {}
    for k, z in enumerate(zonotopes):
        groups.setdefault(z.G.shape[1], []).append(k)
    batches = [group[i:i + CUT_BATCH] for group in groups.values()
               for i in range(0, len(group), CUT_BATCH)]
    for members in batches:
        c = np.array([zonotopes[k].c for k in members])             # (K, n)
        G = np.array([zonotopes[k].G for k in members])             # (K, n, m)
        W = np.matmul(H, G)                                         # (K, rows, m)
        centre = c @ H.T                                            # (K, rows)
        spread = np.abs(W).sum(axis=2)
        scale = np.abs(b) + np.abs(c) @ np.abs(H).T + spread        # (K, rows)
        empty = np.any(centre - spread - CUT_MARGIN * scale > b, axis=1)
        crossing = (centre + spread > b) & ~empty[:, None]
        low, high = -np.ones(W.shape[::2]), np.ones(W.shape[::2])   # (K, m)
        for i in np.flatnonzero(crossing.any(axis=0)):
            active = crossing[:, i] & ~empty
            w = W[:, i]
            least = np.minimum(w * low, w * high)                   # each term's least value
            slack = (b[i] - centre[:, i] - least.sum(axis=1)        # b - min of h_i.x
                     + CUT_MARGIN * scale[:, i])
            empty |= active & (slack < 0)
            active &= slack >= 0
            with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                bound = (slack[:, None] + least) / w                # xi_j's far end
            high = np.where(active[:, None] & (w > 0), np.minimum(high, bound), high)
            low = np.where(active[:, None] & (w < 0), np.maximum(low, bound), low)
        low = np.where(low > -1, low - CUT_MARGIN, low)
        high = np.where(high < 1, high + CUT_MARGIN, high)
        narrowed = np.flatnonzero(crossing.any(axis=1) & ~empty)
        middle = (low[narrowed] + high[narrowed]) / 2
        radius = (high[narrowed] - low[narrowed]) / 2
        # G is this function's own copy: where every member is narrowed, scale it in place
        generators = G if narrowed.size == G.shape[0] else G[narrowed]
        centres = c[narrowed] + np.matmul(generators, middle[:, :, None])[:, :, 0]
        generators *= radius[:, None, :]
        for j, k in enumerate(narrowed):
            found[members[k]] = Zonotope.trusted(centres[j], generators[j])
        for k in np.flatnonzero(empty):
            found[members[k]] = None
    return found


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

    def _shifted(self, offset) -> "Box":
        return Box(self.low + offset, self.high + offset)

    def minkowski_sum(self, other: ConvexSet) -> ConvexSet:
        if isinstance(other, Box):
            return Box(self.low + other.low, self.high + other.high)
        return super().minkowski_sum(other)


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
            raise NotFinite("shape matrix has a non-finite entry")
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

    def _shifted(self, offset) -> "Ellipsoid":
        return Ellipsoid(self.c + offset, self.Q)


@dataclass(frozen=True, eq=False)
class CartesianProduct(ConvexSet):
    """S_1 x ... x S_k: the points whose consecutive blocks lie in the blocks' sets (a
    spec's Init part, one set per state). Support functions, support vectors and
    membership are exact, block by block; the image under a map is a zonotope when
    every block is one, and otherwise not one of these sets."""

    blocks: tuple[ConvexSet, ...]

    def __post_init__(self):
        object.__setattr__(self, "blocks", tuple(self.blocks))
        zonotopes = [to_zonotope(block) for block in self.blocks]
        joined = None           # the product as one zonotope, when every block is one
        if all(z is not None for z in zonotopes):
            G = np.zeros((self.dim, sum(z.G.shape[1] for z in zonotopes)))
            row = column = 0
            for z in zonotopes:
                G[row:row + z.dim, column:column + z.G.shape[1]] = z.G
                row, column = row + z.dim, column + z.G.shape[1]
            joined = Zonotope(np.concatenate([z.c for z in zonotopes] + [np.zeros(0)]), G)
        object.__setattr__(self, "_zonotope", joined)

    @property
    def dim(self) -> int:
        return sum(block.dim for block in self.blocks)

    @property
    def center(self) -> np.ndarray:
        return np.concatenate([block.center for block in self.blocks] + [np.zeros(0)])

    def _split(self, x) -> list[np.ndarray]:
        x = self._direction(x)
        cuts = np.cumsum([block.dim for block in self.blocks])[:-1]
        return np.split(x, cuts)

    def support_function(self, direction) -> float:
        if self._zonotope is not None:
            return self._zonotope.support_function(direction)
        return float(sum(block.support_function(d)
                         for block, d in zip(self.blocks, self._split(direction))))

    def support_vector(self, direction) -> np.ndarray:
        if self._zonotope is not None:
            return self._zonotope.support_vector(direction)
        return np.concatenate([block.support_vector(d) for block, d in
                               zip(self.blocks, self._split(direction))] + [np.zeros(0)])

    def contains(self, x, tol: float = 1e-9) -> bool:
        return all(block.contains(part, tol)
                   for block, part in zip(self.blocks, self._split(x)))

    def interval_hull(self) -> "Box":
        hulls = [block.interval_hull() for block in self.blocks]
        return Box(np.concatenate([h.low for h in hulls] + [np.zeros(0)]),
                   np.concatenate([h.high for h in hulls] + [np.zeros(0)]))

    def linear_map(self, matrix) -> Zonotope:
        if self._zonotope is None:
            raise TypeError("the image of a product with a block that is not a zonotope "
                            "is not one of hhv's sets; take the interval hull first")
        return self._zonotope.linear_map(matrix)


def to_zonotope(value: ConvexSet) -> Zonotope | None:
    """The set as a zonotope when it is one exactly (zonotope, point, box, a product of
    these), else None."""
    if isinstance(value, Zonotope):
        return value
    if isinstance(value, CartesianProduct):
        return value._zonotope
    if isinstance(value, Box):
        return Zonotope(value.center, np.diag(value.radius))
    return None


@dataclass(frozen=True, eq=False)
class Polyhedron(ConvexSet):
    """{x : A x <= b}, possibly unbounded (support functions are then +inf).

    Support functions and membership are exact (an LP with scipy's HiGHS); the
    image under an invertible map is {y : A M^-1 y <= b}.
    """

    A: np.ndarray
    b: np.ndarray

    def __post_init__(self):
        A = np.atleast_2d(np.array(self.A, dtype=float))
        b = _vector(self.b, "polyhedron bounds")
        if A.shape[0] != b.shape[0]:
            raise ValueError(f"{A.shape[0]} rows against {b.shape[0]} bounds")
        if not np.all(np.isfinite(A)):
            raise NotFinite("constraint matrix has a non-finite entry")
        A.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    @property
    def dim(self) -> int:
        return self.A.shape[1]

    @property
    def center(self) -> np.ndarray:
        """The centre of the largest ball inside (Chebyshev centre)."""
        from scipy.optimize import linprog

        norms = np.linalg.norm(self.A, axis=1)
        cost = np.zeros(self.dim + 1)
        cost[-1] = -1.0
        result = linprog(cost, A_ub=np.hstack([self.A, norms[:, None]]), b_ub=self.b,
                         bounds=[(None, None)] * self.dim + [(0, None)], method="highs")
        if result.status != 0:
            raise ValueError("the polyhedron is empty or has no bounded centre")
        return result.x[:-1]

    def support_function(self, direction) -> float:
        from scipy.optimize import linprog

        d = self._direction(direction)
        result = linprog(-d, A_ub=self.A, b_ub=self.b, bounds=[(None, None)] * self.dim,
                         method="highs")
        if result.status == 3:
            return float("inf")
        if result.status != 0:
            raise ValueError(f"the polyhedron's LP failed: {result.message}")
        return float(-result.fun)

    def support_vector(self, direction) -> np.ndarray:
        from scipy.optimize import linprog

        d = self._direction(direction)
        result = linprog(-d, A_ub=self.A, b_ub=self.b, bounds=[(None, None)] * self.dim,
                         method="highs")
        if result.status != 0:
            raise ValueError("no support vector: the polyhedron is empty or unbounded there")
        return result.x

    def contains(self, x, tol: float = 1e-9) -> bool:
        x = self._direction(x)
        return bool(np.all(self.A @ x <= self.b + tol * np.maximum(1.0, np.abs(self.b))))

    def linear_map(self, matrix) -> "Polyhedron":
        M = np.asarray(matrix, dtype=float)
        if M.shape != (self.dim, self.dim) or abs(np.linalg.det(M)) < 1e-300:
            raise ValueError("a polyhedron in constraint form maps exactly only under an "
                             "invertible square matrix")
        return Polyhedron(self.A @ np.linalg.inv(M), self.b)

    def _shifted(self, offset) -> "Polyhedron":
        return Polyhedron(self.A, self.b + self.A @ offset)


class HalfSpace(Polyhedron):
    """{x : a.x <= b}."""

    def __init__(self, a, b: float):
        super().__init__(np.atleast_2d(np.asarray(a, dtype=float)), [b])
