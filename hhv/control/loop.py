"""The closed loop of one component in one mode, as a linear system x' = A x + c + E w.

The flows of the mode are read from the automaton with the signal inputs held
at given constant values. Only the states that matter are kept: those the
property reads and, recursively, those their flows read. If one of their flows
is nonlinear (the rotation Omega(Theta) in pc), the loop is linearised only when
asked (``linearised``): the Jacobian at the mode's equilibrium for w = 0, by
complex-step differentiation (exact to rounding for analytic flows), a named
approximation that the verdict reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhv.model.automaton import HybridAutomaton
from hhv.model.expr import Apply, Const, Expr, Var, VarKind, affine_form, children, evaluate
from hhv.model.expr import substitute, variables
from hhv.sets import ConvexSet


class LoopError(ValueError):
    """The mode's closed loop cannot be put in the form the analysis needs."""


@dataclass(frozen=True, eq=False)
class Loop:
    """x' = A x + c + E w over ``states`` (names and dimensions, stacked in that order).

    ``disturbances`` are (name, dimension, bound set) stacked in w. ``linearised_at``
    is the equilibrium of the Jacobian linearisation, None when the flows are affine.
    """

    component: str
    mode: str
    states: tuple[tuple[str, int], ...]
    A: np.ndarray
    c: np.ndarray
    E: np.ndarray
    disturbances: tuple[tuple[str, int, ConvexSet], ...]
    linearised_at: np.ndarray | None

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def matrix(self, form) -> np.ndarray:
        """An affine form's coefficients as a matrix over the loop's state."""
        try:
            return form.matrix(dict(self.states))
        except KeyError as missing:
            raise LoopError(f"{missing} is not a state of the loop") from None


def mode_loop(automaton: HybridAutomaton, mode: str, given: dict[str, np.ndarray],
              needed: set[str], linearise: bool = False) -> Loop:
    """The loop of ``automaton`` in ``mode`` over the states ``needed`` and those their
    flows read; signal inputs take the values ``given``."""
    flows = {name: flow.rhs for name, flow in automaton.modes[mode].flows.items()}
    inputs = {p.name: p for p in automaton.signal_inputs}

    def fix(var: Var) -> Expr | None:
        if var.kind is VarKind.INPUT:
            if var.name not in given:
                raise LoopError(f"the flow reads input '{var.name}'; give it a value with "
                                f"'given {{ {var.name} = ...; }}'")
            return Const((inputs[var.name].dim, 1), None, given[var.name])
        return None

    kept: list[str] = []
    queue = [s.name for s in automaton.states if s.name in needed]
    while queue:
        name = queue.pop(0)
        if name in kept:
            continue
        kept.append(name)
        flows[name] = substitute(flows[name], fix)
        queue.extend(v for v in variables(flows[name])
                     if v in {s.name for s in automaton.states} and v not in kept)
    order = [s for s in automaton.states if s.name in kept]
    states = tuple((f"{automaton.name}.{s.name}", s.dim) for s in order)
    disturbances = tuple((f"{automaton.name}.{d.name}", d.dim, d.bound)
                         for d in automaton.disturbances)
    n = sum(s.dim for s in order)
    q = sum(d.dim for d in automaton.disturbances)
    forms = {s.name: affine_form(flows[s.name]) for s in order}
    nonlinear = [name for name, form in forms.items() if form is None]
    if nonlinear and not linearise:
        raise LoopError(f"the flow of '{nonlinear[0]}' in mode '{mode}' is nonlinear; add "
                        "'linearised' to use its Jacobian linearisation at the equilibrium "
                        "(an approximation)")
    if not nonlinear:
        A = np.zeros((n, n))
        c = np.zeros(n)
        E = np.zeros((n, q))
        start = 0
        for s in order:
            form = forms[s.name]
            for name, coefficient in form.coefficients.items():
                block = _block(order, automaton, name, coefficient.shape[1])
                if block[0] == "state":
                    A[start:start + s.dim, block[1]:block[1] + coefficient.shape[1]] += coefficient
                else:
                    E[start:start + s.dim, block[1]:block[1] + coefficient.shape[1]] += coefficient
            c[start:start + s.dim] = form.constant[:, 0]
            start += s.dim
        return Loop(automaton.name, mode, states, A, c, E, disturbances, None)
    return _linearised(automaton, mode, order, flows, states, disturbances, n, q)


def _block(order, automaton: HybridAutomaton, name: str, dim: int) -> tuple[str, int]:
    start = 0
    for s in order:
        if s.name == name:
            return "state", start
        start += s.dim
    start = 0
    for d in automaton.disturbances:
        if d.name == name:
            return "disturbance", start
        start += d.dim
    raise LoopError(f"the flow reads '{name}', which is not part of the loop")


def _linearised(automaton, mode, order, flows, states, disturbances, n, q) -> Loop:
    for s in order:
        if _uses_abs(flows[s.name]):
            raise LoopError(f"the flow of '{s.name}' uses abs(), which the complex-step "
                            "linearisation cannot differentiate")

    def field(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        values, start = {}, 0
        for s in order:
            values[s.name] = x[start:start + s.dim]
            start += s.dim
        start = 0
        for d in automaton.disturbances:
            values[d.name] = w[start:start + d.dim]
            start += d.dim
        memo: dict = {}         # the flows share sub-expressions (Omega)
        return np.concatenate([evaluate(flows[s.name], values, memo).reshape(-1)
                               for s in order])

    def jacobian(x: np.ndarray, w: np.ndarray, wrt_state: bool) -> np.ndarray:
        h = 1e-30
        size = n if wrt_state else q
        columns = []
        for k in range(size):
            step = np.zeros(size, dtype=complex)
            step[k] = 1j * h
            value = field(x + step, w) if wrt_state else field(x.astype(complex), w + step)
            columns.append(value.imag / h)
        return np.array(columns).T.reshape(n, size)

    x = np.zeros(n)
    w0 = np.zeros(q)
    for _ in range(50):  # Newton's method for f(x, 0) = 0, from x = 0
        value = field(x, w0).real
        if np.max(np.abs(value), initial=0.0) < 1e-12:
            break
        J = jacobian(x, w0, True)
        try:
            x = x - np.linalg.solve(J, value)
        except np.linalg.LinAlgError:
            raise LoopError(f"mode '{mode}' has no isolated equilibrium to linearise at") \
                from None
    else:
        raise LoopError(f"Newton's method found no equilibrium of mode '{mode}'")
    A = jacobian(x, w0, True)
    E = jacobian(x, w0, False) if q else np.zeros((n, 0))
    c = -A @ x  # the linear model A (x - x_e) + E w
    return Loop(automaton.name, mode, states, A, c, E, disturbances, x)


def _uses_abs(expr: Expr) -> bool:
    stack = [expr]
    while stack:
        node = stack.pop()
        if isinstance(node, Apply) and node.function == "abs":
            return True
        stack.extend(children(node))
    return False
