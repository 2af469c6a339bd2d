"""Typed expressions over the continuous variables of an automaton.

An expression has a shape ``(rows, cols)`` and, where known, a unit. Parts
without variables are folded into :class:`Const` during elaboration, so what
remains mentions states, continuous inputs or disturbances. Two questions are
answered here for the rest of hhv:

* :func:`affine_form`: is the expression affine in the variables, and with
  which coefficient matrices? (flows, guards, invariants, resets);
* :func:`evaluate`: its value for given variable values (simulation, tests).

Known nonlinear terms (``sin``/``cos`` of state components, as in the
paper's rotation Omega(Theta)) stay in the tree as :class:`Apply` nodes and
products of non-constant factors, so later analyses can enclose them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import replace as replace_fields
from enum import Enum
from typing import Callable

import numpy as np

from hhv.model.units import Unit


class VarKind(str, Enum):
    """What a variable is, in the paper's tuple: X, U_C, or a disturbance input."""

    STATE = "state"
    INPUT = "input"
    DISTURBANCE = "disturbance"


@dataclass(frozen=True, eq=False)
class Expr:
    """Base of typed expressions. ``shape`` is (rows, cols); ``unit`` may be None."""

    shape: tuple[int, int]
    unit: Unit | None


@dataclass(frozen=True, eq=False)
class Const(Expr):
    value: np.ndarray = field(default=None)

    def __post_init__(self):
        value = np.array(self.value, dtype=float, copy=True).reshape(self.shape)
        value.setflags(write=False)
        object.__setattr__(self, "value", value)


@dataclass(frozen=True, eq=False)
class Var(Expr):
    """A whole vector variable (``index`` None) or one of its components."""

    name: str = ""
    kind: VarKind = VarKind.STATE
    dim: int = 1
    index: int | None = None


@dataclass(frozen=True, eq=False)
class Add(Expr):
    terms: tuple[Expr, ...] = ()


@dataclass(frozen=True, eq=False)
class Neg(Expr):
    operand: Expr = None


@dataclass(frozen=True, eq=False)
class Mul(Expr):
    """Matrix product, or scaling when either factor is 1x1."""

    left: Expr = None
    right: Expr = None


@dataclass(frozen=True, eq=False)
class Div(Expr):
    """Division by a scalar."""

    numerator: Expr = None
    denominator: Expr = None


@dataclass(frozen=True, eq=False)
class Transpose(Expr):
    operand: Expr = None


@dataclass(frozen=True, eq=False)
class Block(Expr):
    """Block matrix ``[a, b; c, d]``: rows of blocks with matching heights and widths."""

    rows: tuple[tuple[Expr, ...], ...] = ()


@dataclass(frozen=True, eq=False)
class Apply(Expr):
    """An elementwise function of a 1x1 argument: sin, cos, tan, sqrt, exp, abs."""

    function: str = ""
    operand: Expr = None


ELEMENTWISE = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan,
    "sqrt": np.sqrt, "exp": np.exp, "abs": np.abs,
}


def children(expr: Expr) -> tuple[Expr, ...]:
    """The direct sub-expressions of ``expr``."""
    if isinstance(expr, Add):
        return expr.terms
    if isinstance(expr, (Neg, Transpose, Apply)):
        return (expr.operand,)
    if isinstance(expr, Mul):
        return (expr.left, expr.right)
    if isinstance(expr, Div):
        return (expr.numerator, expr.denominator)
    if isinstance(expr, Block):
        return tuple(b for row in expr.rows for b in row)
    return ()


def variables(expr: Expr) -> set[str]:
    """Names of the vector variables that ``expr`` mentions."""
    found: set[str] = set()
    stack = [expr]
    while stack:
        node = stack.pop()
        if isinstance(node, Var):
            found.add(node.name)
        stack.extend(children(node))
    return found


def substitute(expr: Expr, replace: Callable[[Var], Expr | None]) -> Expr:
    """``expr`` with each vector variable ``v`` replaced by ``replace(v)``.

    ``replace`` receives the variable (its ``index`` ignored) and returns the
    column expression that stands for the whole vector, or None to keep it.
    A component ``v[i]`` becomes row i of the replacement. Used by the
    composition operator to put another component's output map h in place of
    a connected input, and to qualify names.
    """
    if isinstance(expr, Var):
        whole = replace(expr)
        if whole is None:
            return expr
        if expr.index is None:
            return whole
        row = np.zeros((1, expr.dim))
        row[0, expr.index] = 1.0
        return Mul((1, 1), expr.unit, Const((1, expr.dim), None, row), whole)
    if isinstance(expr, Const):
        return expr
    if isinstance(expr, Add):
        return replace_fields(expr, terms=tuple(substitute(t, replace) for t in expr.terms))
    if isinstance(expr, (Neg, Transpose, Apply)):
        return replace_fields(expr, operand=substitute(expr.operand, replace))
    if isinstance(expr, Mul):
        return replace_fields(expr, left=substitute(expr.left, replace),
                              right=substitute(expr.right, replace))
    if isinstance(expr, Div):
        return replace_fields(expr, numerator=substitute(expr.numerator, replace),
                              denominator=substitute(expr.denominator, replace))
    if isinstance(expr, Block):
        return replace_fields(expr, rows=tuple(tuple(substitute(b, replace) for b in row)
                                               for row in expr.rows))
    raise TypeError(f"not an expression: {expr!r}")


def evaluate(expr: Expr, values: dict[str, np.ndarray], memo: dict | None = None) -> np.ndarray:
    """Value of ``expr`` with each vector variable taken from ``values`` (SI units).

    Values may be complex: the complex-step derivative of :mod:`hhv.control.loop`
    evaluates flows at x + i h e_k. A sub-expression that the tree shares (a ``let``
    such as the paper's Omega(Theta), used in several flows) is evaluated once per
    ``memo``: pass one dict to evaluate several expressions at the same ``values``.
    """
    return _evaluate(expr, values, {} if memo is None else memo)


def _evaluate(expr: Expr, values: dict[str, np.ndarray], memo: dict) -> np.ndarray:
    found = memo.get(id(expr))
    if found is not None:
        return found[1]
    rule = _RULES.get(type(expr))
    if rule is None:
        raise TypeError(f"not an expression: {expr!r}")
    value = rule(expr, values, memo)
    memo[id(expr)] = (expr, value)      # the node is kept, so its id is not reused
    return value


def _variable(expr: Var, values, memo) -> np.ndarray:
    vector = np.asarray(values[expr.name])
    vector = vector.astype(complex if np.iscomplexobj(vector) else float).reshape(expr.dim, 1)
    return vector if expr.index is None else vector[expr.index:expr.index + 1, :]


def _sum(expr: Add, values, memo) -> np.ndarray:
    value = _evaluate(expr.terms[0], values, memo)
    for term in expr.terms[1:]:
        value = value + _evaluate(term, values, memo)
    return value


def _product_value(expr: Mul, values, memo) -> np.ndarray:
    left, right = _evaluate(expr.left, values, memo), _evaluate(expr.right, values, memo)
    return left * right if left.shape == (1, 1) or right.shape == (1, 1) else left @ right


_RULES = {
    Const: lambda e, v, m: e.value,
    Var: _variable,
    Add: _sum,
    Neg: lambda e, v, m: -_evaluate(e.operand, v, m),
    Mul: _product_value,
    Div: lambda e, v, m: _evaluate(e.numerator, v, m) / _evaluate(e.denominator, v, m),
    Transpose: lambda e, v, m: _evaluate(e.operand, v, m).T,
    Block: lambda e, v, m: np.concatenate(
        [np.concatenate([_evaluate(b, v, m) for b in row], axis=1) for row in e.rows], axis=0),
    Apply: lambda e, v, m: ELEMENTWISE[e.function](_evaluate(e.operand, v, m)),
}
"""How :func:`evaluate` computes each kind of node from its children's values."""


@dataclass(frozen=True, eq=False)
class AffineForm:
    """``sum_k coefficients[k] @ v_k + constant`` for vector variables ``v_k``.

    ``coefficients`` maps a variable name to a matrix of shape
    (rows, dim of the variable); ``constant`` has shape (rows, 1).
    """

    coefficients: dict[str, np.ndarray]
    constant: np.ndarray

    @property
    def rows(self) -> int:
        return self.constant.shape[0]

    def coefficient(self, name: str, dim: int) -> np.ndarray:
        """The coefficient matrix of ``name`` (zeros when it does not appear)."""
        found = self.coefficients.get(name)
        return np.zeros((self.rows, dim)) if found is None else found

    def matrix(self, layout: dict[str, int]) -> np.ndarray:
        """The coefficients stacked over the variables of ``layout`` (name -> dimension,
        in order): a (rows, sum of dimensions) matrix. A variable outside ``layout``
        raises KeyError with its name."""
        offsets, total = {}, 0
        for name, dim in layout.items():
            offsets[name] = total
            total += dim
        matrix = np.zeros((self.rows, total))
        for name, coefficient in self.coefficients.items():
            start = offsets[name]
            matrix[:, start:start + coefficient.shape[1]] += coefficient
        return matrix

    def scaled(self, factor: np.ndarray) -> "AffineForm":
        """``factor @ self`` for a constant matrix, or ``factor * self`` for a scalar."""
        if factor.shape == (1, 1):
            return AffineForm({k: factor[0, 0] * v for k, v in self.coefficients.items()},
                              factor[0, 0] * self.constant)
        return AffineForm({k: factor @ v for k, v in self.coefficients.items()},
                          factor @ self.constant)

    def value(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The form at the given variable values (a column)."""
        total = self.constant.astype(float)
        for name, coefficient in self.coefficients.items():
            total = total + coefficient @ np.asarray(values[name], dtype=float).reshape(-1, 1)
        return total

    def plus(self, other: "AffineForm") -> "AffineForm":
        merged = dict(self.coefficients)
        for name, value in other.coefficients.items():
            merged[name] = merged[name] + value if name in merged else value
        return AffineForm(merged, self.constant + other.constant)


def affine_form(expr: Expr) -> AffineForm | None:
    """Decompose a column expression into an :class:`AffineForm`, or None if nonlinear."""
    if expr.shape[1] != 1:
        return None
    return _affine(expr)


def _affine(expr: Expr) -> AffineForm | None:
    rows = expr.shape[0]
    if isinstance(expr, Const):
        if expr.shape[1] != 1:
            return None
        return AffineForm({}, expr.value.copy())
    if isinstance(expr, Var):
        if expr.index is None:
            coefficient = np.eye(expr.dim)
        else:
            coefficient = np.zeros((1, expr.dim))
            coefficient[0, expr.index] = 1.0
        return AffineForm({expr.name: coefficient}, np.zeros((rows, 1)))
    if isinstance(expr, Add):
        forms = [_affine(t) for t in expr.terms]
        if any(f is None for f in forms):
            return None
        total = forms[0]
        for f in forms[1:]:
            total = total.plus(f)
        return total
    if isinstance(expr, Neg):
        inner = _affine(expr.operand)
        return None if inner is None else inner.scaled(-np.ones((1, 1)))
    if isinstance(expr, Mul):
        left, right = expr.left, expr.right
        if isinstance(left, Const):
            inner = _affine(right)
            return None if inner is None else inner.scaled(left.value)
        if isinstance(right, Const):
            if right.shape == (1, 1) or left.shape == (1, 1):
                # e * c, or a scalar e times a constant column c: c @ e
                inner = _affine(left)
                return None if inner is None else inner.scaled(right.value)
            if isinstance(left, Transpose) and expr.shape == (1, 1):
                # e' * c  =  c' * e  for a column e
                inner = _affine(left.operand)
                return None if inner is None else inner.scaled(right.value.T)
        return None
    if isinstance(expr, Div):
        if not isinstance(expr.denominator, Const):
            return None
        inner = _affine(expr.numerator)
        return None if inner is None else inner.scaled(1.0 / expr.denominator.value)
    if isinstance(expr, Block):
        if any(len(row) != 1 for row in expr.rows):
            return None
        forms = [_affine(row[0]) for row in expr.rows]
        if any(f is None for f in forms):
            return None
        names = sorted({n for f in forms for n in f.coefficients})
        dims = {}
        for f in forms:
            for n, c in f.coefficients.items():
                dims[n] = c.shape[1]
        return AffineForm(
            {n: np.vstack([f.coefficient(n, dims[n]) for f in forms]) for n in names},
            np.vstack([f.constant for f in forms]),
        )
    return None


def render(expr: Expr) -> str:
    """A compact text form, for messages and reports."""
    if isinstance(expr, Const):
        if expr.shape == (1, 1):
            return f"{expr.value[0, 0]:g}"
        return f"<{expr.shape[0]}x{expr.shape[1]} constant>"
    if isinstance(expr, Var):
        return expr.name if expr.index is None else f"{expr.name}[{expr.index}]"
    if isinstance(expr, Add):
        return "(" + " + ".join(render(t) for t in expr.terms) + ")"
    if isinstance(expr, Neg):
        return "-" + render(expr.operand)
    if isinstance(expr, Mul):
        return f"{render(expr.left)}*{render(expr.right)}"
    if isinstance(expr, Div):
        return f"{render(expr.numerator)}/{render(expr.denominator)}"
    if isinstance(expr, Transpose):
        return render(expr.operand) + "'"
    if isinstance(expr, Block):
        return "[" + "; ".join(", ".join(render(b) for b in row) for row in expr.rows) + "]"
    if isinstance(expr, Apply):
        return f"{expr.function}({render(expr.operand)})"
    return repr(expr)


@dataclass(frozen=True, eq=False)
class Atom:
    """A nonlinear atom ``function(argument)`` of an affine scalar argument, e.g.
    cos(x_in.theta). Two atoms are equal when the function and the argument's
    coefficients are."""

    function: str
    argument: AffineForm

    @property
    def key(self) -> tuple:
        found = self.__dict__.get("_key")
        if found is None:
            found = (self.function, float(self.argument.constant[0, 0]),
                     tuple(sorted((n, c.tobytes())
                                  for n, c in self.argument.coefficients.items())))
            object.__setattr__(self, "_key", found)
        return found

    def __eq__(self, other) -> bool:
        return isinstance(other, Atom) and self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)

    def __lt__(self, other: "Atom") -> bool:
        return self.key < other.key


@dataclass(frozen=True, eq=False)
class AtomPolynomial:
    """``sum over monomials m of  m(atoms) * coefficient[m]``; a monomial is a sorted
    tuple of :class:`Atom` s, () the constant monomial 1.

    A column expression's coefficients are :class:`AffineForm` s (affine in the
    variables); any other shape's are constant matrices. This is the form of
    the paper's flows x_out' = Omega'(Theta) C x_in: products of sines and
    cosines of the angles, each times a linear function of the states.
    """

    shape: tuple[int, int]
    terms: dict

    def is_constant(self) -> bool:
        return all(isinstance(v, np.ndarray) or not v.coefficients for v in self.terms.values())

    def atoms(self) -> list[Atom]:
        """The distinct atoms, in their order (the same in every process, unlike a
        set's, whose order follows the hash seed)."""
        return sorted({a for monomial in self.terms for a in monomial})

    def value(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The polynomial at the given variable values (for tests and simulation)."""
        total = np.zeros(self.shape)
        for monomial, coefficient in self.terms.items():
            factor = 1.0
            for atom in monomial:
                factor *= float(ELEMENTWISE[atom.function](atom.argument.value(values))[0, 0])
            part = coefficient if isinstance(coefficient, np.ndarray) else coefficient.value(values)
            total = total + factor * part
        return total


def atom_polynomial(expr: Expr) -> AtomPolynomial | None:
    """``expr`` as a polynomial in its nonlinear atoms with affine coefficients, or
    None when it is not of that form (a product of two variable factors, an
    atom of a nonlinear argument, a division by a variable)."""
    return _poly(expr)


def _as_matrix(value, shape) -> np.ndarray:
    """A constant coefficient as a matrix of ``shape``."""
    return value if isinstance(value, np.ndarray) else value.constant.reshape(shape)


def _normal(shape, terms: dict) -> AtomPolynomial:
    """Column polynomials keep AffineForm coefficients, the others matrices."""
    fixed = {}
    for monomial, value in terms.items():
        if shape[1] == 1 and isinstance(value, np.ndarray):
            value = AffineForm({}, value.reshape(shape).copy())
        fixed[monomial] = value
    return AtomPolynomial(shape, fixed)


def _add_values(a, b):
    if isinstance(a, np.ndarray):
        return a + b
    return a.plus(b)


def _product(a, b):
    """The coefficient of the product of two terms, or None if it is not affine
    (both factors depend on the variables, or the shapes need a variable matrix)."""
    a_var = not isinstance(a, np.ndarray) and bool(a.coefficients)
    b_var = not isinstance(b, np.ndarray) and bool(b.coefficients)
    ma = a if isinstance(a, np.ndarray) else a.constant
    mb = b if isinstance(b, np.ndarray) else b.constant
    if a_var and b_var:
        return None
    if not a_var and not b_var:
        return ma * mb if ma.shape == (1, 1) or mb.shape == (1, 1) else ma @ mb
    if b_var:
        if ma.shape == (1, 1) or ma.shape[1] == b.rows:
            return b.scaled(ma)      # constant @ affine column, or a scalar times it
        return None                  # a matrix times a scalar form: not a column
    if mb.shape == (1, 1) or (a.rows == 1 and mb.shape[1] == 1):
        return a.scaled(mb)          # affine times a scalar, or a scalar affine times a column
    return None


def _poly(expr: Expr) -> AtomPolynomial | None:
    shape = expr.shape
    if isinstance(expr, (Const, Var)):
        if isinstance(expr, Const):
            return _normal(shape, {(): expr.value.copy()})
        if shape[1] != 1:
            return None
        return _normal(shape, {(): _affine(expr)})
    if isinstance(expr, Add):
        parts = [_poly(t) for t in expr.terms]
        if any(p is None for p in parts):
            return None
        terms: dict = {}
        for part in parts:
            for monomial, value in part.terms.items():
                terms[monomial] = (_add_values(terms[monomial], value)
                                   if monomial in terms else value)
        return _normal(shape, terms)
    if isinstance(expr, Neg):
        inner = _poly(expr.operand)
        if inner is None:
            return None
        return _normal(shape, {m: (-v if isinstance(v, np.ndarray) else v.scaled(-np.ones((1, 1))))
                               for m, v in inner.terms.items()})
    if isinstance(expr, Mul):
        left, right = _poly(expr.left), _poly(expr.right)
        if left is None or right is None:
            return None
        terms = {}
        for ml, vl in left.terms.items():
            for mr, vr in right.terms.items():
                value = _product(vl, vr)
                if value is None:
                    return None
                monomial = tuple(sorted(ml + mr))
                terms[monomial] = (_add_values(terms[monomial], value)
                                   if monomial in terms else value)
        return _normal(shape, terms)
    if isinstance(expr, Div):
        if not isinstance(expr.denominator, Const):
            return None
        inner = _poly(expr.numerator)
        if inner is None:
            return None
        factor = 1.0 / expr.denominator.value
        return _normal(shape, {m: (v * factor if isinstance(v, np.ndarray) else v.scaled(factor))
                               for m, v in inner.terms.items()})
    if isinstance(expr, Transpose):
        inner = _poly(expr.operand)
        if inner is None:
            return None
        if inner.is_constant():
            return _normal(shape, {m: _as_matrix(v, expr.operand.shape).T
                                   for m, v in inner.terms.items()})
        return inner if shape == (1, 1) else None
    if isinstance(expr, Block):
        blocks = [[_poly(b) for b in row] for row in expr.rows]
        if any(b is None for row in blocks for b in row):
            return None
        # sorted, not a set: a set's order follows the hash seed
        monomials = sorted({m for row in blocks for b in row for m in b.terms})
        if shape[1] == 1:
            parts = [row[0] for row in blocks]
            terms = {}
            for m in monomials:
                forms = [p.terms.get(m, AffineForm({}, np.zeros((p.shape[0], 1))))
                         for p in parts]
                names = sorted({n for f in forms for n in f.coefficients})
                dims = {n: c.shape[1] for f in forms for n, c in f.coefficients.items()}
                terms[m] = AffineForm(
                    {n: np.vstack([f.coefficient(n, dims[n]) for f in forms]) for n in names},
                    np.vstack([f.constant for f in forms]))
            return _normal(shape, terms)
        if not all(b.is_constant() for row in blocks for b in row):
            return None
        terms = {}
        for m in monomials:
            terms[m] = np.block([[_as_matrix(b.terms[m], b.shape) if m in b.terms
                                  else np.zeros(b.shape) for b in row] for row in blocks])
        return _normal(shape, terms)
    if isinstance(expr, Apply):
        inner = _poly(expr.operand)
        if inner is None or set(inner.terms) - {()}:
            return None
        argument = inner.terms.get((), AffineForm({}, np.zeros((1, 1))))
        if not argument.coefficients:
            value = ELEMENTWISE[expr.function](argument.constant)
            return _normal(shape, {(): value})
        return _normal(shape, {(Atom(expr.function, argument),): np.ones((1, 1))})
    return None
