"""``always P`` by hybrid reachability, for systems whose product is linear.

The collapsed product (hhv.compose) gives the modes and the edges (chains of
product edges at one instant). When every mode's composed flow is affine in the
states and the disturbances, and no signal input is left open, the product is a
linear hybrid automaton for :func:`hhv.reach.hybrid.reach_hybrid`:

* the flow of a mode is x' = A x + c + E w, with u = c + E w over the interval
  hull of the disturbance bounds;
* invariants and guards become half-spaces (strict inequalities by their
  closure); atoms that are not affine after substitution are left out, which
  only enlarges the sets;
* a chain's resets are composed, and the guards of its later steps are pulled
  back through the resets before them.

``always P`` is proved when every linear constraint of P (a conjunction) holds on
every reachable set up to the property's horizon, and the search was complete
(no jump bound cut it short). Anything else is unknown, with the reason; this
analysis produces no violation yet (a simulation witness is future work).
"""

from __future__ import annotations

import time

import numpy as np

from hhv.check.verdict import Result, Verdict
from hhv.compose.product import ProductEdge, _Context, compose, composed_flows
from hhv.model.automaton import LinearConstraint
from hhv.model.expr import Var, VarKind, affine_form
from hhv.model.property import Property, PropertyKind, conjuncts
from hhv.model.system import Model
from hhv.reach.hybrid import LinearEdge, LinearMode, reach_hybrid
from hhv.sets import Box, to_zonotope

METHOD = "hybrid reachability (zonotopes)"


class _Unsupported(Exception):
    """The system is outside what this analysis handles; the message says why."""


def _result(model, prop, verdict, start, message, margin=None, certificate=None) -> Result:
    return Result(str(model.root), prop.system, prop.name, verdict, METHOD,
                  time.perf_counter() - start, message, margin, None, (), certificate)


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
        self.disturbances = disturbances
        self.offsets, total = {}, 0
        for name, dim in states.items():
            self.offsets[name] = total
            total += dim
        self.n = total

    def matrix(self, form) -> np.ndarray:
        """An affine form's coefficients as a matrix over the stacked states."""
        try:
            return form.matrix(self.states)
        except KeyError as missing:
            raise _Unsupported(f"{missing} is not a state") from None

    def flow(self, mode) -> tuple[np.ndarray, Box]:
        A = np.zeros((self.n, self.n))
        low, high = np.zeros(self.n), np.zeros(self.n)
        for name, rhs in composed_flows(self.system, mode).items():
            form = affine_form(rhs)
            if form is None:
                raise _Unsupported(f"the flow of {name} in ({', '.join(mode)}) is nonlinear")
            start = self.offsets[name]
            rows = slice(start, start + form.rows)
            for variable, value in form.coefficients.items():
                if variable in self.offsets:
                    o = self.offsets[variable]
                    A[rows, o:o + value.shape[1]] += value
                else:  # a disturbance: its effect over the bound's interval hull
                    dim, bound = self.disturbances[variable]
                    hull = bound.interval_hull()
                    effect = Box(hull.low, hull.high).linear_map(value).interval_hull()
                    low[rows] += effect.low
                    high[rows] += effect.high
            low[rows] += form.constant[:, 0]
            high[rows] += form.constant[:, 0]
        return A, Box(low, high)

    def halfspaces(self, atoms, read) -> list[tuple[np.ndarray, float]]:
        """Half-spaces of the affine atoms, each expression mapped by ``read``."""
        found = []
        for atom in atoms:
            if not isinstance(atom, LinearConstraint):
                continue
            left, right = affine_form(read(atom.lhs)), affine_form(read(atom.rhs))
            if left is None or right is None:
                continue  # not decided: leaving it out only enlarges the set
            form = left.plus(right.scaled(-np.ones((1, 1))))
            if any(v not in self.offsets for v in form.coefficients):
                continue
            a = self.matrix(form)[0]
            c = float(form.constant[0, 0])
            if atom.op in ("<", "<=", "=="):
                found.append((a, -c))
            if atom.op in (">", ">=", "=="):
                found.append((-a, c))
        return found

    def edge(self, edge: ProductEdge) -> LinearEdge:
        """The chain of ``edge`` as one guarded affine jump."""
        M, offset = np.eye(self.n), np.zeros(self.n)
        guard: list[tuple[np.ndarray, float]] = []
        for step in edge.chain or (edge,):
            for move in step.moves:
                i = self.context.index[move.component]
                for a, b in self.halfspaces(move.edge.guard.atoms,
                                            lambda e, i=i, m=step.source:
                                            self.context.qualified(i, e, m)):
                    guard.append((a @ M, b - a @ offset))  # pulled back through the resets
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
        return LinearEdge(_mode_name(edge.source), _mode_name(edge.target), tuple(guard), M,
                          offset)


def _mode_name(mode) -> str:
    return "(" + ", ".join(mode) + ")"


def check_always(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    atoms = conjuncts(prop.predicate)
    if not all(isinstance(a, LinearConstraint) for a in atoms):
        return _result(model, prop, Verdict.UNKNOWN, start, "this analysis handles a "
                       "conjunction of linear constraints on states")
    if prop.horizon is None:
        return _result(model, prop, Verdict.UNKNOWN, start, "give the property a horizon "
                       "(with { horizon = ...; }): the reachability analysis is bounded")
    try:
        linear = _Linearised(model, prop)
        product = compose(linear.system, explain=False)
        modes, edges = [], []
        for mode in product.modes:
            A, U = linear.flow(mode)
            invariant = []
            for i, a in enumerate(linear.system.components):
                invariant += linear.halfspaces(
                    a.modes[mode[i]].invariant.atoms,
                    lambda e, i=i, m=mode: linear.context.qualified(i, e, m))
            modes.append(LinearMode(_mode_name(mode), A, U, tuple(invariant)))
        edges = [linear.edge(e) for e in product.edges]
        initial = []
        for mode in product.initial:
            raw, chain = product.initial_chains[mode]
            if chain:
                raise _Unsupported("the system starts with a chain of instantaneous edges")
            initial.append((_mode_name(mode), _initial_set(linear, raw)))
        rows = [(atom, linear.matrix(form)[0], limit)
                for atom in atoms for form, limit, _strict in atom.bounds()]
    except _Unsupported as reason:
        return _result(model, prop, Verdict.UNKNOWN, start, f"not supported here: {reason}")
    step = prop.step or prop.horizon / 1000
    flowpipe = reach_hybrid(modes, edges, initial, prop.horizon, step)
    report, worst = [], None
    for atom, a, limit in rows:
        bound = flowpipe.bound(a, 0.0, prop.horizon)
        margin = limit - bound
        report.append({"constraint": atom.text, "bound": bound, "limit": limit,
                       "margin": margin})
        if worst is None or margin < worst[1]:
            worst = (atom.text, margin)
    certificate = {"pieces": len(flowpipe.pieces), "step_s": step,
                   "modes_reached": sorted(flowpipe.modes_reached()),
                   "constraints": report, "complete": flowpipe.complete}
    if not flowpipe.complete:
        return _result(model, prop, Verdict.UNKNOWN, start, f"incomplete: {flowpipe.reason}",
                       None, certificate)
    if all(e["margin"] > 1e-9 * max(1.0, abs(e["limit"])) for e in report):
        return _result(model, prop, Verdict.PROVED, start, f"every reachable set up to "
                       f"{prop.horizon:g} s satisfies it; the smallest margin is "
                       f"{worst[1]:.4g} ({worst[0]})", worst[1], certificate)
    return _result(model, prop, Verdict.UNKNOWN, start, f"{worst[0]}: the reachable sets "
                   f"reach {worst[1] * -1:+.4g} beyond the limit; a smaller step may help, "
                   "and a violation needs a simulated witness (not built yet)", None,
                   certificate)


def _initial_set(linear: _Linearised, mode) -> Box:
    low, high = np.zeros(linear.n), np.zeros(linear.n)
    for i, a in enumerate(linear.system.components):
        condition = next(c for c in a.init if c.mode == mode[i])
        for state, bound in condition.sets.items():
            o = linear.offsets[f"{a.name}.{state}"]
            hull = (to_zonotope(bound) or bound).interval_hull()
            low[o:o + hull.dim], high[o:o + hull.dim] = hull.low, hull.high
    return Box(low, high)


ANALYSES = {PropertyKind.ALWAYS: check_always}
