"""``always P``, ``never P`` and ``eventually P within T`` by hybrid reachability of a
system's product.

The collapsed product (hhv.compose) gives the modes and the edges (chains of
product edges at one instant). When every mode's composed flow is affine in the
states and the disturbances, or a polynomial in sines and cosines of states with
affine coefficients (the paper's Omega(Theta)), and no signal input is left
open, the product becomes linear hybrid automata for
:func:`hhv.reach.hybrid.reach_hybrid`:

* the flow of a mode is x' = A x + c + E w, with w over the interval hull of the
  disturbance bounds (a zonotope: E w keeps its direction); sines and cosines are
  enclosed by :mod:`hhv.reach.enclosure`, with assume-guarantee rounds on the
  ranges the enclosure needs (:func:`_enclosed_reach`);
* invariants and guards become half-spaces (strict inequalities by their
  closure); atoms that are not affine after substitution are left out, which
  only enlarges the sets; the rows of the system's ``always`` properties are not
  used as cuts (they are requirements, :func:`_reach`);
* a chain's resets are composed, and the guards of its later steps are pulled
  back through the resets before them.

``always P`` is proved when every linear constraint of P (a conjunction; a part
``M implies C`` applies in the modes where M holds) holds on every reachable set up
to the property's horizon, and the search was complete (no jump bound cut it short).
``never P`` is proved when no such set meets any region of P. Either is violated
when a simulated run of the model's own flows breaks it (:mod:`hhv.check.witness`).
``eventually P within T`` (bounded liveness, :func:`check_eventually`) is violated by a
simulated run that avoids P or is time-locked, and proved from the same sets when clocks
end every visit outside P by T. Anything else is unknown, with the reason.
docs/reachability.md, sections 4 to 4.4, is the description.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linprog

from hhv.check.verdict import Result, Verdict
from hhv.check.witness import ROUNDING, LocalSearch, PathMode, Row, avoiding_run, bang, \
    find_region_witness, find_witness, row_key, same_row, simulate_path
from hhv.compose.product import (
    NO_RUN,
    ProductEdge,
    _Context,
    analysed_product,
    composed_flows,
    initial_conditions,
)
from hhv.model.automaton import LinearConstraint, SetMembership
from hhv.model.expr import AffineForm, AtomPolynomial, Var, VarKind, affine_form, \
    atom_polynomial
from hhv.model.property import And, ModePredicate, Not, Or, Property, PropertyKind, \
    conjuncts
from hhv.model.system import Model
from hhv.reach.enclosure import FlowEnclosure, NotEnclosable, Unbounded
from hhv.reach.hybrid import LinearEdge, LinearMode, _cuts, _rows, reach_hybrid, supports
from hhv.reach.linear import DiscretisationError
from hhv.sets import Box, CartesianProduct, NotFinite, Point, Zonotope, to_zonotope

METHOD = "hybrid reachability (zonotopes)"
LIVENESS = "simulated run (bounded liveness)"
LIVENESS_PROOF = "hybrid reachability (zonotopes, bounded liveness)"


def _component(name: str, state, component: str) -> str:
    """A stacked component as the language writes it: A.y, A.x_out.psi or A.v[0]."""
    if state.components == (state.name,):
        return name
    return f"{name}[{component}]" if component.isdigit() else f"{name}.{component}"


class _Unsupported(Exception):
    """The system is outside what this analysis handles; the message says why."""


class _Undecided(_Unsupported):
    """The analysis handles the system but its computation cannot decide (the sets
    overflow, a step's error cannot be bounded, there is no run); the message says why."""


def _why(reason: _Unsupported) -> str:
    """The reason, as the message of an unknown verdict."""
    return str(reason) if isinstance(reason, _Undecided) else f"not supported here: {reason}"


def _result(model, prop, verdict, start, message, margin=None, certificate=None,
            witness=None, method=METHOD) -> Result:
    method += " (small-angle model)" if prop.linearised else ""
    if prop.linearised:
        message += ("; this is about the small-angle model (the flows' first-order "
                    "Taylor polynomial at zero states), an approximation of the spec's "
                    "flows")
    return Result(str(model.root), prop.system, prop.name, verdict, method,
                  time.perf_counter() - start, message, margin, witness, (), certificate)


class _Linearised:
    """The product of a system as matrices over its stacked states."""

    def __init__(self, model: Model, prop: Property):
        self.system = model.system(prop.system)
        self.context = _Context(self.system)
        variables = self.context.all_variables()
        states = {f"{a.name}.{s.name}": s.dim for a in self.system.components
                  for s in a.states}
        disturbances = {f"{a.name}.{d.name}": (d.dim, d.bound) for a in self.system.components
                        for d in a.disturbances}
        free = [v for v in variables if v not in states and v not in disturbances]
        if free:
            raise _Unsupported(f"signal input {free[0]} is open; the flow needs its values")
        self.states = states
        self.components = [_component(f"{a.name}.{s.name}", s, c)
                           for a in self.system.components for s in a.states
                           for c in s.components]
        self.disturbances = disturbances
        self.offsets, total = {}, 0
        for name, dim in states.items():
            self.offsets[name] = total
            total += dim
        if total == 0:
            raise _Unsupported("the system has no continuous state (the sets need one: "
                               "a clock, for instance)")
        self.n = total

    def matrix(self, form) -> np.ndarray:
        """An affine form's coefficients as a matrix over the stacked states."""
        try:
            return form.matrix(self.states)
        except KeyError as missing:
            raise _Unsupported(f"{missing} is not a state") from None

    def flow(self, mode) -> tuple[np.ndarray, Zonotope, FlowEnclosure | None]:
        """x' = A x + u, u in the zonotope, for the affine part of the mode's flow
        (a disturbance w in its bound's interval hull enters as E w, keeping its
        direction); the terms with nonlinear atoms (sines and cosines of states)
        are returned as a :class:`FlowEnclosure` (None if there are none)."""
        A = np.zeros((self.n, self.n))
        centre, effects = np.zeros(self.n), {}
        polynomials = {}
        for name, rhs in composed_flows(self.system, mode).items():
            form = affine_form(rhs)
            start = self.offsets[name]
            if form is None:
                polynomial = atom_polynomial(rhs)
                if polynomial is None:
                    raise _Unsupported(f"the flow of {name} in ({', '.join(mode)}) is not a "
                                       "polynomial in sines and cosines of the states "
                                       "with affine coefficients")
                form = polynomial.terms.get((), AffineForm({}, np.zeros((rhs.shape[0], 1))))
                polynomials[start] = AtomPolynomial(polynomial.shape, {
                    m: v for m, v in polynomial.terms.items() if m})
            rows = slice(start, start + form.rows)
            for variable, value in form.coefficients.items():
                if variable in self.offsets:
                    o = self.offsets[variable]
                    A[rows, o:o + value.shape[1]] += value
                else:  # a disturbance: E w over the bound's interval hull
                    dim, _bound = self.disturbances[variable]
                    effect = effects.setdefault(variable, np.zeros((self.n, dim)))
                    effect[rows] += value
            centre[rows] += form.constant[:, 0]
        generators = [np.zeros((self.n, 0))]
        for variable in self.disturbances:   # one generator per disturbance component
            effect = effects.get(variable)
            dim, bound = self.disturbances[variable]
            hull = bound.interval_hull()
            if effect is None:
                effect = np.zeros((self.n, dim))
            centre += effect @ hull.center
            generators.append(effect @ np.diag(hull.radius))
        U = Zonotope(centre, np.hstack(generators))
        if not polynomials:
            return A, U, None
        try:
            return A, U, FlowEnclosure(polynomials, self.states, self.components)
        except NotEnclosable as reason:
            raise _Unsupported(f"the flow in ({', '.join(mode)}): {reason}") from None

    def halfspaces(self, atoms, read, strict: list | None = None
                   ) -> list[tuple[np.ndarray, float]]:
        """Half-spaces of the affine atoms, each expression mapped by ``read``.

        By default an atom that is not affine after substitution is left out (that only
        enlarges a set). With a list ``strict``, every atom must give half-spaces (else
        _Unsupported: a simulated run must keep them all), and ``strict`` receives, for
        each half-space, whether its atom is a strict inequality."""
        found = []
        for atom in atoms:
            form = None
            if isinstance(atom, SetMembership) and isinstance(atom.set, (Box, Point)):
                rows = self._box_rows(atom, read)
                if rows is not None:
                    found += rows
                    if strict is not None:
                        strict += [False] * len(rows)
                    continue
            if isinstance(atom, LinearConstraint):
                left, right = affine_form(read(atom.lhs)), affine_form(read(atom.rhs))
                if left is not None and right is not None:
                    form = left.plus(right.scaled(-np.ones((1, 1))))
                    if any(v not in self.offsets for v in form.coefficients):
                        form = None
            if form is None:
                if strict is not None:
                    raise _Unsupported(f"the condition {getattr(atom, 'text', atom)} is not "
                                       "linear in the states")
                continue  # not decided: leaving it out only enlarges the set
            a = self.matrix(form)[0]
            c = float(form.constant[0, 0])
            rows = ([(a, -c)] if atom.op in ("<", "<=", "==") else []) + \
                ([(-a, c)] if atom.op in (">", ">=", "==") else [])
            found += rows
            if strict is not None:
                strict += [atom.op in ("<", ">")] * len(rows)
        return found

    def _box_rows(self, atom: SetMembership, read) -> list | None:
        """``e in box(low, high)`` (or a point) as the rows low <= e <= high, or None when
        e is not affine in the states after ``read``."""
        form = affine_form(read(atom.operand))
        if form is None or any(v not in self.offsets for v in form.coefficients):
            return None
        a, c = self.matrix(form), form.constant[:, 0]
        low, high = ((atom.set.c, atom.set.c) if isinstance(atom.set, Point)
                     else (atom.set.low, atom.set.high))
        return ([(a[k], float(high[k] - c[k])) for k in range(a.shape[0])]
                + [(-a[k], float(c[k] - low[k])) for k in range(a.shape[0])])

    def edge(self, edge: ProductEdge, exact: bool = False) -> LinearEdge:
        """The chain of ``edge`` as one guarded affine jump (:meth:`steps_edge`)."""
        return self.steps_edge(edge.chain or (edge,), exact)

    def steps_edge(self, steps, exact: bool = False) -> LinearEdge:
        """The product edges ``steps`` (a chain, taken at one instant) as one guarded
        affine jump: its guards, each pulled back
        through the resets before it; an atom that is not affine is left out (that only
        enlarges the sets), and the exact reading below is attached as ``exact`` (None
        when there is none). ``exact``, for a simulated run: every guard atom
        must be a closed linear constraint in the states, and every atom of the
        invariants of the transient modes on the way a linear constraint in the states
        (else _Unsupported); those invariants are part of the guard, strict rows marked
        (a run is in a mode only while its invariant holds, at an instant too). The sets
        do without them: a state they would cut is time-locked on the way, which the
        sets do not represent either way (docs/reachability.md 4)."""
        M, offset = np.eye(self.n), np.zeros(self.n)
        guard: list[tuple[np.ndarray, float]] = []
        strictness: list[bool] = []
        for k, step in enumerate(steps):
            for move in step.moves:
                i = self.context.index[move.component]
                strict: list | None = [] if exact else None
                for a, b in self.halfspaces(move.edge.guard.atoms,
                                            lambda e, i=i, m=step.source:
                                            self.context.qualified(i, e, m), strict):
                    guard.append((a @ M, b - a @ offset))  # pulled back through the resets
                    strictness.append(False)
                if strict is not None and any(strict):
                    raise _Unsupported("a strict guard holds only after its boundary")
            reset = self.context.reset_map(step.moves, step.source)
            R, r = np.eye(self.n), np.zeros(self.n)
            for name, dim in self.states.items():
                image = reset(Var((dim, 1), None, name, VarKind.STATE, dim))
                if image is None:
                    continue
                form = affine_form(image)
                if form is None:
                    raise _Unsupported(f"the reset of {name} is nonlinear")
                o = self.offsets[name]
                R[o:o + dim] = self.matrix(form)
                r[o:o + dim] = form.constant[:, 0]
            M, offset = R @ M, R @ offset + r
            if exact and k + 1 < len(steps):        # a transient mode on the way
                for i, a in enumerate(self.system.components):
                    strict = []
                    for h, b in self.halfspaces(
                            a.modes[step.target[i]].invariant.continuous,
                            lambda e, i=i, m=step.target: self.context.qualified(i, e, m),
                            strict):
                        guard.append((h @ M, b - h @ offset))
                    strictness += strict
        read = LinearEdge(_mode_name(steps[0].source), _mode_name(steps[-1].target),
                          tuple(guard), M, offset,
                          tuple(strictness) if any(strictness) else ())
        if exact:
            return read
        try:
            return replace(read, exact=self.steps_edge(steps, exact=True))
        except _Unsupported:
            return read


def _mode_name(mode) -> str:
    return "(" + ", ".join(mode) + ")"


ROUNDS = 8
"""Rounds of the assume-guarantee iteration for flows with nonlinear atoms."""
MAX_GROWTH = 10.0
"""A round whose widest range is this many times wider than its assumption ends the
iteration (unknown), as do two rounds in a row that more than double it: the
remainder then feeds the ranges faster than they settle. The rule saves time; it can
turn a proof that later rounds might find into unknown, never the other way."""


@dataclass
class _Mode:
    """A product mode as the reachability analysis sees it."""

    name: str
    A: np.ndarray
    U: Zonotope
    invariant: tuple
    enclosure: FlowEnclosure | None
    parts: tuple[str, ...]    # the component modes of the product mode
    #: The invariant as a witness must keep it, (H, b, strict, row keys): every row,
    #: strict ones marked (a witness drops those its property restates, Row.waived);
    #: None when an atom cannot be read exactly (not linear in the states, or reading a
    #: disturbance): no witness runs through it.
    exact: tuple | None

    def linear(self, ranges: dict | None) -> LinearMode:
        """The mode's linear flow: exact when it has no atoms; else the enclosure's
        linear part plus its remainder box over ``ranges`` (None: no remainder,
        every atom at its value at zero states)."""
        if self.enclosure is None:
            return LinearMode(self.name, self.A, self.U, self.invariant)
        n = self.A.shape[0]
        centre = self.enclosure.centre(ranges)
        A, c = self.enclosure.linear_part(n, centre)
        U = Zonotope(self.U.c + c, self.U.G)
        if ranges is not None:
            low, high = self.enclosure.remainder(n, centre, ranges)
            rows = np.flatnonzero(high - low)
            box = np.zeros((n, rows.size))
            box[rows, np.arange(rows.size)] = (high - low)[rows] / 2
            U = Zonotope(U.c + (low + high) / 2, np.hstack([U.G, box]))
        return LinearMode(self.name, self.A + A, U, self.invariant)


def _ranges(flowpipe, mode: _Mode) -> dict | None:
    """The range of each of the enclosure's forms over the mode's reachable sets."""
    forms = mode.enclosure.forms()
    D = np.array([f.a for f in forms])
    both, _ = flowpipe.bounds(np.vstack([D, -D]), modes={mode.name})
    high, low = both[:len(forms)], both[len(forms):]
    if not (np.all(np.isfinite(high)) and np.all(np.isfinite(low))):
        return None
    return {f.key: (-lo + f.b, hi + f.b) for f, lo, hi in zip(forms, low, high)}


def _widened(assumed: dict | None, found: dict) -> dict:
    """The hull of both, each interval widened by a tenth of its width (and 1e-9)."""
    merged = {}
    for key, (low, high) in found.items():
        if assumed is not None and key in assumed:
            low, high = min(low, assumed[key][0]), max(high, assumed[key][1])
        pad = 0.1 * (high - low) + 1e-9 * (1.0 + max(abs(low), abs(high)))
        merged[key] = (low - pad, high + pad)
    return merged


def _ranges_inside(found: dict, assumed: dict) -> bool:
    """Every range found lies strictly inside the one assumed for it."""
    return all(assumed[k][0] < low and high < assumed[k][1] for k, (low, high) in found.items())


def _enclosed_reach(modes: list[_Mode], edges, initial, horizon, step, probe,
                    probe_ranges: dict):
    """Reachability with the nonlinear atoms enclosed, by assume-guarantee rounds.

    Round 0 is ``probe``, the flowpipe with every atom at zero (no remainder), with the
    ranges ``probe_ranges`` (:func:`_all_ranges` of it). Each later
    round assumes
    ranges for the enclosure's forms in every mode (the last round's, widened)
    and adds the remainder they imply. When every mode that the round reaches
    had an assumption and its computed ranges lie strictly inside it, the
    round's sets contain every behaviour: take the first time t at which some
    trajectory leaves its assumption; up to t it is a trajectory of the
    enclosing linear system, so it lies in the computed sets, strictly inside
    the assumption, and by continuity (and because jumps land in computed sets)
    it stays inside a little beyond t: there is no such t. Returns (flowpipe,
    rounds, "") or (None, rounds, why) when the rounds did not close.
    """
    assumed: dict[str, dict] = {}
    growth = []
    by_name = {m.name: m for m in modes}
    halted: list[str] = []      # the mode whose ranges stopped the last round early

    def too_wide(partial) -> str | None:
        """Why a round can stop at once: its last visit's ranges are more than
        MAX_GROWTH times wider than assumed, so the round would end the iteration
        (a round that closes has every range inside its assumption)."""
        mode = by_name[partial.pieces[-1].mode]
        if mode.enclosure is None:
            return None
        found = _ranges(partial, mode)
        if found is None or _growth(found, assumed.get(mode.name)) > MAX_GROWTH:
            halted.append(mode.name)
            return f"the ranges in {mode.name} grow past {MAX_GROWTH:g} times the assumed"
        return None

    for round_ in range(ROUNDS):
        if round_:
            try:
                linear = [m.linear(assumed.get(m.name)) for m in modes]
                with np.errstate(over="ignore", invalid="ignore"):   # NotFinite tells
                    flowpipe = reach_hybrid(linear, edges, initial, horizon, step,
                                            max_jumps=MAX_JUMPS, stop=too_wide)
            except Unbounded as reason:
                return None, round_ + 1, f"the remainder is unbounded: {reason}"
            except DiscretisationError as reason:
                return None, round_ + 1, f"the flowpipe: {reason}"
            except NotFinite:
                return None, round_ + 1, "the reachable sets overflow floating point"
            found = _all_ranges(flowpipe, modes)
        else:
            flowpipe, found = probe, probe_ranges
        if any(r is None for r in found.values()):
            return None, round_ + 1, "a range is unbounded"
        if halted:
            break                  # stopped early: its ranges grow faster than they settle
        if round_ and all(name in assumed and _ranges_inside(r, assumed[name])
                          for name, r in found.items()):
            return flowpipe, round_ + 1, ""
        if round_:
            growth.append(max(_growth(r, assumed.get(name)) for name, r in found.items()))
            if growth[-1] > MAX_GROWTH or (len(growth) >= 2 and growth[-1] > 2
                                           and growth[-2] > 2):
                break                       # the ranges grow faster than they settle
        assumed = {name: _widened(assumed.get(name), r) for name, r in found.items()}
    widest = max(((m, *m.enclosure.widest_argument(found[m.name])) for m in modes
                  if m.name in found), key=lambda t: t[2][1] - t[2][0])
    mode, label, (low, high) = widest
    where = f" (in {halted[0]}, past {MAX_GROWTH:g} times the assumed)" if halted else ""
    return None, round_ + 1, (f"the ranges it assumes keep growing{where}; the widest "
                              f"argument of a sine or cosine is {label} in "
                              f"[{low:.3g}, {high:.3g}] in {mode.name}")


def _all_ranges(flowpipe, modes: list[_Mode]) -> dict:
    """The ranges of every reached mode's enclosure forms (mode name -> ranges)."""
    reached = flowpipe.modes_reached()
    return {m.name: _ranges(flowpipe, m) for m in modes
            if m.enclosure is not None and m.name in reached}


def _growth(found: dict, assumed: dict | None) -> float:
    """How many times wider the widest found range is than its assumption."""
    if assumed is None:
        return float("inf")
    return max(((high - low) / max(assumed[k][1] - assumed[k][0], 1e-300)
                for k, (low, high) in found.items() if k in assumed), default=float("inf"))


MAX_JUMPS = 30

_CACHE: dict = {}
"""One reachability run per (model, system, horizon, step): the properties of a
system read their bounds from it."""


def _small_angle(mode: _Mode) -> tuple[np.ndarray, Zonotope]:
    """(A, U) of the small-angle model of the mode's flow: its first-order Taylor
    polynomial at zero states (:meth:`FlowEnclosure.taylor`)."""
    if mode.enclosure is None:
        return mode.A, mode.U
    A, c = mode.enclosure.taylor(mode.A.shape[0])
    return mode.A + A, Zonotope(mode.U.c + c, mode.U.G)


def _requirement_rows(model: Model, linear: "_Linearised") -> list[np.ndarray]:
    """The rows that the system's `always` and `never` properties require, for
    :func:`_reach`: each row a.x < b of an `always`, and the row -a.x <= -b that keeps a
    state out of a `never` region of one row a.x >= b (a region of several rows is
    left by breaking any one of them, so none of them restates an invariant)."""
    keys = []
    for prop in model.properties:
        if prop.kind not in (PropertyKind.ALWAYS, PropertyKind.NEVER) \
                or prop.system != linear.system.name:
            continue
        sign = 1.0 if prop.kind is PropertyKind.ALWAYS else -1.0
        groups = ([_atoms(prop.predicate)] if prop.kind is PropertyKind.ALWAYS else
                  [conjuncts(d) for d in _disjuncts(prop.predicate)])
        for atoms in groups:
            bounds = [bound for atom in atoms if isinstance(atom, LinearConstraint)
                      for bound in atom.bounds()]
            if prop.kind is PropertyKind.NEVER and len(bounds) != 1:
                continue
            for form, limit, _strict in bounds:
                try:
                    keys.append(row_key(sign * linear.matrix(form)[0], sign * limit))
                except _Unsupported:
                    continue
    return keys


@dataclass
class _Analysis:
    """The reachability of a system's product for one horizon and step.

    ``probe`` is the flowpipe with every atom at its value at zero states (for
    Omega(Theta) v, whose sines multiply states, the small-angle model): exact when
    the flows have no atoms, else round 0 of the assume-guarantee iteration, which
    guides the witness search. The enclosed rounds are run on demand, once
    (:meth:`enclosed`)."""

    modes: list[_Mode]
    edges: list
    initial: list
    horizon: float
    step: float
    probe: object
    starts: dict[str, list]
    """Where a witness may start in each initial mode: the parts of Init that no edge at
    time 0 leads to, each the product of its sets (:func:`_initial_parts`), and the
    images of the parts from which a chain of urgent edges leads there at time 0
    (:class:`_ChainStart`). A witness starts at a support vector of one of them."""
    _enclosed: tuple | None = None
    _zero_inside: bool | None = None
    _probe_ranges: dict | None = None

    def probe_ranges(self) -> dict:
        """The ranges of every reached mode's enclosure forms over the probe's sets
        (:func:`_all_ranges`), computed once."""
        if self._probe_ranges is None:
            self._probe_ranges = _all_ranges(self.probe, self.modes)
        return self._probe_ranges

    @functools.cached_property
    def by_name(self) -> dict[str, _Mode]:
        return {m.name: m for m in self.modes}

    @property
    def enclosing(self) -> bool:
        return any(m.enclosure is not None for m in self.modes)

    def enclosed(self) -> tuple:
        """(flowpipe, rounds, why): the probe when there is nothing to enclose, else the
        assume-guarantee rounds' result (:func:`_enclosed_reach`)."""
        if not self.enclosing:
            return self.probe, 0, ""
        if self._enclosed is None:
            self._enclosed = _enclosed_reach(self.modes, self.edges, self.initial,
                                             self.horizon, self.step, self.probe,
                                             self.probe_ranges())
        return self._enclosed

    def zero_inside(self) -> bool:
        """Every atom's argument range over the probe's sets contains the argument's
        value at zero states.

        Then every run of round 0's model (every atom at its value at zero) is a run
        of each enclosed round's linear system: along it, the difference of its flow
        from the
        round's linear part is sum_m (m(0) - c_m) l_m(x), and m(0) - c_m lies in the
        interval of m - c_m over the assumed ranges (which contain the probe's), so
        the term lies in the remainder box. The rounds' sets, computed by the same
        algorithm, then contain round 0's runs, and where the probe's sets
        already pass a limit, :func:`check_always` does not run the rounds. That is a
        rule to save time: it can turn a proof into unknown (the probe is an
        over-approximation too), never the other way."""
        if self._zero_inside is None:
            modes = self.by_name
            self._zero_inside = all(
                ranges is not None and modes[name].enclosure.contains_zero(ranges)
                for name, ranges in self.probe_ranges().items())
        return self._zero_inside


def _reach(model: Model, linear: "_Linearised", horizon: float, step: float,
           small_angle: bool = False) -> _Analysis:
    """The :class:`_Analysis` of the system's product, computed once per model,
    system, horizon and step. The rows that the system's `always` and `never`
    properties require (:func:`_requirement_rows`) are not used to cut the sets where
    they are also rows of an invariant (the paper's Inv_R is both): with them, a
    property would hold only because the semantics blocks the behaviours that break
    it. Without them the sets over-approximate the semantics, so a proof stays sound.
    ``small_angle``: the small-angle model, nothing enclosed (``always ...
    linearised``)."""
    key = (id(model), linear.system.name, horizon, step, small_angle)
    cached = _CACHE.get(key)
    if cached is not None and cached[0] is model:
        return cached[1]
    product = analysed_product(linear.system)
    _check_runs(product)
    requirements = _requirement_rows(model, linear)
    modes = []
    for mode in product.modes:
        A, U, enclosure = linear.flow(mode)
        invariant = []
        for i, a in enumerate(linear.system.components):
            invariant += linear.halfspaces(
                a.modes[mode[i]].invariant.atoms,
                lambda e, i=i, m=mode: linear.context.qualified(i, e, m))
        invariant = [(a, b) for a, b in invariant
                     if not any(same_row(row_key(a, b), r) for r in requirements)]
        modes.append(_Mode(_mode_name(mode), A, U, tuple(invariant), enclosure, mode,
                           _exact_invariant(linear, mode)))
    edges = [linear.edge(e) for e in product.edges]
    initial, starts = [], {}
    for mode in product.initial:
        for raw, chain in product.initial_chains[mode]:
            regions = _entered(linear, raw, chain)
            initial += [(_mode_name(mode), region) for region in regions]
            if not chain:       # a witness starts in Init itself, not in its hull
                starts.setdefault(_mode_name(mode), []).extend(_initial_parts(linear, raw))
            else:
                starts.setdefault(_mode_name(mode), []).extend(_chain_starts(linear, raw,
                                                                             chain))
    try:
        if small_angle:
            modes = [_Mode(m.name, *_small_angle(m), m.invariant, None, m.parts, m.exact)
                     for m in modes]
        linears = [m.linear(None) for m in modes]
    except Unbounded as reason:
        raise _Unsupported(f"the flow at zero states: {reason}") from None
    try:
        with np.errstate(over="ignore", invalid="ignore"):    # NotFinite tells
            probe = reach_hybrid(linears, edges, initial, horizon, step,
                                 max_jumps=MAX_JUMPS)
    except DiscretisationError as reason:
        raise _Undecided(f"the flowpipe at a step of {step:g} s: {reason}") from None
    except NotFinite:
        raise _Undecided(f"the reachable sets overflow floating point within the horizon "
                           f"of {horizon:g} s (the flow grows without bound there): a "
                           "shorter horizon") from None
    analysis = _Analysis(modes, edges, initial, horizon, step, probe, starts)
    _CACHE.clear()                    # keep one run: the sets can be large
    _CACHE[key] = (model, analysis)
    return analysis


def _invariant_rows(linear: "_Linearised", mode, atoms_of) -> tuple[list, list]:
    """The rows of the product mode's invariant atoms (``atoms_of`` picks them from a
    component mode's invariant), each read exactly, and whether each is strict;
    _Unsupported when one cannot be read so (:meth:`_Linearised.halfspaces`)."""
    rows, strict = [], []
    for i, a in enumerate(linear.system.components):
        rows += linear.halfspaces(atoms_of(a.modes[mode[i]].invariant),
                                  lambda e, i=i, m=mode: linear.context.qualified(i, e, m),
                                  strict)
    return rows, strict


def _exact_invariant(linear: "_Linearised", mode) -> tuple | None:
    """:attr:`_Mode.exact` of the product mode."""
    try:
        rows, strict = _invariant_rows(linear, mode, lambda inv: inv.continuous)
    except _Unsupported:
        return None
    return (np.array([a for a, _b in rows]).reshape(-1, linear.n),
            np.array([b for _a, b in rows], dtype=float), np.array(strict, dtype=bool),
            [row_key(a, b) for a, b in rows])


def _check_runs(product) -> None:
    """_Unsupported when the collapsed product has no initial mode: no run at all, so
    every property would hold vacuously. (A run that ends where time cannot pass,
    Product.dead_ends, is the runner's to weigh: :func:`hhv.check.runner.covering`.)"""
    if not product.initial:
        raise _Undecided(NO_RUN)


def _atoms(predicate) -> list:
    """The atoms of the predicate (below its and, or, not), in order."""
    if isinstance(predicate, (And, Or)):
        return [a for p in predicate.operands for a in _atoms(p)]
    if isinstance(predicate, Not):
        return _atoms(predicate.operand)
    return [predicate]


def _is_mode_formula(part) -> bool:
    if isinstance(part, (And, Or)):
        return all(_is_mode_formula(p) for p in part.operands)
    if isinstance(part, Not):
        return _is_mode_formula(part.operand)
    return isinstance(part, ModePredicate)


def _holds(formula, parts: tuple[str, ...], index: dict[str, int]) -> bool:
    """The mode formula in the product mode whose component modes are ``parts``."""
    if isinstance(formula, And):
        return all(_holds(p, parts, index) for p in formula.operands)
    if isinstance(formula, Or):
        return any(_holds(p, parts, index) for p in formula.operands)
    if isinstance(formula, Not):
        return not _holds(formula.operand, parts, index)
    return parts[index[formula.component]] in formula.modes


def _condition_text(formula) -> str:
    """The text of a mode formula, for the report."""
    if isinstance(formula, ModePredicate):
        return formula.text
    if isinstance(formula, Not):
        return f"not {_condition_text(formula.operand)}"
    joiner = " and " if isinstance(formula, And) else " or "
    return "(" + joiner.join(_condition_text(p) for p in formula.operands) + ")"


def _requirements(prop: Property, linear: "_Linearised", by_name: dict) -> list[Row] | None:
    """The rows of ``always P``: P is a conjunction whose parts are linear constraints
    (required everywhere) or ``M implies C`` (``not M or C``: C, a conjunction of
    linear constraints, required in the product modes where the mode formula M
    holds); None when P has another shape."""
    rows = []
    for part in conjuncts(prop.predicate):
        condition, modes, body = "", None, part
        if isinstance(part, Or):
            modal = [p for p in part.operands if _is_mode_formula(p)]
            rest = [p for p in part.operands if not _is_mode_formula(p)]
            if len(rest) != 1:
                return None
            body = rest[0]
            premise = [p.operand if isinstance(p, Not) else Not(p) for p in modal]
            modes = frozenset(name for name, m in by_name.items()
                              if all(_holds(p, m.parts, linear.context.index)
                                     for p in premise))
            condition = " where " + " and ".join(_condition_text(p) for p in premise)
        atoms = conjuncts(body)
        if not all(isinstance(a, LinearConstraint) for a in atoms):
            return None
        rows += [Row(atom.text + condition, linear.matrix(form)[0], limit, modes)
                 for atom in atoms for form, limit, _strict in atom.bounds()]
    return rows


def _bounds(flowpipe, rows: list[Row], horizon: float) -> tuple[np.ndarray, list]:
    """Each row's bound over [0, horizon] in its modes, and where it is attained."""
    bounds, where = np.full(len(rows), -np.inf), [None] * len(rows)
    for modes in {row.modes for row in rows}:
        chosen = [i for i, row in enumerate(rows) if row.modes == modes]
        found, at = flowpipe.bounds(np.array([rows[i].a for i in chosen]), 0.0, horizon,
                                    modes)
        for i, value, place in zip(chosen, found, at):
            bounds[i], where[i] = value, place
    return bounds, where


_SHAPE = ("this analysis handles a conjunction of linear constraints on states, each "
          "required everywhere or where a mode formula holds ('Comp in mode implies ...')")


def _prepared(model: Model, prop: Property, start: float, read):
    """(linear, analysis, step, read(prop, linear, modes by name)) for a property over
    the reachable sets, or the unknown Result that says why there are none."""
    if prop.horizon is None:
        return _result(model, prop, Verdict.UNKNOWN, start, "give the property a horizon "
                       "(with { horizon = ...; }): the reachability analysis is bounded")
    try:
        linear = _Linearised(model, prop)
        step = prop.step or prop.horizon / 1000
        analysis = _reach(model, linear, prop.horizon, step, prop.linearised)
        return linear, analysis, step, read(prop, linear, analysis.by_name)
    except _Unsupported as reason:
        return _result(model, prop, Verdict.UNKNOWN, start, _why(reason))


def _layout(linear: "_Linearised") -> dict:
    """The stacked states and disturbances, named for a witness, and ``shapes``: for
    each disturbance whose bound is not a box, (its first column of xi, its bound, the
    bound's interval hull), so that a witness holds it at a support point of the bound
    itself rather than at a corner of the hull."""
    shapes, column = [], 0
    for dim, bound in linear.disturbances.values():
        if not isinstance(bound, Box) and dim:
            shapes.append((column, bound, bound.interval_hull()))
        column += dim
    return {"states": list(linear.states.items()),
            "disturbances": [(name, dim) for name, (dim, _b) in linear.disturbances.items()],
            "shapes": shapes}


def _replayed(prop: Property) -> str:
    return ("a simulation of " + ("the small-angle model's flows" if prop.linearised else
                                  "the model's own flows")
            + " under the witness disturbance replays it")


def check_always(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    if not all(isinstance(a, (LinearConstraint, ModePredicate))
               for a in _atoms(prop.predicate)):
        return _result(model, prop, Verdict.UNKNOWN, start, _SHAPE)
    prepared = _prepared(model, prop, start, _requirements)
    if isinstance(prepared, Result):
        return prepared
    linear, analysis, step, rows = prepared
    by_name, starts = analysis.by_name, analysis.starts
    if rows is None:
        return _result(model, prop, Verdict.UNKNOWN, start, _SHAPE)
    skipped = None      # where the small-angle sets pass a limit, if that ends the rounds
    if analysis.enclosing:
        probe_bounds, probe_where = _bounds(analysis.probe, rows, prop.horizon)
        over = [i for i, (b, row) in enumerate(zip(probe_bounds, rows)) if b >= row.limit]
        if over and analysis.zero_inside():
            i = max(over, key=lambda i: probe_bounds[i] - rows[i].limit)
            piece, k = probe_where[i]
            skipped = (rows[i].text, probe_bounds[i] - rows[i].limit,
                       {"mode": piece.mode, "time_in_mode_s": list(piece.span(k))})
    if skipped is None:
        flowpipe, rounds, why = analysis.enclosed()
    else:
        flowpipe, rounds, why = None, 0, ""
    if flowpipe is None and analysis.enclosing:
        guide, bounds, where = analysis.probe, probe_bounds, probe_where
    else:
        guide = flowpipe if flowpipe is not None else analysis.probe
        bounds, where = _bounds(guide, rows, prop.horizon)
    rounding = guide.rounding(linear.n, step, prop.horizon)
    report, worst, blurred = [], None, None
    for row, bound, at in zip(rows, bounds, where):
        if at is None:          # no reachable set in the row's modes
            report.append({"constraint": row.text, "bound": None, "limit": row.limit,
                           "margin": None, "note": "no reachable set where it applies"})
            continue
        margin = row.limit - float(bound)
        piece, k = at
        allowance = float(_slack_of(row.a, np.float64(row.limit), 1e-9, rounding))
        entry = {"constraint": row.text, "bound": float(bound), "limit": row.limit,
                 "margin": margin, "mode": piece.mode, "time_s": list(piece.window(k)),
                 "time_in_mode_s": list(piece.span(k)), "rounding_allowance": allowance}
        report.append(entry)
        if worst is None or margin < worst[1]["margin"]:
            worst = (row.text, entry)
        if margin <= allowance and (blurred is None or margin < blurred[1]["margin"]):
            blurred = (row.text, entry)
    if flowpipe is not None and flowpipe.complete and blurred is None:
        how = (f" (nonlinear terms enclosed, {rounds} assume-guarantee rounds)"
               if rounds else "")
        if worst is None:
            return _result(model, prop, Verdict.PROVED, start, f"no reachable set up to "
                           f"{prop.horizon:g} s is in a mode where it applies{how}", None,
                           _certificate(flowpipe, step, rounds, report))
        text, entry = worst
        return _result(model, prop, Verdict.PROVED, start, f"every reachable set up to "
                       f"{prop.horizon:g} s satisfies it{how}; the smallest margin is "
                       f"{entry['margin']:.4g} ({text}){_place(entry)}", entry["margin"],
                       _certificate(flowpipe, step, rounds, report))
    waived = tuple((row_key(r.a, r.limit), r.modes) for r in rows)
    search = LocalSearch()
    varies = any(dim for dim, _bound in linear.disturbances.values())
    witness = find_witness(guide, bounds, by_name, starts,
                           [replace(r, waived=waived) for r in rows], prop.horizon,
                           _layout(linear), prop.falsify, search)
    if witness is not None and not _admissible(
            linear, by_name[witness["run"][0]["mode"]].parts, witness):
        witness = None
    if witness is not None:
        return _result(model, prop, Verdict.VIOLATED, start,
                       f"{witness['constraint']} fails at t = {witness['time_s']:.4g} s in "
                       f"{witness['mode']} (value {witness['value']:.4g}, limit "
                       f"{witness['limit']:.4g}): {_replayed(prop)}",
                       witness["limit"] - witness["value"], witness=witness)
    # without sound sets, the report still gives round 0's bounds: labelled as that
    # approximation, never as a certificate
    small_angle = {"small_angle_model": {"constraints": report, "note": "bounds of round "
                                         "0's sets, with every sine and cosine at its value "
                                         "at zero states (for sines and cosines that "
                                         "multiply states, as in Omega(Theta) v, the "
                                         "small-angle model), an approximation of the "
                                         "flows: evidence of nothing about the model"}}
    if search.nearest:
        small_angle["local_search"] = _nearest_runs(search.nearest)
    if skipped is not None:
        text, excess, entry = skipped
        return _result(model, prop, Verdict.UNKNOWN, start,
                       f"{text}: the sets with every sine and cosine at zero (round 0) "
                       f"already pass the limit by {excess:.4g}{_place(entry)}. Every "
                       "argument of a sine or cosine ranges over its value at zero states "
                       "there, so the enclosure's sets would contain every run of round "
                       f"0's model; its rounds were not run. "
                       f"{_no_witness(prop, search, varies, True)}. "
                       "The sets over-approximate; smaller "
                       "disturbance bounds or initial sets shrink them. The certificate "
                       "gives round 0's bound of each constraint, with its mode and time",
                       certificate=small_angle)
    if flowpipe is None:
        return _result(model, prop, Verdict.UNKNOWN, start,
                       f"the enclosure of the nonlinear terms did not close in {rounds} "
                       f"assume-guarantee rounds: {why}. The remainder depends on "
                       "these ranges: smaller ones (smaller disturbance bounds or initial "
                       f"sets) shrink it; {_no_witness(prop, search, varies)}. "
                       "The certificate gives the bound of each constraint over the sets "
                       "with every sine and cosine at zero (round 0); `linearised` checks "
                       "the small-angle model instead, as a named approximation",
                       certificate=small_angle)
    certificate = _certificate(flowpipe, step, rounds, report)
    if search.nearest:
        certificate["local_search"] = _nearest_runs(search.nearest)
    if not flowpipe.complete:
        return _result(model, prop, Verdict.UNKNOWN, start, f"incomplete: {flowpipe.reason}",
                       None, certificate)
    text, entry = blurred    # not None: a row that no set reaches cannot fail
    if entry["margin"] > 0:
        return _result(model, prop, Verdict.UNKNOWN, start, f"{text}: the reachable sets "
                       f"stay {entry['margin']:.4g} below the limit{_place(entry)}, within "
                       f"the allowance for the floating-point rounding of their "
                       f"computation ({entry['rounding_allowance']:.3g}: "
                       f"{_rounding_text(guide)}); "
                       f"{_no_witness(prop, search, varies)}", None, certificate)
    if -entry["margin"] <= entry["rounding_allowance"]:
        return _result(model, prop, Verdict.UNKNOWN, start, f"{text}: the reachable sets "
                       f"reach {-entry['margin']:+.4g} beyond the limit{_place(entry)}, "
                       f"less than the allowance for the floating-point rounding of their "
                       f"computation ({entry['rounding_allowance']:.3g}: "
                       f"{_rounding_text(guide)}), whose rounding the sets also carry; "
                       f"states measured from an offset near their values would round "
                       f"less; {_no_witness(prop, search, varies)}", None, certificate)
    return _result(model, prop, Verdict.UNKNOWN, start, f"{text}: the reachable sets "
                   f"reach {-entry['margin']:+.4g} beyond the limit{_place(entry)}; a smaller "
                   f"step may help; {_no_witness(prop, search, varies)}", None,
                   certificate)


def _rounding_text(flowpipe) -> str:
    return (f"the states and the terms of their products reach {flowpipe.magnitude():.3g} "
            "in absolute value, and each product rounds to about 1e-16 of that")


def _no_witness(prop: Property, search: LocalSearch, varies: bool,
                first: bool = False) -> str:
    """The unknown verdict's words on the witness search, with what to try, and the
    local search's nearest run (``search``: find_witness's record) if it has one.
    ``varies``: the model has a disturbance, which the local search needs."""
    text = "no simulated witness of a violation was found"
    if not varies:
        text += " (the model has no disturbance, so no local search can vary one)"
    elif not prop.falsify:
        text += " (`falsify = N` would end the search with N rounds on the model's own flows)"
    elif search.searches:
        text += (f", nor by {search.searches} local search{'es' if search.searches > 1 else ''}"
                 f" of up to {prop.falsify} rounds on the model's own flows")
    else:
        text += (" (no local search could run: it starts from an initial set, and "
                 "no candidate visit is reached from one)")
    if search.nearest:
        run = max(search.nearest, key=lambda r: r["value"] - r["limit"])
        text += (f"; its nearest run that keeps the invariants comes within "
                 f"{run['limit'] - run['value']:.4g} of the limit of {run['constraint']}, "
                 f"at t = {run['time_s']:.4g} s in {run['mode']}")
    return text[0].upper() + text[1:] if first else text


def _nearest_runs(nearest: list) -> dict:
    """The local search's best runs, for the report, labelled as what they are."""
    return {"nearest_runs": nearest,
            "note": "per candidate visit, the run of the model's own flows that came "
                    "nearest to the limit while keeping the invariants (the value of the "
                    "row it aimed at, at time_s), after its rounds of local search: "
                    "evidence of nothing about the other runs"}


def _place(entry: dict) -> str:
    low, high = entry["time_in_mode_s"]
    return f" in {entry['mode']}, {low:.4g}-{high:.4g} s after entering it"


def _span_text(piece, k: int) -> str:
    """The times after the visit's start that its set k covers, for a message."""
    low, high = piece.span(k)
    return f"{low:.4g}-{high:.4g} s"


def _certificate(flowpipe, step: float, rounds: int, report: list,
                 key: str = "constraints") -> dict:
    """What the sets show: ``report`` under ``key`` (per constraint of always, per
    region of never), the pieces, the modes reached and where invariants cut."""
    certificate = {"pieces": len(flowpipe.pieces), "step_s": step,
                   "modes_reached": sorted(flowpipe.modes_reached()),
                   key: report, "complete": flowpipe.complete,
                   "invariant_contacts": [{"mode": p.mode, "time_s": list(p.window(p.contact))}
                                          for p in flowpipe.pieces if p.contact is not None]}
    if rounds:
        certificate["enclosure_rounds"] = rounds
    return certificate


RUN_LIMIT_S = 1000.0
"""The longest run (model time, s) that :func:`timed_run` simulates."""


def _path_mode(linear: _Linearised, mode, xi: np.ndarray | None = None) -> PathMode:
    """The product mode's flow with every disturbance held at w = centre + radius * xi
    over its bound's interval hull (None: at the centre), and all the rows of its
    invariant (each atom must be linear: a simulated run keeps them all)."""
    A, U, enclosure = linear.flow(mode)
    rows, strict = _invariant_rows(linear, mode, lambda inv: inv.atoms)
    H, b = (np.array([h for h, _b in rows]).reshape(-1, linear.n),
            np.array([b for _h, b in rows], dtype=float))
    u = U.c if xi is None else U.c + U.G @ xi
    return PathMode(_mode_name(mode), A, u, enclosure, H, b, np.array(strict, dtype=bool))


def timed_run(model: Model, prop: Property, path: list, edges: list[ProductEdge]
              ) -> dict | None:
    """A run of the property's system along ``path`` (product modes, each entered by the
    product edge before it in ``edges``) as a witness, or None when this search finds
    none: from the centre of the initial set, with every disturbance at the centre of
    its bound, each edge taken as soon as its guard holds, and a self-loop of a mode
    (with a guard or a reset) where an invariant row reaches its bound
    (:func:`hhv.check.witness.simulate_path`); a run may start through a chain of
    urgent edges at time 0 (:func:`_start_points`), which the witness names."""
    try:
        linear = _Linearised(model, prop)
        product = analysed_product(linear.system)
        points = _start_points(linear, product, path[0])
        modes = [_path_mode(linear, m) for m in path]
        jumps = [linear.edge(e, exact=True) for e in edges]
        loops = []
        for m in path:
            loops.append([])
            for e in product.edges:
                if e.source == m and e.target == m:
                    loop = linear.edge(e, exact=True)
                    if _changes(linear, loop, m, m):
                        loops[-1].append(loop)
    except _Unsupported:
        return None
    if not _centred(linear):
        return None        # the centre of a bound's hull is not in it (a polytope)
    for x0, chain, _how in points:
        entries = simulate_path(modes, jumps, loops, x0, RUN_LIMIT_S)
        if entries is not None:
            witness = _centred_run(linear, x0, entries, entries[-1][1],
                                   "where its guard holds")
            if chain is not None:
                witness["initial_chain"] = chain
            return witness
    return None


def _centred_run(linear: _Linearised, x0: np.ndarray, entries: list, time_s: float,
                 where: str, xi: np.ndarray | None = None) -> dict:
    """The witness of a run simulated with every disturbance held at w = centre + radius
    * xi (None: 0, the centre), in the format of an `always` witness
    (docs/reachability.md 4.2): the entry (mode, time) of each visit, up to ``time_s``;
    each jump taken ``where``."""
    layout = _layout(linear)
    size = sum(d for _n, d in layout["disturbances"])
    return {"kind": "simulated run", "mode": entries[-1][0], "time_s": time_s,
            "run": [{"mode": name, "from_s": t} for name, t in entries],
            "initial_state": x0.tolist(),
            "state_layout": [[name, dim] for name, dim in layout["states"]],
            "disturbance": [{"from_s": 0.0,
                             "xi": [0.0] * size if xi is None else list(map(float, xi))}],
            "disturbance_layout": [[name, dim] for name, dim in layout["disturbances"]],
            "note": "w = centre + radius * xi over each disturbance's bound (xi = 0: the "
                    f"centre); each jump of 'run' is taken at its 'from_s', {where}"}


def _holding(linear: _Linearised, mode, goal) -> list[np.ndarray | None]:
    """The constant disturbances that an `eventually` counterexample tries, as xi over
    each bound's interval hull: the centre (None), then, for each row h.x <= b of the
    goal's regions in the initial product mode, the disturbance that pushes h.x up
    hardest there (the sign of h E, or a support point of a bound that is not a box),
    each once and only where it lies in the bounds."""
    _A, U, _enclosure = linear.flow(mode)
    found: list[np.ndarray | None] = [None]
    shapes = _layout(linear)["shapes"]
    for H, _b in goal(_mode_name(mode)):
        for h in H:
            g = h @ U.G
            if not np.any(g):
                continue
            xi = bang(g, shapes)
            if _in_bounds(linear, xi) and not any(
                    f is not None and np.array_equal(f, xi) for f in found):
                found.append(xi)
    return found


def _changes(linear: _Linearised, edge: LinearEdge, source, target) -> bool:
    """False for a self-loop with no guard and the identity reset: taking it is the same
    as staying (docs/composition.md), and it never ends a mode."""
    return bool(edge.guard) or source != target or bool(np.any(edge.M != np.eye(linear.n))) \
        or bool(np.any(edge.c))


def _start_points(linear: _Linearised, product, mode, directions=()
                  ) -> list[tuple[np.ndarray, dict | None, str]]:
    """Where simulated runs start in the initial product mode ``mode``, each with its
    ``initial_chain`` (None: none): the centre of each part of Init that no chain leaves
    (:func:`_initial_points`), and the image of the centre of each part from which a
    chain of urgent edges enters ``mode`` at time 0, where the chain can be taken from
    it (:func:`_enters_by_chain`); then, for each of ``directions``, the support vector
    of each of these sets along it. Each with the words that say where it is."""
    centre, support = "the centre of the initial set", "a support point of the initial set"
    found: list[tuple[np.ndarray, dict | None, str]] = []
    later: list[tuple[np.ndarray, dict | None, str]] = []
    for raw, chain in product.initial_chains[mode]:
        if not chain:
            found += [(x0, None, centre) for x0 in _initial_points(linear, raw)]
            later += [(np.asarray(part.support_vector(d), dtype=float), None, support)
                      for part in _initial_parts(linear, raw) for d in directions]
            continue
        for start in _chain_starts(linear, raw, chain):
            for x0, into, how in [(start.center, found, centre)] + [
                    (start.support_vector(d), later, support) for d in directions]:
                record = start.record(x0)
                if _enters_by_chain(linear, record, x0):
                    into.append((x0, record, how))
    return found + later


def _initial_points(linear: _Linearised, mode) -> list[np.ndarray]:
    """For simulated runs, the centre of each box of :func:`_initial_sets` that lies in
    its part of Init (every component's set contains its part)."""
    centres = [np.asarray(box.center, dtype=float) for box in _initial_sets(linear, mode)]
    return [x0 for x0 in centres if _in_init(linear, mode, x0)]


def _admissible(linear: _Linearised, mode, witness: dict) -> bool:
    """Whether a witness that starts in the product mode ``mode`` starts in Init (or,
    with an ``initial_chain``, is entered at time 0 by that chain from a point of Init:
    :func:`_enters_by_chain`) and keeps every disturbance in its bound. The sets read
    both through their interval hulls, whose corners an ellipsoid does not contain, and
    the witness search did too until 2026-12-22 (a witness started at the corner
    (0.1, 0.1) of a disc of radius 0.1); this check guards every witness."""
    x0 = np.asarray(witness["initial_state"], dtype=float)
    chain = witness.get("initial_chain")
    if chain is None and not _in_init(linear, mode, x0):
        return False
    if chain is not None and not _enters_by_chain(linear, chain, x0):
        return False
    return all(_in_bounds(linear, np.asarray(segment["xi"], dtype=float))
               for segment in witness["disturbance"])


def _enters_by_chain(linear: _Linearised, chain: dict, x0: np.ndarray) -> bool:
    """Whether the witness's ``initial_chain`` is a run at time 0 into ``x0``: its
    point lies in Init of its raw mode, keeps that mode's invariant (strict rows
    strictly), enables the chain (every guard and the invariants on the way, read
    exactly), and the chain's resets take it to x0."""
    product = analysed_product(linear.system)
    found = [(raw, steps) for m in product.initial for raw, steps in product.initial_chains[m]
             if steps and _mode_name(raw) == chain["from_mode"]
             and _mode_name(m) == chain["to_mode"] and _moves(steps) == chain["moves"]]
    read = _chain_rows(linear, *found[0]) if found else None
    if read is None:
        return False
    jump, H, b, strict = read
    p = np.asarray(chain["from_state"], dtype=float)
    if not _in_init(linear, found[0][0], p):
        return False
    values = H @ p
    if np.any(values[~strict] > b[~strict]) or np.any(values[strict] >= b[strict]):
        return False
    return bool(np.array_equal(jump.M @ p + jump.c, x0))


def _chain_rows(linear: _Linearised, raw, steps):
    """(jump, H, b, strict) of a chain of urgent edges at time 0 from the raw initial
    mode ``raw``: the chain read exactly, and the rows H p <= b that its starting point
    p must keep (``strict`` rows strictly): ``raw``'s invariant, the chain's guards and
    the invariants on the way. None when one cannot be read exactly."""
    try:
        jump = linear.steps_edge(steps, exact=True)
    except _Unsupported:
        return None
    exact = _exact_invariant(linear, raw)
    if exact is None:
        return None
    H = np.vstack([exact[0]] + [np.atleast_2d(a) for a, _b in jump.guard]
                  ).reshape(-1, linear.n)
    b = np.concatenate([exact[1], [b for _a, b in jump.guard]])
    strict = np.concatenate([exact[2], jump.rows_strict()]).astype(bool)
    return jump, H, b, strict


def _in_bounds(linear: _Linearised, xi: np.ndarray) -> bool:
    """Whether w = centre + radius * xi (over each bound's interval hull, as witnesses
    give it) lies in every disturbance's bound."""
    offset = 0
    for dim, bound in linear.disturbances.values():
        hull = bound.interval_hull()
        if not bound.contains(hull.center + hull.radius * xi[offset:offset + dim]):
            return False
        offset += dim
    return True


def _centred(linear: _Linearised) -> bool:
    """Whether the centre of every disturbance bound's interval hull (where a centred
    run holds it) lies in the bound: not so for every polytope."""
    return _in_bounds(linear, np.zeros(sum(dim for dim, _b in linear.disturbances.values())))


def _in_init(linear: _Linearised, mode, x0: np.ndarray) -> bool:
    """Whether x0 lies in a part of Init in the product mode (every component's set
    contains its part of x0)."""
    return any(all(bound.contains(x0[linear.offsets[f"{a.name}.{state}"]:][:bound.dim])
                   for a, condition in zip(linear.system.components, conditions)
                   for state, bound in condition.sets.items())
               for conditions in initial_conditions(linear.system, mode))


def _entered(linear: _Linearised, raw, chain) -> list[Zonotope]:
    """The states in which the initial mode is entered from the initial mode ``raw``
    of the uncollapsed product through ``chain`` (the edges taken at time 0): each
    part of Init in ``raw``, cut by ``raw``'s invariant (a run is there for an
    instant), the chain's guards and the invariants of the transient modes on the way
    (their closures; an atom that is not linear is left out), and mapped by its
    resets."""
    boxes = [to_zonotope(box) for box in _initial_sets(linear, raw)]
    if not chain:
        return boxes
    jump = linear.steps_edge(chain)
    rows = list(jump.guard) + list(jump.exact.guard if jump.exact is not None else ())
    for i, a in enumerate(linear.system.components):
        rows += linear.halfspaces(a.modes[raw[i]].invariant.atoms,
                                  lambda e, i=i: linear.context.qualified(i, e, raw))
    cut = _cuts(boxes, _rows(rows, linear.n))
    return [Zonotope(jump.M @ z.c + jump.c, jump.M @ z.G) for z in cut if z is not None]


class _ChainStart:
    """The states in which a chain of urgent edges (``jump``, read exactly) enters the
    initial mode at time 0 from ``part``, a part of Init in the raw initial mode
    ``raw``, for a witness: its support vectors are images x = M p + c of support
    vectors p of the part that keep ``rows`` (the raw mode's invariant and the chain's
    conditions, H p <= b: an LP over the part's generators, a little inside), an upper
    bound of its support function ignores the rows (only a run's check decides), and
    :meth:`record` names the chain and the point of Init that a start came from (a
    witness's ``initial_chain``)."""

    def __init__(self, part: CartesianProduct, jump: LinearEdge, raw, steps, rows):
        self.part, self.jump, self.rows = part, jump, rows
        self.names = {"from_mode": _mode_name(raw), "to_mode": _mode_name(steps[-1].target),
                      "moves": _moves(steps)}
        self._origins: dict[bytes, np.ndarray] = {}

    def _image(self, p: np.ndarray) -> np.ndarray:
        x = self.jump.M @ p + self.jump.c
        self._origins[x.tobytes()] = p
        return x

    @property
    def center(self) -> np.ndarray:
        return self._image(np.asarray(self.part.center, dtype=float))

    def support_function(self, d) -> float:
        d = np.asarray(d, dtype=float)
        return float(d @ self.jump.c + self.part.support_function(self.jump.M.T @ d))

    def support_vector(self, d) -> np.ndarray:
        d = np.asarray(d, dtype=float)
        direction = self.jump.M.T @ d
        p = np.asarray(self.part.support_vector(direction), dtype=float)
        H, b = self.rows
        zonotope = to_zonotope(self.part)
        if H.size and np.any(H @ p > b) and zonotope is not None:
            c, G = zonotope.c, zonotope.G
            inside = b - H @ c - 1e-9 * np.maximum(1.0, np.abs(b))
            lp = linprog(-(direction @ G), A_ub=H @ G, b_ub=inside,
                         bounds=[(-1, 1)] * G.shape[1], method="highs")
            if lp.status == 0:
                p = c + G @ lp.x
        return self._image(p)

    def record(self, x: np.ndarray) -> dict | None:
        """The ``initial_chain`` of a start x that this set gave (None: not one)."""
        origin = self._origins.get(np.asarray(x, dtype=float).tobytes())
        return None if origin is None else {**self.names, "from_state": origin.tolist()}


def _chain_starts(linear: _Linearised, raw, chain) -> list[_ChainStart]:
    """A :class:`_ChainStart` per part of Init in ``raw``; none when the chain cannot
    be read exactly (a strict guard, an atom that is not linear)."""
    read = _chain_rows(linear, raw, chain)
    if read is None:
        return []
    jump, H, b, _strict = read
    return [_ChainStart(part, jump, raw, chain, (H, b))
            for part in _initial_parts(linear, raw)]


def _moves(steps) -> list[list[str]]:
    """The moves of each step of a chain, as a witness names them."""
    return [[move.text for move in step.moves] for step in steps]


def _initial_parts(linear: _Linearised, mode) -> list[CartesianProduct]:
    """Init in the product mode: one set per part of the union (a combination of the
    components' `initial` declarations, :func:`initial_conditions`), the product of
    the part's sets in the order of the stacked states (a state with no set at 0)."""
    parts = []
    for conditions in initial_conditions(linear.system, mode):
        declared = {f"{a.name}.{state}": bound
                    for a, condition in zip(linear.system.components, conditions)
                    for state, bound in condition.sets.items()}
        names = sorted(linear.states, key=lambda name: linear.offsets[name])
        parts.append(CartesianProduct([declared.get(name, Point(np.zeros(linear.states[name])))
                                       for name in names]))
    return parts


def _initial_sets(linear: _Linearised, mode) -> list[Box]:
    """Init in the product mode as boxes: the interval hull of each part of
    :func:`_initial_parts` (the sets' starts; a witness starts in the part itself)."""
    return [part.interval_hull() for part in _initial_parts(linear, mode)]


@dataclass(frozen=True)
class _Region:
    """The closure {x : H x <= b} of a conjunction of linear constraints, in the
    product modes ``modes`` (None: every mode); ``rows`` holds each row's text."""

    text: str
    H: np.ndarray
    b: np.ndarray
    rows: tuple[str, ...]
    modes: frozenset[str] | None


def _disjuncts(predicate) -> list:
    if isinstance(predicate, Or):
        return [d for p in predicate.operands for d in _disjuncts(p)]
    return [predicate]


def _regions(prop: Property, linear: "_Linearised", by_name: dict,
             whole_modes: bool = False) -> list[_Region] | None:
    """The regions of ``never P`` or ``eventually P``: each disjunct of P is a
    conjunction of linear constraints and mode formulas; with ``whole_modes`` it may be
    a mode formula alone (a region with no rows: the whole of those modes). None when P
    has another shape. ``by_name`` maps a product mode's name to an object with its
    ``parts``."""
    regions = []
    for disjunct in _disjuncts(prop.predicate):
        modal, rows, texts = [], [], []
        for part in conjuncts(disjunct):
            if _is_mode_formula(part):
                modal.append(part)
            elif isinstance(part, LinearConstraint):
                for form, limit, _strict in part.bounds():
                    rows.append((linear.matrix(form)[0], limit))
                    texts.append(part.text)
            else:
                return None
        if not rows and not (whole_modes and modal):
            return None        # a condition on modes only: the product's graph decides it
        modes = None
        if modal:
            modes = frozenset(name for name, m in by_name.items()
                              if all(_holds(p, m.parts, linear.context.index) for p in modal))
        text = " and ".join([_condition_text(p) for p in modal] + list(dict.fromkeys(texts)))
        regions.append(_Region(text, np.array([a for a, _b in rows]).reshape(-1, linear.n),
                               np.array([b for _a, b in rows], dtype=float), tuple(texts),
                               modes))
    return regions


SEPARATION_TOL = 1e-9
"""A set misses a region when a row, or the linear program, separates them by more than
this (relative to max(1, |b|))."""


def _meets(flowpipe, region: _Region, horizon: float, rounding: float):
    """(meetings, closest, programs): per piece of ``flowpipe`` in the region's modes,
    its first set (piece, k) over [0, horizon] that may meet the region; the closest
    approach of the sets before them, (separation, row text or "", piece, k); and how
    many sets needed a linear program.

    A zonotope c + G xi misses {H x <= b} when one row's least value over it,
    h.c - |h G|1, is above b. Otherwise the linear program max t subject to
    H (c + G xi) + t <= b, xi in [-1, 1] (HiGHS) looks for a point inside. When it
    finds none (t < 0), its dual y >= 0 (sum 1) combines the rows into one, y'H x <=
    y'b, that every point of the region keeps; the set misses the region when that
    row's least value over it is above y'b, checked here in numpy as for one row (the
    solver's tolerances never decide it). Its excess is the separation. A separation
    within the rounding allowance of its row (``rounding`` per unit of its 1-norm,
    :meth:`HybridFlowpipe.rounding`) does not count."""
    tol = _slack_of(region.H, region.b, SEPARATION_TOL, rounding)
    meetings, closest, programs = [], None, 0
    for piece in flowpipe.pieces:
        if (region.modes is not None and piece.mode not in region.modes) or not piece.sets:
            continue
        keep = np.flatnonzero(piece.start_low + piece.starts_ends()[0] <= horizon)
        if not keep.size:
            continue
        if not region.b.size:           # the whole mode: its first set is in it
            meetings.append((piece, int(keep[0])))
            continue
        least = -supports(-region.H, [piece.sets[j] for j in keep])    # sets x rows
        gap = least - region.b
        for j, row_gap in zip(keep, gap):
            r = int(np.argmax(row_gap - tol))
            if row_gap[r] > tol[r]:
                found = (float(row_gap[r]), region.rows[r], piece, int(j))
            else:
                programs += 1
                z = piece.sets[j]
                m = z.G.shape[1]
                lp = linprog(np.append(np.zeros(m), -1.0),
                             A_ub=np.hstack([region.H @ z.G, np.ones((region.b.size, 1))]),
                             b_ub=region.b - region.H @ z.c,
                             bounds=[(-1.0, 1.0)] * m + [(None, None)], method="highs")
                separation, least_gap = -np.inf, 0.0
                if lp.status == 0 and -lp.fun < 0:
                    y = np.maximum(-lp.ineqlin.marginals, 0.0)
                    if y.sum() > 0:
                        y = y / y.sum()
                        h, beta = y @ region.H, float(y @ region.b)
                        separation = float(h @ z.c - np.abs(h @ z.G).sum()) - beta
                        least_gap = float(_slack_of(h, np.float64(beta), SEPARATION_TOL,
                                                    rounding))
                if not separation > least_gap:
                    meetings.append((piece, int(j)))
                    break
                found = (separation, "", piece, int(j))
            if closest is None or found[0] < closest[0]:
                closest = found
    return meetings, closest, programs


def check_never(model: Model, prop: Property) -> Result:
    """``never P``: no reachable state in [0, horizon] is in P (SpaceEx's forbidden
    states). P is a disjunction of regions, each a conjunction of linear constraints
    (their closure is used: sound) and mode formulas."""
    start = time.perf_counter()
    shape = ("this analysis handles regions: conjunctions of linear constraints on states "
             "and mode formulas, joined by 'or'")
    prepared = _prepared(model, prop, start, functools.partial(_regions, whole_modes=True))
    if isinstance(prepared, Result):
        return prepared
    linear, analysis, step, regions = prepared
    if regions is None:
        return _result(model, prop, Verdict.UNKNOWN, start, shape)
    def meets(flowpipe) -> list:
        rounding = flowpipe.rounding(linear.n, step, prop.horizon)
        return [_meets(flowpipe, region, prop.horizon, rounding) for region in regions]

    skipped, found = None, None
    if analysis.enclosing:
        found = meets(analysis.probe)
        hit = next(((r, m[0]) for r, (m, _c, _n) in zip(regions, found) if m), None)
        if hit is not None and analysis.zero_inside():
            skipped = hit
    flowpipe, rounds, why = analysis.enclosed() if skipped is None else (None, 0, "")
    guide = flowpipe if flowpipe is not None else analysis.probe
    if found is None or guide is not analysis.probe:
        found = meets(guide)
    report, first_meeting, programs = [], None, 0
    for region, (meetings, closest, n) in zip(regions, found):
        programs += n
        entry = {"region": region.text, "meets": bool(meetings)}
        if meetings:
            piece, k = meetings[0]
            entry.update(mode=piece.mode, time_s=list(piece.window(k)))
            first_meeting = first_meeting or (region, meetings)
        elif closest is not None:
            separation, row, piece, k = closest
            entry.update(separation=separation, by=row or "all rows at once (LP)",
                         mode=piece.mode, time_s=list(piece.window(k)))
        report.append(entry)
    sound = flowpipe is not None and flowpipe.complete
    if sound and first_meeting is None:
        how = (f" (nonlinear terms enclosed, {rounds} assume-guarantee rounds)"
               if rounds else "")
        apart = [e for e in report if "separation" in e]
        certificate = _certificate(flowpipe, step, rounds, report, key="regions")
        certificate["linear_programs"] = programs
        if not apart:
            return _result(model, prop, Verdict.PROVED, start, f"no reachable set up to "
                           f"{prop.horizon:g} s is in a mode where it applies{how}", None,
                           certificate)
        near = min(apart, key=lambda e: e["separation"])
        return _result(model, prop, Verdict.PROVED, start, f"no reachable set up to "
                       f"{prop.horizon:g} s meets it{how}; the closest set is "
                       f"{near['separation']:.4g} from {near['region']} (by "
                       f"{near['by']}), in {near['mode']} at t in "
                       f"[{near['time_s'][0]:.4g}, {near['time_s'][1]:.4g}] s",
                       near["separation"], certificate)
    if first_meeting is not None:
        region, meetings = first_meeting
        piece, k = meetings[0]
        if region.b.size:
            gap = -supports(-region.H, [piece.sets[k]])[0] - region.b
            p = int(np.argmax(gap))           # the row closest to keeping the set out
            others = np.arange(region.b.size) != p
            row = Row(region.text, -region.H[p], -float(region.b[p]), region.modes,
                      (region.H[others], region.b[others]) if others.any() else None)
        else:                                 # a whole mode: 0.x >= -1 holds in it
            row = Row(region.text, np.zeros(linear.n), -1.0, region.modes)
        row = replace(row, waived=tuple((row_key(-r.H[0], -r.b[0]), r.modes)
                                        for r in regions if r.b.size == 1))
        witness = find_region_witness(meetings, analysis.by_name, analysis.starts,
                                      row, prop.horizon, _layout(linear))
        if witness is not None and not _admissible(
                linear, analysis.by_name[witness["run"][0]["mode"]].parts, witness):
            witness = None
        if witness is not None:
            return _result(model, prop, Verdict.VIOLATED, start,
                           f"{region.text} is reached at t = {witness['time_s']:.4g} s in "
                           f"{witness['mode']}: {_replayed(prop)}", witness=witness)
    if skipped is not None:
        region, (piece, k) = skipped
        return _result(model, prop, Verdict.UNKNOWN, start,
                       f"the sets with every sine and cosine at zero (round 0) already "
                       f"meet {region.text} in "
                       f"{piece.mode}, {_span_text(piece, k)} after entering it, "
                       "and every argument of a sine or cosine ranges "
                       "over its value at zero states, so the enclosure's rounds were not "
                       "run; no simulated witness was found")
    if flowpipe is None:
        return _result(model, prop, Verdict.UNKNOWN, start,
                       f"the enclosure of the nonlinear terms did not close in {rounds} "
                       f"assume-guarantee rounds: {why}; no simulated witness was found")
    certificate = _certificate(flowpipe, step, rounds, report, key="regions")
    if not flowpipe.complete:
        return _result(model, prop, Verdict.UNKNOWN, start, f"incomplete: {flowpipe.reason}",
                       None, certificate)
    region, ((piece, k), *_others) = first_meeting
    rounding = flowpipe.rounding(linear.n, step, prop.horizon)
    blurred = (f" (or comes within the allowance for the floating-point rounding of the "
               f"sets, {rounding:.3g} per unit of a row's 1-norm: {_rounding_text(flowpipe)})"
               if rounding > SEPARATION_TOL else "")
    return _result(model, prop, Verdict.UNKNOWN, start, f"a reachable set meets "
                   f"{region.text}{blurred} in {piece.mode}, {_span_text(piece, k)} after "
                   "entering it; a smaller step may "
                   "help; no simulated witness was found", None, certificate)


def check_eventually(model: Model, prop: Property) -> Result:
    """``eventually P within T``: every run reaches P by T s (UPPAAL's A<> P with a
    time bound; a run that no edge or flow can extend, a time-lock, ends without P).
    P is one region or several joined by ``or``, each a conjunction of linear
    constraints on states and mode formulas (a mode formula alone: the whole mode).
    Proved when P holds on all of Init, or from the reachable sets (:func:`_liveness`);
    violated by a simulated run that avoids P up to T or is time-locked before
    (:func:`hhv.check.witness.avoiding_run`); otherwise unknown (docs/reachability.md
    4.4)."""
    start = time.perf_counter()
    T = prop.within
    try:
        linear = _Linearised(model, prop)
        product = analysed_product(linear.system)
        _check_runs(product)
        regions = _regions(prop, linear, {_mode_name(m): _Parts(m) for m in product.modes},
                           whole_modes=True)
    except _Unsupported as reason:
        return _result(model, prop, Verdict.UNKNOWN, start, _why(reason),
                       method=LIVENESS)
    if regions is None:
        return _result(model, prop, Verdict.UNKNOWN, start, "this analysis handles a goal "
                       "that is one region or several joined by or, each a conjunction of "
                       "linear constraints on states and mode formulas", method=LIVENESS)

    def goal(name: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """The rows (H, b) of each region of P in the mode (no rows: all of it)."""
        return [(r.H, r.b) for r in regions if r.modes is None or name in r.modes]

    def starts_inside(m) -> bool:
        return all(not jumps and all(any(_strictly_inside(H, b, box)
                                         for H, b in goal(_mode_name(m)))
                                     for box in _initial_sets(linear, raw))
                   for raw, jumps in product.initial_chains[m])

    outside = [m for m in product.initial if not starts_inside(m)]
    if not outside:
        return _result(model, prop, Verdict.PROVED, start, "it holds at time 0 in every "
                       "initial mode, on the whole initial set", method=LIVENESS)
    cache: dict = {}

    def mode_of(mode, xi=None) -> PathMode:
        key = (mode, None if xi is None else xi.tobytes())
        if key not in cache:
            cache[key] = _path_mode(linear, mode, xi)
        return cache[key]

    by_name = {_mode_name(m): m for m in product.modes}

    def edges_for(xi):
        def edges(name: str):
            out, exact = [], True
            for e in product.edges:
                if e.source != by_name[name]:
                    continue
                try:
                    edge = linear.edge(e, exact=True)
                    target = mode_of(e.target, xi)
                except _Unsupported:
                    exact = False
                    continue
                if _changes(linear, edge, e.source, e.target):
                    out.append((edge, target, _needs_environment(linear, e)))
            return exact, out
        return edges

    for mode in outside if _centred(linear) else ():
        run = None
        away = [h for H, _b in goal(_mode_name(mode)) for h in H]  # h.x up: away from it
        points = _start_points(linear, product, mode, away)
        for xi in _holding(linear, mode, goal):
            for point in points:
                try:
                    run = avoiding_run(mode_of(mode, xi), point[0], edges_for(xi), goal, T)
                except _Unsupported:
                    run = None
                if run is not None:
                    break
            if run is not None:
                break
        if run is None:
            continue
        x0, chain, how = point
        last, when = run["entries"][-1][0], run["end_s"]
        ends = (f"stays out of it up to t = {T:g} s, in {last}" if run["ends"] == "horizon"
                else f"is time-locked at t = {when:.4g} s in {last} (an invariant row "
                "reaches its bound and no edge can be taken"
                + (" unless the environment sends an input, which it may never do"
                   if run["waiting"] else "") + "): a run that ends without it")
        witness = _centred_run(linear, x0, run["entries"], when,
                               "where an invariant row reaches its bound", xi)
        witness["ends"] = run["ends"]
        if chain is not None:
            witness["initial_chain"] = chain
        held = ("every disturbance at the centre of its bound" if xi is None else
                "the disturbance held where it pushes a row of the goal away hardest")
        return _result(model, prop, Verdict.VIOLATED, start, f"a run {ends}: simulated from "
                       f"{how} with {held}, an edge taken only where an invariant ends a "
                       "mode", witness=witness, method=LIVENESS)
    try:
        why = _liveness(model, prop, linear, product, regions, mode_of)
    except _Unsupported as reason:
        why = _why(reason)
    if why is None:
        return _result(model, prop, Verdict.PROVED, start, f"every run enters it by t = {T:g} "
                       "s: the reachable sets leave every mode outside it by then, each "
                       "visit ended by a clock row of its invariant where an edge is enabled "
                       "from every state, and no set reaches another invariant bound (no "
                       "run is time-locked)", method=LIVENESS_PROOF)
    return _result(model, prop, Verdict.UNKNOWN, start, "no run that avoids it up to "
                   f"t = {T:g} s was found (from the centre of the initial set and of every "
                   "disturbance, taking an edge only where an invariant ends a mode), and "
                   f"the reachable sets do not prove it: {why}", method=LIVENESS)


def _liveness(model: Model, prop: Property, linear: _Linearised, product, regions: list,
              mode_of) -> str | None:
    """None when the reachable sets up to T = ``prop.within`` show that every run enters
    one of the ``regions`` by T, else why not. A visit reaches the goal at its first set
    that lies wholly inside a region of its mode; its sets before that must keep every
    row of its invariant strictly inside (below), and the window of that set must end by
    T. Every visit that does not reach it must
    * be over by T: the window of its last set ends by T;
    * be ended by a clock row of its invariant (a row whose value moves at a fixed rate,
      the same for every state of the visit; :class:`hhv.reach.hybrid.Piece` ``end``)
      before the horizon, and at that instant some edge that needs no external event must
      be enabled from every state of the time-point set (its guard and the target's
      invariant after the reset hold on the whole set);
    * keep every other row of its invariant (all of them, the rows of `always`
      properties included) strictly inside its bound on every set.
    A run that never enters the goal would then be in a set of a visit outside it at
    every instant up to T; it cannot be time-locked (no set reaches a bound where no edge
    is enabled, and where a clock ends the visit one is), nor be outside the goal after
    T, nor take more than the jumps of a complete search."""
    T = prop.within
    analysis = _reach(model, linear, T, prop.step or T / 1000, prop.linearised)
    flowpipe, _rounds, why = analysis.enclosed()
    if flowpipe is None:
        return f"the enclosure of the nonlinear terms did not close ({why})"
    if not flowpipe.complete:
        return flowpipe.reason
    by_name = {_mode_name(m): m for m in product.modes}
    rounding = flowpipe.rounding(linear.n, prop.step or T / 1000, T)
    for piece in flowpipe.pieces:
        if not piece.sets:
            continue
        inside = [k for k, region in enumerate(piece.sets)
                  if any(_strictly_inside(r.H, r.b, region, rounding) for r in regions
                         if r.modes is None or piece.mode in r.modes)]
        reached = inside[0] if inside else None
        sets = piece.sets if reached is None else piece.sets[:reached]
        # a run that enters the visit last is in the goal from the start of set reached on
        last = (piece.window(len(piece.sets) - 1)[1] if reached is None
                else piece.start_high + piece.span(reached)[0])
        if last > T * (1 + 1e-9):
            return (f"runs may be in {piece.mode} until t = {last:.4g} s"
                    + (" before its sets lie in the goal" if reached is not None else ""))
        if reached is not None:
            bad = _time_lock_row(linear, by_name[piece.mode], mode_of, sets, None, rounding)
            if bad:
                return bad
            continue
        if piece.end is None:
            return (f"no clock row of its invariant ends the visit to {piece.mode} that "
                    f"starts at t = {piece.start_low:.4g} s, before t = {T:g} s")
        mode = by_name[piece.mode]
        bad = _time_lock_row(linear, mode, mode_of, piece.sets, piece.end, rounding)
        if bad:
            return bad
        if not any(_enabled_everywhere(_exact_edge(linear, e), mode_of(e.target),
                                       piece.end, linear.flow(mode)[:2], rounding)
                   for e in product.edges
                   if e.source == mode and not _needs_environment(linear, e)):
            return (f"where a clock ends the visit to {piece.mode}, no edge that the "
                    "system takes by itself is enabled from every state")
    return None


def _exact_edge(linear: _Linearised, edge: ProductEdge) -> LinearEdge | None:
    """``linear.edge(edge, exact=True)``, or None when it cannot be read exactly."""
    try:
        return linear.edge(edge, exact=True)
    except _Unsupported:
        return None


def _needs_environment(linear: _Linearised, edge: ProductEdge) -> bool:
    """The product edge waits for the environment: a move of its first step is
    triggered by, or reads, an input that no component drives (which may never come),
    or the invariant of a mode it enters (on the way or at its end) needs such an
    input at some value. The later steps of a chain are urgent, so their own triggers
    and conditions read driven inputs only."""
    context = linear.context
    steps = edge.chain or (edge,)
    if any(not context.is_internal(context.index[m.component], c.port)
           for m in steps[0].moves for c in m.edge.conditions):
        return True
    return any(not context.is_internal(i, c.port)
               for step in steps for i, a in enumerate(linear.system.components)
               for c in a.modes[step.target[i]].invariant.discrete)


def _time_lock_row(linear: _Linearised, mode, mode_of, sets: list[Zonotope],
                   end: Zonotope | None, rounding: float = 0.0) -> str | None:
    """Why a run may be time-locked in ``sets`` of a visit to the product mode: a set
    reaches the bound of a row of its invariant (all rows, the `always` requirements
    included). With ``end``, the time-point set where a clock ends the visit, the closed
    clock rows are exempt (their value moves at a fixed rate, the same for every state
    of the visit, one value on ``end``): they are met only there."""
    if not sets:
        return None
    rows = mode_of(mode)
    A, U, enclosure = linear.flow(mode)
    moved = np.zeros(linear.n, dtype=bool)    # rows with sines and cosines in them
    for offset, polynomial in (enclosure.polynomials.items() if enclosure else ()):
        moved[offset:offset + polynomial.shape[0]] = True
    tops = supports(rows.H, sets).max(axis=0)
    for h, b, strict, top in zip(rows.H, rows.b, rows.strict, tops):
        clock = end is not None and not strict and not np.any(h @ A) \
            and not np.any(h @ U.G) and not np.any(h[moved]) and not np.any(h @ end.G)
        if not clock and top >= b - float(_slack_of(h, np.float64(b), 1e-9, rounding)):
            return (f"a set of {_mode_name(mode)} reaches the bound of an invariant row "
                    "there (a run may be time-locked)")
    return None


@dataclass(frozen=True)
class _Parts:
    """A product mode's component modes, for :func:`_regions`."""

    parts: tuple


def _strictly_inside(H: np.ndarray, b: np.ndarray, region, rounding: float = 0.0) -> bool:
    """Every row of H x <= b holds strictly on the whole region (no rows: always): a goal
    region is the closure of its constraints, and strictly inside it every strict
    constraint holds too. ``rounding``: the sets' allowance per unit of a row's 1-norm
    (:meth:`HybridFlowpipe.rounding`)."""
    if not H.shape[0]:
        return True
    tops = supports(H, [to_zonotope(region) or region])[0]
    return bool(np.all(tops < b - _slack_of(H, b, 1e-9, rounding)))


def _slack_of(H: np.ndarray, b: np.ndarray, relative: float, rounding: float) -> np.ndarray:
    """Each row's slack: ``relative`` times max(1, |b|), or the rounding allowance of
    the sets (``rounding`` times the row's 1-norm) if larger."""
    return np.maximum(relative * np.maximum(1.0, np.abs(b)), rounding * np.abs(H).sum(axis=-1))


def _enabled_everywhere(edge: LinearEdge | None, target: PathMode, region: Zonotope,
                        flow: tuple[np.ndarray, Zonotope], rounding: float) -> bool:
    """The edge's guard holds on the whole region, and the target's invariant, on its
    image by the reset (strict rows of both strictly). False for None (an edge that
    cannot be read exactly). The region is the time-point set where a clock ends a
    visit (``flow``: the mode's A and input set): a guard row that moves with the clock
    (a.A = 0, no input, flat on the region, a rate) is met there at its bound, and may
    pass it by ROUNDING (relative). Every other row must hold beyond the sets' rounding
    allowance (``rounding`` per unit of its 1-norm): an audit of 2026-12-22 proved
    `eventually` where x = 1 - 5e-13 met a guard x >= 1 within the relative slack."""
    if edge is None:
        return False
    A, U = flow
    for (h, b), strict in zip(edge.guard, edge.rows_strict()):
        top = supports(h[None, :], [region])[0, 0]
        clock = (not np.any(h @ A) and not np.any(h @ U.G) and float(h @ U.c) != 0
                 and not np.any(h @ region.G))
        if clock and not strict:
            holds = top <= b + ROUNDING * max(1.0, abs(b))
        else:
            tight = float(_slack_of(h, np.float64(b), 0.0, rounding))
            holds = top < b - tight if strict else top <= b - tight
        if not holds:
            return False
    image = region.linear_map(edge.M)
    image = Zonotope(image.c + edge.c, image.G)
    if not target.H.size:
        return True
    tops = supports(target.H, [image])[0]
    tight = _slack_of(target.H, target.b, 0.0, rounding)
    return bool(np.all(np.where(target.strict, tops < target.b - tight,
                                tops <= target.b - tight)))


ANALYSES = {PropertyKind.ALWAYS: check_always, PropertyKind.NEVER: check_never,
            PropertyKind.EVENTUALLY: check_eventually}
