"""The floating-point rounding of the reachable sets: an allowance off every margin, and
the error of each product carried forward by the flow (docs/reachability.md 2).

The sets are computed in floating point, not in interval arithmetic. Two estimates
from the standard error bounds stand for the rounding:

* **carried**: each step of a flowpipe (x -> Phi x + v) and each reset (x -> M x + c)
  adds to the set, as one more input, a box that bounds the error of that product,
  :func:`product_error`, and for a step the error of Phi and of the drift themselves,
  measured in long double (:func:`exponential_error`). The later steps and resets map that box like any input, so an
  early error grows as the dynamics make it grow (a non-normal reset applied 25 times,
  ||M^25|| = 4.5e9, turns an error of 1e-16 into one of 1e-7);
* **allowed**: a margin must also exceed :func:`rounding_allowance`, the errors of all
  the products added up without amplification, over the largest state: it covers what
  the carried boxes do not (the supports, cuts and hulls computed from the sets, and
  the guess of the extents), at the price of counting the products twice.

Neither is an interval enclosure: both use the bound |fl(M x) - M x| <= gamma_(n+1)
|M| |x| (Higham 2002, 3.5) with a factor ROUNDING_STEPS for the matrix exponential and
the sums.
"""

from __future__ import annotations

import numpy as np

UNIT_ROUNDOFF = np.finfo(float).eps / 2

ROUNDING_STEPS = 4.0
"""The allowance for the floating-point rounding of the sets, per unit of ||a||_1 of a
row a.x <= b, is ROUNDING_STEPS (K + P)(n + 2) u m: K steps of the horizon and P
visits, each a product by a matrix of n columns (|fl(M x) - M x| <= gamma_(n+1) |M|
|x|, Higham 2002, 3.5), u the unit roundoff, and m the largest state or term of a
product (|Phi| |x| of the steps, |M| |x| + |c| of the resets) so far; the factor 4 for
the matrix exponential and the sums. The search widens every invariant and guard row
that it cuts by it; the checks take it off every margin."""


def rounding_allowance(magnitude: float, n: int, steps: float) -> float:
    """ROUNDING_STEPS's allowance for ``steps`` products over states up to ``magnitude``."""
    return ROUNDING_STEPS * steps * (n + 2) * UNIT_ROUNDOFF * magnitude


EXTENDED = np.finfo(np.longdouble).eps < np.finfo(float).eps
"""Whether numpy's long double is wider than the double (80-bit on x86-64 Linux), so that
:func:`exponential_error` can measure the exponential's error; where it is not
(Windows, ARM macOS), that error is taken as zero."""

TAYLOR_TERMS = 24
"""Terms of the extended-precision Taylor series, after scaling the block to a 1-norm
below 1/16 (the remainder is below 16^-25 / 25!, far below the long double's 1e-19)."""


def exponential_error(A: np.ndarray, u: np.ndarray, delta: float, Phi: np.ndarray,
                      drift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The errors |Phi - e^(delta A)| (entrywise) and |drift - Phi1(A, delta) u| of a step
    computed in doubles (scipy's expm of the Van Loan block [[delta A, delta u], [0, 0]]),
    measured against the same block's exponential in long double: a Taylor series after
    scaling and squaring, whose own error is some 1e-19 of the double's scale. A
    measurement, not a bound; zeros where the long double is the double (EXTENDED).
    Its cost is that of some 30 long double products of order n + 1, which numpy does
    without BLAS: 3 ms at n = 28, 14 ms at n = 48, 0.12 s at n = 100 (2026-12-22), once
    per flowpipe of a visit."""
    n = A.shape[0]
    if not EXTENDED:
        return np.zeros((n, n)), np.zeros(n)
    block = np.zeros((n + 1, n + 1), dtype=np.longdouble)
    block[:n, :n] = np.asarray(A, dtype=np.longdouble) * np.longdouble(delta)
    block[:n, n] = np.asarray(u, dtype=np.longdouble) * np.longdouble(delta)
    norm = float(np.abs(block).sum(axis=0).max(initial=0.0))
    squarings = max(0, int(np.ceil(np.log2(norm))) + 4) if norm > 0 else 0
    scaled = block / np.longdouble(2.0) ** squarings
    term = total = np.eye(n + 1, dtype=np.longdouble)
    for k in range(1, TAYLOR_TERMS + 1):
        term = term @ scaled / k
        total = total + term
    for _ in range(squarings):
        total = total @ total
    exact_Phi, exact_drift = total[:n, :n], total[:n, n]
    return (np.abs(Phi - exact_Phi).astype(float), np.abs(drift - exact_drift).astype(float))


def product_error(M: np.ndarray, extent: np.ndarray, c: np.ndarray | None = None
                  ) -> np.ndarray:
    """Per component, a bound of the floating-point error of M x + c over every x with
    |x_j| <= extent_j: ROUNDING_STEPS (n + 2) u (|M| extent + |c|)_i. A row computed
    exactly has none: one with no term (the value is c_i), or with the single term
    x_j times a power of two (a copy, a sign, a doubling) and c_i = 0."""
    M = np.asarray(M, dtype=float)
    n = M.shape[1]
    offset = np.zeros(M.shape[0]) if c is None else np.abs(np.asarray(c, dtype=float))
    error = ROUNDING_STEPS * (n + 2) * UNIT_ROUNDOFF * (np.abs(M) @ extent + offset)
    terms = np.count_nonzero(M, axis=1)
    mantissa, _exponent = np.frexp(np.abs(M).max(axis=1, initial=0.0))
    exact = (terms == 0) | ((terms == 1) & (mantissa == 0.5) & (offset == 0))
    error[exact] = 0.0
    return error
