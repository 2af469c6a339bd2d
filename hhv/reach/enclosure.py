"""Sound linear enclosures of flows that are polynomials in nonlinear atoms.

The paper's output kinematics x_out' = Omega'(Theta) C x_in and the pc law
u = F x_in + G Omega(Theta) Kp (r - x_out) are, after composition, polynomials
in sines and cosines of the angles whose coefficients are affine in the states
(:class:`hhv.model.expr.AtomPolynomial`):

    f(x) = sum_m  m(x) l_m(x),   m a product of atoms, l_m affine.

For any numbers c_m, f(x) = sum_m c_m l_m(x) + r(x) with the remainder
r(x) = sum_m (m(x) - c_m) l_m(x). hhv takes c_m = m at the centre of the
atoms' argument intervals (the small-angle model when those are centred at 0)
and, for every state in a set X where each argument lies in its interval and
each l_m in its range,

    r(x) in R = sum_m [m(X) - c_m] * [l_m(X)],

evaluated in interval arithmetic with outward rounding (mpmath.iv; the image of
each sine, cosine, tangent, exponential and square root widened by two units in the
last place, as mpmath's are not all rounded outwards: its exp's upper end was measured
below the true value by half a unit), so R encloses the remainder rigorously. The flow
is then the linear flow x' = sum_m c_m l_m(x) with the extra bounded input r in R, an
interval-matrix enclosure in the sense of Althoff's conservative linearisation (HSCC 2008),
except that the remainder is bounded through the *ranges of the forms l_m*
rather than the box of the states: the pc law's l_m is the tracking error
r - x_out, small even when r and x_out each range over metres.

The ranges over X are not known before the reachable set is: hhv.check closes
the circle by an assume-guarantee iteration (docs/reachability.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from mpmath import iv

from hhv.model.expr import AffineForm, Atom, AtomPolynomial

_INTERVAL = {"sin": iv.sin, "cos": iv.cos, "tan": iv.tan, "exp": iv.exp, "sqrt": iv.sqrt}
_WIDEN_ULPS = 2   # units in the last place added on each side of a function's image
_POINT = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "sqrt": np.sqrt}
_DERIVATIVE = {"sin": np.cos, "cos": lambda t: -np.sin(t), "tan": lambda t: 1 + np.tan(t) ** 2,
               "exp": np.exp, "sqrt": lambda t: 0.5 / np.sqrt(t)}


def image(function: str, low: float, high: float):
    """An interval (mpmath.iv) that contains function(x) for every x in [low, high]:
    mpmath's image, widened outwards by _WIDEN_ULPS units in the last place."""
    found = _INTERVAL[function](iv.mpf([low, high]))
    a, b = float(found.a), float(found.b)
    for _ in range(_WIDEN_ULPS):
        a, b = np.nextafter(a, -np.inf), np.nextafter(b, np.inf)
    return iv.mpf([a, b])


class NotEnclosable(Exception):
    """The polynomial has an atom or a form that this enclosure cannot bound."""


class Unbounded(Exception):
    """An atom's argument range leaves the atom's domain or reaches a pole (sqrt of a
    negative number, tan at pi/2): no finite remainder or centre."""


@dataclass(frozen=True)
class Form:
    """The linear function a.x + b of the stacked states x, scaled so that
    max |a_i| = 1 and the first nonzero a_i is positive; ``key`` identifies it."""

    a: np.ndarray
    b: float

    @property
    def key(self) -> bytes:
        """Exact: forms that differ in any bit keep their own ranges."""
        return np.append(self.a, self.b).tobytes()


def normalised(a: np.ndarray, b: float) -> tuple[Form, float] | None:
    """(form, s) with a.x + b = s (form.a.x + form.b), or None if a is zero."""
    nonzero = np.flatnonzero(a)
    if nonzero.size == 0:
        return None
    s = float(np.max(np.abs(a)))
    if a[nonzero[0]] < 0:
        s = -s
    return Form(a / s, b / s), s


def _scaled_interval(bounds: tuple[float, float], s: float):
    """s [low, high], rounded outwards."""
    return iv.mpf([bounds[0], bounds[1]]) * iv.mpf(s)


class FlowEnclosure:
    """The flows of one mode: affine rows as they are, polynomial rows enclosed.

    ``polynomials`` maps a state (its offset in the stacked vector) to its
    flow polynomial; ``layout`` is the stacked states (name -> dimension), and
    ``components`` names each stacked component for messages (``name[i]`` if not given).
    """

    def __init__(self, polynomials: dict[int, AtomPolynomial], layout: dict[str, int],
                 components: list[str] | None = None):
        self.layout = layout
        self.components = components or [f"{name}[{i}]" for name, dim in layout.items()
                                          for i in range(dim)]
        self.polynomials = polynomials
        self.arguments: dict[Atom, tuple[Form, float]] = {}
        self.rows: list[tuple[int, tuple, AffineForm]] = []   # (offset, monomial, l_m)
        for offset, polynomial in polynomials.items():
            for atom in polynomial.atoms():
                if atom.function not in _INTERVAL:
                    raise NotEnclosable(f"{atom.function} has no interval enclosure here")
                form = self._form(atom.argument, 0)
                if form is None:
                    raise NotEnclosable(f"the argument of {atom.function} does not "
                                        "depend on the states (write it as a constant)")
                self.arguments[atom] = form
            for monomial, coefficient in polynomial.terms.items():
                if monomial:
                    self.rows.append((offset, monomial, coefficient))
        try:
            matrices = [c.matrix(layout) for _o, _m, c in self.rows]
        except KeyError as name:
            raise NotEnclosable(f"{name} is not a state") from None
        # field() in a few array operations: the atoms' arguments as one matrix, the
        # atoms of one function side by side, and for each distinct monomial m the
        # matrix [L_m | k_m] of its coefficients l_m(x) = L_m x + k_m
        n = sum(layout.values())
        atoms = sorted(self.arguments, key=lambda a: a.function)      # stable
        index = {a: i for i, a in enumerate(atoms)}
        self._argument = np.array([self.arguments[a][1] * self.arguments[a][0].a
                                   for a in atoms]).reshape(-1, n)
        self._offset = np.array([self.arguments[a][1] * self.arguments[a][0].b
                                 for a in atoms])
        self._functions = []         # (function, first, end): its atoms are side by side
        for name in sorted({a.function for a in atoms}):
            where = [i for i, a in enumerate(atoms) if a.function == name]
            self._functions.append((_POINT[name], where[0], where[-1] + 1))
        distinct = {m: j for j, m in enumerate(dict.fromkeys(m for _o, m, _c in self.rows))}
        degree = max((len(m) for m in distinct), default=0)
        self._monomials = np.array([[index[a] for a in m] + [len(atoms)] * (degree - len(m))
                                    for m in distinct], dtype=int).reshape(-1, degree)
        terms = np.zeros((n, len(distinct), n + 1))
        for (offset, monomial, c), matrix in zip(self.rows, matrices):
            rows = slice(offset, offset + c.rows)
            terms[rows, distinct[monomial], :n] += matrix
            terms[rows, distinct[monomial], n] += c.constant[:, 0]
        self._terms = terms.reshape(n, -1)

    def field(self, A: np.ndarray, u: np.ndarray):
        """The function y -> A y + u + (the enclosed terms at y), exact up to rounding
        (simulation calls it some ten thousand times a run, so it takes a few array
        operations): with the monomial 1 carrying [A | u] and each distinct monomial
        m of the atoms the matrix [L_m | k_m] of its coefficient l_m(y) = L_m y + k_m,

            f(y) = [A | u | L_1 | k_1 | ... | L_M | k_M] ((1, m_1(y), ..., m_M(y)) (x) (y, 1)),

        with (x) the Kronecker product."""
        matrix = np.hstack([np.asarray(A, dtype=float),
                            np.asarray(u, dtype=float).reshape(-1, 1), self._terms])
        argument, offset, functions = self._argument, self._offset, self._functions
        monomials, one = self._monomials, np.ones(1)

        def f(y: np.ndarray) -> np.ndarray:
            arguments = argument @ y + offset
            atoms = np.concatenate([g(arguments[a:b]) for g, a, b in functions] + [one])
            factors = np.concatenate((one, atoms[monomials].prod(axis=1)))
            return matrix @ np.multiply.outer(factors, np.concatenate((y, one))).ravel()

        return f

    def _form(self, affine: AffineForm, row: int) -> tuple[Form, float] | None:
        try:
            a = affine.matrix(self.layout)[row]
        except KeyError as name:
            raise NotEnclosable(f"{name} is not a state") from None
        return normalised(a, float(affine.constant[row, 0]))

    def forms(self) -> list[Form]:
        """Every linear function whose range the remainder needs (deduplicated)."""
        found: dict[bytes, Form] = {}
        for form, _s in self.arguments.values():
            found[form.key] = form
        for _offset, _monomial, coefficient in self.rows:
            for i in range(coefficient.rows):
                pair = self._form(coefficient, i)
                if pair is not None:
                    found[pair[0].key] = pair[0]
        return list(found.values())

    def _argument_range(self, atom: Atom, ranges) -> tuple[float, float]:
        form, s = self.arguments[atom]
        scaled = _scaled_interval(ranges[form.key], s)
        return float(scaled.a), float(scaled.b)

    def widest_argument(self, ranges) -> tuple[str, tuple[float, float]]:
        """The atom argument with the widest range: (its text, its range)."""
        def width(a: Atom) -> float:
            low, high = self._argument_range(a, ranges)
            return high - low

        atom = max(self.arguments, key=width)
        form, s = self.arguments[atom]
        terms = [(s * form.a[i], self.components[i]) for i in np.flatnonzero(form.a)]
        text = " + ".join(name if k == 1 else f"-{name}" if k == -1 else f"{k:.3g} {name}"
                          for k, name in terms)
        return text, self._argument_range(atom, ranges)

    def contains_zero(self, ranges) -> bool:
        """Every atom's argument range contains the argument's value at zero states."""
        for atom, (form, s) in self.arguments.items():
            low, high = self._argument_range(atom, ranges)
            if not low <= s * form.b <= high:
                return False
        return True

    def centre(self, ranges) -> dict[Atom, float]:
        """c for each atom: its value at the centre of its argument's range, or at
        zero states when no range is known (the small-angle model)."""
        found = {}
        for atom, (form, s) in self.arguments.items():
            if ranges is None:
                argument = s * form.b
            else:
                low, high = self._argument_range(atom, ranges)
                argument = 0.5 * (low + high)
            with np.errstate(all="ignore"):
                value = float(_POINT[atom.function](argument))
            if not np.isfinite(value):
                raise Unbounded(f"{atom.function} at {argument:.4g}, the centre of its "
                                "argument's range, is not a finite number")
            found[atom] = value
        return found

    def linear_part(self, n: int, centre: dict[Atom, float]) -> tuple[np.ndarray, np.ndarray]:
        """(A, c) of x' = A x + c over the polynomial rows, with every monomial at c_m."""
        A, c = np.zeros((n, n)), np.zeros(n)
        for offset, polynomial in self.polynomials.items():
            for monomial, coefficient in polynomial.terms.items():
                factor = float(np.prod([centre[a] for a in monomial])) if monomial else 1.0
                rows = slice(offset, offset + coefficient.rows)
                A[rows] += factor * coefficient.matrix(self.layout)
                c[rows] += factor * coefficient.constant[:, 0]
        return A, c

    def taylor(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(A, c) of the first-order Taylor polynomial at zero states of the polynomial
        rows: each term m(x) l_m(x) becomes m(0) l_m(x) + l_m(0) grad m(0).x, so that
        der(p) = sin(th) becomes th, and sin(th) v (v a state) becomes 0. Unbounded
        where an atom or its derivative is not finite at zero (sqrt(x) at x = 0)."""
        centre = self.centre(None)
        A, c = self.linear_part(n, centre)
        for offset, polynomial in self.polynomials.items():
            for monomial, coefficient in polynomial.terms.items():
                if not monomial or not np.any(coefficient.constant):
                    continue
                grad = np.zeros(n)      # the product rule, position by position
                for i, atom in enumerate(monomial):
                    others = [centre[b] for j, b in enumerate(monomial) if j != i]
                    grad += float(np.prod(others)) * self._gradient(atom)
                rows = slice(offset, offset + coefficient.rows)
                A[rows] += np.outer(coefficient.constant[:, 0], grad)
        return A, c

    def _gradient(self, atom: Atom) -> np.ndarray:
        """The gradient of the atom at zero states."""
        form, s = self.arguments[atom]
        with np.errstate(all="ignore"):
            slope = float(_DERIVATIVE[atom.function](s * form.b))
        if not np.isfinite(slope):
            raise Unbounded(f"the derivative of {atom.function} at {s * form.b:.4g} "
                            "(zero states) is not a finite number")
        return slope * s * form.a

    def remainder(self, n: int, centre: dict[Atom, float], ranges) -> tuple[np.ndarray,
                                                                             np.ndarray]:
        """(low, high) of the remainder box R over the states where every form lies
        in ``ranges`` (form key -> (low, high)), outward rounded."""
        total = [iv.mpf(0) for _ in range(n)]
        atoms = {}
        for a in self.arguments:
            low, high = self._argument_range(a, ranges)
            try:
                atoms[a] = image(a.function, low, high)
            except (ValueError, ZeroDivisionError):     # mpmath's ComplexResult included
                raise Unbounded(f"{a.function} over [{low:.4g}, {high:.4g}] leaves its "
                                "domain") from None
        for offset, monomial, coefficient in self.rows:
            product = iv.mpf(1)
            for atom in monomial:
                product = product * atoms[atom]
            factor = product - iv.mpf(float(np.prod([centre[a] for a in monomial])))
            for i in range(coefficient.rows):
                pair = self._form(coefficient, i)
                if pair is None:
                    value = factor * iv.mpf(float(coefficient.constant[i, 0]))
                else:
                    form, s = pair
                    value = factor * _scaled_interval(ranges[form.key], s)
                total[offset + i] += value
        # iv works at double precision, so its endpoints are floats, rounded outwards
        low = np.array([float(t.a) for t in total])
        high = np.array([float(t.b) for t in total])
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise Unbounded("an atom reaches a pole over its argument's range (tan at "
                            "pi/2) or a term is unbounded")
        return low, high
