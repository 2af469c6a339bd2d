"""Simulated witnesses for `always` and `never` properties that the reachable sets
cannot prove (docs/reachability.md 4.2 and 4.3).

A witness is a run of the model: an initial state, the jumps of a path of visits
(each at a known time) and a piecewise-constant disturbance, simulated with the
model's exact flows (the enclosed sines and cosines at their true values;
solve_ivp, DOP853, rtol 1e-10). Every invariant row that is not a requirement is
checked along it, and each jump's guard where it is taken: a run that breaks an
invariant is not a run of the model and proves nothing. Only a simulated value
past the limit (by WITNESS_TOL, relative) makes a property `violated`; for a region
of `never`, a simulated state inside all its rows at once.

The disturbance is chosen for the linear parts of the modes along the path (the
small-angle model; for it, the search below is exact up to its time grid):

* first bang-bang over the whole run (:func:`worst_disturbance`): for the time T
  of the last visit where a.x can be largest, the disturbance of Pontryagin's
  maximum principle, xi = sign(adjoint' Gamma) in every cell, from the initial state
  where the adjoint's support is (then from the centre of the initial set, whose
  jumps' guards the sets' times were computed for);
* when that run breaks an invariant (a wind that maximises the speed may also
  drive the yaw rate past its bound), the largest a.x(T) over the disturbances
  that keep the invariants at sampled times, by a linear program (HiGHS) over
  coarser cells (:class:`_Program`), corrected by the difference of the model's own
  flows from the linear ones along the last simulated run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq, linprog, minimize_scalar

from hhv.reach.hybrid import supports
from hhv.sets.linear import rows_hold_exactly

WITNESS_TOL = 1e-6
"""A simulated value must pass the limit by this much, relative to max(1, |limit|) and
to the size of the terms of a.x along the run (the simulation's error scales with the
states)."""
WITNESS_TRIES = 4
"""Visits tried per property before the verdict stays unknown."""
LP_CELLS = 300
"""The constrained search holds the disturbance constant over at most this many cells."""
LP_MARGIN = 0.02
"""The margin (relative to max(1e-3, |b|)) by which the linear program keeps each
invariant row at its sample times."""
LP_ROUNDS = 3
"""Linear programs per visit: after a simulated run that breaks an invariant, the next
one corrects each row's bound by the difference of the model's flows from the linear
ones along that run."""
LATE_STEPS = 20
"""A jump that the sets' windows put earlier than the simulated run meets its guard
flows on, with the same disturbance, for at most this many grid steps (later times
shift with it)."""
LP_TRIES = 2
"""Visits (the first ones whose bang-bang run breaks an invariant) given the linear
program: each costs up to LP_ROUNDS solves and simulations of the whole run."""
ROUNDING = 1e-12
"""How far (relative to max(1, |b|)) a simulated state may pass the bound b of a closed
row it keeps, for rounding, and how far inside a strict row's bound it must stay: a
clock met by an event is off by a few ulps. (It was 1e-9, which let a run take a guard
x >= 1e6 + 5e-4 at x = 1e6: an audit of 2026-12-22.)"""
FALSIFY_RADIUS = 0.5
"""The local search's first trust region: xi may move this far in each cell."""
FALSIFY_SMALLEST = 1e-3
"""The local search stops when its trust region is smaller than this."""
FALSIFY_PENALTY = 1e4
"""What the local search's linear program pays per unit of relative row excess."""
FALSIFY_STILL = 1e-9
"""The local search stops, on a run that keeps the rows, when its program expects
a.x(T) to rise by less than this (relative to max(1, |limit|)) in the trust region."""
ROW_TOL = 1e-9
"""Two rows whose keys (:func:`row_key`) differ by at most this much, relative to
max(1, |entry|), are the same row."""


def row_key(a: np.ndarray, b: float) -> np.ndarray:
    """The row a.x <= b scaled to a largest coefficient of 1, for :func:`same_row`."""
    s = float(np.max(np.abs(a))) or 1.0
    return np.append(a, b) / s


def same_row(key: np.ndarray, other: np.ndarray) -> bool:
    """Whether two row keys are the same row up to a positive factor and ROW_TOL: the
    same atom read through two expressions (pi/6 and 30 deg) differs by rounding only.
    (A tolerance, not a rounding of both keys, which can split two such rows that lie
    on either side of a rounding boundary.)"""
    return key.shape == other.shape and bool(np.allclose(key, other, rtol=ROW_TOL,
                                                         atol=ROW_TOL))


@dataclass(frozen=True)
class Row:
    """a.x < limit over the stacked states, required in the product modes ``modes``
    (None: in every mode); ``text`` is the constraint as the spec writes it.

    A violation is a state with a.x >= limit and, when ``side`` is given (a matrix S
    and limits s), S x <= s as well: for ``never P``, the state lies in P's region.
    ``waived``: the invariant rows that the property restates, as (row key, the modes
    where it applies or None); a witness need not keep them there (docs/reachability.md
    4, requirements), and keeps every other invariant row. ``siblings``: the property's
    other rows (without ``side``); a run aimed at this row reports the first of them
    all that it breaks, so that the witness gives the property's first failure."""

    text: str
    a: np.ndarray
    limit: float
    modes: frozenset[str] | None = None
    side: tuple[np.ndarray, np.ndarray] | None = None
    waived: tuple = ()
    siblings: tuple = ()

    def applies(self, mode: str) -> bool:
        return self.modes is None or mode in self.modes


def find_witness(guide, bounds, modes: dict, starts: dict, rows: list[Row], horizon: float,
                 layout: dict, falsify: int = 0, search: LocalSearch | None = None
                 ) -> dict | None:
    """A simulated run that breaks a row of the property, or None.

    Every visit of ``guide`` (a HybridFlowpipe) whose sets pass the limit of a row
    that applies in its mode is a candidate: the shortest paths of visits first (the
    simplest runs), the largest excess first among equals, up to WITNESS_TRIES of
    them; each is traced back through the jumps that started it (each at its
    earliest time). ``modes`` maps a mode name to the analysis' mode (its flow,
    enclosure and invariant); ``layout`` names the stacked states and disturbances
    for the report. With ``falsify`` (the property's option), the visits whose sets
    come nearest to a limit follow, nearest first, up to WITNESS_TRIES in all, and each
    candidate ends with a local search of that many rounds on the model's own flows
    (:func:`_falsify`): the guide's sets are those of the small-angle model in the
    mission, which may miss a violation that the nonlinear terms make. ``search``
    (when given) counts the searches that find nothing and keeps the best run each
    simulated that keeps the invariants.
    """
    over = [i for i, (b, row) in enumerate(zip(bounds, rows)) if b >= row.limit]
    if not over and not falsify:
        return None
    passing, near = [], []
    for piece in guide.pieces:
        applying = [i for i in (range(len(rows)) if falsify else over)
                    if rows[i].applies(piece.mode)]
        if not piece.sets or not applying:
            continue
        D = np.array([rows[i].a for i in applying])
        limits = np.array([rows[i].limit for i in applying])
        excess = supports(D, piece.sets) - limits          # sets x rows
        r = int(np.argmax(excess.max(axis=0)))
        if excess[:, r].max() >= 0:
            last = int(np.flatnonzero(excess[:, r] >= 0)[-1])
            passing.append((float(excess[:, r].max()), applying[r], piece, last))
        else:
            near.append((float(excess[:, r].max()), applying[r], piece,
                         int(np.argmax(excess[:, r]))))
    passing.sort(key=lambda c: (len(_chain(c[2])), -c[0]))
    near.sort(key=lambda c: -c[0])
    programs = [LP_TRIES]           # visits left that may get the linear program
    for _excess, i, piece, last in (passing + near)[:WITNESS_TRIES]:
        aimed = replace(rows[i], siblings=tuple(r for k, r in enumerate(rows) if k != i))
        found = _witness_through(modes, starts, aimed, piece, last, horizon, layout,
                                 programs, falsify=falsify, search=search)
        if found is not None:
            return found
    return None


def find_region_witness(meetings, modes: dict, starts: dict, row: Row, horizon: float,
                        layout: dict) -> dict | None:
    """A simulated run into a region (``row`` with its ``side`` rows), or None.

    ``meetings`` are sets (piece, k) that meet the region, at most one per visit;
    the shortest paths of visits first, up to WITNESS_TRIES of them, each with the
    disturbance aimed at a.x at the time of its set (:func:`_witness_through`)."""
    programs = [LP_TRIES]
    for piece, k in sorted(meetings, key=lambda m: len(_chain(m[0])))[:WITNESS_TRIES]:
        found = _witness_through(modes, starts, row, piece, k, horizon, layout, programs,
                                 aim=k)
        if found is not None:
            return found
    return None


def _witness_through(modes, starts, row, piece, last, horizon, layout, programs,
                     aim: int | None = None, falsify: int = 0,
                     search: LocalSearch | None = None):
    """The witness along the path of visits that ends in ``piece``, or None. The run
    is simulated up to the end of the piece's set ``last``, the last one past the
    row's limit, a step beyond, and as long again as its jumps may come late (at most
    LATE_STEPS steps each, and no more than the spread of the visit's start). With
    ``aim``, the disturbance aims at the time of that set (not earlier).
    ``programs[0]`` counts down the linear programs still allowed; ``falsify`` rounds
    of local search (:func:`_falsify`) follow when they find nothing, recorded in
    ``search``."""
    a, limit = row.a, row.limit
    chain = _chain(piece)
    entries = [0.0]
    for later in chain[1:]:
        entries.append(entries[-1] + later.origin[2])
    path = [modes[v.mode] for v in chain]
    edges = [v.origin[1] for v in chain[1:]]
    linears = [m.linear(None) for m in path]
    dt = piece.delta if piece.delta > 0 else 0.01
    initial = starts.get(chain[0].mode)     # Init in the first mode: their union
    if not initial:
        return None            # entered only through edges at time 0: not searched here
    x0 = np.asarray(initial[0].center, dtype=float)
    late = min(piece.start_high - piece.start_low, (len(chain) - 1) * LATE_STEPS * dt)
    reach = piece.span(last)[1] if piece.delta > 0 else dt     # the end of set ``last``
    span = min(entries[-1] + late + reach + max(piece.delta, dt), horizon) - entries[-1]
    status = "none"
    if aim is not None:      # into a region: the centre disturbance first
        nominal = [[] for _ in path]
        for j, mode in enumerate(linears):
            end = entries[j + 1] if j + 1 < len(path) else entries[-1] + span
            _append(nominal[j], entries[j], end, np.zeros(mode.U.G.shape[1]))
        status, run = _run(path, edges, entries, nominal, row, x0, dt)
    earliest = 0.0 if aim is None or piece.delta == 0 else piece.span(aim)[0]
    plan, T, worst, chosen = worst_disturbance(linears, edges, entries, a, x0, span, dt,
                                               earliest, initial, layout.get("shapes"))
    if status != "found":
        # from the initial state that makes a.x(T) largest, then (its jumps' guards may
        # not hold from there) from the centre of its initial set
        centre = np.asarray(chosen.center, dtype=float)
        for x0 in ([worst, centre] if np.any(worst != centre) else [centre]):
            status, run = _run(path, edges, entries, plan, row, x0, dt)
            if status == "found":
                break
    if status == "blocked" and programs[0] > 0 and any(m.U.G.shape[1] for m in linears):
        programs[0] -= 1
        program = _Program(linears, edges, entries, a, x0, T, dt, span)
        shift = np.zeros(program.b.size)
        for _round in range(LP_ROUNDS):
            for robust in (False, True):   # the second only when the first is blocked
                xi = program.solve(shift, limit, robust)
                if xi is None:
                    break
                states = []
                status, run = _run(path, edges, entries, program.plan(xi), row, x0, dt,
                                   program.samples, states)
                if status != "blocked":
                    break
            if xi is None or status != "blocked":
                break
            shift = program.shift(xi, states)
            if shift is None:
                break
    if status != "found" and falsify and any(m.U.G.shape[1] for m in linears):
        # a.x at the end of the set ``last`` (the linear parts' best T sees only them)
        at = min(span, dt * max(1, round(reach / dt)))
        status, run = _falsify(path, edges, entries, linears, a, x0, at, dt, span, row,
                               falsify, search)
    if status != "found":
        return None
    (time_s, value, mode_name, visit, broken), segments, times = run
    if time_s > horizon * (1 + 1e-12):
        return None            # late guards moved the violation past the horizon
    found = {"kind": "simulated run", "constraint": broken.text, "mode": mode_name,
            "time_s": time_s, "value": value, "limit": broken.limit,
            "run": [{"mode": v.mode, "from_s": t}           # up to the violation's visit
                    for v, t in zip(chain[:visit + 1], times[:visit + 1])],
            "initial_state": x0.tolist(),
            "state_layout": [[name, dim] for name, dim in layout["states"]],
            "disturbance": [{"from_s": float(t), "xi": xi.tolist()} for t, xi in segments],
            "disturbance_layout": [[name, dim] for name, dim in layout["disturbances"]],
            "note": "w = centre + radius * xi over each disturbance's bound, held from "
                    "'from_s' until the next; each jump of 'run' is taken at its 'from_s'"}
    for S in initial:          # a start through a chain of urgent edges at time 0
        record = S.record(x0) if hasattr(S, "record") else None
        if record is not None:
            found["initial_chain"] = record
            break
    return found


def _chain(piece) -> list:
    """The visits from an initial one to ``piece``, through the jumps that started each
    (a joined start through its earliest)."""
    chain = [piece]
    while chain[0].origin is not None:
        chain.insert(0, chain[0].origin[0])
    return chain


def _run(path, edges, entries, plan, row: Row, x0, dt, samples=None, states=None):
    """Simulate the path under ``plan`` (per visit, cells (from, to, xi)).

    Returns ("found", ((time, value, mode, visit index), disturbance segments, entry
    times)) at the first instant past the row's limit in a mode where it applies,
    ("blocked", None) when an invariant or a guard
    fails before it (not a run of the model), or ("none", None) when the run stays
    below the limit. With ``samples`` (per visit, planned times), the states over
    the grid step that ends at each are appended to ``states`` (an n x 5 array), and
    a broken invariant does not stop the simulation (the verdict stays "blocked")."""
    a, limit = row.a, row.limit
    tol = WITNESS_TOL * max(1.0, abs(limit))
    aimed = (row,) + row.siblings
    blocked = False
    segments = []
    times = list(entries)
    x = x0.copy()
    delay = 0.0      # how much later than planned the run is (guards reached late)
    for j, mode in enumerate(path):
        times[j] += delay
        if mode.exact is None:
            return "blocked", None         # its invariant cannot be read exactly
        H, b, strict, keys = mode.exact
        keep = np.array([not any(same_row(key, k) and (m is None or mode.name in m)
                                 for k, m in row.waived) for key in keys], dtype=bool)
        H, b, strict = H[keep], b[keep], strict[keep]
        slack = _slack(b, strict)
        xi = np.zeros(mode.U.G.shape[1])
        t = times[j]
        if np.any(_outside(H, slack, strict, x[:, None])):
            blocked = True                 # the visit's invariant fails on entry
            if samples is None:
                return "blocked", None
        for s0, s1, xi in plan[j]:
            s0, s1 = s0 + delay, s1 + delay
            if not segments or np.any(segments[-1][1] != xi):
                segments.append((s0, xi))
            if s1 <= s0:
                continue
            sol = _flow(mode, xi, s0, s1, x)
            if sol is None:
                return "none", None
            if samples is not None:     # the states over each grid step that ends here
                states.extend(sol.sol(np.clip(np.linspace(t - dt, t, 6)[1:] + delay, s0, s1))
                              for t in samples[j] if s0 + 1e-12 < t + delay <= s1 + 1e-12)
            t_hit, broken = None, row
            if row.side is None:          # the first instant past a limit, of any row aimed at
                grid = _dense(sol, float(sol.t[0]), float(sol.t[-1]))
                Y = sol.sol(grid)             # once for all the rows
                for r in aimed:
                    t_r = _passes(sol, r, grid, Y) if r.applies(mode.name) else None
                    if t_r is not None and (t_hit is None or t_r < t_hit):
                        t_hit, broken = t_r, r
            elif row.applies(mode.name):  # inside a region: its rows at once, on a fine grid
                S, s = row.side
                grid = np.linspace(s0, s1, max(2, int(math.ceil(10 * (s1 - s0) / dt)) + 1))
                y = sol.sol(grid)
                scale = np.abs(y).max(initial=0.0)    # the simulation's error scales with it
                inside = (a @ y >= limit + max(tol, WITNESS_TOL * np.abs(a).sum() * scale)) \
                    & np.all(S @ y <= (s - WITNESS_TOL * np.maximum(
                        np.maximum(1.0, np.abs(s)), np.abs(S).sum(axis=1) * scale))[:, None],
                        axis=0)
                if inside.any():
                    t_hit = float(grid[np.argmax(inside)])
            # the run must be one of the model up to the violation, not after it
            if _breaks(sol, s0, s1 if t_hit is None else t_hit, H, slack, strict) or \
                    _grazes(sol, s0, s1 if t_hit is None else t_hit, H, b):
                blocked = True             # not a run of the model: an invariant fails
                if samples is None:
                    return "blocked", None
            if t_hit is not None and not blocked:
                crossing = (t_hit, float(broken.a @ sol.sol(t_hit)), mode.name, j, broken)
                return "found", (crossing, segments, times)
            x, t = sol.y[:, -1], s1
        if j + 1 < len(path):
            edge = edges[j]
            if edge.exact is not None and not _guard_holds(edge.exact, x, at_bound=False):
                # the sets' windows put the jump early (or at a clock's bound to
                # rounding): flow on (same disturbance) until the guard holds, at most
                # LATE_STEPS steps
                if not segments or np.any(segments[-1][1] != xi):
                    segments.append((t, xi))   # an empty plan (a visit of no time): 0
                awaited = _awaited(edge.exact, x)
                late = _flow(mode, xi, t, t + LATE_STEPS * dt, x, _below(awaited))
                if late is None or not late.t_events[0].size:
                    return "blocked", None  # the jump's guard does not hold
                if _breaks(late, t, late.t[-1], H, slack, strict) or \
                        _grazes(late, t, late.t[-1], H, b):
                    return "blocked", None
                delay += float(late.t_events[0][0]) - t
                x = late.y_events[0][0]
                if not _passes_guard(_field(mode.A, mode.U.c + mode.U.G @ xi,
                                            mode.enclosure), t + delay, x, awaited):
                    return "blocked", None  # the run only approaches the guard
            if edge.exact is None or not _guard_holds(edge.exact, x):
                return "blocked", None      # the sets' guard holds, not every condition
            x = edge.M @ x + edge.c
    return ("blocked" if blocked else "none"), None


def _passes(sol, row: Row, grid: np.ndarray, Y: np.ndarray) -> float | None:
    """The first instant where a simulated piece passes the row's limit (by WITNESS_TOL,
    relative to the largest of 1, |limit| and |a| |x| over the piece, since the
    simulation's error scales with the states), on its dense output; None if it does
    not. On the dense grid of
    :func:`_dense` (``grid``, the states there ``Y``), and at the peaks between its
    samples before the first sample past the limit (:func:`_candidates`,
    :func:`_peak`): a row may pass its limit and come back within a solver step,
    before the run's first sample past it."""
    terms = float((np.abs(row.a) @ np.abs(Y)).max(initial=0.0))   # the sum's largest terms
    level = row.limit + WITNESS_TOL * max(1.0, abs(row.limit), terms)

    def excess(t: float) -> float:
        return float(row.a @ sol.sol(t)) - level

    values = row.a @ Y - level
    over = np.flatnonzero(values >= 0)
    first = int(over[0]) if over.size else grid.size
    if first == 0:
        return float(grid[0])
    for i in _candidates(values[:first]):     # every sample here is below the level
        top, at = _peak(excess, grid, i)
        if top >= 0:
            return brentq(excess, float(grid[max(i - 1, 0)]), at, xtol=1e-9)
    if not over.size:
        return None
    return brentq(excess, float(grid[first - 1]), float(grid[first]), xtol=1e-9)


def _dense(sol, t0: float, t1: float) -> np.ndarray:
    """The times from t0 to t1 (both included) at which a simulated run's rows are
    checked on the dense output of the solve_ivp solution ``sol``: DENSE per solver
    step, as a row crossed and recrossed within a step has no sign change at the
    steps."""
    steps = int(np.count_nonzero((sol.t > t0) & (sol.t < t1))) + 1
    return np.linspace(t0, t1, DENSE * steps + 1)


def _candidates(values: np.ndarray) -> np.ndarray:
    """The samples of a smooth function, ``values`` on the dense grid of :func:`_dense`,
    where it may rise above 0 between the samples: its local maxima (the ends
    included) within twice their second difference of 0. (A parabola through three
    samples rises at most an eighth of its second difference above the largest.)"""
    if values.size < 3:
        return np.arange(values.size)
    d2 = np.abs(np.diff(values, 2))
    d2 = np.concatenate([d2[:1], d2, d2[-1:]])
    left = np.concatenate([[True], values[1:] >= values[:-1]])
    right = np.concatenate([values[:-1] >= values[1:], [True]])
    return np.flatnonzero(left & right & (values + 2.0 * d2 > 0))


def _peak(f, grid: np.ndarray, i: int) -> tuple[float, float]:
    """The largest value of the scalar function f(t) near the sample i of ``grid``,
    between its neighbours (bounded scalar minimisation of -f), and where: (f, t)."""
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    if hi <= lo:
        return f(lo), float(lo)
    found = minimize_scalar(lambda t: -f(t), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-12 * max(1.0, abs(hi))})
    at_sample = f(grid[i])
    if at_sample >= -float(found.fun):
        return at_sample, float(grid[i])
    return -float(found.fun), float(found.x)


def _breaks(sol, t0: float, t1: float, H: np.ndarray, slack: np.ndarray,
            strict: np.ndarray) -> bool:
    """Whether the flow ``sol`` leaves the rows H y <= slack (:func:`_outside`) between
    t0 and t1: on the dense grid, and at the peaks between its samples that could
    pass a row's bound (:func:`_candidates`, refined by :func:`_peak`). A row broken
    for 1 ms by 1e-7 (x = sin t against x <= 0.9999999) lies between the samples."""
    if not H.shape[0]:
        return False
    grid = _dense(sol, t0, t1)
    Y = sol.sol(grid)
    if np.any(_outside(H, slack, strict, Y)):
        return True
    for h, bound, open_ in zip(H, slack, strict):
        def excess(t, h=h, bound=bound):
            return float(h @ sol.sol(t)) - bound
        values = h @ Y - bound
        for i in _candidates(values):
            top, _t = _peak(excess, grid, i)
            if top >= 0 if open_ else top > 0:
                return True
    return False


def _grazes(sol, t0: float, t1: float, H: np.ndarray, b: np.ndarray) -> bool:
    """Whether the flow ``sol`` comes within WITNESS_TOL of a row's bound (relative to
    the largest of 1, |b| and |h| |y| over [t0, t1]) other than on its last approach:
    there the simulated run keeps the row and the exact one, within the solver's error
    of it, may not. The last approach (the row near its bound from the last time it was
    clearly inside, to t1) is where a run meets a row at an event, or a plan's cell
    ends; a row that is near its bound there must be clearly inside before. A sixth
    audit of 2026-12-22: x = e^(5e-12 t) sin(10 t) first passes x <= 1 + 1e-9 at t =
    200.59 s, but the solver's run (1.1e-12 of amplitude lost per radian) stays below it
    to t = 400 s, and `EF`, `never`, `always` and `eventually` were decided by that run."""
    if not H.shape[0]:
        return False
    grid = _dense(sol, t0, t1)
    Y = sol.sol(grid)
    terms = np.abs(H) @ np.abs(Y)
    for h, bound, size in zip(H, b, terms.max(axis=1)):
        level = bound - WITNESS_TOL * max(1.0, abs(bound), float(size))
        values = h @ Y - level
        near = values >= 0
        clear = np.flatnonzero(~near)
        if not near[-1]:
            last = grid.size               # no last approach
        else:                              # the last approach starts after ``last``
            last = int(clear[-1]) + 1 if clear.size else 0
        if np.any(near[:last]):
            return True

        def excess(t, h=h, level=level):
            return float(h @ sol.sol(t)) - level
        for i in _candidates(values[:last]):
            if _peak(excess, grid[:last], i)[0] >= 0:
                return True
    return False


def _slack(b: np.ndarray, strict: np.ndarray) -> np.ndarray:
    """The bounds that :func:`_outside` compares with for rows H y <= b (strict ones
    where ``strict``): strict rows must hold clearly, closed ones up to rounding
    (ROUNDING, relative)."""
    rounding = ROUNDING * np.maximum(1.0, np.abs(b))
    return np.where(strict, b - rounding, b + rounding)


def _outside(H: np.ndarray, slack: np.ndarray, strict: np.ndarray, Y: np.ndarray
             ) -> np.ndarray:
    """Per column of Y: whether it leaves the rows H y <= slack (strict rows: y must stay
    below their slack, closed ones may reach it)."""
    values = H @ Y
    return np.any(np.where(strict[:, None], values >= slack[:, None],
                           values > slack[:, None]), axis=0)


def _field(A: np.ndarray, u: np.ndarray, enclosure):
    """The mode's exact vector field y -> A y + u (+ the enclosure's terms at y)."""
    if enclosure is None:
        return lambda y: A @ y + u
    return enclosure.field(A, u)


def _flow(mode, xi: np.ndarray, t0: float, t1: float, x: np.ndarray, until=None):
    """solve_ivp of the mode's exact flow (its enclosure's terms at their true values)
    with the disturbance xi held, from x at t0 to t1 (DOP853, rtol 1e-10, dense output);
    ``until``, a function of (t, y), stops it where it falls to 0. None if it fails."""
    field = _field(mode.A, mode.U.c + mode.U.G @ xi, mode.enclosure)   # xi is held

    def rhs(_t, y):
        return field(y)

    events = None
    if until is not None:
        def events(t, y):
            return until(t, y)
        events.terminal, events.direction = True, -1
    sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=True, events=events)
    return sol if sol.success else None


class _Cells:
    """(Phi, drift, Gamma) of a linear mode x' = A x + c + G xi over a length h, with
    xi held: x(h) = Phi x(0) + drift + Gamma xi (one matrix exponential per mode and
    length)."""

    def __init__(self):
        self.cache = {}

    def __call__(self, mode, h: float):
        key = (id(mode), round(h, 12))
        if key not in self.cache:
            A, c, G = mode.A, mode.U.c, mode.U.G
            n, q = A.shape[0], G.shape[1]
            aug = np.zeros((n + 1 + q, n + 1 + q))
            aug[:n, :n], aug[:n, n], aug[:n, n + 1:] = A * h, c * h, G * h
            step = expm(aug)
            self.cache[key] = (step[:n, :n], step[:n, n], step[:n, n + 1:])
        return self.cache[key]


def _grid(t0: float, t1: float, h: float) -> list[tuple[float, float]]:
    """[t0, t1] in cells of h, the last one shorter."""
    cells = int(math.ceil((t1 - t0) / h - 1e-9)) if t1 > t0 else 0
    return [(t0 + c * h, min(t0 + (c + 1) * h, t1)) for c in range(cells)]


def _entry_state(linears, edges, entries, x0, cell):
    """The state at the last visit's entry under the centre disturbance."""
    x = x0
    for mode, edge, t0, t1 in zip(linears[:-1], edges, entries[:-1], entries[1:]):
        if t1 > t0:
            Phi, drift, _Gamma = cell(mode, t1 - t0)
            x = Phi @ x + drift
        x = edge.M @ x + edge.c
    return x


def bang(g: np.ndarray, shapes) -> np.ndarray:
    """xi that makes g.xi largest: the sign of g, except over a disturbance whose bound
    is not a box (``shapes``: (first column, bound, its interval hull)), where w =
    centre + radius * xi is the bound's support vector along g / radius."""
    xi = np.where(g >= 0, 1.0, -1.0)
    for start, bound, hull in shapes or ():
        cols = slice(start, start + bound.dim)
        r = hull.radius
        w = bound.support_vector(np.divide(g[cols], r, out=np.zeros(r.size), where=r > 0))
        xi[cols] = np.divide(w - hull.center, r, out=np.zeros(r.size), where=r > 0)
    return xi


def worst_disturbance(linears, edges, entries, a, x0, span: float, dt: float,
                      earliest: float = 0.0, initial: list | None = None,
                      shapes: list | None = None):
    """The bang-bang disturbance over the whole run that makes a.x(T) largest for the
    linear flows, T (from the last entry, on the dt grid in (earliest, span]), and the
    initial state in the union of the sets ``initial`` (each with a support vector;
    None: x0) that does.

    With W the effect at the last entry of each earlier cell's disturbance and P the
    map from the initial state to the state there (one backward pass), a.x(T) for
    T = K dt is a.x_free(T) + sum_k<K |a Phi^k Gamma| + sum |a Phi^K W|, plus, for an
    initial state in a set S of ``initial`` rather than x0, at most rho(d, S) - d.x0
    with d = a Phi^K P; so every K is scored at the cost of a product with W; the cells
    then take xi = sign of their adjoint's product with Gamma (a support point of a
    bound that is not a box, ``shapes``: :func:`bang`), the initial state is the
    support vector along d of the set where rho(d, S) is largest, and the disturbance
    is at its centre from T to span (the model's own flows may pass the limit later
    than their linear parts). Returns (plan, T, initial state, its set), the plan per
    visit as cells (from, to, xi)."""
    cell = _Cells()
    n = x0.size
    x = _entry_state(linears, edges, entries, x0, cell)
    blocks = []                       # (visit, from, to, W_c), latest first
    transition = np.eye(n)            # from the current time to the last entry
    for j in range(len(linears) - 2, -1, -1):
        transition = transition @ edges[j].M
        for s0, s1 in reversed(_grid(entries[j], entries[j + 1], dt)):
            Phi, _drift, Gamma = cell(linears[j], s1 - s0)
            blocks.append((j, s0, s1, transition @ Gamma))
            transition = transition @ Phi
    W = np.hstack([b[3] for b in blocks]) if blocks else np.zeros((n, 0))
    Phi, drift, Gamma = cell(linears[-1], dt)
    powers, row, gain, best = [], a.copy(), 0.0, (-np.inf, 1)
    first = max(1, int(math.floor(earliest / dt + 1e-9)))
    for K in range(1, max(first, int(math.ceil(span / dt - 1e-9))) + 1):
        x = Phi @ x + drift
        powers.append(row)            # a Phi^(K-1)
        gain += float(np.abs(row @ Gamma).sum())
        row = row @ Phi               # a Phi^K: the adjoint at the last entry
        value = float(a @ x) + gain + float(np.abs(row @ W).sum())
        if initial is not None:
            d = row @ transition
            value += max(S.support_function(d) for S in initial) - float(d @ x0)
        if value > best[0] and K >= first:
            best = (value, K)
    K = best[1]
    entry_row = powers[K - 1] @ Phi
    chosen, start = None, x0
    if initial is not None:
        d = entry_row @ transition
        chosen = max(initial, key=lambda S: S.support_function(d))
        start = np.asarray(chosen.support_vector(d), dtype=float)
    last = np.zeros((K, Gamma.shape[1]))
    for k in range(K):                # the cell K-1-k sees a Phi^k Gamma
        last[K - 1 - k] = bang(powers[k] @ Gamma, shapes)
    plan = [[] for _ in linears]
    for j, s0, s1, W_c in reversed(blocks):
        _append(plan[j], s0, s1, bang(entry_row @ W_c, shapes))
    for k in range(K):
        _append(plan[-1], entries[-1] + k * dt, entries[-1] + (k + 1) * dt, last[k])
    _append(plan[-1], entries[-1] + K * dt, entries[-1] + span, np.zeros(Gamma.shape[1]))
    return plan, K * dt, start, chosen


class _Program:
    """The disturbance that makes a.x(T) (T after the last entry) largest for the
    linear flows while every invariant row h.x <= b that the disturbance can move
    holds, less LP_MARGIN max(1e-3, |b|), at every point of the dt grid: a linear
    program (HiGHS) over xi in [-1, 1] per cell, the disturbance held over cells of a
    multiple of dt (at most about LP_CELLS of them).

    x(t) is affine in the cells' xi: its sensitivity X = [x_free, dx/dxi] is carried
    forward through every step (X <- Phi X, plus drift and Gamma in the cell's
    columns) and jump (X <- M X); each row at each grid point is a constraint (one
    dense program: HiGHS solves the mission's 7,700 rows in about a second, faster
    than adding the broken rows round by round). ``solve(shift)`` moves each row's
    bound by ``shift`` (the model's own flows minus the linear ones along the last
    run, over each grid step: what the linear program cannot see, the nonlinear terms
    and the peaks between grid points).

    With ``along`` (per grid step, (Phi, drift, Gamma) of the model's own flows
    linearised along a simulated run: :func:`_linearised`) the steps are those instead
    of the linear parts', and :meth:`near` solves the program within a trust region."""

    def __init__(self, linears, edges, entries, a, x0, T: float, dt: float, span: float,
                 along: list | None = None):
        self.span = entries[-1] + span
        cell = _Cells()
        total = entries[-1] + T
        h = dt * max(1, int(math.ceil(total / (LP_CELLS * dt))))
        ends = list(entries[1:]) + [total]
        self.cells = [(j, s0, s1) for j in range(len(linears))
                      for s0, s1 in _grid(entries[j], ends[j], h)]
        self.columns, offset = [], 0
        for j, _s0, _s1 in self.cells:
            self.columns.append(offset)
            offset += linears[j].U.G.shape[1]
        self.widths = [linears[j].U.G.shape[1] for j, _s0, _s1 in self.cells]
        X = np.zeros((x0.size, 1 + offset))
        X[:, 0] = x0
        rows, free, limits, scales = [], [], [], []
        self.samples = [[] for _ in linears]       # per visit: its grid times
        self.H = []                                # per sample: its rows
        self.grid = []                             # every grid step: (visit, t0, t1, cell)
        self.every = [[] for _ in linears]         # per visit: the ends of all its steps
        self.invariants = []                       # per grid step: the rows (H, b) it keeps
        for c, ((j, s0, s1), col) in enumerate(zip(self.cells, self.columns)):
            mode = linears[j]
            H = np.array([r for r, _b in mode.invariant]).reshape(-1, x0.size)
            b = np.array([b for _r, b in mode.invariant])
            for t0, t1 in _grid(s0, s1, dt):
                if along is None:
                    Phi, drift, Gamma = cell(mode, t1 - t0)
                else:
                    Phi, drift, Gamma = along[len(self.grid)]
                self.grid.append((j, t0, t1, c))
                self.every[j].append(t1)
                self.invariants.append((H, b))
                X = Phi @ X
                X[:, 0] += drift
                X[:, 1 + col:1 + col + Gamma.shape[1]] += Gamma
                sensitive = np.abs(H @ X[:, 1:]).max(axis=1, initial=0.0) > 0
                if np.any(sensitive):  # rows the disturbance cannot move (clocks) are
                    Hs, bs = H[sensitive], b[sensitive]  # left to the simulation
                    rows.append(Hs @ X[:, 1:])
                    free.append(Hs @ X[:, 0])
                    scale = np.maximum(1e-3, np.abs(bs))
                    scales.extend(scale)
                    limits.extend(bs - LP_MARGIN * scale)
                    self.samples[j].append(t1)
                    self.H.append(Hs)
            if s1 >= ends[j] - 1e-12 and j + 1 < len(linears):
                X = edges[j].M @ X
                X[:, 0] += edges[j].c
        self.objective = -(a @ X[:, 1:])
        self.value = float(a @ X[:, 0])    # a.x(T) with xi = 0
        self.A = np.vstack(rows) if rows else np.zeros((0, offset))
        self.free = np.concatenate(free) if free else np.zeros(0)
        self.b = np.array(limits) - self.free
        self.scales = np.array(scales)
        self.last = None                   # (the bounds, the first program's solution)

    def solve(self, shift: np.ndarray, limit: float, robust: bool = False):
        """xi of every cell, or None when the program has no solution.

        ``shift`` may only tighten a bound: a row that the run stayed below does not
        get more room. With ``robust``, when the largest a.x(T) passes ``limit``, a
        second program keeps half of that excess and, within it, the invariant rows as
        far inside their bounds as it can (the largest common margin, relative to
        max(1e-3, |b|)). The first program's optimum is degenerate in every cell that
        a.x(T) does not see, and the vertex HiGHS returned there decided, from one CPU
        to another, whether the simulated run kept the rows that the linear flows see
        only approximately. (The second program costs another LP, about 0.9 s on the
        mission's `speed` witness, and its caller another simulated run.)"""
        b = self.b - np.maximum(shift, 0.0)
        rows = {"A_ub": self.A, "b_ub": b} if b.size else {}
        if self.last is None or not np.array_equal(self.last[0], b):
            self.last = (b, linprog(self.objective, **rows, bounds=(-1.0, 1.0),
                                    method="highs"))
        found = self.last[1]                  # the robust call follows the plain one
        if found.status != 0:
            return None
        best = self.value - found.fun
        if not robust or best <= limit or not b.size:
            return found.x
        goal = limit + 0.5 * (best - limit)
        width = self.objective.size
        cost = np.zeros(width + 1)
        cost[-1] = -1.0                               # the margin s, largest
        A = np.block([[self.A, self.scales[:, None]],
                      [self.objective[None, :], np.zeros((1, 1))]])
        safest = linprog(cost, A_ub=A, b_ub=np.append(b, self.value - goal),
                         bounds=[(-1.0, 1.0)] * width + [(0.0, 1.0)], method="highs")
        return safest.x[:width] if safest.status == 0 else found.x

    def near(self, centre: np.ndarray, radius: float) -> np.ndarray | None:
        """xi within ``radius`` of ``centre`` in every cell (and in [-1, 1]) that makes
        a.x(T) largest, the rows kept where they can be: each row's excess over its
        bound (relative to max(1e-3, |b|)) is a slack, one for all rows, that costs
        FALSIFY_PENALTY per unit, so a run that breaks a row is pulled back inside
        first. A row that no xi in the region can break is left out. None if HiGHS
        fails."""
        lo = np.maximum(-1.0, centre - radius)
        hi = np.minimum(1.0, centre + radius)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        binding = self.A @ mid + np.abs(self.A) @ half > self.b if self.b.size else \
            np.zeros(0, dtype=bool)
        A = np.hstack([self.A[binding], -self.scales[binding, None]])
        cost = np.append(self.objective, FALSIFY_PENALTY)
        rows = {"A_ub": A, "b_ub": self.b[binding]} if np.any(binding) else {}
        found = linprog(cost, **rows, bounds=list(zip(lo, hi)) + [(0.0, None)],
                        method="highs")
        return np.clip(found.x[:-1], lo, hi) if found.status == 0 else None

    def excess(self, states: list) -> float:
        """The largest excess of a row over its bound (relative to max(1e-3, |b|)) on
        ``states`` (one n x m array per grid step, as :func:`_run` collects them for
        ``every``), 0 if the run keeps every row; inf if it stopped early."""
        if len(states) != len(self.grid):
            return math.inf
        worst = 0.0
        for (H, b), x in zip(self.invariants, states):
            if b.size:
                over = ((H @ x).max(axis=1) - b) / np.maximum(1e-3, np.abs(b))
                worst = max(worst, float(over.max()))
        return worst

    def plan(self, xi: np.ndarray) -> list:
        """The cells (from, to, xi) per visit; the centre disturbance after T."""
        plan = [[] for _ in self.samples]
        for (j, s0, s1), col, q in zip(self.cells, self.columns, self.widths):
            _append(plan[j], s0, s1, np.clip(xi[col:col + q], -1.0, 1.0))
        _append(plan[-1], plan[-1][-1][1], self.span, np.zeros(self.widths[-1]))
        return plan

    def shift(self, xi: np.ndarray, states: list) -> np.ndarray | None:
        """The rows' largest values on the simulated states over each grid step (in
        order: ``states`` holds one n x m array per step) minus the linear program's
        prediction at the step's end; None if the run stopped early."""
        if len(states) != len(self.H):
            return None
        actual = np.concatenate([(H @ x).max(axis=1) for H, x in zip(self.H, states)]) \
            if states else np.zeros(0)
        return actual - (self.free + self.A @ xi)


def _linearised(program: _Program, path, edges, x0: np.ndarray, xi: np.ndarray,
                states: list) -> list:
    """(Phi, drift, Gamma) of every grid step of ``program``: the model's own flow
    linearised at the state where the step starts on the simulated run (``states``, as
    :meth:`_Program.excess` takes them), Phi = exp(J h) and Gamma = int_0^h exp(J s) ds G
    (one matrix exponential), J the flow's Jacobian by forward differences; the drift
    makes the run itself exact: x(t1) = Phi x(t0) + drift + Gamma xi."""
    along, x, visit = [], x0, 0
    for (j, t0, t1, c), points in zip(program.grid, states):
        for k in range(visit, j):                  # the jumps since the last step
            x = edges[k].M @ x + edges[k].c
        visit = j
        mode = path[j]
        G = mode.U.G
        col, q = program.columns[c], program.widths[c]
        xi_c = xi[col:col + q]
        field = _field(mode.A, mode.U.c + G @ xi_c, mode.enclosure)
        f0 = field(x)
        n = x.size
        J = np.empty((n, n))
        for i in range(n):
            h = 1e-7 * max(1.0, abs(x[i]))
            y = x.copy()
            y[i] += h
            J[:, i] = (field(y) - f0) / h
        aug = np.zeros((n + q, n + q))
        aug[:n, :n], aug[:n, n:] = J * (t1 - t0), G * (t1 - t0)
        step = expm(aug)
        Phi, Gamma = step[:n, :n], step[:n, n:]
        end = points[:, -1]
        along.append((Phi, end - Phi @ x - Gamma @ xi_c, Gamma))
        x = end
    return along


@dataclass
class LocalSearch:
    """What the local searches of :func:`_falsify` that found nothing did: how many ran
    (``searches``) and, per search that simulated one, its best run that keeps the
    invariants (``nearest``)."""

    searches: int = 0
    nearest: list = field(default_factory=list)


def _falsify(path, edges, entries, linears, a, x0, T: float, dt: float, span: float,
             row: Row, rounds: int, search: LocalSearch | None = None):
    """A local search for a run that passes the row, on the model's own flows: up to
    ``rounds`` trust-region steps of successive linear programming (as in sequential
    convex programming for trajectory optimisation). Each step linearises the flows
    along the current simulated run (:func:`_linearised`), solves the program of
    :class:`_Program` (a.x(T) largest, the invariant rows kept at the grid points)
    within a box of the current disturbance (:meth:`_Program.near`), and simulates the
    result; a run that keeps the invariants and raises a.x(T), or that breaks them less,
    is the next current one, and the box grows; otherwise it halves. From the centre
    disturbance; it stops when the box is below FALSIFY_SMALLEST, or when the current
    run keeps the rows and the program expects no rise (FALSIFY_STILL). Returns _run's
    (status, run). It counts itself in ``search``, and when it finds nothing appends to
    its ``nearest`` its best run that keeps the rows, as {"constraint", "mode",
    "time_s", "value", "limit", "rounds"} (a.x at
    the end of its last grid step, at time_s), if it simulated one."""
    if search is not None:
        search.searches += 1
    base = _Program(linears, edges, entries, a, x0, T, dt, span)
    xi = np.zeros(base.objective.size)
    radius, current = FALSIFY_RADIUS, None
    for _round in range(rounds + 1):
        states = []
        status, run = _run(path, edges, entries, base.plan(xi), row, x0, dt, base.every,
                           states)
        if status == "found":
            return status, run
        excess = base.excess(states)
        if excess == math.inf:
            if current is None:
                return status, None
            radius *= 0.5
        else:
            value = float(a @ states[-1][:, -1])
            if current is None or (excess <= 0 and (current[2] > 0 or value > current[1])) \
                    or (current[2] > 0 and excess < current[2]):
                along = _linearised(base, path, edges, x0, xi, states)
                current = (xi, value, excess, _Program(linears, edges, entries, a, x0, T,
                                                       dt, span, along))
                radius = min(1.0, 2.0 * radius) if _round else radius
            else:
                radius *= 0.5
        if radius < FALSIFY_SMALLEST:
            break
        xi = current[3].near(current[0], radius)
        if xi is None:
            break
        # a run that keeps the rows, where the program sees nothing better in the box:
        # nor will it in the smaller boxes of the rounds left
        rise = float(current[3].objective @ (current[0] - xi))
        if current[2] <= 0 and rise <= FALSIFY_STILL * max(1.0, abs(row.limit)):
            break
    if search is not None and current is not None and current[2] <= 0:
        search.nearest.append({"constraint": row.text, "mode": path[-1].name,
                        "time_s": base.grid[-1][2] if base.grid else entries[-1],
                        "value": current[1], "limit": row.limit, "rounds": _round})
    return "none", None


def _append(cells: list, s0: float, s1: float, xi: np.ndarray) -> None:
    """Add the cell (s0, s1, xi), merged with the last one when xi is the same."""
    if cells and np.array_equal(cells[-1][2], xi) and abs(cells[-1][1] - s0) < 1e-12:
        cells[-1] = (cells[-1][0], s1, xi)
    else:
        cells.append((s0, s1, xi))


PATH_EVENTS = 10_000
"""Events (guards met, invariant bounds reached) a simulated path may take."""
CROSSING_WINDOW_S = 1.0
"""How long past a located guard a run's flow is continued to see it pass the guard
(:func:`_passes_guard`)."""
DENSE = 10
"""Points per solver step at which a simulated run's rows are checked (:func:`_dense`)."""


@dataclass(frozen=True)
class PathMode:
    """A mode of a path to simulate: x' = A x + u (+ the enclosure's terms at their true
    values) while H x <= b, ``strict`` marking the rows of strict inequalities."""

    name: str
    A: np.ndarray
    u: np.ndarray
    enclosure: object
    H: np.ndarray
    b: np.ndarray
    strict: np.ndarray


def simulate_path(modes: list[PathMode], jumps: list, loops: list[list], x0: np.ndarray,
                  limit_s: float) -> list | None:
    """A run through ``modes`` from x0, or None when there is none of this kind.

    ``jumps[j]`` is the edge (a LinearEdge: closed guard rows, x := M x + c) from mode j
    to mode j + 1; it is taken as soon as its guard holds. ``loops[j]`` are mode j's
    self-loops, taken only where an invariant row reaches its bound (the zigzag's legs).
    Each mode's flow is integrated (solve_ivp, DOP853, rtol 1e-10) with the rows of the
    guard and of the invariant as events. The run fails where an invariant row would be
    crossed and no edge can be taken, where a strict row is reached, or after ``limit_s``
    s. Returns the entry time of each visit: [(mode name, time)]."""
    x, t = np.asarray(x0, dtype=float), 0.0
    entries = []
    events_left = PATH_EVENTS
    for j, mode in enumerate(modes):
        entries.append((mode.name, t))
        while True:
            if _outside(mode.H, _slack(mode.b, mode.strict), mode.strict, x[:, None])[0]:
                return None               # the invariant does not hold here
            if j + 1 == len(modes):
                return entries
            if _guard_holds(jumps[j], x, at_bound=False):
                break
            awaited = _awaited(jumps[j], x)
            events = [_below(awaited)] + [_crossing(h, c) for h, c in zip(mode.H, mode.b)]
            sol = _flow_events(mode, t, limit_s, x, events)
            if sol is None or sol.status != 1:
                return None               # no event before the limit: the guard never holds
            hit = next(i for i, times in enumerate(sol.t_events) if times.size)
            if hit and mode.strict[hit - 1]:
                return None               # a strict row reached: not a run from here
            events_left -= 1
            if events_left == 0 or float(sol.t_events[hit][0]) <= t:
                return None               # no progress (an event at once, or Zeno)
            t, x = float(sol.t_events[hit][0]), sol.y_events[hit][0]
            if _guard_holds(jumps[j], x) and _passes_guard(
                    _field(mode.A, mode.u, mode.enclosure), t, x, awaited):
                break
            loop = next((e for e in loops[j] if _guard_holds(e, x)), None)
            if loop is None:
                return None               # blocked: the invariant forces a jump it lacks
            x = loop.M @ x + loop.c
            entries.append((mode.name, t))
        x = jumps[j].M @ x + jumps[j].c
    return None


def _meets_goal(regions, sol, t0: float) -> bool:
    """Whether the flow ``sol`` from t0 comes within WITNESS_TOL (relative to max(1,
    |b|)) of a region of the goal. A visit shorter than a solver step (x = sin t above
    0.999 for 0.09 s, in steps of 0.3 s) has no sign change at the steps, so the
    regions' events miss it, and a run that only touches a region (x = sin t and
    x >= 1) does not stay out of it. So each region's excess (its rows' largest
    excess over their bounds) is sampled on the dense output (:func:`_dense`), and
    refined where it may fall to 0 between the samples (:func:`_candidates`,
    :func:`_peak`)."""
    grid = _dense(sol, t0, sol.t[-1])
    Y = sol.sol(grid)
    for H, b in regions:
        if not H.size:
            continue
        bound = b + WITNESS_TOL * np.maximum(1.0, np.abs(b))

        def closeness(t, H=H, bound=bound):       # minus the excess: >= 0 in the region
            return -float(np.max(H @ sol.sol(t) - bound))
        values = -np.max(H @ Y - bound[:, None], axis=0)
        if np.any(values >= 0) or any(_peak(closeness, grid, i)[0] >= 0
                                      for i in _candidates(values)):
            return True
    return False


def _nearly_enabled(edge, target: PathMode, x: np.ndarray, after: np.ndarray) -> bool:
    """Whether the edge's guard at x and its target's invariant at ``after`` hold with
    every row read as closed and 1e-9 (relative) of room: the reading on the other
    side of :func:`_guard_holds`, for the claim that no edge can be taken (a target's
    strict row t < 1 + 1e-13 holds at t = 1, which the strict reading refuses)."""
    rows = [(h, b) for h, b in edge.guard] + list(zip(target.H, target.b))
    states = [x] * len(edge.guard) + [after] * target.b.size
    return all(float(h @ y) <= b + 1e-9 * max(1.0, abs(b)) for (h, b), y in zip(rows, states))


def _in_goal(regions, x: np.ndarray) -> bool:
    """x lies in one of the regions (rows H, b; no rows: everywhere)."""
    return any(np.all(H @ x <= b + 1e-9 * np.maximum(1.0, np.abs(b))) for H, b in regions)


def _leaves(mode: PathMode, h: np.ndarray, x: np.ndarray) -> bool:
    """The flow at x points out of the row h.x <= b, clearly (not a graze, which a
    run could survive): h.f(x) > 1e-6 |h| |f(x)|."""
    f = _field(mode.A, mode.u, mode.enclosure)(x)
    return float(h @ f) > 1e-6 * float(np.linalg.norm(h) * np.linalg.norm(f))


def _guard_holds(edge, x: np.ndarray, at_bound: bool = True) -> bool:
    """Every row of the edge's guard holds at x. ``at_bound``: x is where the run met
    the guard (an event located on it, or a clock's planned instant), so a closed row
    may pass its bound by rounding (:func:`_slack`); otherwise (a state on entry, or
    after a reset) every row must hold exactly, in rational arithmetic on the floats:
    a second audit of 2026-12-22 had x = 1e12 - 0.5 take a guard x >= 1e12 at t = 0
    within the slack of 1e-12 |b|."""
    if not edge.guard:
        return True
    H = np.array([h for h, _b in edge.guard])
    b = np.array([b for _h, b in edge.guard], dtype=float)
    strict = np.array(edge.rows_strict(), dtype=bool)
    if not at_bound:
        return rows_hold_exactly(H, b, strict, x)
    return not _outside(H, _slack(b, strict), strict, x[:, None])[0]


def _passes_guard(field, t: float, x: np.ndarray, awaited: list) -> bool:
    """Whether the flow ``field`` from x, where an event put the ``awaited`` rows of a
    guard (h.x <= b) at their bounds, passes each of them by WITNESS_TOL of its size
    (max(1, |b|, |h| |x|)) within CROSSING_WINDOW_S, the invariant ignored. The exact
    trajectory is within the simulation's error of the simulated one, on the rows' far
    side before the event and past them after it, so it meets them too. A run that only
    approaches a guard does not pass it: x' = a - x with a = 1 - 2^-33 never reaches
    x >= 1, but the solver's error put x at 1 + 3.9e-9 after 83 s, and an `EF` was proved
    by that run (a fifth audit of 2026-12-22)."""
    if not awaited:
        return True
    H = np.array([h for h, _b in awaited], dtype=float)
    b = np.array([b for _h, b in awaited], dtype=float)
    target = b - WITNESS_TOL * np.maximum(np.maximum(1.0, np.abs(b)), np.abs(H) @ np.abs(x))
    if np.all(H @ x <= target):
        return True
    sol = solve_ivp(lambda _t, y: field(y), (t, t + CROSSING_WINDOW_S), x, method="DOP853",
                    rtol=1e-10, atol=1e-12, events=[_below(list(zip(H, target)))])
    return sol.success and sol.t_events[0].size > 0


def _awaited(edge, x: np.ndarray) -> list:
    """The rows of the edge's guard that fail at x, as the event of a late jump aims at
    them: a closed row at its bound, a strict one 2e-9 (relative) inside it, well past
    the rounding that :func:`_slack` allows. The rows that hold at x are left to :func:`_guard_holds` at the event:
    two rows that meet their bounds at the same instant (the zigzag's last leg and the
    task ending together) make the largest excess of all rows touch 0 without
    crossing it, which no event sees. Aiming at the bound itself rather than at its
    rounding's edge, the state at the event passes the check whichever side of the
    bound the event's root lands on (aimed at the edge, it could fail by its last
    bits, as it did on one CPU and not on another)."""
    H = np.array([h for h, _b in edge.guard], dtype=float).reshape(-1, x.size)
    b = np.array([b for _h, b in edge.guard], dtype=float)
    strict = np.array(edge.rows_strict(), dtype=bool)
    values, slack = H @ x, _slack(b, strict)
    fails = np.where(strict, values >= slack, values > slack)
    aims = np.where(strict, b - 2e-9 * np.maximum(1.0, np.abs(b)), b)
    return [(H[i], float(aims[i])) for i in np.flatnonzero(fails)]


def _below(guard):
    """An event where every row of the guard holds (its largest excess falls to 0)."""
    if not guard:
        def event(_t, _y):
            return -1.0
    else:
        H = np.array([h for h, _b in guard], dtype=float)
        b = np.array([b for _h, b in guard], dtype=float)

        def event(_t, y):
            return float(np.max(H @ y - b))
    event.terminal, event.direction = True, -1
    return event


def _crossing(h: np.ndarray, b: float):
    """An event where the invariant row h.x <= b reaches its bound."""
    def event(_t, y):
        return h @ y - b
    event.terminal, event.direction = True, 1
    return event


def _flow_events(mode: PathMode, t0: float, t1: float, x: np.ndarray, events):
    """solve_ivp of the mode's flow from x at t0 towards t1, stopped by ``events``."""
    if t1 <= t0:
        return None
    field = _field(mode.A, mode.u, mode.enclosure)

    def rhs(_t, y):
        return field(y)

    sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=1e-10, atol=1e-12,
                    events=events, dense_output=True)
    if not sol.success:
        return None
    # an invariant row crossed and recrossed within one solver step has no sign change
    # at the steps; a strict row must hold strictly
    if _breaks(sol, t0, sol.t[-1], mode.H, _slack(mode.b, mode.strict), mode.strict) or \
            _grazes(sol, t0, sol.t[-1], mode.H, mode.b):
        return None
    return sol


def avoiding_run(mode: PathMode, x0: np.ndarray, edges, goal, until_s: float
                 ) -> dict | None:
    """A run that stays out of the goal up to ``until_s`` s, or is time-locked before
    it, taking an edge only where an invariant row reaches its bound; or None.

    ``goal(name)`` gives the regions of the goal in a mode, each as rows (H, b) (no
    rows: the whole mode); entering one (all its rows at once, an event of the
    integration) ends the search. ``edges(name)`` gives (exact, [(edge, target
    PathMode, waits)]) for a mode: the edges out of it (LinearEdge) with their targets
    and whether each waits for an external event or input value (which the environment
    may never send), and whether every edge out of it could be read exactly (only then
    may a time-lock be claimed: an edge left out might be enabled). At a bound, an edge
    whose guard holds and whose target's invariant holds after the reset (strict rows
    strictly) is taken, to a state outside the goal if there is one; if every such edge
    enters it and one of them does not wait for the environment, this run reaches it,
    and None is returned; if they all wait, the environment sends nothing and the run is
    time-locked there. Returns {"entries": [(mode, time)], "end_s", "ends": "horizon" |
    "time-lock"}, and with a time-lock "waiting": whether an edge waits for the
    environment there."""
    x, t = np.asarray(x0, dtype=float), 0.0
    entries = [(mode.name, 0.0)]
    for _event in range(PATH_EVENTS):
        if _outside(mode.H, _slack(mode.b, mode.strict), mode.strict, x[:, None])[0]:
            return None                   # the invariant does not hold here (strictly)
        regions = goal(mode.name)
        if _in_goal(regions, x):
            return None                   # this run reaches the goal
        events = [_crossing(h, c) for h, c in zip(mode.H, mode.b)]
        events += [_below(list(zip(H, b))) for H, b in regions]
        sol = _flow_events(mode, t, until_s, x, events)
        if sol is None or _meets_goal(regions, sol, t):
            return None
        if sol.status == 0:
            end = sol.y[:, -1]
            if np.any(mode.b - mode.H @ end <= 1e-9 * np.maximum(1.0, np.abs(mode.b))):
                return None    # at an invariant's bound at T: a forced jump may be due by T
            return {"entries": entries, "end_s": until_s, "ends": "horizon"}
        hit = next(i for i, times in enumerate(sol.t_events) if times.size)
        if hit >= len(mode.b):
            return None                   # it enters a region of the goal
        if mode.strict[hit] or float(sol.t_events[hit][0]) <= t:
            return None        # the run ends short of a strict row, or makes no progress
        t, x = float(sol.t_events[hit][0]), sol.y_events[hit][0]
        exact, out = edges(mode.name)
        enabled, near = [], 0
        for edge, target, waits in out:
            after = edge.M @ x + edge.c
            if _guard_holds(edge, x) and not _outside(
                    target.H, _slack(target.b, target.strict), target.strict,
                    after[:, None])[0]:
                enabled.append((target, after, waits))
            near += _nearly_enabled(edge, target, x, after)
        outside = [(target, after) for target, after, _waits in enabled
                   if not _in_goal(goal(target.name), after)]
        if outside:
            mode, x = outside[0]
            entries.append((mode.name, t))
        elif (not all(waits for _target, _after, waits in enabled) or not exact
              or not _leaves(mode, mode.H[hit], x) or near > len(enabled)):
            return None        # (an edge nearly enabled: no time-lock is claimed there)
        else:
            return {"entries": entries, "end_s": t, "ends": "time-lock",
                    "waiting": bool(enabled)}
    return None
