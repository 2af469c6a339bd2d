"""Reachability of linear hybrid automata, mode by mode, sound in dense time.

A mode has the flow x' = A x + u, u(t) in U, and an invariant given by half-spaces
a.x <= b; an edge has a guard (half-spaces) and an affine reset x := M x + c. From
each initial (mode, set), :func:`reach_hybrid` computes the zonotope flowpipe of
:func:`hhv.reach.linear.reach_zonotope` and

* cuts every set by the invariant (``Zonotope.intersect_halfspaces``): a state is in
  a mode only while its invariant holds;
* stops the flowpipe at the first set that lies wholly outside the invariant
  (every trajectory has left by then). This is where a mode is left: unlike
  CORA, which keeps a set until it has *fully* left the invariant and then
  intersects the guards, hhv intersects the guards with every set that still
  meets the invariant, and stops at the first set that meets it no more; both
  are sound;
* takes **clock rows** exactly. A half-space a.x <= b is a clock row of a visit
  when a'A = 0 and a.x is the same for every start state and every input: then
  a.x(t) = g0 + rate t for every trajectory, as for the supervisor's clock ts or
  a reference that moves at a fixed rate. A clock row of the invariant fixes the
  time the mode must be left; the flowpipe is computed up to exactly that time
  (its step shortened to land on it). When the clock rows of a guard hold at
  one instant only, the jump is taken from the *time-point* set at that
  instant, and the target's start time is known to the same precision as the
  source's;
* for the other edges, intersects each set with the guard; the sets that meet it
  are joined into their interval hull, mapped by the reset, and start a flowpipe
  in the target mode whose start time is uncertain: [first, last + delta] of
  the sets that met the guard. A flowpipe that starts in [a, b] has its k-th set
  over [a + s_k, b + s_(k+1)], where [s_k, s_(k+1)] is the set's time in the mode
  (k delta, except in a lead-in);
* on a stiff step (delta rho(|A|) > LEAD_STIFF), starts each visit with a **lead-in**:
  the first steps, up to LEAD_TIME_CONSTANTS / rho(|A|) s, are computed with sub-steps
  h (h rho(|A|) <= LEAD_STIFF), and the rest of the flowpipe starts from the time-point
  set at their end. A jump changes the control law at once, and the fast modes (the
  rotor's flapping) move within a step; one set over the whole step encloses that
  motion by a chord and a hull, which the next visit inherits through its joined
  start (on the Fig. 10 mission, |b1| in Emergency from 1.10 to 0.43 rad, small-angle
  model, docs/reachability.md 3);
* carries the floating-point rounding of each step and reset in the sets, as one more
  input (:mod:`hhv.reach.rounding`), and widens every invariant and guard row where it
  cuts a set by the allowance for the rounding of the sets so far (the clock rows'
  times stay exact), so that rounding never cuts a state of a mode or hides a jump.

Pending starts in the same mode are joined (interval hull, union of start
windows) before the mode is computed, and modes are taken in the topological
order of the mode graph's strongly connected components, so that a mode that
every other mode can jump to (an emergency mode) is computed once.

A joined start's hull combines, at its corners, states that no trajectory has
together. The sets stay those of the hull (for cuts, guards and the next jumps), and
the piece keeps the **members** of the join (each set that met the guard, reduced)
in a :class:`hhv.reach.linear.UnionFlowpipe`: a bound along a direction is, set by
set, the smaller of the hull set's support and the largest of the members' flowpipes'
(LGG09 supports, which differ only in their homogeneous term), computed for the sets
in the order of their supports until no set left can beat the best
(:meth:`HybridFlowpipe.bounds`). On the Fig. 10 mission's Emergency mode
(entered from 4,335 sets), the small-angle bound of |theta| falls from 0.540 to
0.375 rad and of |b1| from 0.43 to 0.21.

Jumps are bounded by ``max_jumps``; when the bound stops the search before the
horizon the result says so (``complete`` is False) and it is not a proof.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import NamedTuple

import networkx as nx
import numpy as np

from hhv.reach.linear import (UnionFlowpipe, flow_step, reach_zonotope, reduce_members,
                              spectral_radius)
from hhv.reach.rounding import product_error, rounding_allowance
from hhv.sets import Box, ConvexSet, Zonotope, intersect_each, to_zonotope
from hhv.sets.basic import CUT_BATCH

_TIME_TOL = 1e-9   # s, relative to max(1, t): instants closer than this are one
START_ORDER = 4.0  # generators per dimension of a visit's start set (Girard reduction)
LEAD_STIFF = 0.5
"""A step with delta rho(|A|) above this starts each visit with a lead-in of sub-steps h,
h rho(|A|) <= LEAD_STIFF (module docstring)."""
LEAD_TIME_CONSTANTS = 5.0
"""The lead-in lasts at least this many of the fastest time constant 1 / rho(|A|), in
whole steps."""
LEAD_SETS = 10_000
"""At most this many sub-steps in a lead-in: on a flow stiffer than that (delta rho(|A|)
above 5,000, such as an entry of 1e20 1/s) the sub-steps stay above LEAD_STIFF, which
costs precision only (every step is an enclosure at any size) and keeps the time and
memory of a visit bounded."""
ORDER = 4.0
"""Generators per dimension of a flowpipe's first set Omega_0, reduced once for the
explicit sets (:func:`hhv.reach.linear.reach_zonotope`). Measured on the Fig. 10
mission (23 states, 16 visits of up to 4,200 steps; 2026-12-13, when it also bounded
the input part): against 10, the largest small-angle bound of |phi| is 0.703 rad
instead of 0.693 (1.5 % looser), the check takes 4.1 s instead of 5.0 s and 0.56 GB
instead of 1.0 GB."""
INPUT_ORDER = 2.0
"""Generators per dimension of a flowpipe's input part S_k (GLGM06 reduction, after each
sum). Measured on the small-angle mission (docs/examples/mission_small_angle.hhv,
2026-12-17, `hhv check -j 1`): against 4, the largest bounds of |phi|, |theta|, |a1|,
|b1| move from 0.3898, 0.3764, 0.1528, 0.2114 rad to 0.3899, 0.3770, 0.1534, 0.2120,
and the check takes 5.0 to 5.2 s instead of 6.0 to 6.5 s and 603 MB instead of 711 MB;
the input part as its interval hull alone took 4.8 to 5.1 s with 0.3912, 0.3807, 0.1545,
0.2157 rad."""


@dataclass(frozen=True)
class LinearMode:
    """x' = A x + u, u in U, while every a.x <= b of ``invariant`` holds."""

    name: str
    A: np.ndarray
    U: ConvexSet
    invariant: tuple[tuple[np.ndarray, float], ...] = ()


@dataclass(frozen=True)
class LinearEdge:
    """From ``source`` to ``target`` where the guard's half-spaces hold; x := M x + c.
    ``strict`` marks the rows that must hold strictly (a witness's jump reads it; the
    sets use the closure); empty: none. ``exact``, on an edge of the sets: the same
    jump as a simulated witness must take it (every condition on the way, strict rows
    marked), or None when it cannot be read exactly."""

    source: str
    target: str
    guard: tuple[tuple[np.ndarray, float], ...]
    M: np.ndarray
    c: np.ndarray
    strict: tuple[bool, ...] = ()
    exact: "LinearEdge | None" = None

    def rows_strict(self) -> tuple[bool, ...]:
        """Per row of the guard, whether it must hold strictly."""
        return self.strict or (False,) * len(self.guard)


@dataclass
class Piece:
    """The flowpipe of one visit to a mode, started at a time in [start_low, start_high].

    Set k covers the times [spans[k], spans[k + 1]] s after the start (None: k delta
    to (k + 1) delta; a lead-in has shorter sets first). A visit that must end at
    once (its invariant's clock is at its limit) has ``delta`` 0 and its start set as
    its only set."""

    mode: str
    sets: list[Zonotope]
    delta: float
    start_low: float
    start_high: float
    jumps: int
    contact: int | None = None   # the first set that the invariant had to cut
    origin: tuple | None = None  # (piece, edge, offset): the jump that started this visit,
    #                              taken ``offset`` s after that piece's start (its earliest)
    end: Zonotope | None = None  # the time-point set where a clock row of the invariant
    #                              ends the visit before the horizon (None: no such end)
    spans: np.ndarray | None = None
    joined: UnionFlowpipe | None = None   # the flowpipe from the members of a joined start
    magnitude: float = 0.0       # the largest |x_i| of the visit's sets (before any cut),
    #                              or term of their products (hhv.reach.rounding)
    extent: np.ndarray | None = None   # per component, the bound of |x_i| whose products'
    #                                    rounding the visit's flowpipe carries

    def span(self, k: int) -> tuple[float, float]:
        """The times (s) after the visit's start that set k covers."""
        if self.spans is None:
            return k * self.delta, (k + 1) * self.delta
        return float(self.spans[k]), float(self.spans[k + 1])

    def starts_ends(self) -> tuple[np.ndarray, np.ndarray]:
        """span(k) of every set, as two arrays."""
        if self.spans is None:
            k = np.arange(len(self.sets))
            return k * self.delta, (k + 1) * self.delta
        return self.spans[:-1], self.spans[1:]

    def window(self, k: int) -> tuple[float, float]:
        """The absolute times (s) that set k covers."""
        s0, s1 = self.span(k)
        return self.start_low + s0, self.start_high + s1


@dataclass
class HybridFlowpipe:
    """All pieces; ``complete`` is False when the jump bound cut the search short."""

    pieces: list[Piece] = field(default_factory=list)
    complete: bool = True
    reason: str = ""

    def bound(self, direction, t0: float = 0.0, t1: float = math.inf,
              mode: str | None = None) -> float:
        """sup of d.x(t) over t in [t0, t1] (in ``mode`` if given); -inf if none reached."""
        modes = None if mode is None else {mode}
        return float(self.bounds(np.atleast_2d(direction), t0, t1, modes)[0][0])

    def bounds(self, directions: np.ndarray, t0: float = 0.0, t1: float = math.inf,
               modes: Collection[str] | None = None) -> tuple[np.ndarray, list]:
        """For each row d of ``directions``: sup of d.x(t) over [t0, t1] in ``modes``
        (every mode if None; -inf if no set is there) and where it is attained, as
        (piece, k) or None. A piece with a joined start bounds each set by the smaller
        of its support and the union flowpipe's (module docstring)."""
        D = np.asarray(directions, dtype=float)
        best = np.full(D.shape[0], -math.inf)
        where: list = [None] * D.shape[0]
        for piece in self.pieces:
            if (modes is not None and piece.mode not in modes) or not piece.sets:
                continue
            s0, s1 = piece.starts_ends()
            keep = np.flatnonzero((piece.start_high + s1 >= t0)
                                  & (piece.start_low + s0 <= t1))
            if not keep.size:
                continue
            values = supports(D, [piece.sets[j] for j in keep])   # sets x directions
            for i in range(D.shape[0]):
                peak, k = _peak(piece, D[i], keep, values[:, i], best[i])
                if peak > best[i]:
                    best[i], where[i] = peak, (piece, k)
        return best, where

    def modes_reached(self) -> set[str]:
        return {p.mode for p in self.pieces if p.sets}

    def magnitude(self) -> float:
        """The largest |x_i| over every set of every piece, or term of their products
        (0 if there is none): the scale of the floating-point rounding in their
        computation."""
        return max((piece.magnitude for piece in self.pieces), default=0.0)

    def rounding(self, n: int, step: float, horizon: float) -> float:
        """The rounding allowance of these sets per unit of ||a||_1
        (:func:`hhv.reach.rounding.rounding_allowance`)."""
        return rounding_allowance(self.magnitude(), n, horizon / step + len(self.pieces))


def _magnitude(sets: list[Zonotope]) -> float:
    """The largest |x_i| over the zonotopes (0 if there are none)."""
    return float(_extent(sets).max(initial=0.0)) if sets else 0.0


def _extent(sets: list[Zonotope]) -> np.ndarray:
    """The largest |x_i| over the (non-empty list of) zonotopes, per component."""
    top = np.zeros(sets[0].c.shape[0])
    groups: dict[int, list[Zonotope]] = {}
    for z in sets:
        groups.setdefault(z.G.shape[1], []).append(z)
    for group in groups.values():
        c = np.abs(np.array([z.c for z in group]))
        G = np.abs(np.array([z.G for z in group])).sum(axis=2)
        top = np.maximum(top, (c + G).max(axis=0))
    return top


def _expected_extent(A: np.ndarray, U: Zonotope, start: Zonotope, step: float,
                     steps: int) -> np.ndarray:
    """Per component, the largest |x_i| at the ends of the steps over the start's centre's
    path, its radius mapped (|Phi^k| r_0) and the input's (sum_j |Phi^j| step r_U): a
    guess at the extent of a visit's sets, the discretisation's error left out (the
    rounding they carry is checked against their own extent)."""
    Phi, drift = flow_step(A, U.c, step)
    r0, rU = np.abs(start.G).sum(axis=1), step * np.abs(U.G).sum(axis=1)
    x, power, inputs = start.c, np.eye(A.shape[0]), np.zeros(A.shape[0])
    top = np.abs(x) + r0
    for _ in range(steps):
        inputs = inputs + np.abs(power) @ rU
        x, power = Phi @ x + drift, Phi @ power
        top = np.maximum(top, np.abs(x) + np.abs(power) @ r0 + inputs)
    return top


def _widened(rows: tuple[np.ndarray, np.ndarray], rounding: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """The half-spaces H x <= b with each b moved out by ``rounding`` ||h||_1."""
    H, b = rows
    return H, b + rounding * np.abs(H).sum(axis=1) if H.size else b


def _peak(piece: Piece, d: np.ndarray, keep: np.ndarray, values: np.ndarray,
          floor: float) -> tuple[float, int]:
    """The largest bound of d.x over the piece's sets ``keep`` (``values``: their
    supports), and the set where it is; with a joined start, each set's bound is the
    smaller of its support and the union flowpipe's, taken in the order of the
    supports until no set left can beat the best so far (nor ``floor``)."""
    if piece.joined is None:
        top = int(values.argmax())                            # the first largest
        return float(values[top]), int(keep[top])
    order = np.argsort(-values, kind="stable")
    peak, where = -math.inf, int(keep[order[0]])
    for i in range(0, order.size, _BATCH):
        batch = order[i:i + _BATCH]
        if values[batch[0]] <= max(peak, floor):
            break
        bounds = np.minimum(values[batch], piece.joined.supports(d, keep[batch]))
        j = int(bounds.argmax())
        if bounds[j] > peak:
            peak, where = float(bounds[j]), int(keep[batch[j]])
    return peak, where


_BATCH = 16   # sets whose union bounds are computed together


def supports(D: np.ndarray, regions: list[Zonotope]) -> np.ndarray:
    """The support function of each zonotope in each direction (row of D): a
    (regions x directions) array."""
    found = np.zeros((len(regions), D.shape[0]))
    groups: dict[int, list[int]] = {}
    for k, z in enumerate(regions):         # the same number of generators: one array
        groups.setdefault(z.G.shape[1], []).append(k)
    for group in groups.values():
        for i in range(0, len(group), CUT_BATCH):
            members = group[i:i + CUT_BATCH]
            c = np.array([regions[k].c for k in members])           # (K, n)
            G = np.array([regions[k].G for k in members])           # (K, n, m)
            found[members] = c @ D.T + np.abs(np.matmul(D, G)).sum(axis=2)
    return found


def _rows(halfspaces, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The half-spaces a.x <= b as the matrix of the a's and the vector of the b's."""
    H = np.array([a for a, _b in halfspaces], dtype=float).reshape(-1, n)
    return H, np.array([b for _a, b in halfspaces], dtype=float)


def _cut(region: Zonotope, rows) -> Zonotope | None:
    """The zonotope cut by the half-spaces ``rows`` (:func:`_rows`); None if they
    exclude it, the same object when it crosses none."""
    return _cuts([region], rows)[0]


def _cuts(regions: list[Zonotope], rows) -> list[Zonotope | None]:
    """:func:`_cut` of each region, computed together (:func:`intersect_each`)."""
    H, b = rows
    return intersect_each(regions, H, b) if b.size else list(regions)


def _clock(a, A: np.ndarray, start: Zonotope, U: Zonotope) -> tuple[float, float] | None:
    """(g0, rate) when a.x(t) = g0 + rate t for every trajectory of the visit, else None."""
    a = np.asarray(a, dtype=float)
    scale = float(np.abs(a).sum())
    if scale == 0 or np.abs(a @ A).max(initial=0.0) > 0:
        return None
    if np.abs(a @ start.G).max(initial=0.0) > 0 or np.abs(a @ U.G).max(initial=0.0) > 0:
        return None
    return float(a @ start.c), float(a @ U.c)


def _times(g0: float, rate: float, b: float) -> tuple[float, float]:
    """The time interval [t_on, t_off] (t >= 0) where g0 + rate t <= b."""
    slack = _TIME_TOL * max(1.0, abs(b))
    if rate == 0:
        return (0.0, math.inf) if g0 <= b + slack else (math.inf, -math.inf)
    crossing = (b - g0) / rate
    if rate > 0:
        return (0.0, crossing) if crossing >= -_TIME_TOL else (math.inf, -math.inf)
    return max(0.0, crossing), math.inf


def _hull(regions: list[ConvexSet]) -> Box:
    hull = regions[0].interval_hull()
    low, high = hull.low, hull.high
    for region in regions[1:]:
        other = region.interval_hull()
        low, high = np.minimum(low, other.low), np.maximum(high, other.high)
    return Box(low, high)


def _enclosure(regions: list[Zonotope], normals: list[np.ndarray], rows: list
               ) -> Zonotope | None:
    """One parallelotope that contains the states of the regions where a guard was met,
    or None when none can be there: the smaller in volume of two boxes,

    - the interval hull, and
    - the hull in an orthonormal basis whose first axes span the guard's
      state-dependent rows (``normals``), the rest the coordinate axes
      orthogonalised against them: tight across a tilted guard, where the axis box
      of a thin slanted band is wide;

    each clipped by the half-spaces a.x <= b of ``rows`` (the guard's and the source
    mode's invariant: every such state meets them) whose normal is one of its axes,
    which is the box's exact intersection with them. The regions are cut sets, which
    can reach past the guard (the cut narrows each generator's interval separately);
    the clip keeps a start set from reaching into the next guard at once. (CORA's
    calcBasis offers the axis box, a PCA basis and one along the flow, and may keep
    several enclosures as a zonotope bundle: Althoff, Stursberg and Buss, CDC 2011.)"""
    n = regions[0].dim
    bases = [np.eye(n)]
    if normals:
        Q, _r = np.linalg.qr(np.hstack([np.array(normals, dtype=float).reshape(-1, n).T,
                                        np.eye(n)]))
        bases.append(Q)
    best = None
    for Q in bases:
        if Q is bases[0]:                 # the axes: each region's interval hull
            centres = np.array([z.c for z in regions])
            radii = np.array([np.abs(z.G).sum(axis=1) for z in regions])
            both = np.concatenate([(centres + radii).max(axis=0),
                                   (radii - centres).max(axis=0)])
        else:
            both = np.max(supports(np.vstack([Q.T, -Q.T]), regions), axis=0)
        high, low = both[:n], -both[n:]
        reach = float(np.max(np.abs(both)))
        for a, b in rows:
            a = np.asarray(a, dtype=float)
            along = Q.T @ a
            axis = int(np.argmax(np.abs(along)))
            scale = float(np.linalg.norm(a))
            if scale == 0 or abs(abs(along[axis]) - scale) > 1e-12 * scale:
                continue                  # not along an axis of this basis
            limit = b / along[axis]       # a.x <= b is y_axis <= limit (or >= if < 0)
            # outwards by more than the rounding of the division and of the other
            # axes' 1e-12 parts of a, so that no state on the row's boundary is cut
            tol = 1e-9 * (1.0 + abs(limit) + reach)
            if along[axis] > 0:
                high[axis] = min(high[axis], limit + tol)
            else:
                low[axis] = max(low[axis], limit - tol)
        slack = 1e-9 * (1.0 + np.abs(high) + np.abs(low))
        if np.any(low > high + slack):
            return None                   # no state of the regions meets every row
        low, high = np.minimum(low, high), np.maximum(low, high)   # apart by rounding
        # an orthonormal Q is orthonormal to rounding: widen by 1e-9 of the scale so
        # that the box holds Q'x for every x it must contain
        radius = (high - low) / 2 + (slack if Q is not bases[0] else 0.0)
        volume = float(np.sum(np.log(radius + np.finfo(float).tiny)))
        if best is None or volume < best[0]:
            best = (volume, Zonotope(Q @ ((high + low) / 2), Q * radius))
    return best[1]


class _Start(NamedTuple):
    """A pending start of a visit: the mode, the set, the window of start times (s), the
    jumps so far, the jump that gave it ((piece, edge, offset), None at time 0), the
    sets it is the image of ([(sets, M, c, box)], None: itself alone), and the box of
    its reset's rounding (None: no reset)."""

    mode: str
    region: ConvexSet
    low: float
    high: float
    jumps: int
    origin: tuple | None = None
    images: list | None = None
    rounded: np.ndarray | None = None


def _order(modes: list[LinearMode], edges: list[LinearEdge]) -> dict[str, int]:
    """A topological rank of each mode's strongly connected component."""
    graph = nx.DiGraph()
    graph.add_nodes_from(m.name for m in modes)
    graph.add_edges_from((e.source, e.target) for e in edges)
    condensed = nx.condensation(graph)
    rank = {c: i for i, c in enumerate(nx.topological_sort(condensed))}
    return {name: rank[condensed.graph["mapping"][name]] for name in graph}


def reach_hybrid(modes: list[LinearMode], edges: list[LinearEdge],
                 initial: list[tuple[str, ConvexSet]], horizon: float, delta: float, *,
                 max_jumps: int = 20, order: float = ORDER,
                 input_order: float = INPUT_ORDER,
                 stop: Callable[[HybridFlowpipe], str | None] | None = None
                 ) -> HybridFlowpipe:
    """The reachable sets over [0, horizon] (module docstring). ``order`` and
    ``input_order`` are the orders of each flowpipe's first set and input part (ORDER,
    INPUT_ORDER). ``stop``, called with the result after each visit, may end the search
    early with a reason: the result is then incomplete, as with the jump bound."""
    by_name = {m.name: m for m in modes}
    rank = _order(modes, edges)
    result = HybridFlowpipe()
    magnitude = 0.0      # the largest |x_i| of the sets so far, for the rounding allowance
    extent = None        # per component, the extents whose rounding the flowpipes carry
    pending = [_Start(name, to_zonotope(region) or region, 0.0, 0.0, 0)
               for name, region in initial]
    while pending:
        name = min(pending, key=lambda p: (rank[p.mode], p.low)).mode
        joined = [p for p in pending if p.mode == name]
        pending = [p for p in pending if p.mode != name]
        start = (joined[0].region if len(joined) == 1
                 else to_zonotope(_hull([p.region for p in joined])))
        members = (joined[0].images if len(joined) == 1 else
                   [m for p in joined
                    for m in (p.images or [([p.region], None, None, p.rounded)])])
        boxes = [p.rounded for p in joined if p.rounded is not None]
        low, high = min(p.low for p in joined), max(p.high for p in joined)
        jumps = max(p.jumps for p in joined)
        piece, jumps_out, reason = _visit(by_name[name], start, low, high, jumps, horizon,
                                          delta, (order, input_order),
                                          [e for e in edges if e.source == name],
                                          max_jumps, members,
                                          (magnitude, extent,
                                           horizon / delta + len(result.pieces)),
                                          np.max(boxes, axis=0) if boxes else None)
        if piece is None:
            continue
        magnitude = max(magnitude, piece.magnitude)
        if piece.extent is not None:
            extent = piece.extent if extent is None else np.maximum(extent, piece.extent)
        piece.origin = min(joined, key=lambda p: p.low).origin
        result.pieces.append(piece)
        if reason:
            result.complete, result.reason = False, reason
        stopped = stop(result) if stop is not None else None
        if stopped:
            result.complete, result.reason = False, stopped
            return result
        pending.extend(jumps_out)
    return result


def _flowpipe(A: np.ndarray, start: Zonotope, U: Zonotope, step: float, steps: int,
              orders: tuple[float, float], extent: np.ndarray | None = None
              ) -> tuple[list[Zonotope], np.ndarray | None, Zonotope, list]:
    """The sets of ``steps`` steps from ``start``, their times in the mode (None: k step
    to (k + 1) step), the time-point set at the end, and the runs of equal steps as
    (discretisation, count); with a lead-in on a stiff step (module docstring).
    ``orders``: those of the first set and of the input part (ORDER, INPUT_ORDER);
    ``extent``: the bound of |x_i| whose products' rounding the steps carry (None: none)."""
    order, input_order = orders
    rho = spectral_radius(np.abs(A))
    if step * rho <= LEAD_STIFF:
        flowpipe = reach_zonotope(A, start, U, step, steps, order=order,
                                  input_order=input_order, extent=extent)
        return flowpipe.sets, None, flowpipe.end, [(flowpipe.discretisation, steps)]
    lead = min(steps, max(1, math.ceil(LEAD_TIME_CONSTANTS / (rho * step) - 1e-9)))
    split = min(math.ceil(step * rho / LEAD_STIFF), max(1, LEAD_SETS // lead))
    first = reach_zonotope(A, start, U, step / split, lead * split, order=order,
                           input_order=input_order, extent=extent)
    spans = np.arange(lead * split + 1) * (step / split)
    parts = [(first.discretisation, lead * split)]
    if lead == steps:
        return first.sets, spans, first.end, parts
    rest = reach_zonotope(A, first.end.reduce(START_ORDER), U, step, steps - lead,
                          order=order, input_order=input_order, extent=extent)
    spans = np.concatenate([spans, lead * step + np.arange(1, steps - lead + 1) * step])
    return (first.sets + rest.sets, spans, rest.end,
            parts + [(rest.discretisation, steps - lead)])


def _visit(mode: LinearMode, start: Zonotope, low: float, high: float, jumps: int,
           horizon: float, delta: float, orders: tuple[float, float],
           edges: list[LinearEdge],
           max_jumps: int, members: list | None = None,
           rounding: tuple = (0.0, None, 0.0), box: np.ndarray | None = None):
    """One visit: its piece, the starts it gives in other modes, and a reason if the
    jump bound cut it short. ``members``: the sets whose hull is ``start``, as
    (sets, M, c, box) with the reset x := M x + c that maps them and the box of its
    rounding (None: none), for the union flowpipe of the piece's bounds (the sets
    themselves: the source's, not copies, until the target is computed). ``rounding``:
    the largest |x_i| of the sets before, the extents whose rounding their flowpipes
    carried (per component; None: none yet), and the products the allowance counts (the
    horizon's steps and the visits so far), for the rounding allowance by which every
    invariant and guard row is widened where it cuts and the rounding the steps and
    resets carry (:mod:`hhv.reach.rounding`). ``box``: the rounding of the resets that
    gave the start, added to it (on every component: a clock reset inexactly is uncertain
    like any state, and its rows are then cut like any row)."""
    U = to_zonotope(mode.U)
    if box is not None:      # a clock row with an inexact reset is a clock row no more
        start = Zonotope(start.c, np.hstack([start.G, np.diag(box)[:, box > 0]]))
    clocks, others = [], []
    for a, b in mode.invariant:
        clock = _clock(a, mode.A, start, U)
        (clocks if clock is not None else others).append((a, b, clock))
    duration = horizon - low
    for _a, b, (g0, rate) in clocks:
        t_on, t_off = _times(g0, rate, b)
        if t_on > _TIME_TOL * max(1.0, horizon):
            return None, [], ""       # the invariant does not hold at the start
        duration = min(duration, t_off)
    ended = duration < horizon - low - _TIME_TOL * max(1.0, horizon)   # by a clock
    n = mode.A.shape[0]
    seen, carried, products = rounding
    size = _magnitude([start])
    blur = rounding_allowance(max(seen, size), n, products)
    start = _cut(start, _widened(_rows([(a, b) for a, b, _ in others], n), blur))
    if start is None:
        return None, [], ""
    start = start.reduce(START_ORDER)
    frozen = not np.any(mode.A) and not np.any(U.G)
    if duration <= _TIME_TOL * max(1.0, horizon):
        piece = Piece(mode.name, [start], 0.0, low, high, jumps)
        end, duration = start, 0.0
    elif frozen and not np.any(U.c):      # x' = 0: one set for the whole visit
        piece = Piece(mode.name, [start], duration, low, high, jumps)
        end = start
    else:
        steps = max(1, int(math.ceil(duration / delta - 1e-9)))
        step = duration / steps
        # the rounding carried is that of products over twice the extents expected (or
        # those so far): where the visit's sets exceed them, it is computed again
        bound = 2.0 * _expected_extent(mode.A, U, start, step, steps)
        if carried is not None:
            bound = np.maximum(bound, carried)
        moving = np.any(mode.A, axis=1)
        while True:
            sets, spans, end, parts = _flowpipe(mode.A, start, U, step, steps, orders,
                                                bound)
            extent = _extent(sets)
            if all(np.all(product_error(d.Phi, extent)[moving] <= d.carried[moving])
                   for d, _n in parts):
                break
            bound = np.maximum(bound, 2.0 * extent)
        # the products' terms: |Phi| |x| may exceed |x| (a non-normal Phi)
        size = max(size, float(extent.max(initial=0.0)),
                   max(float((np.abs(d.Phi) @ extent).max(initial=0.0)) for d, _n in parts))
        blur = rounding_allowance(max(seen, size), n, products)
        invariant = _widened(_rows(mode.invariant, n), blur)
        kept: list[Zonotope] = []
        contact = None
        for region, cut in zip(sets, _cuts(sets, invariant)):
            if cut is None:             # wholly outside: every run has left
                break
            if cut is not region and contact is None:
                contact = len(kept)
            kept.append(cut)
        piece = Piece(mode.name, kept, step, low, high, jumps, contact,
                      spans=None if spans is None else spans[:len(kept) + 1], extent=bound)
        if members is not None:
            boxes = [box for _group, _M, _c, box in members if box is not None]
            piece.joined = UnionFlowpipe(
                [block for group, M, c, _box in members
                 for block in reduce_members(group, M, c)],
                parts, np.max(boxes, axis=0) if boxes else None)
        end = end if len(kept) == len(sets) else None
    if ended:
        piece.end = end
    out, reason = [], ""
    for edge in edges:
        clocks, others = [], []
        for a, b in edge.guard:
            clock = _clock(a, mode.A, start, U)
            (clocks if clock is not None else others).append((a, b, clock))
        t_on, t_off = 0.0, duration
        for _a, b, (g0, rate) in clocks:
            on, off = _times(g0, rate, b)
            t_on, t_off = max(t_on, on), min(t_off, off)
        if t_on > t_off + _TIME_TOL * max(1.0, t_off):
            continue                                  # the guard's clocks never allow it
        instant = t_off - t_on <= _TIME_TOL * max(1.0, t_off)
        if instant and abs(t_on - duration) <= _TIME_TOL * max(1.0, duration) \
                and end is not None:
            region = _cut(end, _widened(_rows([(a, b) for a, b, _ in others]
                                              + list(mode.invariant), n), blur))
            if region is None:
                continue
            regions, first, last = [region], low + duration, high + duration
        else:
            guard = _widened(_rows(edge.guard, n), blur)
            hits = [(k, g) for k, g in enumerate(_cuts(piece.sets, guard)) if g is not None]
            if not hits:
                continue
            regions = [g for _k, g in hits]
            first, last = piece.window(hits[0][0])[0], piece.window(hits[-1][0])[1]
        if jumps >= max_jumps:
            reason = (f"the jump bound {max_jumps} stopped the search in mode {mode.name} "
                      f"at t >= {first:.4g} s")
            continue
        if len(regions) > 1:
            after = _enclosure(regions, [a for a, _b, _c in others],
                               [(a, b + blur * float(np.abs(a).sum()))
                                for a, b in list(edge.guard) + list(mode.invariant)])
            if after is None:
                continue
        else:
            after = regions[0]
        # the reset's terms, |M| |x| + |c|, may exceed every state (x := 1e15 a - 1e15 b)
        c = np.asarray(edge.c, dtype=float)
        reached = _extent(regions)
        size = max(size, float((np.abs(edge.M) @ reached).max(initial=0.0)
                               + np.abs(c).max(initial=0.0)))
        after = after.linear_map(edge.M)
        after = Zonotope(after.c + c, after.G)
        rounded = product_error(edge.M, reached, c)    # carried from the target's start
        images = [(regions, edge.M, c, rounded)] if len(regions) > 1 else None
        if first <= horizon + _TIME_TOL * max(1.0, horizon):   # a jump at the horizon too
            out.append(_Start(edge.target, after, first, last, jumps + 1,
                              (piece, edge, first - low), images, rounded))
    piece.magnitude = size
    return piece, out, reason
