"""The floating-point rounding of the reachable sets: an allowance off every margin, and
the error of each product carried forward by the flow (docs/reachability.md 2).

The sets are computed in floating point, not in interval arithmetic. Two estimates
from the standard error bounds stand for the rounding:

* **carried**: each step of a flowpipe (x -> Phi x + v) and each reset (x -> M x + c)
  adds to the set, as one more input, a box that bounds the error of that product,
  :func:`product_error`. The later steps and resets map that box like any input, so an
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
