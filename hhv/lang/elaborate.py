"""Elaboration: resolve names, shapes and units of a parsed module into the typed model.

The pass walks each declaration once and never stops at the first error:
each failed declaration adds a :class:`~hhv.errors.Diagnostic` and is marked
*poisoned*, so that later uses of it do not report the same cause again.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field

import numpy as np

from hhv.compose.composability import composability_violations
from hhv.errors import Code, Diagnostic
from hhv.lang import ast
from hhv.model import expr as E
from hhv.model.automaton import (
    Conjunction,
    DiscreteCondition,
    Disturbance,
    Edge,
    EventPort,
    Flow,
    HybridAutomaton,
    InitialCondition,
    LinearConstraint,
    Mode,
    SetMembership,
    SignalPort,
    StateVector,
)
from hhv.model.property import (
    And,
    CtlAnd,
    CtlNot,
    CtlOr,
    CtlTemporal,
    CtlUntil,
    LoopQuery,
    ModePredicate,
    Not,
    Or,
    Property,
    PropertyKind,
)
from hhv.model.system import Connection, System
from hhv.model.units import DIMENSIONLESS, KNOWN, SECOND, Unit, unit_from_factors
from hhv.sets import Box, ConvexSet, Ellipsoid, Point, Zonotope

#: Largest number of entries in a matrix built by zeros/ones/eye.
MAX_ELEMENTS = 1_000_000
#: Largest number of time steps of a property: its horizon (or `within` bound) over its step.
MAX_STEPS = 1_000_000


class _Fail(Exception):
    """Abandon the current declaration; ``diagnostic`` None means already reported."""

    def __init__(self, diagnostic: Diagnostic | None):
        super().__init__(diagnostic.message if diagnostic else "poisoned")
        self.diagnostic = diagnostic


def _fail(code: Code, message: str, span: ast.Span, hint: str | None = None):
    raise _Fail(Diagnostic(code, message, span, hint))


# ---------------------------------------------------------------- bindings


@dataclass(frozen=True)
class Poison:
    """A declaration that failed; using it reports nothing new."""

    span: ast.Span


@dataclass(frozen=True)
class ConstBinding:
    value: E.Const
    span: ast.Span


@dataclass(frozen=True)
class LetBinding:
    value: E.Expr
    span: ast.Span


@dataclass(frozen=True)
class VarBinding:
    """A vector variable: a state, a continuous input or a disturbance."""

    name: str  # qualified name used in expressions
    kind: E.VarKind
    components: tuple[str, ...]
    units: tuple[Unit | None, ...]
    span: ast.Span

    @property
    def unit(self) -> Unit | None:
        if self.units and all(u is not None and u == self.units[0] for u in self.units):
            return self.units[0]
        return None


@dataclass(frozen=True)
class PortBinding:
    name: str  # qualified name
    values: tuple[str, ...]
    span: ast.Span


@dataclass(frozen=True)
class AutomatonBinding:
    automaton: HybridAutomaton
    span: ast.Span


@dataclass(frozen=True)
class SystemBinding:
    system: System
    span: ast.Span


Binding = Poison | ConstBinding | LetBinding | VarBinding | PortBinding | AutomatonBinding | SystemBinding

_BUILTIN_CONSTANTS = {"pi": np.pi}
_SET_CONSTRUCTORS = {"point", "box", "zonotope", "ellipsoid"}
_FUNCTIONS = {"zeros", "ones", "eye", "diag", "blkdiag", "inv", *E.ELEMENTWISE} | _SET_CONSTRUCTORS


@dataclass
class Scope:
    """Names visible at a point, innermost first through ``parent``."""

    names: dict[str, Binding] = field(default_factory=dict)
    parent: "Scope | None" = None

    def lookup(self, name: str) -> Binding | None:
        scope = self
        while scope is not None:
            if name in scope.names:
                return scope.names[name]
            scope = scope.parent
        return None

    def all_names(self) -> set[str]:
        found: set[str] = set()
        scope = self
        while scope is not None:
            found |= set(scope.names)
            scope = scope.parent
        return found | set(_BUILTIN_CONSTANTS)


def _suggest(name: str, candidates) -> str | None:
    close = difflib.get_close_matches(name, sorted(candidates), n=1, cutoff=0.7)
    return f"did you mean '{close[0]}'?" if close else None


# ---------------------------------------------------------------- units


def unit_of(node: ast.UnitExpr | None) -> Unit | None:
    """The unit a unit expression names; fails on unknown unit names."""
    if node is None:
        return None
    for factor in node.factors:
        if abs(factor.power) > 8:
            _fail(Code.UNKNOWN_UNIT, f"unit power {factor.power} is out of range (-8..8)",
                  factor.name.span)
        if factor.name.text not in KNOWN:
            _fail(Code.UNKNOWN_UNIT, f"unknown unit '{factor.name.text}'", factor.name.span,
                  hint="known units: " + ", ".join(sorted(KNOWN)))
    return unit_from_factors([(f.name.text, f.power) for f in node.factors])


def declared_unit(node: ast.UnitExpr | None) -> Unit | None:
    """A unit on a declared component: it must be coherent SI (rad/s, not deg/s)."""
    unit = unit_of(node)
    if unit is not None and not unit.is_coherent:
        _fail(Code.UNIT_MISMATCH,
              f"declared unit '{node.text}' is not a coherent SI unit; declare '{unit.coherent}'",
              node.span, hint="literals may use any unit (15 [deg/s]); stored values are SI")
    return unit


def _check_units(a: Unit | None, b: Unit | None, span: ast.Span, what: str) -> Unit | None:
    if a is not None and b is not None and not a.same_dimension(b):
        _fail(Code.UNIT_MISMATCH, f"unit mismatch in {what}: '{a}' against '{b}'", span)
    return a if a is not None else b


# ---------------------------------------------------------------- expressions


class ExprBuilder:
    """Turn syntax-tree expressions into typed :mod:`hhv.model.expr` trees."""

    def __init__(self, scope: Scope, allow_variables: bool):
        self.scope = scope
        self.allow_variables = allow_variables

    # -- entry points --------------------------------------------------------
    def build(self, node: ast.Expr) -> E.Expr:
        result = self._build(node)
        if isinstance(result, ConvexSet):
            _fail(Code.WRONG_KIND, "a set is not allowed here", node.span,
                  hint="sets (point, box, zonotope, ellipsoid) go after 'in'")
        return result

    def build_set(self, node: ast.Expr, unit: Unit | None = None) -> ConvexSet:
        """A constant set; if ``unit`` is given, written units of its points must agree."""
        if isinstance(node, ast.Call) and node.function.text in _SET_CONSTRUCTORS:
            return self._set(node, unit)
        if isinstance(node, ast.Ref):
            binding = self.scope.lookup(node.parts[0].text)
            if isinstance(binding, Poison):
                raise _Fail(None)
        _fail(Code.WRONG_KIND, "expected a set: point(c), box(lo, hi), zonotope(c, G) or "
              "ellipsoid(c, Q)", node.span)

    def constant(self, node: ast.Expr) -> np.ndarray:
        result = self.build(node)
        if not isinstance(result, E.Const):
            _fail(Code.NOT_CONSTANT, "expected a constant", node.span)
        return result.value

    # -- nodes ---------------------------------------------------------------
    def _build(self, node):
        if isinstance(node, ast.Number):
            unit = unit_of(node.unit)
            value = node.value * (unit.scale if unit else 1.0)
            if not np.isfinite(value):
                _fail(Code.NON_FINITE, f"number {node.text} is too large", node.span)
            return E.Const((1, 1), unit.coherent if unit else None, value)
        if isinstance(node, ast.String):
            _fail(Code.NON_NUMERIC, f"expected a number, found the string \"{node.value}\"",
                  node.span)
        if isinstance(node, ast.Ref):
            return self._ref(node)
        if isinstance(node, ast.Call):
            return self._call(node)
        if isinstance(node, ast.MatrixLiteral):
            return self._matrix(node)
        if isinstance(node, ast.BinOp):
            return self._binop(node)
        if isinstance(node, ast.Neg):
            operand = self.build(node.operand)
            if isinstance(operand, E.Const):
                return E.Const(operand.shape, operand.unit, -operand.value)
            return E.Neg(operand.shape, operand.unit, operand)
        if isinstance(node, ast.Transpose):
            operand = self.build(node.operand)
            shape = (operand.shape[1], operand.shape[0])
            if isinstance(operand, E.Const):
                return E.Const(shape, operand.unit, operand.value.T)
            return E.Transpose(shape, operand.unit, operand)
        raise TypeError(node)  # pragma: no cover - the grammar has no other nodes

    def _ref(self, node: ast.Ref):
        head = node.parts[0]
        binding = self.scope.lookup(head.text)
        if binding is None:
            if head.text in _BUILTIN_CONSTANTS and len(node.parts) == 1:
                return E.Const((1, 1), None, _BUILTIN_CONSTANTS[head.text])
            _fail(Code.UNKNOWN_NAME, f"unknown name '{head.text}'", head.span,
                  hint=_suggest(head.text, self.scope.all_names()))
        return self._resolve(binding, node.parts, node)

    def _resolve(self, binding: Binding, parts: tuple[ast.Name, ...], node: ast.Ref):
        head, rest = parts[0], parts[1:]
        if isinstance(binding, Poison):
            raise _Fail(None)
        if isinstance(binding, (ConstBinding, LetBinding)):
            if rest:
                _fail(Code.WRONG_KIND, f"'{head.text}' has no component '{rest[0].text}'",
                      rest[0].span)
            if isinstance(binding, LetBinding) and not self.allow_variables and \
                    not isinstance(binding.value, E.Const):
                _fail(Code.NOT_CONSTANT, f"'{head.text}' depends on variables", head.span)
            return binding.value
        if isinstance(binding, VarBinding):
            if not self.allow_variables:
                _fail(Code.NOT_CONSTANT, f"'{head.text}' is a {binding.kind.value}, "
                      "not a constant", head.span)
            dim = len(binding.components)
            if not rest:
                return E.Var((dim, 1), binding.unit, binding.name, binding.kind, dim, None)
            if len(rest) > 1:
                _fail(Code.WRONG_KIND, f"'{head.text}.{rest[0].text}' has no components",
                      rest[1].span)
            component = rest[0].text
            if component not in binding.components:
                _fail(Code.UNKNOWN_NAME, f"'{head.text}' has no component '{component}'",
                      rest[0].span, hint="its components are " + ", ".join(binding.components))
            index = binding.components.index(component)
            return E.Var((1, 1), binding.units[index], binding.name, binding.kind, dim, index)
        if isinstance(binding, PortBinding):
            _fail(Code.WRONG_KIND, f"'{head.text}' is a discrete port; compare it with "
                  f"'{head.text} == value' or '{head.text} in {{...}}'", head.span)
        if isinstance(binding, AutomatonBinding):
            if not rest:
                _fail(Code.WRONG_KIND, f"'{head.text}' is an automaton, not a value", head.span)
            inner = component_scope(binding.automaton).lookup(rest[0].text)
            if inner is None:
                _fail(Code.UNKNOWN_NAME, f"automaton '{head.text}' has no state, input or port "
                      f"'{rest[0].text}'", rest[0].span)
            return self._resolve(inner, rest, node)
        _fail(Code.WRONG_KIND, f"'{head.text}' is a system, not a value", head.span)

    def _args(self, node: ast.Call, count: int | tuple[int, ...]):
        counts = (count,) if isinstance(count, int) else count
        if len(node.args) not in counts:
            expected = " or ".join(str(c) for c in counts)
            _fail(Code.BAD_ARGUMENTS, f"{node.function.text}() takes {expected} argument"
                  f"{'s' if counts != (1,) else ''}, got {len(node.args)}", node.span)

    def _int_arg(self, node: ast.Expr) -> int:
        value = self.constant(node)
        if value.shape != (1, 1) or value[0, 0] != int(value[0, 0]) or value[0, 0] < 0:
            _fail(Code.BAD_ARGUMENTS, "expected a non-negative integer", node.span)
        return int(value[0, 0])

    def _size(self, rows: int, cols: int, span: ast.Span):
        # each side too: a 1e20 x 0 matrix has no entries, but numpy cannot make it
        if rows * cols > MAX_ELEMENTS or max(rows, cols) > MAX_ELEMENTS:
            _fail(Code.TOO_LARGE, f"a {rows:.3g}x{cols:.3g} matrix exceeds {MAX_ELEMENTS} entries "
                  "(or rows, or columns)",
                  span)

    def _call(self, node: ast.Call):
        name = node.function.text
        if name not in _FUNCTIONS:
            binding = self.scope.lookup(name)
            if binding is not None:
                _fail(Code.WRONG_KIND, f"'{name}' is not a function", node.function.span)
            _fail(Code.UNKNOWN_NAME, f"unknown function '{name}'", node.function.span,
                  hint=_suggest(name, _FUNCTIONS))
        if name in _SET_CONSTRUCTORS:
            return self._set(node)
        if name in ("zeros", "ones"):
            self._args(node, (1, 2))
            rows = self._int_arg(node.args[0])
            cols = self._int_arg(node.args[1]) if len(node.args) == 2 else 1
            self._size(rows, cols, node.span)
            fill = np.zeros if name == "zeros" else np.ones
            return E.Const((rows, cols), None, fill((rows, cols)))
        if name == "eye":
            self._args(node, 1)
            n = self._int_arg(node.args[0])
            self._size(n, n, node.span)
            return E.Const((n, n), None, np.eye(n))
        if name == "diag":
            self._args(node, 1)
            value = self.constant(node.args[0])
            if 1 in value.shape:
                n = value.size
                self._size(n, n, node.span)
                return E.Const((n, n), None, np.diag(value.reshape(-1)))
            return E.Const((min(value.shape), 1), None, np.diag(value).reshape(-1, 1))
        if name == "blkdiag":
            if not node.args:
                _fail(Code.BAD_ARGUMENTS, "blkdiag() needs at least one matrix", node.span)
            blocks = [self.constant(a) for a in node.args]
            rows, cols = sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)
            self._size(rows, cols, node.span)
            result = np.zeros((rows, cols))
            r = c = 0
            for b in blocks:
                result[r:r + b.shape[0], c:c + b.shape[1]] = b
                r, c = r + b.shape[0], c + b.shape[1]
            return E.Const((rows, cols), None, result)
        if name == "inv":
            self._args(node, 1)
            value = self.constant(node.args[0])
            if value.shape[0] != value.shape[1]:
                _fail(Code.DIMENSION_MISMATCH, f"inv() needs a square matrix, got "
                      f"{value.shape[0]}x{value.shape[1]}", node.args[0].span)
            if value.size == 0:
                _fail(Code.DIMENSION_MISMATCH, "inv() of an empty matrix", node.args[0].span)
            condition = np.linalg.cond(value)
            if not condition < 1e12:
                _fail(Code.SINGULAR_MATRIX, "matrix is singular or nearly so "
                      f"(condition number {condition:.3g})", node.args[0].span)
            return E.Const(value.shape, None, np.linalg.inv(value))
        # elementwise functions
        self._args(node, 1)
        operand = self.build(node.args[0])
        if name in ("sin", "cos", "tan") and operand.unit is not None and \
                not operand.unit.is_dimensionless and operand.unit.powers != (0, 0, 1, 0):
            _fail(Code.UNIT_MISMATCH, f"{name}() needs an angle, got '{operand.unit}'",
                  node.args[0].span)
        if isinstance(operand, E.Const):
            with np.errstate(all="ignore"):
                value = E.ELEMENTWISE[name](operand.value)
            if not np.all(np.isfinite(value)):
                _fail(Code.NON_FINITE, f"{name}() of this argument is not finite", node.span)
            unit = operand.unit if name == "abs" else None
            return E.Const(operand.shape, unit, value)
        if operand.shape != (1, 1):
            _fail(Code.DIMENSION_MISMATCH, f"{name}() of a non-constant needs a scalar, got "
                  f"{operand.shape[0]}x{operand.shape[1]}", node.args[0].span)
        return E.Apply((1, 1), operand.unit if name == "abs" else None, name, operand)

    def _set(self, node: ast.Call, unit: Unit | None = None) -> ConvexSet:
        name = node.function.text

        def vector(arg):
            built = self.build(arg)
            if not isinstance(built, E.Const):
                _fail(Code.NOT_CONSTANT, "expected a constant", arg.span)
            _check_units(unit, built.unit, arg.span, f"the points of {name}()")
            value = built.value
            if 1 not in value.shape and value.size:
                _fail(Code.DIMENSION_MISMATCH, f"expected a vector, got "
                      f"{value.shape[0]}x{value.shape[1]}", arg.span)
            return value.reshape(-1)

        try:
            if name == "point":
                self._args(node, 1)
                return Point(vector(node.args[0]))
            if name == "box":
                self._args(node, 2)
                low, high = vector(node.args[0]), vector(node.args[1])
                if low.shape != high.shape:
                    _fail(Code.DIMENSION_MISMATCH, f"box bounds have dimensions {low.size} "
                          f"and {high.size}", node.span)
                return Box(low, high)
            if name == "zonotope":
                self._args(node, 2)
                centre, generators = vector(node.args[0]), self.constant(node.args[1])
                if generators.shape[0] != centre.size:
                    _fail(Code.DIMENSION_MISMATCH, f"zonotope centre has dimension {centre.size}"
                          f" but the generator matrix has {generators.shape[0]} rows", node.span)
                return Zonotope(centre, generators)
            self._args(node, 2)
            centre, shape = vector(node.args[0]), self.constant(node.args[1])
            if shape.shape != (centre.size, centre.size):
                _fail(Code.DIMENSION_MISMATCH, f"ellipsoid centre has dimension {centre.size} "
                      f"but the shape matrix is {shape.shape[0]}x{shape.shape[1]}", node.span)
            return Ellipsoid(centre, shape)
        except ValueError as error:
            _fail(Code.BAD_SET, f"invalid {name}: {error}", node.span)

    def _matrix(self, node: ast.MatrixLiteral):
        rows = []
        for row in node.rows:
            blocks = [self.build(b) for b in row]
            height = blocks[0].shape[0]
            for block, block_node in zip(blocks, row):
                if block.shape[0] != height:
                    _fail(Code.BAD_MATRIX_SHAPE, f"blocks in one row must have the same height: "
                          f"{height} and {block.shape[0]}", block_node.span)
            rows.append(blocks)
        width = sum(b.shape[1] for b in rows[0])
        for row, row_node in zip(rows, node.rows):
            row_width = sum(b.shape[1] for b in row)
            if row_width != width:
                _fail(Code.BAD_MATRIX_SHAPE, f"rows must have the same width: {width} and "
                      f"{row_width}", row_node[0].span)
        height = sum(r[0].shape[0] for r in rows)
        self._size(height, width, node.span)
        units = {b.unit for r in rows for b in r}
        unit = units.pop() if len(units) == 1 else None
        if all(isinstance(b, E.Const) for r in rows for b in r):
            value = np.block([[b.value for b in r] for r in rows])
            return E.Const((height, width), unit, value)
        return E.Block((height, width), unit, tuple(tuple(r) for r in rows))

    def _binop(self, node: ast.BinOp):
        left, right = self.build(node.left), self.build(node.right)
        ls, rs = left.shape, right.shape
        if node.op in "+-":
            if ls != rs:
                _fail(Code.DIMENSION_MISMATCH, f"cannot {'add' if node.op == '+' else 'subtract'}"
                      f" {_dims(rs)} {'to' if node.op == '+' else 'from'} {_dims(ls)}", node.span)
            unit = _check_units(left.unit, right.unit, node.span, f"'{node.op}'")
            if isinstance(left, E.Const) and isinstance(right, E.Const):
                with np.errstate(all="ignore"):
                    value = left.value + right.value if node.op == "+" else \
                        left.value - right.value
                if not np.all(np.isfinite(value)):
                    _fail(Code.NON_FINITE, "sum is not finite", node.span)
                return E.Const(ls, unit, value)
            if node.op == "-":
                right = E.Neg(rs, right.unit, right)
            terms = (*(left.terms if isinstance(left, E.Add) else (left,)), right)
            return E.Add(ls, unit, terms)
        if node.op == "*":
            if ls == (1, 1) or rs == (1, 1):
                shape = rs if ls == (1, 1) else ls
            elif ls[1] == rs[0]:
                shape = (ls[0], rs[1])
                self._size(*shape, node.span)
            else:
                _fail(Code.DIMENSION_MISMATCH, f"cannot multiply {_dims(ls)} by {_dims(rs)}",
                      node.span)
            unit = _product_unit(left, right)
            if isinstance(left, E.Const) and isinstance(right, E.Const):
                with np.errstate(all="ignore"):
                    if ls == (1, 1) or rs == (1, 1):
                        value = left.value * right.value
                    else:
                        value = left.value @ right.value
                    finite = np.all(np.isfinite(value))
                if not finite:
                    _fail(Code.NON_FINITE, "product is not finite", node.span)
                return E.Const(shape, unit, value)
            return E.Mul(shape, unit, left, right)
        # division
        if rs != (1, 1):
            _fail(Code.DIMENSION_MISMATCH, f"can only divide by a scalar, not by {_dims(rs)}",
                  node.right.span)
        unit = None
        if left.unit is not None and right.unit is not None:
            unit = left.unit * right.unit.inverse()
        elif right.unit is None and isinstance(right, E.Const):
            unit = left.unit  # x / 2 has the unit of x
        elif left.unit is None and isinstance(left, E.Const) and right.unit is not None:
            unit = right.unit.inverse()  # 1 / T has the inverse unit of T
        if isinstance(right, E.Const):
            if right.value[0, 0] == 0:
                _fail(Code.NON_FINITE, "division by zero", node.right.span)
            if isinstance(left, E.Const):
                with np.errstate(all="ignore"):
                    value = left.value / right.value[0, 0]
                if not np.all(np.isfinite(value)):
                    _fail(Code.NON_FINITE, "quotient is not finite", node.span)
                return E.Const(ls, unit, value)
        return E.Div(ls, unit, left, right)


def _dims(shape) -> str:
    return f"{shape[0]}x{shape[1]}"


def _product_unit(left: E.Expr, right: E.Expr) -> Unit | None:
    if left.unit is not None and right.unit is not None:
        return left.unit * right.unit
    # a bare number scales: 2*x has the unit of x
    if left.unit is None and isinstance(left, E.Const) and left.shape == (1, 1):
        return right.unit
    if right.unit is None and isinstance(right, E.Const) and right.shape == (1, 1):
        return left.unit
    return None


# ---------------------------------------------------------------- constraints


class ConstraintBuilder:
    """Linear constraints, set membership and discrete-port conditions."""

    def __init__(self, module: ast.Module, scope: Scope):
        self.module = module
        self.scope = scope
        self.exprs = ExprBuilder(scope, allow_variables=True)

    def atoms(self, node) -> list:
        if isinstance(node, ast.Compare):
            return self._compare(node)
        if isinstance(node, ast.PortIn):
            port = self._port(node.port)
            if port is None:
                _fail(Code.WRONG_KIND, "'in {...}' needs a discrete port on the left",
                      node.port.span)
            return [self._condition(port, node.values, node.span, negate=False)]
        # membership in a set
        operand = self.exprs.build(node.operand)
        bound = self.exprs.build_set(node.set, operand.unit)
        if operand.shape != (bound.dim, 1):
            _fail(Code.DIMENSION_MISMATCH, f"{_dims(operand.shape)} vector against a set of "
                  f"dimension {bound.dim}", node.span)
        if E.affine_form(operand) is None:
            _fail(Code.NOT_LINEAR, "the vector in a membership constraint must be affine",
                  node.operand.span)
        return [SetMembership(operand, bound, self.module.text_of(node.span), node.span)]

    def _port(self, node: ast.Expr) -> PortBinding | None:
        if not isinstance(node, ast.Ref):
            return None
        binding = self.scope.lookup(node.parts[0].text)
        parts = node.parts
        if isinstance(binding, AutomatonBinding) and len(parts) == 2:
            binding = component_scope(binding.automaton).lookup(parts[1].text)
            parts = parts[1:]
        if isinstance(binding, PortBinding) and len(parts) == 1:
            return binding
        return None

    def _condition(self, port: PortBinding, values, span, negate: bool) -> DiscreteCondition:
        names = []
        for value in values:
            if value.text not in port.values:
                _fail(Code.UNKNOWN_EVENT, f"'{value.text}' is not a value of port "
                      f"'{port.name}'", value.span,
                      hint="its values are " + ", ".join(port.values))
            names.append(value.text)
        chosen = frozenset(port.values) - frozenset(names) if negate else frozenset(names)
        return DiscreteCondition(port.name, chosen, self.module.text_of(span), span)

    def _compare(self, node: ast.Compare) -> list:
        atoms = []
        for i, op in enumerate(node.ops):
            left, right = node.operands[i], node.operands[i + 1]
            span = ast.Span(node.span.path, left.span.line, left.span.column,
                            right.span.end_line, right.span.end_column)
            atoms.extend(self._pair(left, op, right, span))
        return atoms

    def _pair(self, left: ast.Expr, op: ast.Name, right: ast.Expr, span: ast.Span) -> list:
        port_left, port_right = self._port(left), self._port(right)
        if port_left or port_right:
            port = port_left or port_right
            other = right if port_left else left
            if op.text not in ("==", "!="):
                _fail(Code.WRONG_KIND, f"a discrete port can only be compared with '==' or "
                      f"'!=', not '{op.text}'", op.span)
            if not (isinstance(other, ast.Ref) and len(other.parts) == 1):
                _fail(Code.WRONG_KIND, "compare a discrete port with one of its values",
                      other.span)
            return [self._condition(port, other.parts, span, negate=op.text == "!=")]
        if op.text == "!=":
            _fail(Code.NOT_LINEAR, "'!=' on continuous values is not a convex constraint",
                  op.span)
        text = self.module.text_of(span)
        # |e| < c  is  e < c and -e < c
        for abs_side, other, flipped in ((left, right, False), (right, left, True)):
            if isinstance(abs_side, ast.Call) and abs_side.function.text == "abs":
                upper = op.text in ("<", "<=") if not flipped else op.text in (">", ">=")
                if not upper:
                    _fail(Code.NOT_LINEAR, "abs(e) can only be bounded from above", op.span)
                if len(abs_side.args) != 1:
                    _fail(Code.BAD_ARGUMENTS, "abs() takes 1 argument", abs_side.span)
                inner = self._scalar(abs_side.args[0])
                bound = self._scalar(other)
                strict = "<" if op.text in ("<", ">") else "<="
                _check_units(inner.unit, bound.unit, span, "comparison")
                negated = E.Neg(inner.shape, inner.unit, inner)
                return [LinearConstraint(inner, strict, bound, text, span),
                        LinearConstraint(negated, strict, bound, text, span)]
        lhs, rhs = self._scalar(left), self._scalar(right)
        _check_units(lhs.unit, rhs.unit, span, "comparison")
        return [LinearConstraint(lhs, op.text, rhs, text, span)]

    def _scalar(self, node: ast.Expr) -> E.Expr:
        value = self.exprs.build(node)
        if value.shape != (1, 1):
            _fail(Code.DIMENSION_MISMATCH, f"comparisons are between scalars, this is "
                  f"{_dims(value.shape)}", node.span,
                  hint="bound a vector with 'x in box(lo, hi)'")
        if E.affine_form(value) is None:
            _fail(Code.NOT_LINEAR, "guards, invariants and properties must be linear in the "
                  "states and inputs", node.span)
        return value


# ---------------------------------------------------------------- component scope


def component_scope(automaton: HybridAutomaton) -> Scope:
    """Names of an automaton seen from outside: states, inputs, disturbances, ports."""
    names: dict[str, Binding] = {}
    prefix = automaton.name + "."
    for s in automaton.states:
        names[s.name] = VarBinding(prefix + s.name, E.VarKind.STATE, s.components, s.units, s.span)
    for p in automaton.signal_inputs:
        names[p.name] = VarBinding(prefix + p.name, E.VarKind.INPUT, p.components, p.units, p.span)
    for d in automaton.disturbances:
        names[d.name] = VarBinding(prefix + d.name, E.VarKind.DISTURBANCE, d.components, d.units,
                                   d.span)
    for port in (*automaton.event_inputs, *automaton.event_outputs):
        names[port.name] = PortBinding(prefix + port.name, port.values, port.span)
    return Scope(names)


# ---------------------------------------------------------------- declarations


class Elaborator:
    """Elaborate one module given the bindings its imports provide."""

    def __init__(self, module: ast.Module, imported: dict[str, Binding],
                 data: dict[str, Binding]):
        self.module = module
        self.diagnostics: list[Diagnostic] = []
        self.globals = Scope(dict(imported))
        self.exports: dict[str, Binding] = {}
        self.properties: list[Property] = []
        self.item: object | None = None    # the declaration being elaborated
        for name, binding in data.items():
            self.globals.names[name] = binding
            self.exports[name] = binding
        # names that come from imports and data files: a declaration may not hide them
        self.imported_spans: dict[str, ast.Span] = {
            name: binding.span for name, binding in {**imported, **data}.items()}

    def report(self, failure: _Fail) -> None:
        if failure.diagnostic is not None:
            self.diagnostics.append(failure.diagnostic)

    def run(self) -> None:
        declared: dict[str, ast.Span] = dict(self.imported_spans)
        for item in self.module.items:
            self.item = item
            name = getattr(item, "name", None)
            if isinstance(item, (ast.ImportSpec, ast.ImportData)):
                continue
            if name is not None and not isinstance(item, ast.PropertyDecl):
                if name.text in declared:
                    first = declared[name.text]
                    where = f"line {first.line}" if first.path == name.span.path else \
                        f"{first.path}:{first.line}"
                    self.diagnostics.append(Diagnostic(
                        Code.DUPLICATE_NAME, f"'{name.text}' is already declared at {where}",
                        name.span))
                    continue
                declared[name.text] = name.span
            if isinstance(item, ast.ConstDecl):
                self._const(item, self.globals)
                self.exports[item.name.text] = self.globals.names[item.name.text]
            elif isinstance(item, ast.AutomatonDecl):
                self._bind(item.name, self._automaton(item))
            elif isinstance(item, ast.SystemDecl):
                self._bind(item.name, self._system(item))
            elif isinstance(item, ast.PropertyDecl):
                if item.name.text in {p.name for p in self.properties}:
                    self.diagnostics.append(Diagnostic(
                        Code.DUPLICATE_NAME, f"property '{item.name.text}' is declared twice",
                        item.name.span))
                    continue
                try:
                    self.properties.append(self._property(item))
                except _Fail as failure:
                    self.report(failure)

    def _bind(self, name: ast.Name, binding: Binding) -> None:
        self.globals.names[name.text] = binding
        self.exports[name.text] = binding

    def _const(self, item: ast.ConstDecl | ast.LetDecl, scope: Scope, allow_vars=False) -> None:
        try:
            value = ExprBuilder(scope, allow_variables=allow_vars).build(item.value)
            if not allow_vars and not isinstance(value, E.Const):
                _fail(Code.NOT_CONSTANT, f"'{item.name.text}' is not a constant", item.value.span)
            binding = ConstBinding(value, item.span) if isinstance(value, E.Const) \
                else LetBinding(value, item.span)
            scope.names[item.name.text] = binding
        except _Fail as failure:
            self.report(failure)
            scope.names[item.name.text] = Poison(item.span)

    # -- automata ------------------------------------------------------------
    def _shape(self, shape: ast.Shape, name: ast.Name):
        """Components and units of a declared vector."""
        if shape.components is not None:
            seen: set[str] = set()
            for c in shape.components:
                if c.name.text in seen:
                    _fail(Code.DUPLICATE_NAME, f"component '{c.name.text}' is declared twice",
                          c.name.span)
                seen.add(c.name.text)
            return (tuple(c.name.text for c in shape.components),
                    tuple(declared_unit(c.unit) for c in shape.components))
        if shape.size is not None:
            if shape.size == 0:
                _fail(Code.DIMENSION_MISMATCH, "a vector needs at least one component", shape.span)
            if shape.size > 10_000:
                _fail(Code.TOO_LARGE, "a vector may have at most 10000 components", shape.span)
            return tuple(str(i) for i in range(shape.size)), (None,) * shape.size
        return (name.text,), (declared_unit(shape.unit),)

    def _automaton(self, item: ast.AutomatonDecl) -> Binding:
        builder = _AutomatonBuilder(self, item)
        automaton = builder.build()
        if automaton is None:
            return Poison(item.span)
        return AutomatonBinding(automaton, item.span)

    # -- systems -------------------------------------------------------------
    def _system(self, item: ast.SystemDecl) -> Binding:
        errors_before = len(self.diagnostics)
        components: list[HybridAutomaton] = []
        seen: set[str] = set()
        for name in item.components:
            binding = self.globals.lookup(name.text)
            if name.text in seen:
                self.diagnostics.append(Diagnostic(Code.DUPLICATE_NAME, f"component "
                                        f"'{name.text}' appears twice", name.span))
                continue
            seen.add(name.text)
            if binding is None:
                self.diagnostics.append(Diagnostic(
                    Code.UNKNOWN_COMPONENT, f"unknown automaton '{name.text}'", name.span,
                    _suggest(name.text, [n for n, b in self.globals.names.items()
                                         if isinstance(b, AutomatonBinding)])))
            elif isinstance(binding, AutomatonBinding):
                components.append(binding.automaton)
            elif not isinstance(binding, Poison):
                self.diagnostics.append(Diagnostic(Code.WRONG_KIND, f"'{name.text}' is not an "
                                                   "automaton", name.span))
        if len(self.diagnostics) > errors_before or len(components) < len(item.components):
            return Poison(item.span)
        by_name = {c.name: c for c in components}
        connections: list[Connection] = []
        driven: dict[tuple[str, str], Connection] = {}
        for node in item.connections:
            try:
                connection = self._connection(node, by_name)
            except _Fail as failure:
                self.report(failure)
                target = by_name.get(node.target.parts[0].text)
                if target is not None and len(node.target.parts) == 2:
                    driven.setdefault((target.name, node.target.parts[1].text), None)
                continue
            key = (connection.target, connection.target_port)
            if driven.get(key, False) is None:
                continue  # an earlier connection to this input failed and was reported
            if key in driven:
                self.diagnostics.append(Diagnostic(
                    Code.INPUT_DRIVEN_TWICE, f"input '{node.target.text}' is already connected "
                    f"at line {driven[key].span.line}", node.span))
                continue
            driven[key] = connection
            connections.append(connection)
        # connections by name for every input left open
        for target in components:
            for port in (*target.event_inputs, *target.signal_inputs):
                if (target.name, port.name) in driven:
                    continue
                sources = [c for c in components if c is not target and any(
                    o.name == port.name for o in (*c.event_outputs, *c.signal_outputs))]
                if len(sources) > 1:
                    self.diagnostics.append(Diagnostic(
                        Code.INPUT_DRIVEN_TWICE, f"input '{target.name}.{port.name}' would be "
                        f"driven by {' and '.join(s.name + '.' + port.name for s in sources)}",
                        item.name.span, hint="connect one of them explicitly with 'connect'"))
                    continue
                if not sources:
                    continue  # an external input of the system
                source = sources[0]
                output = next(o for o in (*source.event_outputs, *source.signal_outputs)
                              if o.name == port.name)
                try:
                    connections.append(self._check_ports(
                        source, output, target, port, {}, explicit=False, span=item.name.span))
                except _Fail as failure:
                    self.report(failure)
        self.diagnostics.extend(composability_violations(tuple(components),
                                                         tuple(connections)))
        if len(self.diagnostics) > errors_before:
            return Poison(item.span)
        return SystemBinding(System(item.name.text, tuple(components), tuple(connections),
                                    item.span), item.span)

    def _connection(self, node: ast.Connection, by_name) -> Connection:
        def endpoint(ref: ast.Ref, outputs: bool):
            if len(ref.parts) != 2:
                _fail(Code.WRONG_KIND, "a connection end is written Component.port", ref.span)
            component = by_name.get(ref.parts[0].text)
            if component is None:
                _fail(Code.UNKNOWN_COMPONENT, f"'{ref.parts[0].text}' is not a component of "
                      "this system", ref.parts[0].span)
            ports = (*component.event_outputs, *component.signal_outputs) if outputs \
                else (*component.event_inputs, *component.signal_inputs)
            port = next((p for p in ports if p.name == ref.parts[1].text), None)
            if port is None:
                _fail(Code.UNKNOWN_NAME, f"'{component.name}' has no "
                      f"{'output' if outputs else 'input'} '{ref.parts[1].text}'",
                      ref.parts[1].span, _suggest(ref.parts[1].text, [p.name for p in ports]))
            return component, port

        source, output = endpoint(node.source, outputs=True)
        target, port = endpoint(node.target, outputs=False)
        mapping = {}
        for old, new in node.value_map:
            if not isinstance(output, EventPort):
                _fail(Code.CONNECTION_MISMATCH, "a value map needs discrete ports", old.span)
            if old.text not in output.values:
                _fail(Code.UNKNOWN_EVENT, f"'{old.text}' is not a value of output "
                      f"'{output.name}'", old.span)
            mapping[old.text] = new.text
        return self._check_ports(source, output, target, port, mapping, True, node.span)

    def _check_ports(self, source, output, target, port, mapping, explicit, span) -> Connection:
        where = f"'{source.name}.{output.name}' -> '{target.name}.{port.name}'"
        if isinstance(output, EventPort) != isinstance(port, EventPort):
            _fail(Code.CONNECTION_MISMATCH, f"{where} connects a discrete port to a "
                  "continuous one", span)
        if isinstance(output, EventPort):
            missing = [mapping.get(v, v) for v in output.values
                       if mapping.get(v, v) not in port.values]
            if missing:
                _fail(Code.CONNECTION_MISMATCH, f"{where}: input has no value "
                      f"{', '.join(repr(m) for m in missing)}", span,
                      hint="map values with 'connect A.out -> B.in { a -> b; }'")
            kind = "event"
        else:
            if output.dim != port.dim:
                _fail(Code.CONNECTION_MISMATCH, f"{where}: output has dimension {output.dim}, "
                      f"input {port.dim}", span)
            for unit_out, unit_in in zip(output.units, port.units):
                _check_units(unit_out, unit_in, span, where)
            kind = "signal"
        return Connection(source.name, output.name, target.name, port.name, kind, mapping,
                          explicit, span)

    # -- properties ----------------------------------------------------------
    def _property(self, item: ast.PropertyDecl) -> Property:
        binding = self.globals.lookup(item.system.text)
        if binding is None:
            _fail(Code.UNKNOWN_NAME, f"unknown system '{item.system.text}'", item.system.span,
                  _suggest(item.system.text, [n for n, b in self.globals.names.items()
                                              if isinstance(b, SystemBinding)]))
        if isinstance(binding, Poison):
            raise _Fail(None)
        if not isinstance(binding, SystemBinding):
            _fail(Code.WRONG_KIND, f"'{item.system.text}' is not a system", item.system.span)
        system = binding.system
        scope = Scope({c.name: AutomatonBinding(c, c.span) for c in system.components},
                      parent=self.globals)
        events: tuple[str, ...] = ()
        loop = None
        if item.loop is not None:
            loop = self._loop(item, scope, system)
        if item.kind == "bounded":
            predicate = self._loop_predicate(item.predicate, scope, system, loop)
        elif item.kind == "ctl":
            predicate = self._ctl(item.predicate, scope, system)
        elif item.predicate is None:
            predicate = None
        elif item.kind in ("deadlock_free", "entering"):
            predicate = self._mode_formula(item.predicate, scope, system)
            events = self._external_events(item.events, system)
        else:
            predicate = self._predicate(item.predicate, scope, system)
        constants = ExprBuilder(self.globals, allow_variables=False)
        within = None
        if item.within is not None:
            within = self._time(constants, item.within, "the bound of 'within'")
        options: dict[str, float] = {}
        spans: dict[str, ast.Span] = {}
        for option in item.options:
            spans[option.name.text] = option.value.span
            if option.name.text not in ("horizon", "step", "falsify"):
                _fail(Code.BAD_OPTION, f"unknown option '{option.name.text}'", option.name.span,
                      hint="options are: horizon, step, falsify")
            if option.name.text in options:
                _fail(Code.DUPLICATE_NAME, f"option '{option.name.text}' is set twice",
                      option.name.span)
            if option.name.text == "falsify":
                if item.kind != "always":
                    _fail(Code.BAD_OPTION, "'falsify' is an option of 'always' properties",
                          option.name.span)
                options["falsify"] = self._count(constants, option.value, "falsify")
            else:
                options[option.name.text] = self._time(constants, option.value,
                                                       option.name.text)
        length = options.get("horizon", within)
        if "step" in options and length is not None and length / options["step"] > MAX_STEPS:
            _fail(Code.TOO_LARGE, f"{length:g} s in steps of {options['step']:g} s is more "
                  f"than {MAX_STEPS:,} steps",
                  spans["step"], hint="take a larger step or a shorter horizon")
        return Property(item.name.text, system.name, PropertyKind(item.kind), predicate,
                        self.module.text_of(item.span), within, options.get("horizon"),
                        options.get("step"), item.span, events, loop, item.linearised,
                        int(options.get("falsify", 0)))

    def _loop(self, item: ast.PropertyDecl, scope: Scope, system: System) -> LoopQuery:
        decl = item.loop
        component = next((c for c in system.components if c.name == decl.component.text), None)
        if component is None:
            _fail(Code.UNKNOWN_COMPONENT, f"'{decl.component.text}' is not a component of "
                  f"system '{system.name}'", decl.component.span,
                  _suggest(decl.component.text, [c.name for c in system.components]))
        for mode in decl.modes:
            if mode.text not in component.modes:
                _fail(Code.UNKNOWN_MODE, f"'{component.name}' has no mode '{mode.text}'",
                      mode.span, _suggest(mode.text, component.modes))
        if not any(state.dim for state in component.states):
            _fail(Code.BAD_TEMPORAL, f"'{item.kind}' is about a mode's continuous flow, and "
                  f"'{component.name}' has no continuous state", decl.component.span)
        constants = ExprBuilder(self.globals, allow_variables=False)
        given: dict[str, np.ndarray] = {}
        for name, value in decl.given:
            port = next((p for p in component.signal_inputs if p.name == name.text), None)
            if port is None:
                _fail(Code.UNKNOWN_NAME, f"'{component.name}' has no signal input "
                      f"'{name.text}'", name.span,
                      _suggest(name.text, [p.name for p in component.signal_inputs]))
            if name.text in given:
                _fail(Code.DUPLICATE_NAME, f"input '{name.text}' is given twice", name.span)
            built = constants.build(value)
            if not isinstance(built, E.Const):
                _fail(Code.NOT_CONSTANT, "a given input must be a constant", value.span)
            if built.shape != (port.dim, 1):
                _fail(Code.DIMENSION_MISMATCH, f"input '{port.name}' has dimension {port.dim}, "
                      f"the value is {_dims(built.shape)}", value.span)
            _check_units(_common(port.units), built.unit, value.span, f"input '{port.name}'")
            given[name.text] = np.array(built.value, dtype=float)
        output, gamma, disturbance = None, None, None
        if item.kind == "hinf":
            if not any(d.name == decl.disturbance.text for d in component.disturbances):
                _fail(Code.UNKNOWN_NAME, f"'{component.name}' has no disturbance "
                      f"'{decl.disturbance.text}'", decl.disturbance.span,
                      _suggest(decl.disturbance.text, [d.name for d in component.disturbances]))
            disturbance = decl.disturbance.text
            output = ExprBuilder(scope, allow_variables=True).build(decl.output)
            if output.shape[1] != 1 or E.affine_form(output) is None:
                _fail(Code.NOT_LINEAR, "the output of 'hinf' must be an affine column vector",
                      decl.output.span)
            own = {f"{component.name}.{s.name}" for s in component.states}
            if not E.variables(output) <= own:
                _fail(Code.BAD_TEMPORAL, f"the output of 'hinf' may read only the states of "
                      f"'{component.name}'", decl.output.span)
            bound = constants.build(decl.bound)
            if not isinstance(bound, E.Const) or bound.shape != (1, 1) or \
                    bound.value[0, 0] <= 0:
                _fail(Code.NOT_CONSTANT, "the bound of 'hinf' must be a positive constant",
                      decl.bound.span)
            gamma = float(bound.value[0, 0])
        return LoopQuery(component.name, tuple(m.text for m in decl.modes), given, output,
                         disturbance, gamma, decl.linearised)

    def _loop_predicate(self, node, scope: Scope, system: System, loop: LoopQuery):
        """The predicate of ``bounded``: a conjunction of linear constraints on the states
        of the loop's component."""
        predicate = self._predicate(node, scope, system)
        own = {f"{loop.component}.{s.name}" for s in system.component(loop.component).states}
        stack = [predicate]
        while stack:
            part = stack.pop()
            if isinstance(part, And):
                stack.extend(part.operands)
            elif not isinstance(part, LinearConstraint) or not (
                    E.variables(part.lhs) | E.variables(part.rhs)) <= own:
                _fail(Code.BAD_TEMPORAL, "'bounded' needs a conjunction of linear constraints "
                      f"on the states of '{loop.component}'",
                      getattr(part, "span", node.span))
        return predicate

    def _ctl(self, node, scope: Scope, system: System):
        if isinstance(node, ast.CtlNot):
            return CtlNot(self._ctl(node.operand, scope, system))
        if isinstance(node, ast.CtlAnd):
            return CtlAnd(tuple(self._ctl(p, scope, system) for p in node.operands))
        if isinstance(node, ast.CtlOr):
            return CtlOr(tuple(self._ctl(p, scope, system) for p in node.operands))
        if isinstance(node, ast.CtlTemporal):
            return CtlTemporal(node.operator, self._ctl(node.operand, scope, system))
        if isinstance(node, ast.CtlUntil):
            return CtlUntil(node.quantifier, self._ctl(node.left, scope, system),
                            self._ctl(node.right, scope, system))
        return self._mode_formula(node.predicate, scope, system)

    def _mode_formula(self, node, scope: Scope, system: System):
        """A predicate whose atoms must all be mode predicates (``Comp in mode``)."""
        predicate = self._predicate(node, scope, system)
        stack = [predicate]
        while stack:
            part = stack.pop()
            if isinstance(part, (And, Or)):
                stack.extend(part.operands)
            elif isinstance(part, Not):
                stack.append(part.operand)
            elif not isinstance(part, ModePredicate):
                _fail(Code.BAD_TEMPORAL, "this property is checked on the product's modes, so "
                      "its atoms are mode predicates such as 'Comp in mode'", part.span
                      if hasattr(part, "span") else node.span,
                      hint="constraints on continuous states go in 'always', 'never' or "
                      "'eventually' properties")
        return predicate

    def _external_events(self, names, system: System) -> tuple[str, ...]:
        known = {v for c in system.components for p in c.event_inputs for v in p.values}
        for name in names:
            if name.text not in known:
                _fail(Code.UNKNOWN_EVENT, f"no component of '{system.name}' has an input "
                      f"event '{name.text}'", name.span, _suggest(name.text, sorted(known)))
        return tuple(n.text for n in names)

    def _time(self, builder: ExprBuilder, node: ast.Expr, what: str) -> float:
        value = builder.build(node)
        if not isinstance(value, E.Const) or value.shape != (1, 1):
            _fail(Code.NOT_CONSTANT, f"{what} must be a constant scalar time", node.span)
        _check_units(value.unit, SECOND, node.span, what)
        if value.value[0, 0] <= 0:
            _fail(Code.BAD_OPTION, f"{what} must be positive", node.span)
        return float(value.value[0, 0])

    def _count(self, builder: ExprBuilder, node: ast.Expr, what: str) -> int:
        value = builder.build(node)
        if not isinstance(value, E.Const) or value.shape != (1, 1):
            _fail(Code.NOT_CONSTANT, f"{what} must be a constant scalar count", node.span)
        _check_units(value.unit, DIMENSIONLESS, node.span, what)
        count = float(value.value[0, 0])
        if count < 0 or count != int(count):
            _fail(Code.BAD_OPTION, f"{what} must be a whole number, 0 or more", node.span)
        return int(count)

    def _predicate(self, node, scope: Scope, system: System):
        if isinstance(node, ast.PAnd):
            return And(tuple(self._predicate(p, scope, system) for p in node.operands))
        if isinstance(node, ast.POr):
            return Or(tuple(self._predicate(p, scope, system) for p in node.operands))
        if isinstance(node, ast.PNot):
            return Not(self._predicate(node.operand, scope, system))
        mode_predicate = self._mode_predicate(node, system)
        if mode_predicate is not None:
            return mode_predicate
        atoms = ConstraintBuilder(self.module, scope).atoms(node)
        return atoms[0] if len(atoms) == 1 else And(tuple(atoms))

    def _mode_predicate(self, node, system: System) -> ModePredicate | None:
        """``Comp in mode`` / ``Comp in {m1, m2}``, parsed as membership; None if not one."""
        if isinstance(node, ast.Member) and isinstance(node.set, ast.Ref):
            operand, modes = node.operand, (node.set,)
        elif isinstance(node, ast.PortIn):
            operand, modes = node.port, None
        else:
            return None
        if not (isinstance(operand, ast.Ref) and len(operand.parts) == 1):
            return None
        name = operand.parts[0].text
        component = next((c for c in system.components if c.name == name), None)
        if component is None:
            if isinstance(self.globals.lookup(name), AutomatonBinding):
                _fail(Code.UNKNOWN_COMPONENT, f"'{name}' is not a component of system "
                      f"'{system.name}'", operand.span,
                      _suggest(name, [c.name for c in system.components]))
            return None
        if modes is None:
            names = node.values
        else:
            ref = modes[0]
            if len(ref.parts) != 1:
                _fail(Code.WRONG_KIND, "expected a mode name after 'in'", ref.span)
            names = ref.parts
        for mode in names:
            if mode.text not in component.modes:
                _fail(Code.UNKNOWN_MODE, f"'{name}' has no mode '{mode.text}'", mode.span,
                      _suggest(mode.text, component.modes))
        return ModePredicate(name, frozenset(m.text for m in names),
                             self.module.text_of(node.span), node.span)


class _AutomatonBuilder:
    """Elaborate one automaton declaration."""

    def __init__(self, owner: Elaborator, item: ast.AutomatonDecl):
        self.owner = owner
        self.item = item
        self.module = owner.module
        self.scope = Scope({}, parent=owner.globals)
        self.failed = False
        self.states: dict[str, StateVector] = {}
        self.signal_inputs: dict[str, SignalPort] = {}
        self.disturbances: dict[str, Disturbance] = {}
        self.event_inputs: dict[str, EventPort] = {}
        self.event_outputs: dict[str, EventPort] = {}
        self.signal_outputs: dict[str, SignalPort] = {}
        self.fixed_outputs: dict[str, E.Expr] = {}
        self.input_values: dict[str, tuple[str, ast.Span]] = {}  # value -> (port, span)
        self.outputs_seen: dict[str, EventPort | SignalPort] = {}
        self.failed_outputs: set[str] = set()

    def report(self, failure: _Fail) -> None:
        self.failed = True
        self.owner.report(failure)

    def attempt(self, function, *args):
        try:
            return function(*args)
        except _Fail as failure:
            self.report(failure)
            return None

    def declare(self, name: ast.Name, binding: Binding, namespace: str = "variable") -> bool:
        table = self.scope.names if namespace == "variable" else self.outputs_seen
        if name.text in table:
            previous = table[name.text]
            line = previous.span.line if hasattr(previous, "span") else "?"
            self.report(_Fail(Diagnostic(Code.DUPLICATE_NAME, f"'{name.text}' is already "
                                         f"declared in '{self.item.name.text}' at line {line}",
                                         name.span)))
            return False
        table[name.text] = binding
        return True

    def build(self) -> HybridAutomaton | None:
        items = self.item.items
        modes = [i for i in items if isinstance(i, ast.ModeDecl)]
        mode_spans: dict[str, ast.Span] = {}
        for mode in modes:
            if mode.name.text in mode_spans:
                self.report(_Fail(Diagnostic(
                    Code.DUPLICATE_MODE, f"mode '{mode.name.text}' is already declared at line "
                    f"{mode_spans[mode.name.text].line}", mode.name.span)))
            else:
                mode_spans[mode.name.text] = mode.name.span
        self.mode_names = tuple(mode_spans)
        for item in items:
            if isinstance(item, (ast.ConstDecl, ast.LetDecl)):
                if item.name.text in self.scope.names:
                    self.declare(item.name, Poison(item.span))
                    continue
                errors = len(self.owner.diagnostics)
                self.owner._const(item, self.scope, allow_vars=isinstance(item, ast.LetDecl))
                if len(self.owner.diagnostics) > errors:
                    self.failed = True
            elif not isinstance(item, (ast.ModeDecl, ast.InitialDecl, ast.EdgeDecl)):
                try:
                    self._declaration(item)
                except _Fail as failure:
                    self.report(failure)
                    # later uses of the name must not report the same cause again
                    if isinstance(item, (ast.OutputEvent, ast.OutputSignal)):
                        self.failed_outputs.add(item.name.text)
                    else:
                        self.scope.names.setdefault(item.name.text, Poison(item.span))
        built_modes = {}
        for mode in modes:
            if mode.name.text in built_modes:
                continue
            result = self.attempt(self._mode, mode)
            if result is not None:
                built_modes[mode.name.text] = result
        init = [c for c in (self.attempt(self._initial, i) for i in items
                            if isinstance(i, ast.InitialDecl)) if c is not None]
        if not any(isinstance(i, ast.InitialDecl) for i in items):
            self.report(_Fail(Diagnostic(Code.NO_INITIAL_MODE, f"automaton "
                                         f"'{self.item.name.text}' has no initial mode",
                                         self.item.name.span,
                                         hint="add 'initial MODE { x in point(...); }'")))
        if not modes:
            self.report(_Fail(Diagnostic(Code.UNKNOWN_MODE, f"automaton "
                                         f"'{self.item.name.text}' has no modes",
                                         self.item.name.span)))
        edges = []
        for item in items:
            if isinstance(item, ast.EdgeDecl):
                found = self.attempt(self._edges, item)
                if found:
                    edges.extend(found)
        if self.failed:
            return None
        return HybridAutomaton(
            name=self.item.name.text, modes=built_modes, states=tuple(self.states.values()),
            event_inputs=tuple(self.event_inputs.values()),
            signal_inputs=tuple(self.signal_inputs.values()),
            disturbances=tuple(self.disturbances.values()),
            event_outputs=tuple(self.event_outputs.values()),
            signal_outputs=tuple(self.signal_outputs.values()),
            init=tuple(init), edges=tuple(edges), span=self.item.span)

    def _text(self, span: ast.Span) -> str:
        return self.module.text_of(span).rstrip(";").strip()

    # -- declarations --------------------------------------------------------
    def _declaration(self, item) -> None:
        if isinstance(item, ast.StateDecl):
            components, units = self.owner._shape(item.shape, item.name)
            if self.declare(item.name, VarBinding(item.name.text, E.VarKind.STATE, components,
                                                  units, item.span)):
                self.states[item.name.text] = StateVector(item.name.text, components, units,
                                                          item.span)
        elif isinstance(item, ast.InputSignal):
            components, units = self.owner._shape(item.shape, item.name)
            if self.declare(item.name, VarBinding(item.name.text, E.VarKind.INPUT, components,
                                                  units, item.span)):
                self.signal_inputs[item.name.text] = SignalPort(item.name.text, components, units,
                                                                item.span)
        elif isinstance(item, ast.InputDisturbance):
            components, units = self.owner._shape(item.shape, item.name)
            try:
                bound = ExprBuilder(self.scope, allow_variables=False).build_set(
                    item.set, _common(units))
            except _Fail:
                self.scope.names.setdefault(item.name.text, Poison(item.span))
                raise
            if bound.dim != len(components):
                _fail(Code.DIMENSION_MISMATCH, f"disturbance '{item.name.text}' has dimension "
                      f"{len(components)} but its bound has dimension {bound.dim}", item.set.span)
            if self.declare(item.name, VarBinding(item.name.text, E.VarKind.DISTURBANCE,
                                                  components, units, item.span)):
                self.disturbances[item.name.text] = Disturbance(item.name.text, components, units,
                                                                bound, item.span)
        elif isinstance(item, ast.InputEvent):
            values = self._values(item.values)
            for value in item.values:
                if value.text in self.input_values:
                    port, _ = self.input_values[value.text]
                    _fail(Code.DUPLICATE_NAME, f"value '{value.text}' already belongs to input "
                          f"'{port}'", value.span)
            if self.declare(item.name, PortBinding(item.name.text, values, item.span)):
                self.event_inputs[item.name.text] = EventPort(item.name.text, values, item.span)
                for value in item.values:
                    self.input_values[value.text] = (item.name.text, value.span)
        elif isinstance(item, ast.OutputEvent):
            if item.values is None:
                port = EventPort(item.name.text, self.mode_names, item.span, is_mode=True)
            else:
                port = EventPort(item.name.text, self._values(item.values), item.span)
            if self.declare(item.name, port, namespace="output"):
                self.event_outputs[item.name.text] = port
        elif isinstance(item, ast.OutputSignal):
            components, units = self.owner._shape(item.shape, item.name)
            port = SignalPort(item.name.text, components, units, item.span)
            if not self.declare(item.name, port, namespace="output"):
                return
            self.signal_outputs[item.name.text] = port
            if item.value is not None:
                self.fixed_outputs[item.name.text] = self._signal_value(port, item.value)

    def _values(self, names: tuple[ast.Name, ...]) -> tuple[str, ...]:
        """The listed values without repeats; a repeat is reported, the port still declared."""
        seen: list[str] = []
        for name in names:
            if name.text in seen:
                self.report(_Fail(Diagnostic(Code.DUPLICATE_NAME,
                                             f"value '{name.text}' is listed twice", name.span)))
            else:
                seen.append(name.text)
        return tuple(seen)

    def _signal_value(self, port: SignalPort, node: ast.Expr) -> E.Expr:
        value = ExprBuilder(self.scope, allow_variables=True).build(node)
        if value.shape != (port.dim, 1):
            _fail(Code.DIMENSION_MISMATCH, f"output '{port.name}' has dimension {port.dim}, "
                  f"the value is {_dims(value.shape)}", node.span)
        read = sorted(v for v in E.variables(value) if v not in self.states)
        if read:
            _fail(Code.WRONG_KIND, f"an output map h(v, x) reads only states; this one reads "
                  f"'{read[0]}'", node.span,
                  hint="outputs depend on the mode and the state (Definition 3.2), which "
                  "rules out algebraic loops")
        _check_units(_common(port.units), value.unit, node.span, f"output '{port.name}'")
        return value

    # -- modes ---------------------------------------------------------------
    def _mode(self, node: ast.ModeDecl) -> Mode:
        failed = False
        flows: dict[str, ast.FlowEq] = {}
        component_flows: dict[str, dict[int, tuple[E.Expr, ast.FlowEq]]] = {}
        whole: dict[str, tuple[E.Expr, ast.FlowEq]] = {}
        atoms = []
        event_values: dict[str, str] = {}
        signal_values: dict[str, E.Expr] = {}
        assigned: dict[str, ast.Span] = {}
        exprs = ExprBuilder(self.scope, allow_variables=True)
        constraints = ConstraintBuilder(self.module, self.scope)
        for block in node.blocks:
            if isinstance(block, ast.FlowBlock):
                for eq in block.equations:
                    try:
                        self._flow(eq, exprs, whole, component_flows, flows)
                    except _Fail as failure:
                        self.report(failure)
                        failed = True
            elif isinstance(block, ast.InvBlock):
                for constraint in block.constraints:
                    try:
                        atoms.extend(constraints.atoms(constraint))
                    except _Fail as failure:
                        self.report(failure)
                        failed = True
            else:
                for eq in block.equations:
                    try:
                        self._output(eq, exprs, event_values, signal_values, assigned)
                    except _Fail as failure:
                        self.report(failure)
                        failed = True
        mode_flows: dict[str, Flow] = {}
        for state in self.states.values():
            if state.name in whole:
                rhs, eq = whole[state.name]
                mode_flows[state.name] = Flow(state.name, rhs, self._text(eq.span), eq.span)
            elif state.name in component_flows:
                parts = component_flows[state.name]
                missing = [state.components[i] for i in range(state.dim) if i not in parts]
                if missing and failed:
                    continue  # a flow equation of this mode failed and was reported
                if missing:
                    self.report(_Fail(Diagnostic(
                        Code.MISSING_FLOW, f"mode '{node.name.text}' gives no flow for "
                        f"{', '.join(state.name + '.' + m for m in missing)}", node.name.span)))
                    failed = True
                    continue
                rows = tuple((parts[i][0],) for i in range(state.dim))
                rhs = E.Block((state.dim, 1), None, rows)
                if all(isinstance(r[0], E.Const) for r in rows):
                    rhs = E.Const((state.dim, 1), None, np.vstack([r[0].value for r in rows]))
                first = parts[0][1]
                text = "; ".join(self._text(parts[i][1].span) for i in range(state.dim))
                mode_flows[state.name] = Flow(state.name, rhs, text, first.span)
            elif not failed:
                self.report(_Fail(Diagnostic(
                    Code.MISSING_FLOW, f"mode '{node.name.text}' gives no flow for state "
                    f"'{state.name}'", node.name.span,
                    hint=f"write 'der({state.name}) = 0' if it is constant here")))
                failed = True
        for name in self.signal_outputs:
            if name in self.fixed_outputs:
                signal_values[name] = self.fixed_outputs[name]
            elif name not in signal_values and not failed:
                self.report(_Fail(Diagnostic(
                    Code.MISSING_OUTPUT, f"mode '{node.name.text}' sets no value for output "
                    f"'{name}'", node.name.span)))
                failed = True
        for name, port in self.event_outputs.items():
            if port.is_mode:
                event_values[name] = node.name.text
        if failed:
            raise _Fail(None)
        return Mode(node.name.text, mode_flows, Conjunction(tuple(atoms)), event_values,
                    signal_values, node.span)

    def _flow(self, eq: ast.FlowEq, exprs, whole, component_flows, flows) -> None:
        target = eq.target
        state = self.states.get(target.parts[0].text)
        if state is None:
            binding = self.scope.lookup(target.parts[0].text)
            if binding is None:
                _fail(Code.UNKNOWN_NAME, f"unknown state '{target.parts[0].text}'",
                      target.parts[0].span, _suggest(target.parts[0].text, self.states))
            if isinstance(binding, Poison):
                raise _Fail(None)
            _fail(Code.WRONG_KIND, f"'{target.parts[0].text}' is not a state; der() applies to "
                  "states", target.span)
        if len(target.parts) > 2:
            _fail(Code.WRONG_KIND, f"'{target.text}' is not a state component", target.span)
        key = target.text
        if key in flows or (len(target.parts) == 2 and state.name in whole) or \
                (len(target.parts) == 1 and state.name in component_flows):
            previous = flows.get(key) or flows.get(state.name) or next(
                iter(component_flows[state.name].values()))[1]
            _fail(Code.FLOW_TWICE, f"the flow of '{key}' is already given at line "
                  f"{previous.span.line}", eq.span)
        flows[key] = eq
        rhs = exprs.build(eq.value)
        if len(target.parts) == 1:
            shape, unit = (state.dim, 1), _common(state.units)
        else:
            component = target.parts[1].text
            if component not in state.components:
                _fail(Code.UNKNOWN_NAME, f"'{state.name}' has no component '{component}'",
                      target.parts[1].span, "its components are " + ", ".join(state.components))
            index = state.components.index(component)
            shape, unit = (1, 1), state.units[index]
        if isinstance(rhs, E.Const) and rhs.shape == (1, 1) and rhs.value[0, 0] == 0:
            rhs = E.Const(shape, rhs.unit, np.zeros(shape))   # 0 for a vector, its unit kept
        if rhs.shape != shape:
            _fail(Code.DIMENSION_MISMATCH, f"der({key}) is {_dims(shape)} but the right-hand side "
                  f"is {_dims(rhs.shape)}", eq.value.span)
        if unit is not None and rhs.unit is not None:
            rate = unit * SECOND.inverse()
            if not rate.same_dimension(rhs.unit):
                _fail(Code.UNIT_MISMATCH, f"der({key}) has unit '{rate}' but the right-hand side "
                      f"has '{rhs.unit}'", eq.value.span)
        if len(target.parts) == 1:
            whole[state.name] = (rhs, eq)
        else:
            component_flows.setdefault(state.name, {})[index] = (rhs, eq)

    def _output(self, eq: ast.OutputEq, exprs, event_values, signal_values, assigned) -> None:
        name = eq.name.text
        if name in self.failed_outputs:
            raise _Fail(None)
        if name in assigned:
            _fail(Code.OUTPUT_DRIVEN_TWICE, f"output '{name}' is already set at line "
                  f"{assigned[name].line}", eq.name.span)
        if name in self.fixed_outputs or (name in self.event_outputs
                                          and self.event_outputs[name].is_mode):
            _fail(Code.OUTPUT_DRIVEN_TWICE, f"output '{name}' is already set where it is "
                  "declared", eq.name.span)
        assigned[name] = eq.name.span
        if name in self.event_outputs:
            port = self.event_outputs[name]
            value = eq.value
            if not (isinstance(value, ast.Ref) and len(value.parts) == 1):
                _fail(Code.WRONG_KIND, f"discrete output '{name}' takes one of its values",
                      value.span)
            if value.parts[0].text not in port.values:
                _fail(Code.UNKNOWN_EVENT, f"'{value.parts[0].text}' is not a value of output "
                      f"'{name}'", value.span, "its values are " + ", ".join(port.values))
            event_values[name] = value.parts[0].text
        elif name in self.signal_outputs:
            signal_values[name] = self._signal_value(self.signal_outputs[name], eq.value)
        else:
            _fail(Code.UNKNOWN_NAME, f"'{name}' is not an output of '{self.item.name.text}'",
                  eq.name.span, _suggest(name, [*self.event_outputs, *self.signal_outputs]))

    # -- Init ----------------------------------------------------------------
    def _initial(self, node: ast.InitialDecl) -> InitialCondition:
        if node.mode.text not in self.mode_names:
            _fail(Code.UNKNOWN_MODE, f"unknown mode '{node.mode.text}'", node.mode.span,
                  _suggest(node.mode.text, self.mode_names))
        sets: dict[str, ConvexSet] = {}
        builder = ExprBuilder(self.scope, allow_variables=False)
        for eq in node.equations:
            name = eq.target.parts[0].text
            state = self.states.get(name)
            if state is None:
                binding = self.scope.lookup(name)
                if isinstance(binding, Poison):
                    raise _Fail(None)
                _fail(Code.UNKNOWN_NAME if binding is None else Code.WRONG_KIND,
                      f"'{name}' is not a state of '{self.item.name.text}'", eq.target.span)
            if len(eq.target.parts) != 1:
                _fail(Code.WRONG_KIND, "give the initial set of the whole vector "
                      f"'{name}'", eq.target.span)
            if name in sets:
                _fail(Code.DUPLICATE_NAME, f"initial set of '{name}' is given twice",
                      eq.target.span)
            bound = builder.build_set(eq.set, _common(state.units))
            if bound.dim != state.dim:
                _fail(Code.DIMENSION_MISMATCH, f"state '{name}' has dimension {state.dim} but its "
                      f"initial set has dimension {bound.dim}", eq.set.span)
            sets[name] = bound
        missing = [s for s in self.states if s not in sets]
        if missing:
            _fail(Code.MISSING_INITIAL_SET, f"no initial set for {', '.join(missing)} in "
                  f"mode '{node.mode.text}'", node.mode.span)
        return InitialCondition(node.mode.text, sets, node.span)

    # -- E, Guard, Reset -----------------------------------------------------
    def _edges(self, node: ast.EdgeDecl) -> list[Edge]:
        for name in (node.source, node.target):
            if name is not None and name.text not in self.mode_names:
                _fail(Code.UNKNOWN_MODE, f"edge {'from' if name is node.source else 'to'} "
                      f"unknown mode '{name.text}'", name.span,
                      _suggest(name.text, self.mode_names))
        trigger = None
        if node.trigger:
            ports = set()
            for value in node.trigger:
                if value.text not in self.input_values:
                    _fail(Code.UNKNOWN_EVENT, f"'{value.text}' is not a value of any discrete "
                          f"input of '{self.item.name.text}'", value.span,
                          _suggest(value.text, self.input_values))
                ports.add(self.input_values[value.text][0])
            if len(ports) > 1:
                _fail(Code.WRONG_KIND, "the events of one edge must come from one input port",
                      node.trigger[0].span)
            port = ports.pop()
            first, last = node.trigger[0].span, node.trigger[-1].span
            span = ast.Span(first.path, first.line, first.column, last.end_line, last.end_column)
            trigger = DiscreteCondition(port, frozenset(v.text for v in node.trigger),
                                        "on " + ", ".join(v.text for v in node.trigger), span)
        constraints = ConstraintBuilder(self.module, self.scope)
        atoms = []
        for constraint in node.guard:
            atoms.extend(constraints.atoms(constraint))
        reset, reset_text = self._reset(node)
        sources = self.mode_names if node.source is None else (node.source.text,)
        return [Edge(source, node.target.text, trigger, Conjunction(tuple(atoms)), reset,
                     reset_text, node.span)
                for source in sources if node.source is not None or source != node.target.text]

    def _reset(self, node: ast.EdgeDecl) -> tuple[dict[str, E.Expr], str]:
        exprs = ExprBuilder(self.scope, allow_variables=True)
        whole: dict[str, E.Expr] = {}
        parts: dict[str, dict[int, E.Expr]] = {}
        for eq in node.reset:
            name = eq.target.parts[0].text
            state = self.states.get(name)
            if state is None:
                _fail(Code.UNKNOWN_NAME if self.scope.lookup(name) is None else Code.WRONG_KIND,
                      f"'{name}' is not a state; only states can be reset", eq.target.span)
            value = exprs.build(eq.value)
            if any(v in self.disturbances for v in E.variables(value)):
                _fail(Code.WRONG_KIND, "a reset may not read a disturbance", eq.value.span)
            if len(eq.target.parts) == 1:
                shape, unit = (state.dim, 1), _common(state.units)
                if name in whole or name in parts:
                    _fail(Code.DUPLICATE_NAME, f"'{name}' is reset twice", eq.target.span)
            else:
                component = eq.target.parts[1].text
                if len(eq.target.parts) > 2 or component not in state.components:
                    _fail(Code.UNKNOWN_NAME, f"'{state.name}' has no component '{component}'",
                          eq.target.span)
                index = state.components.index(component)
                shape, unit = (1, 1), state.units[index]
                if name in whole or index in parts.get(name, {}):
                    _fail(Code.DUPLICATE_NAME, f"'{eq.target.text}' is reset twice",
                          eq.target.span)
            if isinstance(value, E.Const) and value.shape == (1, 1) and shape != (1, 1) and \
                    value.value[0, 0] == 0:
                value = E.Const(shape, None, np.zeros(shape))
            if value.shape != shape:
                _fail(Code.DIMENSION_MISMATCH, f"'{eq.target.text}' is {_dims(shape)} but its new "
                      f"value is {_dims(value.shape)}", eq.value.span)
            if E.affine_form(value) is None:
                _fail(Code.NOT_LINEAR, "resets must be affine", eq.value.span)
            _check_units(unit, value.unit, eq.span, f"reset of '{eq.target.text}'")
            if len(eq.target.parts) == 1:
                whole[name] = value
            else:
                parts.setdefault(name, {})[index] = value
        for name, given in parts.items():
            state = self.states[name]
            rows = tuple((given[i],) if i in given else
                         (E.Var((1, 1), state.units[i], name, E.VarKind.STATE, state.dim, i),)
                         for i in range(state.dim))
            whole[name] = E.Block((state.dim, 1), None, rows)
        text = "; ".join(self._text(eq.span) for eq in node.reset) or "identity"
        return whole, text


def _common(units: tuple[Unit | None, ...]) -> Unit | None:
    if units and all(u is not None and u == units[0] for u in units):
        return units[0]
    return None
