"""Reachability of linear hybrid automata, mode by mode, sound in dense time.

A mode has the flow x' = A x + u, u(t) in U, and an invariant given by half-spaces
a.x <= b; an edge has a guard (half-spaces) and an affine reset x := M x + c. From
each initial (mode, set), :func:`reach_hybrid` computes the zonotope flowpipe of
:func:`hhv.reach.linear.reach_zonotope` and

* cuts every set by the invariant (``Zonotope.intersect_halfspace``): a state is in
  a mode only while its invariant holds;
* stops the flowpipe at the first set that lies wholly outside the invariant
  (every trajectory has left by then). This is where a mode is left: unlike
  CORA, which keeps a set until it has *fully* left the invariant and then
  intersects the guards, hhv intersects the guards with every set that still
  meets the invariant, and stops at the first set that meets it no more; both
  are sound;
* for each edge, intersects each set with the guard; the sets that meet it are
  joined into their interval hull, mapped by the reset, and start a flowpipe in
  the target mode whose start time is uncertain: [first, last + delta] of the
  sets that met the guard. A flowpipe that starts in [a, b] has its k-th set
  over [a + k delta, b + (k + 1) delta].

Jumps are bounded by ``max_jumps``; when the bound stops the search before the
horizon the result says so (``complete`` is False) and it is not a proof.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hhv.reach.linear import reach_zonotope
from hhv.sets import ConvexSet, Zonotope, to_zonotope


@dataclass(frozen=True)
class LinearMode:
    """x' = A x + u, u in U, while every a.x <= b of ``invariant`` holds."""

    name: str
    A: np.ndarray
    U: ConvexSet
    invariant: tuple[tuple[np.ndarray, float], ...] = ()


@dataclass(frozen=True)
class LinearEdge:
    """From ``source`` to ``target`` where the guard's half-spaces hold; x := M x + c."""

    source: str
    target: str
    guard: tuple[tuple[np.ndarray, float], ...]
    M: np.ndarray
    c: np.ndarray


@dataclass
class Piece:
    """The flowpipe of one visit to a mode, started at a time in [start_low, start_high]."""

    mode: str
    sets: list[Zonotope]
    delta: float
    start_low: float
    start_high: float
    jumps: int

    def window(self, k: int) -> tuple[float, float]:
        return self.start_low + k * self.delta, self.start_high + (k + 1) * self.delta


@dataclass
class HybridFlowpipe:
    """All pieces; ``complete`` is False when the jump bound cut the search short."""

    pieces: list[Piece] = field(default_factory=list)
    complete: bool = True
    reason: str = ""

    def bound(self, direction, t0: float = 0.0, t1: float = math.inf,
              mode: str | None = None) -> float:
        """sup of d.x(t) over t in [t0, t1] (in ``mode`` if given); -inf if none reached."""
        d = np.asarray(direction, dtype=float)
        best = -math.inf
        for piece in self.pieces:
            if mode is not None and piece.mode != mode:
                continue
            for k, region in enumerate(piece.sets):
                low, high = piece.window(k)
                if high >= t0 and low <= t1:
                    best = max(best, region.support_function(d))
        return best

    def modes_reached(self) -> set[str]:
        return {p.mode for p in self.pieces if p.sets}


def _cut(region: Zonotope, halfspaces) -> Zonotope | None:
    for a, b in halfspaces:
        region = region.intersect_halfspace(a, b)
        if region is None:
            return None
    return region


def _outside(region: Zonotope, halfspaces) -> bool:
    """Whether the whole set violates some half-space (min of a.x above b)."""
    return any(-region.support_function(-np.asarray(a, dtype=float)) > b
               for a, b in halfspaces)


def reach_hybrid(modes: list[LinearMode], edges: list[LinearEdge],
                 initial: list[tuple[str, ConvexSet]], horizon: float, delta: float,
                 max_jumps: int = 20, order: float = 10.0) -> HybridFlowpipe:
    """The reachable sets over [0, horizon] (module docstring)."""
    by_name = {m.name: m for m in modes}
    result = HybridFlowpipe()
    queue = [(name, to_zonotope(region) or region, 0.0, 0.0, 0) for name, region in initial]
    while queue:
        name, start, low, high, jumps = queue.pop(0)
        mode = by_name[name]
        start = _cut(start, mode.invariant)
        if start is None:
            continue
        steps = max(1, int(math.ceil((horizon - low) / delta)))
        flowpipe = reach_zonotope(mode.A, start, mode.U, delta, steps, order=order)
        kept: list[Zonotope] = []
        for region in flowpipe.sets:
            if _outside(region, mode.invariant):
                break
            cut = _cut(region, mode.invariant)
            if cut is None:
                break
            kept.append(cut)
        piece = Piece(name, kept, delta, low, high, jumps)
        result.pieces.append(piece)
        for edge in (e for e in edges if e.source == name):
            hits = [(k, g) for k, g in ((k, _cut(region, edge.guard))
                                        for k, region in enumerate(kept)) if g is not None]
            if not hits:
                continue
            if jumps >= max_jumps:
                result.complete = False
                result.reason = (f"the jump bound {max_jumps} stopped the search in mode "
                                 f"{name} at t >= {piece.window(hits[0][0])[0]:.4g} s")
                continue
            hull = hits[0][1].interval_hull()
            for _k, g in hits[1:]:
                other = g.interval_hull()
                hull = type(hull)(np.minimum(hull.low, other.low),
                                  np.maximum(hull.high, other.high))
            after = to_zonotope(hull).linear_map(edge.M)
            after = Zonotope(after.c + np.asarray(edge.c, dtype=float), after.G)
            first_low, _ = piece.window(hits[0][0])
            _, last_high = piece.window(hits[-1][0])
            if first_low < horizon:
                queue.append((edge.target, after, first_low, last_high, jumps + 1))
    return result
