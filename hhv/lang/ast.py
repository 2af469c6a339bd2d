"""Syntax tree of a spec file: frozen dataclasses that carry their source span.

The parser (:mod:`hhv.lang.parser`) builds these nodes and nothing else; it
checks no names, shapes or units. The elaboration pass
(:mod:`hhv.lang.elaborate`) turns them into the typed model of
:mod:`hhv.model`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Span:
    """A region of a source file; lines and columns count from 1."""

    path: Path
    line: int
    column: int
    end_line: int
    end_column: int


@dataclass(frozen=True)
class Name:
    """An identifier as written, with its span."""

    text: str
    span: Span


# ------------------------------------------------------------------ units


@dataclass(frozen=True)
class UnitFactor:
    """One base or derived unit raised to an integer power (``s^-1``)."""

    name: Name
    power: int


@dataclass(frozen=True)
class UnitExpr:
    """A product of unit factors, as in ``[m/s^2]``."""

    factors: tuple[UnitFactor, ...]
    text: str
    span: Span


# ------------------------------------------------------------------ expressions


@dataclass(frozen=True)
class Number:
    value: float
    text: str
    unit: UnitExpr | None
    span: Span


@dataclass(frozen=True)
class String:
    value: str
    span: Span


@dataclass(frozen=True)
class Ref:
    """A dotted reference: ``x_in``, ``x_in.Vx``, ``Regulation.x_out.z``."""

    parts: tuple[Name, ...]
    span: Span

    @property
    def text(self) -> str:
        return ".".join(p.text for p in self.parts)


@dataclass(frozen=True)
class Call:
    function: Name
    args: tuple["Expr", ...]
    span: Span


@dataclass(frozen=True)
class MatrixLiteral:
    """``[a, b; c, d]``: rows of blocks, concatenated as in MATLAB."""

    rows: tuple[tuple["Expr", ...], ...]
    span: Span


@dataclass(frozen=True)
class BinOp:
    op: str  # one of + - * /
    left: "Expr"
    right: "Expr"
    span: Span


@dataclass(frozen=True)
class Neg:
    operand: "Expr"
    span: Span


@dataclass(frozen=True)
class Transpose:
    operand: "Expr"
    span: Span


Expr = Number | String | Ref | Call | MatrixLiteral | BinOp | Neg | Transpose


# ------------------------------------------------------------------ constraints


@dataclass(frozen=True)
class Compare:
    """``e0 op1 e1 op2 e2 ...``, a chain of comparisons."""

    operands: tuple[Expr, ...]
    ops: tuple[Name, ...]
    span: Span


@dataclass(frozen=True)
class PortIn:
    """``port in {v1, v2}``: a discrete port takes one of the listed values."""

    port: Expr
    values: tuple[Name, ...]
    span: Span


@dataclass(frozen=True)
class Member:
    """``x in box(lo, hi)``: a vector lies in a set."""

    operand: Expr
    set: Expr
    span: Span


Constraint = Compare | PortIn | Member


# ------------------------------------------------------------------ declarations


@dataclass(frozen=True)
class Component:
    name: Name
    unit: UnitExpr | None


@dataclass(frozen=True)
class Shape:
    """Shape of a declared vector: named components, a size, or a scalar."""

    components: tuple[Component, ...] | None
    size: int | None
    unit: UnitExpr | None
    span: Span


@dataclass(frozen=True)
class ImportSpec:
    path: String
    span: Span


@dataclass(frozen=True)
class ImportData:
    path: String
    names: tuple[Name, ...]
    span: Span


@dataclass(frozen=True)
class ConstDecl:
    name: Name
    value: Expr
    span: Span


@dataclass(frozen=True)
class LetDecl:
    name: Name
    value: Expr
    span: Span


@dataclass(frozen=True)
class StateDecl:
    name: Name
    shape: Shape
    span: Span


@dataclass(frozen=True)
class InputEvent:
    name: Name
    values: tuple[Name, ...]
    span: Span


@dataclass(frozen=True)
class InputSignal:
    name: Name
    shape: Shape
    span: Span


@dataclass(frozen=True)
class InputDisturbance:
    name: Name
    shape: Shape
    set: Expr
    span: Span


@dataclass(frozen=True)
class OutputEvent:
    name: Name
    values: tuple[Name, ...] | None  # None: the output is the current mode
    span: Span


@dataclass(frozen=True)
class OutputSignal:
    name: Name
    shape: Shape
    value: Expr | None  # the same map h in every mode, or None: set per mode
    span: Span


@dataclass(frozen=True)
class FlowEq:
    target: Ref
    value: Expr
    span: Span


@dataclass(frozen=True)
class OutputEq:
    name: Name
    value: Expr
    span: Span


@dataclass(frozen=True)
class FlowBlock:
    equations: tuple[FlowEq, ...]
    span: Span


@dataclass(frozen=True)
class InvBlock:
    constraints: tuple[Constraint, ...]
    span: Span


@dataclass(frozen=True)
class OutputBlock:
    equations: tuple[OutputEq, ...]
    span: Span


@dataclass(frozen=True)
class ModeDecl:
    name: Name
    blocks: tuple[FlowBlock | InvBlock | OutputBlock, ...]
    span: Span


@dataclass(frozen=True)
class InitEq:
    target: Ref
    set: Expr
    span: Span


@dataclass(frozen=True)
class InitialDecl:
    mode: Name
    equations: tuple[InitEq, ...]
    span: Span


@dataclass(frozen=True)
class ResetEq:
    target: Ref
    value: Expr
    span: Span


@dataclass(frozen=True)
class EdgeDecl:
    source: Name | None  # None: `*`, every mode but the target
    target: Name
    trigger: tuple[Name, ...]  # empty: no discrete trigger
    guard: tuple[Constraint, ...]
    reset: tuple[ResetEq, ...]
    span: Span


AutomatonItem = (
    StateDecl | InputEvent | InputSignal | InputDisturbance | OutputEvent
    | OutputSignal | ConstDecl | LetDecl | ModeDecl | InitialDecl | EdgeDecl
)


@dataclass(frozen=True)
class AutomatonDecl:
    name: Name
    items: tuple[AutomatonItem, ...]
    span: Span


@dataclass(frozen=True)
class Connection:
    source: Ref  # Component.output
    target: Ref  # Component.input
    value_map: tuple[tuple[Name, Name], ...]
    span: Span


@dataclass(frozen=True)
class SystemDecl:
    name: Name
    components: tuple[Name, ...]
    connections: tuple[Connection, ...]
    span: Span


# ------------------------------------------------------------------ properties


@dataclass(frozen=True)
class PAnd:
    operands: tuple["Predicate", ...]
    span: Span


@dataclass(frozen=True)
class POr:
    operands: tuple["Predicate", ...]
    span: Span


@dataclass(frozen=True)
class PNot:
    operand: "Predicate"
    span: Span


Predicate = PAnd | POr | PNot | Compare | PortIn | Member


@dataclass(frozen=True)
class CtlAtom:
    predicate: Predicate
    span: Span


@dataclass(frozen=True)
class CtlNot:
    operand: "Ctl"
    span: Span


@dataclass(frozen=True)
class CtlAnd:
    operands: tuple["Ctl", ...]
    span: Span


@dataclass(frozen=True)
class CtlOr:
    operands: tuple["Ctl", ...]
    span: Span


@dataclass(frozen=True)
class CtlTemporal:
    """``EF f``, ``AF f``, ``AG f`` or ``EG f``."""

    operator: str
    operand: "Ctl"
    span: Span


@dataclass(frozen=True)
class CtlUntil:
    """``E[ f U g ]`` or ``A[ f U g ]``."""

    quantifier: str
    left: "Ctl"
    right: "Ctl"
    span: Span


Ctl = CtlAtom | CtlNot | CtlAnd | CtlOr | CtlTemporal | CtlUntil


@dataclass(frozen=True)
class Option:
    name: Name
    value: Expr


@dataclass(frozen=True)
class PropertyDecl:
    name: Name
    system: Name
    kind: str  # "always" | "never" | "eventually" | "ctl" | "deadlock_free" | "entering"
    predicate: Predicate | Ctl | None   # None: deadlock_free with no exception
    within: Expr | None
    options: tuple[Option, ...]
    span: Span
    events: tuple[Name, ...] = ()       # entering ... requires {events}
    loop: "LoopDecl | None" = None      # hinf, bounded, stable_switching
    linearised: bool = False            # always ... linearised: the small-angle model


@dataclass(frozen=True)
class LoopDecl:
    """The closed loop a certificate property is about: ``Comp.mode`` (or ``Comp {m1, m2}``),
    inputs held constant, the output of ``hinf`` and its bound, and ``linearised``."""

    component: Name
    modes: tuple[Name, ...]
    given: tuple[tuple[Name, Expr], ...]
    output: Expr | None
    disturbance: Name | None
    bound: Expr | None
    linearised: bool
    span: Span


Item = ImportSpec | ImportData | ConstDecl | AutomatonDecl | SystemDecl | PropertyDecl


@dataclass(frozen=True)
class Module:
    path: Path
    items: tuple[Item, ...]
    source: str

    def text_of(self, span: Span) -> str:
        """The source text that ``span`` covers, on one line."""
        lines = self.source.splitlines()
        if span.line == span.end_line:
            return lines[span.line - 1][span.column - 1:span.end_column - 1]
        first = lines[span.line - 1][span.column - 1:]
        middle = lines[span.line:span.end_line - 1]
        last = lines[span.end_line - 1][:span.end_column - 1]
        return " ".join(part.strip() for part in [first, *middle, last])
