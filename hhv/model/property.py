"""Properties of a system.

Over states and time: safety (``always`` / ``never``) and bounded liveness
(``eventually ... within``). Over the product's modes, checked on the untimed
product graph: a CTL subset (``ctl``), ``deadlock_free`` and ``entering ...
requires``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Mapping

import numpy as np

from hhv.lang.ast import Span
from hhv.model.automaton import DiscreteCondition, LinearConstraint, SetMembership
from hhv.model.expr import Expr


class PropertyKind(str, Enum):
    ALWAYS = "always"
    NEVER = "never"
    EVENTUALLY = "eventually"
    CTL = "ctl"
    DEADLOCK_FREE = "deadlock_free"
    ENTERING = "entering"
    HINF = "hinf"
    BOUNDED = "bounded"
    STABLE_SWITCHING = "stable_switching"


@dataclass(frozen=True)
class ModePredicate:
    """Component ``component`` is in one of ``modes``."""

    component: str
    modes: frozenset[str]
    text: str
    span: Span


@dataclass(frozen=True)
class And:
    operands: tuple["StatePredicate", ...]


@dataclass(frozen=True)
class Or:
    operands: tuple["StatePredicate", ...]


@dataclass(frozen=True)
class Not:
    operand: "StatePredicate"


#: A predicate over the modes and states of a system's components. Continuous
#: atoms refer to variables by qualified names ``Component.vector``.
StatePredicate = And | Or | Not | ModePredicate | LinearConstraint | SetMembership | DiscreteCondition


@dataclass(frozen=True)
class CtlNot:
    operand: "CtlFormula"


@dataclass(frozen=True)
class CtlAnd:
    operands: tuple["CtlFormula", ...]


@dataclass(frozen=True)
class CtlOr:
    operands: tuple["CtlFormula", ...]


@dataclass(frozen=True)
class CtlTemporal:
    """``EF f``, ``AF f``, ``AG f`` or ``EG f``."""

    operator: str
    operand: "CtlFormula"


@dataclass(frozen=True)
class CtlUntil:
    """``E[ left U right ]`` (quantifier "E") or ``A[ left U right ]`` ("A")."""

    quantifier: str
    left: "CtlFormula"
    right: "CtlFormula"


#: A CTL formula whose atoms are mode predicates (boolean combinations of them).
CtlFormula = CtlNot | CtlAnd | CtlOr | CtlTemporal | CtlUntil | ModePredicate | And | Or | Not


@dataclass(frozen=True, eq=False)
class LoopQuery:
    """The closed loop of one component in given modes, for the LMI properties.

    ``given`` holds signal inputs constant (column vectors, SI); ``output`` and
    ``disturbance`` define the transfer of ``hinf``, whose bound is ``gamma``;
    ``linearised`` asks for the Jacobian linearisation at the mode's equilibrium
    where a flow is nonlinear.
    """

    component: str
    modes: tuple[str, ...]
    given: Mapping[str, np.ndarray]
    output: Expr | None
    disturbance: str | None
    gamma: float | None
    linearised: bool

    def __post_init__(self):
        object.__setattr__(self, "given", MappingProxyType(dict(self.given)))


@dataclass(frozen=True, eq=False)
class Property:
    """A named property of a system.

    ``predicate`` is the state predicate (always, never, eventually, entering),
    the formula (ctl) or the exception (deadlock_free, None if there is none).
    ``within`` (s) bounds ``eventually``; ``horizon`` and ``step`` (s) are
    analysis parameters, None when the spec leaves them to the tool.
    ``events`` are the events of ``entering ... requires``; ``loop`` is the closed
    loop of ``hinf``, ``bounded`` and ``stable_switching``. ``linearised`` (always)
    replaces the flows by their first-order Taylor polynomials at zero states, the
    small-angle model: an approximation, named in the verdict. ``falsify`` (always)
    is how many rounds of local search on the model's own flows may look for a
    witness when the proof fails (the option of the same name; 0 by default).
    """

    name: str
    system: str
    kind: PropertyKind
    predicate: StatePredicate | CtlFormula | None
    text: str
    within: float | None
    horizon: float | None
    step: float | None
    span: Span
    events: tuple[str, ...] = ()
    loop: LoopQuery | None = None
    linearised: bool = False  # always: analyse the small-angle model (a named approximation)
    falsify: int = 0          # always: rounds of local search for a witness (0: none)


def conjuncts(predicate) -> list:
    """The operands of a conjunction, flattened, in order (a non-conjunction is one)."""
    found, stack = [], [predicate]
    while stack:
        part = stack.pop()
        if isinstance(part, And):
            stack.extend(reversed(part.operands))
        else:
            found.append(part)
    return found
