"""The input/output hybrid automaton of the paper (Section 3.2.3):

    H = (V, X, U, Y, f, Init, Inv, E, Guard, Reset, h)

=========  ======================================================
paper      here
=========  ======================================================
V          :attr:`HybridAutomaton.modes` (names of :class:`Mode`)
X          :attr:`HybridAutomaton.states` (:class:`StateVector`)
U          :attr:`HybridAutomaton.event_inputs` (U_D, :class:`EventPort`),
           :attr:`HybridAutomaton.signal_inputs` (U_C, :class:`SignalPort`),
           :attr:`HybridAutomaton.disturbances` (:class:`Disturbance`)
Y          :attr:`HybridAutomaton.event_outputs`, :attr:`HybridAutomaton.signal_outputs`
f          :attr:`Mode.flows` (one :class:`Flow` per state vector)
Init       :attr:`HybridAutomaton.init` (:class:`InitialCondition`)
Inv        :attr:`Mode.invariant` (:class:`Conjunction`)
E          :attr:`HybridAutomaton.edges` (:class:`Edge`)
Guard      :attr:`Edge.guard` and :attr:`Edge.trigger`
Reset      :attr:`Edge.reset` (identity for states it omits)
h          :attr:`Mode.event_outputs`, :attr:`Mode.signal_outputs`
=========  ======================================================

Discrete ports carry one value of a finite set at each instant (the paper's
commands such as cmd_P are levels, held while the sending mode is active); a
mode that sets no value on a discrete output sends none there.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

import numpy as np

from hhv.lang.ast import Span
from hhv.model.expr import AffineForm, Expr, affine_form
from hhv.model.units import Unit
from hhv.sets import ConvexSet


@dataclass(frozen=True)
class StateVector:
    """A named continuous state vector, part of X, with named components."""

    name: str
    components: tuple[str, ...]
    units: tuple[Unit | None, ...]
    span: Span

    @property
    def dim(self) -> int:
        return len(self.components)


@dataclass(frozen=True)
class SignalPort:
    """A continuous input (U_C) or output (Y_C) vector signal."""

    name: str
    components: tuple[str, ...]
    units: tuple[Unit | None, ...]
    span: Span

    @property
    def dim(self) -> int:
        return len(self.components)


@dataclass(frozen=True, eq=False)
class Disturbance:
    """A disturbance input w(t), any measurable signal with values in ``bound``."""

    name: str
    components: tuple[str, ...]
    units: tuple[Unit | None, ...]
    bound: ConvexSet
    span: Span

    @property
    def dim(self) -> int:
        return len(self.components)


@dataclass(frozen=True)
class EventPort:
    """A discrete input (U_D) or output (Y_D) port and its finite value set.

    ``is_mode`` marks an output whose value is the current mode (Y_D = V).
    """

    name: str
    values: tuple[str, ...]
    span: Span
    is_mode: bool = False


@dataclass(frozen=True, eq=False)
class LinearConstraint:
    """``lhs op rhs`` with scalar affine sides; ``op`` in <, <=, ==, >=, >."""

    lhs: Expr
    op: str
    rhs: Expr
    text: str
    span: Span

    def affine(self) -> AffineForm:
        """``lhs - rhs`` as an affine form (always affine after elaboration)."""
        left, right = affine_form(self.lhs), affine_form(self.rhs)
        return left.plus(right.scaled(-np.ones((1, 1))))

    def bounds(self) -> list[tuple[AffineForm, float, bool]]:
        """The constraint as upper bounds ``f <= b`` (``f < b`` when strict) on affine
        forms f with no constant: one for <, <=, >, >=, two for ==."""
        form = self.affine()
        linear = AffineForm(form.coefficients, np.zeros_like(form.constant))
        negated = linear.scaled(-np.ones((1, 1)))
        c = float(form.constant[0, 0])
        if self.op in ("<", "<="):
            return [(linear, -c, self.op == "<")]
        if self.op in (">", ">="):
            return [(negated, c, self.op == ">")]
        return [(linear, -c, False), (negated, c, False)]


@dataclass(frozen=True, eq=False)
class SetMembership:
    """``operand in set`` for a vector expression and a constant set."""

    operand: Expr
    set: ConvexSet
    text: str
    span: Span


@dataclass(frozen=True)
class DiscreteCondition:
    """The discrete port ``port`` holds one of ``values``."""

    port: str
    values: frozenset[str]
    text: str
    span: Span


Atom = LinearConstraint | SetMembership | DiscreteCondition


@dataclass(frozen=True)
class Conjunction:
    """A conjunction of atoms; the empty conjunction is ``true``."""

    atoms: tuple[Atom, ...] = ()

    @property
    def text(self) -> str:
        """The source text of the atoms (``abs(e) < c`` gives two atoms, shown once)."""
        texts = list(dict.fromkeys(a.text for a in self.atoms))
        return " and ".join(texts) if texts else "true"

    # cached: the product reads them for every product mode (frozen: computed once)
    @functools.cached_property
    def continuous(self) -> tuple[LinearConstraint | SetMembership, ...]:
        return tuple(a for a in self.atoms if not isinstance(a, DiscreteCondition))

    @functools.cached_property
    def discrete(self) -> tuple[DiscreteCondition, ...]:
        return tuple(a for a in self.atoms if isinstance(a, DiscreteCondition))


@dataclass(frozen=True, eq=False)
class Flow:
    """``der(state) = rhs`` in one mode (part of f)."""

    state: str
    rhs: Expr
    text: str
    span: Span

    def affine(self) -> AffineForm | None:
        """The flow as ``sum_k M_k v_k + c``, or None where it is nonlinear."""
        return affine_form(self.rhs)


@dataclass(frozen=True, eq=False)
class Mode:
    """A discrete mode v in V with its flow f(v, .), invariant Inv(v) and outputs h(v, .)."""

    name: str
    flows: Mapping[str, Flow]
    invariant: Conjunction
    event_outputs: Mapping[str, str]
    signal_outputs: Mapping[str, Expr]
    span: Span

    def __post_init__(self):
        object.__setattr__(self, "flows", MappingProxyType(dict(self.flows)))
        object.__setattr__(self, "event_outputs", MappingProxyType(dict(self.event_outputs)))
        object.__setattr__(self, "signal_outputs", MappingProxyType(dict(self.signal_outputs)))


@dataclass(frozen=True, eq=False)
class Edge:
    """An edge (v, v') in E with its Guard and Reset.

    ``trigger`` is the discrete part of the guard (input events that fire the
    edge), ``guard`` the rest. ``reset`` maps a state vector to its new value;
    states it omits keep their value (the identity reset).
    """

    source: str
    target: str
    trigger: DiscreteCondition | None
    guard: Conjunction
    reset: Mapping[str, Expr]
    reset_text: str
    span: Span

    def __post_init__(self):
        object.__setattr__(self, "reset", MappingProxyType(dict(self.reset)))

    @property
    def events(self) -> tuple[str, ...]:
        return tuple(sorted(self.trigger.values)) if self.trigger else ()

    @property
    def conditions(self) -> tuple[DiscreteCondition, ...]:
        """The discrete conditions on inputs: the trigger, then those of the guard."""
        return ((self.trigger,) if self.trigger else ()) + self.guard.discrete


@dataclass(frozen=True, eq=False)
class InitialCondition:
    """Part of Init: the mode ``mode`` with each state vector in its set."""

    mode: str
    sets: Mapping[str, ConvexSet]
    span: Span

    def __post_init__(self):
        object.__setattr__(self, "sets", MappingProxyType(dict(self.sets)))


@dataclass(frozen=True, eq=False)
class HybridAutomaton:
    """H = (V, X, U, Y, f, Init, Inv, E, Guard, Reset, h); see the module docstring."""

    name: str
    modes: Mapping[str, Mode]
    states: tuple[StateVector, ...]
    event_inputs: tuple[EventPort, ...]
    signal_inputs: tuple[SignalPort, ...]
    disturbances: tuple[Disturbance, ...]
    event_outputs: tuple[EventPort, ...]
    signal_outputs: tuple[SignalPort, ...]
    init: tuple[InitialCondition, ...]
    edges: tuple[Edge, ...]
    span: Span

    def __post_init__(self):
        object.__setattr__(self, "modes", MappingProxyType(dict(self.modes)))

    @property
    def initial_modes(self) -> tuple[str, ...]:
        seen: dict[str, None] = {}
        for condition in self.init:
            seen.setdefault(condition.mode, None)
        return tuple(seen)

    def state(self, name: str) -> StateVector:
        return next(s for s in self.states if s.name == name)
