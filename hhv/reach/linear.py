"""Reachable sets of x' = A x + u, u(t) in U (any measurable input), x(0) in X0,
over [0, N delta], sound in dense time.

With Phi = e^{delta A}, U split into its centre u_c and U0 = U - u_c, and
drift = Phi1(A, delta) u_c (the exact effect of the constant centre over a step,
Phi1 = int_0^delta e^{As} ds):

    Omega_0     = CH(X0, Phi X0 + drift + delta U0) + E          contains x([0, delta]),
    Omega_{k+1} = Phi Omega_k + V,  V = drift + V0,
                  and Omega_k contains x([k delta, (k+1) delta]).

The box E and the boxes of V bound the remainders: of the interpolation of e^{At} x0
between x0 and Phi x0, of the constant input's path, and (in Omega_0) of the
time-varying part. :class:`Discretisation` intersects the infinity-norm terms of
Girard (HSCC 2005) and Le Guernic and Girard (NAHS 2010), the entrywise Phi2(|A|)
boxes of Frehse et al. (CAV 2011) over the vector field A x + u_c, and, on stiff
steps, a bound from the sampled flow (:func:`_sampled_chord`). V0, the varying input's
effect over a step, is the zonotope of its input moments (:func:`_moments`, the
input Taylor terms of CORA); on stiff steps (delta ||A|| > 10), or where that
zonotope would be large (MOMENT_BUDGET), it is delta U0 + box(step), the
integral's mean plus its remainder box.

* :func:`reach_zonotope` (GLGM06 style, wrapping-free): Omega_k = Phi^k Omega_0 +
  S_k, where the homogeneous part Phi^k Omega_0 is mapped exactly (Omega_0 reduced
  once for the explicit sets; its number of generators never grows) and the input
  part S_{k+1} = S_k + Phi^k V is reduced to a bounded order after each sum; the
  reduction errors add up but are never multiplied by Phi again.
* :func:`reach_support` (LGG09 style): no set is formed. For a direction l,
  rho(l, Omega_k) = rho((Phi')^k l, Omega_0) + sum_{i<k} rho((Phi')^i l, V),
  with rho(l, V) = l'drift + rho(l, V0), for the template
  directions or for any direction on demand; this scales to hundreds of
  variables with matrix-vector products.

The convex hull of Omega_0 is enclosed as in Girard 2005 (zonotopes: only the
combinations of x with its own image are needed) or evaluated exactly (support
functions: the larger of the two sets' values). Rounding errors of the matrix
exponential and of the products (relative ~1e-15 per step) are not enclosed by
interval arithmetic; :func:`reach_zonotope` can carry an estimate of them as one more
input (``extent``, :mod:`hhv.reach.rounding`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import expm, matrix_balance

from hhv.reach.rounding import exponential_error, product_error
from hhv.sets import Box, ConvexSet, Point, Zonotope, to_zonotope
from hhv.sets.basic import girard_generators


def _norm(matrix: np.ndarray) -> float:
    return float(np.max(np.abs(matrix).sum(axis=1))) if matrix.size else 0.0


def _sup_norm(region: ConvexSet) -> float:
    """sup over the set of ||x||_inf, from its interval hull (exact for boxes/zonotopes)."""
    hull = region.interval_hull()
    return float(np.max(np.maximum(np.abs(hull.low), np.abs(hull.high)), initial=0.0))


class DiscretisationError(ValueError):
    """The error terms of a step could not be bounded (overflow, or an inconsistency):
    the flowpipe cannot be computed at this step."""


@dataclass(frozen=True)
class Discretisation:
    """Phi = e^{delta A}, the exact effect of U's centre over a step, and the radii of the
    error boxes: ``first`` for Omega_0, ``step`` for the input term of each step.

    U is split into its centre u_c and U0 = U - u_c. The centre, constant, is
    integrated exactly: ``drift`` = Phi1(A, delta) u_c with Phi1(A, delta) =
    int_0^delta e^{As} ds. Only U0 varies in time and needs a remainder. Each
    radius is the smaller, componentwise, of two sound bounds: the scalars alpha,
    beta of the module docstring (infinity norm; beta for U0), and the boxes of
    Frehse et al. (SpaceEx, CAV 2011), which use |A| entrywise and stay small for
    stiff systems whose norm is large:

        first = Phi2c |A (A X0 + u_c)| + Phi2(|A|, delta) |A U0|,
        step  = Phi2(|A|, delta) |A U0|,
        Phi2(M, delta) = sum_{i>=2} delta^i M^{i-2} / i!,
        Phi2c = Phi2(|A|, delta) - (3/8) delta^2 I   (the first term at a quarter: the
                distance of e^{At}x from the chord [x, Phi x] has max(l - l^2) = 1/4),

    with |.| over a set its largest absolute values (interval hull); A X0 + u_c is the
    vector field over X0, so the box measures the deviation from the equilibrium, not
    the absolute state. On steps with delta rho(|A|) > STIFF the first box is also
    intersected with the sampled bound of :func:`_sampled_chord` (the flow itself on a
    grid, which stays of the size of |x| where delta rho(|A|) >> 1 and the Phi2 series
    explodes), and the input boxes with W|U0| + delta|U0| (W >= int |e^{As}| ds). The
    first box may then be off-centre: ``first_centre`` + [-first, first]. Then
    Omega_0 = CH(X0, Phi X0 + drift + delta U0) + first_centre + box(first) and
    V = drift + V0, with V0 = ``inputs`` (the input moments) when U0 is a zonotope and
    the step is not stiff, else delta U0 + box(step).
    """

    delta: float
    Phi: np.ndarray
    drift: np.ndarray
    U0: ConvexSet
    first_centre: np.ndarray
    first: np.ndarray
    step: np.ndarray
    inputs: Zonotope | None = None
    carried: np.ndarray | None = None   # the box of each step's rounding, carried as an
    #                                     input (hhv.reach.rounding; None: not carried)

    def input_supports(self, directions: np.ndarray) -> np.ndarray:
        """rho(l, V - drift) for each row l: the varying input's effect over one step
        (and the box of its rounding, if carried)."""
        if self.inputs is not None:
            out = _supports(self.inputs, directions)
        else:
            out = self.delta * _supports(self.U0, directions) + np.abs(directions) @ self.step
        return out if self.carried is None else out + np.abs(directions) @ self.carried

    @staticmethod
    def of(A: np.ndarray, X0: ConvexSet, U: ConvexSet, delta: float) -> "Discretisation":
        n = A.shape[0]
        centre = np.asarray(U.center, dtype=float)
        U0 = U.minkowski_sum(Zonotope(-centre, np.zeros((n, 0))))
        a = _norm(A)
        # e^{da} - 1 - da, without cancellation (infinite where it overflows)
        growth = math.expm1(delta * a) - delta * a if delta * a < 700 else math.inf
        alpha = beta = 0.0
        if a > 0:
            alpha = growth * (_sup_norm(X0) + _sup_norm(U) / a)
            if _sup_norm(U0) > 0:
                beta = growth * _sup_norm(U0) / a
        # |A (A x + u_c)| over X0: A times the vector field, so the box measures the
        # motion, not the state
        pushed = _largest(X0.linear_map(A).minkowski_sum(Point(centre)).linear_map(A))
        varying, along = _phi2_times(np.abs(A), np.column_stack(
            [_largest(U0.linear_map(A)), pushed]), delta).T
        Phi, drift = flow_step(A, centre, delta)
        # Off the chord between x and Phi x, the distance of x(t) is the series
        # sum_{i>=2} delta^i/i! (l^i - l) A^(i-1) (A x + u_c) (l = t/delta): it depends on
        # the vector field at x, not on x itself. Its t^2 term is off by at most
        # max(l - l^2) = 1/4 of delta^2/2: Phi2's first term counts a quarter there.
        chord = along - 0.375 * delta * delta * pushed
        first = np.minimum(alpha, chord + varying)
        step = np.minimum(beta, varying)
        low, high = -first, first
        if _radius_exceeds(np.abs(A), STIFF / delta):
            # stiff step: the sampled flow bounds the chord's distance, and the input's
            # effect int e^{As} u0 lies in [-W|U0|, W|U0|]; measured from the mean of u0
            # over the step (the reference of the boxes above) it is W|U0| + delta |U0| off
            sampled_low, sampled_high, W = _sampled_chord(A, centre, delta, X0)
            measured = W @ _largest(U0) + delta * _largest(U0)
            varying = np.minimum(varying, measured)
            step = np.minimum(step, measured)
            low = np.maximum(low, sampled_low - varying)
            high = np.minimum(high, sampled_high + varying)
            # both boxes contain the distance, so they meet, up to rounding (where they
            # cross by that much, the box spans both ends)
            if np.any(low > high + 1e-9 * (1.0 + np.abs(low) + np.abs(high))):
                raise DiscretisationError(
                    f"the two bounds of the first set's error disagree at delta = {delta}"
                    " (an internal inconsistency): take a smaller step")
        first_centre, first = (low + high) / 2, np.abs(high - low) / 2
        if not (np.all(np.isfinite(first)) and np.all(np.isfinite(step))):
            raise DiscretisationError(f"the discretisation error is not finite at delta = "
                                      f"{delta}: take a smaller step")
        if np.any(step < 0):
            raise DiscretisationError(f"a negative error radius at delta = {delta} (an "
                                      "internal inconsistency): take a smaller step")
        Z0 = to_zonotope(U0)
        inputs = None
        if Z0 is not None and delta * _norm(A) <= 0.5 * MAX_SUBSTEPS:
            inputs = _moments(A, Z0.G, delta)
        return Discretisation(delta, Phi, drift, U0, first_centre, first, step,
                              inputs)


MOMENT_ORDER = 5.0
"""Generators per dimension kept in the one-step input zonotope (Girard reduction)."""
MAX_SUBSTEPS = 20
"""Stiff steps (delta ||A|| > 10) keep delta U0 + box(step): the entrywise Phi2(|A|) box
stays small where the sub-steps of the moments would be many."""
MOMENT_BUDGET = 100_000
"""Entries of V0's generator matrix above which delta U0 + box(step) is kept, for speed:
each step costs a product with it per direction (ISS, 270 states: 364,500 entries, five
times slower for a bound 5 % tighter)."""


def _moments(A: np.ndarray, G: np.ndarray, delta: float) -> Zonotope | None:
    """A zonotope containing int_0^delta e^{A r} u(r) dr for every measurable u with
    values in the zonotope <0, G> (the varying input U0).

    On a sub-step h (with h ||A|| <= 1/2), the integral is sum_i A^i int_0^h r^i/i!
    u(r) dr, and each weighted mean int r^i/i! u lies in h^(i+1)/(i+1)! U0 (U0 is
    convex and symmetric), so it lies in the sum of the sets h^(i+1)/(i+1)! A^i U0
    for i <= eta plus a box for the tail, whose infinity norm is at most
    h (h a)^(eta+1) e^(ha) / (eta+2)! max|U0| (a = ||A||_inf). These are the input
    Taylor terms of CORA's linear reachability (Althoff, PhD thesis 2010, sec. 3.2).
    The step is the sum of its sub-steps, e^{A j h} V_h for j < s. The result is
    reduced to MOMENT_ORDER generators per dimension (Girard), which encloses it.
    None when its generator matrix would exceed MOMENT_BUDGET entries.
    """
    n = A.shape[0]
    if G.shape[1] == 0 or not np.any(G):
        return Zonotope(np.zeros(n), np.zeros((n, 0)))
    a = _norm(A)
    subs = max(1, int(math.ceil(delta * a / 0.5)))
    h = delta / subs
    eta, tail = 0, math.inf
    while eta < 30:
        tail = (h * a) ** (eta + 1) / math.factorial(eta + 2) * math.exp(h * a)
        if tail <= 1e-10:
            break
        eta += 1
    count = subs * ((eta + 1) * G.shape[1] + n)
    if n * min(count, int(np.floor(MOMENT_ORDER * n))) > MOMENT_BUDGET:
        return None
    parts, term = [], G.astype(float)
    for i in range(eta + 1):
        parts.append(term * (h ** (i + 1) / math.factorial(i + 1)))
        term = A @ term
    radius = h * tail * float(np.abs(G).sum(axis=1).max())
    parts.append(np.eye(n) * radius)
    sub_step = np.hstack(parts)
    E = expm(A * h)
    moved, blocks = sub_step, []
    for _ in range(subs):
        blocks.append(moved)
        moved = E @ moved
    return Zonotope(np.zeros(n), np.hstack(blocks)).reduce(MOMENT_ORDER)


STIFF = 0.5
"""Steps with delta rho(|A|) above this also take the sampled bound of the first set
(:func:`_sampled_chord`); below it the Phi2 series converges fast and is as tight."""


def spectral_radius(M: np.ndarray) -> float:
    """rho(M), numerically: it only chooses between sound bounds and sets a grid's size,
    so its rounding does not matter."""
    return float(np.max(np.abs(np.linalg.eigvals(M)), initial=0.0))


EXACT_CHORD_BUDGET = 2_000_000
"""Up to this many (samples x states x generators), the chord's distance is bounded
sample by sample on the zonotope X0 itself; above, through the interval matrix of M."""
CHORD_SAMPLE = 0.01
"""The sampled chord error (:func:`_sampled_chord`) takes sub-intervals h with
h rho(|A|) <= CHORD_SAMPLE, up to MAX_CHORD_SAMPLES of them: its slack over a
sub-interval is about h rho(|A|) |e^{At} x| (sound for any h; only its size changes)."""
MAX_CHORD_SAMPLES = 5000
CHORD_BLOCK = 1_000_000
"""Entries of the grid's flow matrices e^{A~t_j} that :func:`_sampled_chord` holds at once."""


def _sampled_chord(A: np.ndarray, u: np.ndarray, delta: float,
                   X0: ConvexSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box [low, high] containing x(t) - ((1 - l) x0 + l (Phi x0 + Phi1 u)), l = t/delta,
    for every x0 in X0 and t in [0, delta], where x' = A x + u (u constant).

    With the affine flow written as x~' = A~ x~ (x~ = (x, 1), A~ = [[A, u], [0, 0]]), the
    distance is M(t) x~0 with M(t) = e^{A~t} - I - (t/delta)(Phi~ - I). On a grid
    t_j = j h, M(t_j + s) = M(t_j) + e^{A~t_j}(e^{A~s} - I) - (s/delta)(Phi~ - I) for
    s in [0, h]. The last term moves M(t_j) x~0 along a segment, whose ends are
    bounded on X0 (exactly, on the zonotope, or through the interval matrix [Mlo, Mhi]
    of the entrywise hulls over the grid). The middle one is e^{A~t_j} int_0^s e^{A~r}
    dr A~ x~0, and A~ x~0 = (A x0 + u, 0) is the vector field at x0: its size is
    at most |e^{A~t_j}| int_0^h e^{|A~|r} dr |A X0 + u| entrywise, with |A X0 + u| the
    field's largest absolute values over X0. It measures the motion, not the state:
    states of tens of metres whose differences are fed back (a position and its
    reference) add nothing where the field cancels them. Unlike the power series of
    the Phi2 box, this uses the flow itself, so it stays of the size of the motion on
    stiff steps, where delta rho(|A|) >> 1 and the series' terms are large and cancel
    (the 28-state helicopter at a step of 0.1 s: rho(|A|) delta = 10).

    Also W >= int_0^delta |e^{As}| ds entrywise (the sum over the grid of
    h |e^{A t_j}| e^{|A| h}), so that int_0^delta e^{As} u(s) ds lies in [-W|U|, W|U|].
    """
    n = A.shape[0]
    At = np.zeros((n + 1, n + 1))
    At[:n, :n], At[:n, n] = A, u
    magnitude = np.abs(At)
    rho = spectral_radius(magnitude)
    samples = min(MAX_CHORD_SAMPLES, max(1, int(math.ceil(delta * rho / CHORD_SAMPLE))))
    h = delta / samples
    E = expm(At * h)
    block = np.zeros((2 * (n + 1), 2 * (n + 1)))
    block[:n + 1, :n + 1], block[:n + 1, n + 1:] = magnitude * h, np.eye(n + 1) * h
    grown = exp_nonnegative(block)
    growth = grown[:n, :n]                                   # e^{|A| h}
    within = grown[:n + 1, n + 1:][:, :n]      # int_0^h e^{|A~| r} dr, on the field's rows
    jump = expm(At * delta)[:n] - np.eye(n + 1)[:n]          # Phi~ - I
    field = _largest(X0.linear_map(A).minkowski_sum(Point(u)))   # |A X0 + u|
    size = np.concatenate([_largest(X0), [1.0]])  # |X~0|
    Z = to_zonotope(X0)
    exact = Z is not None and samples * n * (Z.G.shape[1] + 1) <= EXACT_CHORD_BUDGET
    if exact:
        c, G = np.append(Z.c, 1.0), np.vstack([Z.G, np.zeros((1, Z.G.shape[1]))])
    identity = np.eye(n + 1)[:n]
    low, high = np.zeros(n), np.zeros(n)
    Mlo, Mhi = np.zeros((n, n + 1)), np.zeros((n, n + 1))
    motion = np.zeros(n)         # the largest |e^{A~t_j}| int_0^h e^{|A~|r} dr |A X0 + u|
    W = np.zeros((n, n))
    spread_field = within @ field
    block = max(1, CHORD_BLOCK // (n + 1) ** 2)     # grid points handled as one array
    flow = np.eye(n + 1)
    for first in range(0, samples, block):
        count = min(block, samples - first)
        flows = np.empty((count, n, n + 1))            # e^{A~t_j}, its first n rows
        for j in range(count):
            flows[j] = flow[:n]
            flow = flow @ E
        along = (np.arange(first, first + count) * (h / delta))[:, None, None]
        M = flows - identity - along * jump
        ahead = M - (h / delta) * jump
        magnitude_j = np.abs(flows)
        moved = magnitude_j @ spread_field                               # (count, n)
        if exact:
            for N in (M, ahead):
                spread_j = np.abs(N @ G).sum(axis=2) + moved
                centre = N @ c
                low = np.minimum(low, (centre - spread_j).min(axis=0))
                high = np.maximum(high, (centre + spread_j).max(axis=0))
        else:
            motion = np.maximum(motion, moved.max(axis=0))
            Mlo = np.minimum(Mlo, np.minimum(M, ahead).min(axis=0))
            Mhi = np.maximum(Mhi, np.maximum(M, ahead).max(axis=0))
        W += h * magnitude_j[:, :, :n].sum(axis=0) @ growth
    if exact:
        return low, high, W
    mid, rad = (Mlo + Mhi) / 2, (Mhi - Mlo) / 2
    image = X0.linear_map(mid[:, :n]).interval_hull()
    radius = rad @ size + motion
    return image.low + mid[:, n] - radius, image.high + mid[:, n] + radius, W


NONNEGATIVE_TAIL = 1e-30
"""Bound of the Taylor tail that :func:`exp_nonnegative` adds to each entry it can reach."""
MAX_BALANCE_RATIO = 1e200
"""Largest ratio of :func:`exp_nonnegative`'s balancing scales; above it, no balancing
(the tail it adds would have to reach below the smallest float)."""
NONNEGATIVE_ROUNDING = 1e-10
"""The least relative allowance of :func:`exp_nonnegative` for its rounding."""


def exp_nonnegative(N: np.ndarray) -> np.ndarray:
    """An upper bound of e^N, entry by entry, for N >= 0 entrywise, each entry accurate
    relative to itself.

    scipy's expm is accurate relative to the norm of e^N. On a stiff step e^N has
    entries of very different sizes (e^(delta rho) for a fast state, small ones for a
    slow state that does not see it), and its rounding swamps the small ones, even
    making them negative: an audit of 2026-12-17 found -3.76 for a true 0.125, and a
    negative error radius then gave false proofs. Here every term of the series is
    nonnegative, so no cancellation occurs: with X = N / 2^s (||X||_inf <= 1/4), the
    Taylor sum of e^X up to the term K where the tail, at most 2 ||X||^(K+1)/(K+1)! in
    every entry (each entry of a nonnegative matrix is below its infinity norm), is
    below NONNEGATIVE_TAIL (divided by the balancing's largest scale ratio, below, which
    it is multiplied by), plus that bound in each entry the series can reach (the
    reachability pattern of N: elsewhere every power of X is zero), squared s times.
    A product of nonnegative matrices is exact to a relative gamma_n = n eps / (1 - n eps)
    in each entry (Higham, Accuracy and Stability of Numerical Algorithms, 2002, 3.5),
    so the Taylor sum is within (K + 1)(n + 2) eps of itself (each term is one product
    and one division more than the one before), and each squaring doubles the relative
    error and adds gamma_n: the result is within about 2^s (K + 1)(n + 2) eps of the
    truth, entry by entry; twice that, and at least NONNEGATIVE_ROUNDING, is added
    (1e-10 on ISS, where s = 4 and n = 274; 1e-6 where ||N|| = 1e5). Entries below 1e-300
    are left out of this (underflow rounds them to zero); entries that overflow are
    infinite. N is balanced first (scipy's matrix_balance, LAPACK's gebal, scaled by
    powers of two, so exactly): e^N = D e^B D^-1 with B = D^-1 N D, whose norm can be
    far smaller (a gain of 1e16 between two slow states: 52 squarings unbalanced, an
    allowance above 1; 3 balanced. An audit of 2026-12-17 found such gains proved
    false while the allowance did not grow with the squarings)."""
    n = N.shape[0]
    if not np.all(np.isfinite(N)):
        return np.full(N.shape, np.inf)
    # balanced first (a diagonal similarity by powers of two, exact): e^N = D e^B D^-1
    # with B = D^-1 N D of a smaller norm, so fewer squarings
    _B, (scale, _perm) = matrix_balance(N, permute=False, separate=True)
    scale = 2.0 ** np.round(np.log2(scale))
    ratio = float(scale.max() / scale.min())
    if ratio > MAX_BALANCE_RATIO:
        scale, ratio = np.ones(n), 1.0
    N = N / scale[:, None] * scale[None, :]
    norm = float(N.sum(axis=1).max(initial=0.0))
    s = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    X = N / 2.0 ** s                                  # exact: a power of two
    a = norm / 2.0 ** s
    # the tail, added in the balanced coordinates, grows by up to the scale ratio
    target = NONNEGATIVE_TAIL / ratio
    total, term, k, tail = np.eye(n), np.eye(n), 0, 2.0 * a
    while tail > target:                              # tail: 2 a^(k+1)/(k+1)!
        k += 1
        term = term @ X / k
        total += term
        tail *= a / (k + 1)
    if a > 0:
        reach = (N > 0) | np.eye(n, dtype=bool)
        while True:                                    # the transitive closure
            wider = (reach.astype(float) @ reach.astype(float)) > 0
            if np.array_equal(wider, reach):
                break
            reach = wider
        total += tail * reach
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(s):
            total = total @ total
    total = np.where(np.isnan(total), np.inf, total)
    allowance = 2.0 ** (s + 1) * (k + 1) * (n + 2) * np.finfo(float).eps
    with np.errstate(over="ignore", invalid="ignore"):
        total = total * scale[:, None] / scale[None, :]
    return total * (1.0 + max(allowance, NONNEGATIVE_ROUNDING))


def _phi2_times(M: np.ndarray, V: np.ndarray, delta: float) -> np.ndarray:
    """An upper bound of Phi2(M, delta) v = sum_{i>=2} delta^i M^(i-2) v / i!, entry by
    entry, for each column v >= 0 of V and M >= 0: the top right block of the
    exponential of [[delta M, delta V, 0], [0, 0, delta I], [0, 0, 0]] (Van Loan, IEEE
    TAC 1978), with each column scaled to a largest entry of 1 (:func:`exp_nonnegative`:
    the block is nonnegative). An entry that overflows is infinite; a zero column gives
    zeros."""
    n = M.shape[0]
    scale = V.max(axis=0, initial=0.0)
    used = scale > 0
    out = np.zeros(V.shape)
    q = int(used.sum())
    if q:
        block = np.zeros((n + 2 * q, n + 2 * q))
        block[:n, :n] = M * delta
        block[:n, n:n + q] = V[:, used] / scale[used] * delta
        block[n:n + q, n + q:] = np.eye(q) * delta
        with np.errstate(over="ignore", invalid="ignore"):
            out[:, used] = exp_nonnegative(block)[:n, n + q:] * scale[used]
    return out


def flow_step(A: np.ndarray, u: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Phi1(A, delta) u): the exponential of [[delta A, delta u], [0, 0]], u scaled
    to a largest entry of 1 (Van Loan). On a row where A is zero (a clock, a constant)
    the rows are exactly e_i and delta u_i: the exponential's scaling and squaring would
    leave there the rounding of the other rows (2.6e-7 per step on a constant beside a
    stiff block with inputs of 3e10, a fifth audit of 2026-12-22)."""
    n = A.shape[0]
    scale = float(np.max(np.abs(u), initial=0.0)) or 1.0
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n] = A * delta, u / scale * delta
    exponential = expm(block)
    Phi, drift = exponential[:n, :n], exponential[:n, n] * scale
    still = ~np.any(A, axis=1)
    Phi[still] = np.eye(n)[still]
    drift[still] = delta * np.asarray(u, dtype=float)[still]
    return Phi, drift


CW_ITERATIONS = 50
"""Power iterations of :func:`_radius_exceeds` before it computes the eigenvalues."""


def _radius_exceeds(M: np.ndarray, limit: float) -> bool:
    """rho(M) > limit, for M >= 0 entrywise: decided by the Collatz-Wielandt bounds
    min_i (M x)_i / x_i <= rho(M) <= max_i (M x)_i / x_i (any x > 0), with x from power
    iterations; by :func:`spectral_radius` when they do not decide. (It only chooses
    between sound bounds.)"""
    x = np.ones(M.shape[0])
    for _ in range(CW_ITERATIONS):
        y = M @ x
        ratio = y / x
        if ratio.min(initial=math.inf) > limit:
            return True
        if ratio.max(initial=0.0) <= limit:
            return False
        x = y / y.max() + 1e-12           # stays positive where M has a zero row
    return spectral_radius(M) > limit


def _largest(region: ConvexSet) -> np.ndarray:
    """max over the set of |x_i|, for each i."""
    hull = region.interval_hull()
    return np.maximum(np.abs(hull.low), np.abs(hull.high))


@dataclass
class Flowpipe:
    """Sets Omega_k containing x(t) for t in [k delta, (k+1) delta], k = 0..N-1.

    ``support(l)`` gives rho(l, Omega_k) for every k; ``bound(l, t0, t1)`` the
    largest value of l'x(t) over [t0, t1] that the flowpipe allows; ``supports`` and
    ``bounds`` the same for the rows of a matrix, computed together (a range [low,
    high] is the bounds of -l and l). ``discretisation`` is the one the sets were
    computed with.
    """

    delta: float
    steps: int
    _support: callable
    sets: list[ConvexSet] | None = None
    end: ConvexSet | None = None
    discretisation: Discretisation | None = None
    cache: dict = field(default_factory=dict)

    def times(self) -> np.ndarray:
        """The start of each interval."""
        return np.arange(self.steps) * self.delta

    def support(self, direction) -> np.ndarray:
        return self.supports(np.asarray(direction, dtype=float).reshape(1, -1))[0]

    def supports(self, directions) -> np.ndarray:
        """rho(d, Omega_k) for each row d and every k: (rows x steps); the rows not yet
        cached are computed together."""
        D = np.atleast_2d(np.asarray(directions, dtype=float))
        keys = [d.tobytes() for d in D]
        new = {key: d for key, d in zip(keys, D) if key not in self.cache}
        if new:
            for key, values in zip(new, self._support(np.array(list(new.values())))):
                self.cache[key] = values
        return np.array([self.cache[key] for key in keys])

    def bound(self, direction, t0: float = 0.0, t1: float | None = None) -> float:
        """sup of l'x(t) over t in [t0, t1], as the flowpipe encloses it."""
        return float(self.bounds(np.atleast_2d(direction), t0, t1)[0])

    def bounds(self, directions, t0: float = 0.0, t1: float | None = None) -> np.ndarray:
        """:meth:`bound` of each row of ``directions``, computed together. Every set whose
        interval [k delta, (k + 1) delta] meets [t0, t1] counts (both at a shared end, so
        that an instant on a step's boundary is covered whatever the rounding of its
        division by delta); a window that reaches past the flowpipe is an error."""
        horizon = self.steps * self.delta
        t1 = horizon if t1 is None else t1
        if t0 < 0 or t1 < t0 or t1 > horizon * (1 + 1e-12):
            raise ValueError(f"the window [{t0:g}, {t1:g}] is not within the flowpipe's "
                             f"time range [0, {horizon:g}]")
        first = max(0, math.ceil(t0 / self.delta - 1e-9) - 1)
        last = min(self.steps - 1, math.floor(t1 / self.delta + 1e-9))
        return np.max(self.supports(directions)[:, first:last + 1], axis=1)


POWER_BLOCK = 64
"""Steps of :func:`_powers` taken as one matrix product."""


def _powers(PhiT: np.ndarray, d: np.ndarray, count: int) -> np.ndarray:
    """(Phi')^k d for k = 0..count-1, along the first axis; d is one direction (n,) or
    a row of directions for each (p, n), which cost about as much as one. The first
    POWER_BLOCK are taken step by step, each further block of them at once from the
    block before, times Phi^POWER_BLOCK (one matrix product instead of POWER_BLOCK
    matrix-vector products). Its rounding is of the order of the step-by-step
    products': the two agree to 3e-13 of the largest entry on ISS and the building
    (module docstring: rounding is not enclosed)."""
    ells = np.empty((count,) + d.shape)
    ells[0] = d
    Phi = PhiT.T
    first = min(count, POWER_BLOCK)
    for k in range(1, first):
        ells[k] = ells[k - 1] @ Phi
    if count > first:
        n = Phi.shape[0]
        jump = np.linalg.matrix_power(Phi, POWER_BLOCK)
        for k in range(first, count, POWER_BLOCK):
            size = min(POWER_BLOCK, count - k)
            np.matmul(ells[k - POWER_BLOCK:k - POWER_BLOCK + size].reshape(-1, n), jump,
                      out=ells[k:k + size].reshape(-1, n))
    return ells


def _supports(region: ConvexSet, directions: np.ndarray) -> np.ndarray:
    """rho(l, region) for each l along the last axis of ``directions`` (an array of
    the shape of the others): a few array operations for boxes and zonotopes (in
    blocks of rows, to bound the memory), one call per direction else."""
    if isinstance(region, Box):
        return directions @ region.center + np.abs(directions) @ region.radius
    rows = directions.reshape(-1, directions.shape[-1])
    if isinstance(region, Zonotope):
        out = np.empty(rows.shape[0])
        for i in range(0, rows.shape[0], 2048):
            block = rows[i:i + 2048]
            out[i:i + 2048] = block @ region.c + np.abs(block @ region.G).sum(axis=1)
    else:
        out = np.array([region.support_function(row) for row in rows])
    return out.reshape(directions.shape[:-1])


def _before(picked: np.ndarray) -> np.ndarray:
    """The sums of ``picked`` over the steps (first axis) before each step."""
    return np.concatenate([np.zeros((1,) + picked.shape[1:]), np.cumsum(picked, axis=0)[:-1]])


def _check(A, X0: ConvexSet, U: ConvexSet) -> np.ndarray:
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if A.shape[0] != A.shape[1] or X0.dim != A.shape[0] or U.dim != A.shape[0]:
        raise ValueError(f"A is {A.shape}, X0 has dimension {X0.dim}, U {U.dim}")
    return A


def reach_support(A, X0: ConvexSet, U: ConvexSet, delta: float, steps: int) -> Flowpipe:
    """The LGG09 support-function flowpipe (module docstring)."""
    A = _check(A, X0, U)
    disc = Discretisation.of(A, X0, U, delta)
    PhiT, U0 = disc.Phi.T, disc.U0

    def support(D: np.ndarray) -> np.ndarray:
        ells = _powers(PhiT, D, steps + 1)          # (Phi')^k d, k = 0..steps, each d
        ell, moved = ells[:-1], ells[1:]
        drift = ell @ disc.drift
        hull_input = drift + delta * _supports(U0, ell)
        omega0 = np.maximum(_supports(X0, ell), _supports(X0, moved) + hull_input) \
            + ell @ disc.first_centre + np.abs(ell) @ disc.first
        # the input term picked up between step k and k+1 is rho(Phi'^k d, V)
        picked = drift + disc.input_supports(ell)
        return (omega0 + _before(picked)).T

    return Flowpipe(delta, steps, support)


def _first_hull(X: Zonotope, Phi: np.ndarray, V: Zonotope) -> Zonotope:
    """A zonotope containing every (1 - l) x + l (Phi x + v), x in X, v in V, l in [0, 1]:
    the part of CH(X, Phi X + V) that trajectories use (Girard 2005, section 3.1; X's
    generators paired with their images, V's with zeros)."""
    c1, G1 = X.c, np.hstack([X.G, np.zeros((X.dim, V.G.shape[1]))])
    c2, G2 = Phi @ X.c + V.c, np.hstack([Phi @ X.G, V.G])
    return Zonotope((c1 + c2) / 2, np.hstack([(G1 + G2) / 2, ((c1 - c2) / 2)[:, None],
                                              (G1 - G2) / 2]))


def reach_zonotope(A, X0: ConvexSet, U: ConvexSet, delta: float, steps: int,
                   order: float = 20.0, keep_sets: bool = True,
                   input_order: float | None = None,
                   extent: np.ndarray | None = None) -> Flowpipe:
    """The GLGM06 wrapping-free zonotope flowpipe.

    ``sets[k]`` is the zonotope Phi^k Omega_0' + S_k (for guards, cuts and plots):
    Omega_0' is Omega_0 reduced to ``order`` once (Girard), and its image is mapped
    exactly, so the reduction's error is never multiplied by Phi again; the input
    part S_k is reduced to ``input_order`` (default: ``order``) after each sum.
    ``bound`` and ``support`` use neither reduction: along a direction l they add
    rho(l, Phi^k Omega_0) and the exact input sum sum_{i<k} rho((Phi')^i l, V), so
    that no reduction error enters a bound. ``keep_sets=False`` skips the explicit
    sets (bounds only, little memory). ``end`` is the time-point set Phi^N X0 + S_N,
    which contains x(N delta).

    ``extent``, if given, bounds |x_i| over the states the flowpipe reaches: each step
    then adds to V the box of its rounding, product_error(Phi, extent) plus the measured
    error of Phi and of the drift times the states (exponential_error,
    :mod:`hhv.reach.rounding`), so that the later steps carry it. Not on the rows
    where A is zero (clocks, constants): their flow adds a constant, no product, and a
    clock's times are taken exactly (:mod:`hhv.reach.hybrid`).
    """
    A = _check(A, X0, U)
    Z0, ZU = to_zonotope(X0), to_zonotope(U)
    if Z0 is None or ZU is None:
        raise TypeError("the zonotope algorithm needs a zonotope, box or point for X0 and U")
    disc = Discretisation.of(A, X0, U, delta)
    if extent is not None:
        wrong_Phi, wrong_drift = exponential_error(A, ZU.c, delta, disc.Phi, disc.drift)
        carried = product_error(disc.Phi, extent) + wrong_Phi @ extent + wrong_drift
        carried[~np.any(A, axis=1)] = 0.0
        disc = replace(disc, carried=carried)
    if disc.inputs is not None:
        V = Zonotope(disc.drift, disc.inputs.G)
    else:
        V = Zonotope(disc.drift, np.hstack([delta * ZU.G, np.diag(disc.step)]))
    if disc.carried is not None and np.any(disc.carried):
        V = Zonotope(V.c, np.hstack([V.G, np.diag(disc.carried)[:, disc.carried > 0]]))
    hull = _first_hull(Z0, disc.Phi, Zonotope(disc.drift, delta * ZU.G))
    omega0 = Zonotope(hull.c + disc.first_centre, np.hstack([hull.G, np.diag(disc.first)]))
    if not keep_sets:
        return Flowpipe(delta, steps, _zonotope_support(disc, omega0, V, steps), None, None,
                        disc)
    n, Phi = A.shape[0], disc.Phi
    input_order = order if input_order is None else input_order
    limit = int(np.floor(input_order * n))
    if limit < n:
        raise ValueError(f"order {input_order} leaves fewer than n = {n} generators")
    reduced = omega0.reduce(order)
    Hc, HG = reduced.c, reduced.G                 # Phi^k Omega_0'
    Sc, SG = np.zeros(n), np.zeros((n, 0))        # S_k
    Ic, IG = V.c, V.G                             # Phi^k V
    width = HG.shape[1]
    sets: list[Zonotope] = []
    for _ in range(steps):
        G = np.empty((n, width + SG.shape[1]))
        G[:, :width] = HG
        G[:, width:] = SG
        sets.append(Zonotope.trusted(Hc + Sc, G))
        Sc = Sc + Ic
        SG = np.concatenate((SG, IG), axis=1)
        if SG.shape[1] > limit:
            SG = girard_generators(SG, limit)
        Hc, HG, Ic, IG = Phi @ Hc, Phi @ HG, Phi @ Ic, Phi @ IG
    point = Z0.linear_map(np.linalg.matrix_power(Phi, steps))       # Phi^N X0
    end = Zonotope(point.c + Sc, np.hstack([point.G, SG]))
    return Flowpipe(delta, steps, _zonotope_support(disc, omega0, V, steps), sets, end, disc)


def _zonotope_support(disc: Discretisation, omega0: Zonotope, V: Zonotope, steps: int):
    """The support of :func:`reach_zonotope`'s Omega_k along the rows of D, with the
    exact input sum (no reduction)."""
    PhiT = disc.Phi.T

    def support(D: np.ndarray) -> np.ndarray:
        ell = _powers(PhiT, D, steps)
        return (_supports(omega0, ell) + _before(_supports(V, ell))).T

    return support


MEMBER_ORDER = 4.0
"""Generators per dimension of each member of a :class:`UnionFlowpipe`
(:func:`reduce_members`). Measured on the Fig. 10 mission's Emergency mode (4,335
members of about 9 generators per dimension), small-angle |b1|, |theta| bounds and the
time of the eight bounds: unreduced 0.2063, 0.3725 rad in 1.73 s; order 4: 0.2125,
0.3746 in 0.58 s; order 2: 0.2325, 0.3794 in 0.41 s."""


def reduce_members(zonotopes: list[Zonotope], M: np.ndarray | None = None,
                   c: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The zonotopes reduced to MEMBER_ORDER by Girard's method and mapped by
    x -> M x + c (if given), in blocks of equal shape: [(centres K x n, generators
    K x n x m)], the members of a :class:`UnionFlowpipe`."""
    groups: dict[int, list[Zonotope]] = {}
    for z in zonotopes:
        groups.setdefault(z.G.shape[1], []).append(z)
    blocks = []
    for group in groups.values():
        centres = np.array([z.c for z in group])
        G = np.array([z.G for z in group])
        n, m = G.shape[1], G.shape[2]
        limit = int(np.floor(MEMBER_ORDER * n))
        if m > limit:
            # Girard's score, summed over the block: the sets of one flowpipe share
            # the meaning of their columns (the start's generators mapped, the
            # inputs' in the order they were added), so one choice serves them all
            size = np.abs(G)
            score = size.sum(axis=(0, 1)) - size.max(axis=1).sum(axis=0)     # m
            order = np.argsort(score, kind="stable")
            boxed = m - limit + n
            small = np.zeros(m)
            small[order[:boxed]] = 1.0
            box = size @ small                                                # K x n
            G = np.concatenate([np.take(G, np.sort(order[boxed:]), axis=2),
                                box[:, :, None] * np.eye(n)[None]], axis=2)
        if M is not None:
            centres = centres @ M.T + c
            G = M @ G
        blocks.append((centres, G))
    return blocks


MEMBER_BATCH = 256
"""Members of a :class:`UnionFlowpipe` whose supports are computed as one array."""


class UnionFlowpipe:
    """Support functions of the flowpipe from a union of zonotopes, LGG09 per member.

    A visit entered by many sets (every set of a visit that meets a guard) starts
    from a set that contains them all, their interval hull, whose corners combine
    states that no trajectory has together. Along a direction l the flowpipe from
    the union Z_1 u ... u Z_K is the largest of the members' flowpipes, and in
    LGG09 form only the homogeneous term depends on the member:

        rho(l, Omega_k) = max_i max(rho(Phi'^k l, Z_i),
                                    rho(Phi'^(k+1) l, Z_i) + l_k.drift + delta rho(l_k, U0))
                          + l_k.c_E + |l_k|.r_E + sum_(j<k) rho(Phi'^j l, V),

    l_k = Phi'^k l, with the error box (c_E, r_E) of the :class:`Discretisation` of
    the flowpipe computed from a *cover*, a set that contains every start a
    trajectory can have (the hull): the box bounds each trajectory's distance from
    its chord, and a trajectory from a member that lies in the cover has it.
    ``parts`` gives the flowpipe's steps as (discretisation, count) runs (a lead-in
    and the rest, :mod:`hhv.reach.hybrid`): part p starts from e^(A T_p) Z_i + I_p,
    with I_p the inputs' effect up to its start time T_p (support: the sums of
    rho(., V) of the parts before), and its discretisation must be that of a cover
    of those states. ``members`` are blocks (centres K x n, generators K x n x m) from
    :func:`reduce_members`. The bounds hold for the trajectories from members that
    lie in the first cover; for them, ``supports(l, k)`` is an upper bound of l.x(t)
    over set k's time. ``carried``, if given, is a box added to every member: the
    rounding of the reset that mapped them (:mod:`hhv.reach.rounding`).
    """

    def __init__(self, members: list[tuple[np.ndarray, np.ndarray]],
                 parts: list[tuple[Discretisation, int]],
                 carried: np.ndarray | None = None):
        width = max(G.shape[2] for _c, G in members)
        self.centres = np.vstack([c for c, _G in members])                  # K x n
        self.radii = np.vstack([np.abs(G).sum(axis=2) for _c, G in members])   # K x n
        n = self.centres.shape[1]
        if len(members) == 1:
            self.G = members[0][1]                                          # K x n x m
        else:
            self.G = np.zeros((self.centres.shape[0], n, width))
            first = 0
            for _c, G in members:
                self.G[first:first + G.shape[0], :, :G.shape[2]] = G
                first += G.shape[0]
        self.parts = parts
        self.carried = np.zeros(n) if carried is None else carried
        self.first = np.cumsum([0] + [count for _disc, count in self.parts])
        self._cache: dict = {}
        self.flows = [np.eye(n)]     # e^(A T_p): from time 0 to each part's start
        for disc, count in self.parts[:-1]:
            self.flows.append(np.linalg.matrix_power(disc.Phi, count) @ self.flows[-1])

    def _members(self, directions: np.ndarray) -> np.ndarray:
        """max_i rho(d, Z_i) for each row d, plus |d| times the carried box. For each
        row, the member whose interval hull's support is largest gives a lower bound
        (its own support); a member whose hull's support is at most that bound for
        every row cannot raise any maximum, and is skipped. The others are evaluated
        together, in blocks of MEMBER_BATCH."""
        hulls = directions @ self.centres.T + np.abs(directions) @ self.radii.T   # rows x K
        top = hulls.argmax(axis=1)
        out = (np.einsum("rn,rn->r", directions, self.centres[top])
               + np.abs(np.einsum("rn,rnm->rm", directions, self.G[top])).sum(axis=1))
        candidates = np.flatnonzero((hulls > out[:, None]).any(axis=0))
        for i in range(0, candidates.size, MEMBER_BATCH):
            chosen = candidates[i:i + MEMBER_BATCH]
            values = (self.centres[chosen] @ directions.T                      # chosen x rows
                      + np.abs(np.matmul(directions, self.G[chosen])).sum(axis=2))
            out = np.maximum(out, values.max(axis=0))
        return out + np.abs(directions) @ self.carried

    def _inputs_before(self, part: int, directions: np.ndarray) -> np.ndarray:
        """rho(d, I_part) for each row d: the inputs' effect up to the part's start."""
        total = np.zeros(directions.shape[0])
        ds = directions
        for disc, count in reversed(self.parts[:part]):
            for _ in range(count):
                total += ds @ disc.drift + disc.input_supports(ds)
                ds = ds @ disc.Phi
        return total

    def _along(self, d: np.ndarray, part: int, last: int) -> tuple[np.ndarray, np.ndarray]:
        """(Phi'^j d, and sum_{i<j} rho(Phi'^i d, V)) in the part, for j = 0..last at
        least; kept for the last few directions (the bounds ask for a direction's sets
        in batches) and extended on demand."""
        key = (d.tobytes(), part)
        disc, _count = self.parts[part]
        ells, before = self._cache.pop(key, (d[None, :], np.zeros(1)))
        if ells.shape[0] <= last:
            more = _powers(disc.Phi.T, ells[-1], last + 2 - ells.shape[0])[1:]
            picked = more @ disc.drift + disc.input_supports(more)
            tail = ells[-1:] @ disc.drift + disc.input_supports(ells[-1:])
            before = np.concatenate([before, before[-1] + np.cumsum(
                np.concatenate([tail, picked[:-1]]))])
            ells = np.vstack([ells, more])
        if len(self._cache) >= 8:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = (ells, before)
        return ells, before

    def supports(self, direction: np.ndarray, sets: np.ndarray) -> np.ndarray:
        """An upper bound of d.x(t) over the time of each set index in ``sets``."""
        d = np.asarray(direction, dtype=float)
        sets = np.asarray(sets, dtype=int)
        out = np.full(sets.size, np.inf)
        for p, (disc, count) in enumerate(self.parts):
            local = sets - self.first[p]
            inside = np.flatnonzero((local >= 0) & (local < count))
            if inside.size:
                j = local[inside]
                ells, before = self._along(d, p, int(j.max()) + 1)
                now, moved = ells[j], ells[j + 1]
                both = np.vstack([now, moved])
                at = self._members(both @ self.flows[p]) + self._inputs_before(p, both)
                hull_input = now @ disc.drift + disc.delta * _supports(disc.U0, now)
                out[inside] = (np.maximum(at[:j.size], at[j.size:] + hull_input)
                               + now @ disc.first_centre + np.abs(now) @ disc.first
                               + before[j])
        return out
