"""Properties of a system: safety (always / never) and bounded reachability."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from hhv.lang.ast import Span
from hhv.model.automaton import DiscreteCondition, LinearConstraint, SetMembership


class PropertyKind(str, Enum):
    ALWAYS = "always"
    NEVER = "never"
    EVENTUALLY = "eventually"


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


@dataclass(frozen=True, eq=False)
class Property:
    """A named property of a system.

    ``within`` (s) bounds ``eventually``; ``horizon`` and ``step`` (s) are
    analysis parameters, None when the spec leaves them to the tool.
    """

    name: str
    system: str
    kind: PropertyKind
    predicate: StatePredicate
    text: str
    within: float | None
    horizon: float | None
    step: float | None
    span: Span
