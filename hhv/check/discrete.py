"""Discrete properties of a composed system, checked on its untimed product.

The untimed abstraction is the collapsed product (:mod:`hhv.compose.product`)
with a self-loop on every mode (time may pass there). Every run of the system
is a path of this graph, but a path need not be a run: guards on clocks and
states are not checked along it. So the abstraction decides soundly:

* a universal formula (after pushing negations in, only A-quantifiers) that
  holds on the graph holds on every run: ``proved``;
* an existential formula (only E-quantifiers) false on the graph is false for
  the system: ``violated``; the evidence is the exhaustive graph, there is no
  single run to show;
* the other outcomes give a path that only *possibly* is a run. It becomes a
  witness when it can be taken at time 0 (an LP over the initial set, the
  guards and the invariants on the way finds an initial state), or else when a
  simulation takes it (:func:`hhv.check.reachability.timed_run`: the centre
  of the initial set and of every disturbance, each edge as soon as its guard
  holds): then the verdict is ``proved`` (existential) or ``violated``
  (universal) and the witness replays it; otherwise ``unknown``, with the path.

Formulas with both quantifiers are ``unknown``.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import networkx as nx

from hhv.check.reachability import timed_run
from hhv.check.verdict import Result, Verdict
from hhv.compose.product import (
    NO_RUN,
    ModeTuple,
    Product,
    ProductEdge,
    analysed_product,
    enabled_throughout_init,
    is_frozen,
    variable_layout,
    zero_time_run,
)
from hhv.model.property import (
    And,
    CtlAnd,
    CtlNot,
    CtlOr,
    CtlTemporal,
    CtlUntil,
    ModePredicate,
    Not,
    Or,
    Property,
    PropertyKind,
)
from hhv.model.system import Model, System
from hhv.sets.linear import Emptiness

METHOD = "untimed product"


# ---------------------------------------------------------------------------------------
# formulas in negation normal form


@dataclass(frozen=True)
class _Op:
    """A node of a formula in negation normal form.

    ``kind``: "atom" (``atom`` holds), "natom" (it does not), "and", "or", "EF",
    "AF", "AG", "EG", "EU", "AU", "EW", "AW" (W: weak until, for negated untils).
    """

    kind: str
    args: tuple["_Op", ...] = ()
    atom: object = None


_DUAL = {"EF": "AG", "AG": "EF", "AF": "EG", "EG": "AF"}


def _nnf(formula, positive: bool = True) -> _Op:
    if isinstance(formula, (CtlNot, Not)):
        return _nnf(formula.operand, not positive)
    if isinstance(formula, (CtlAnd, And, CtlOr, Or)):
        conjunction = isinstance(formula, (CtlAnd, And))
        kind = "and" if conjunction == positive else "or"
        return _Op(kind, tuple(_nnf(f, positive) for f in formula.operands))
    if isinstance(formula, CtlTemporal):
        kind = formula.operator if positive else _DUAL[formula.operator]
        return _Op(kind, (_nnf(formula.operand, positive),))
    if isinstance(formula, CtlUntil):
        left, right = formula.left, formula.right
        if positive:
            return _Op(formula.quantifier + "U", (_nnf(left), _nnf(right)))
        # not E[f U g] = A[not g W (not f and not g)]; not A[f U g] = E[not g W (...)]
        other = "A" if formula.quantifier == "E" else "E"
        stop = _Op("and", (_nnf(left, False), _nnf(right, False)))
        return _Op(other + "W", (_nnf(right, False), stop))
    if isinstance(formula, ModePredicate):
        return _Op("atom" if positive else "natom", atom=formula)
    raise TypeError(f"not a formula over modes: {formula!r}")


def _quantifiers(op: _Op) -> set[str]:
    found = {op.kind[0]} if op.kind[0] in "EA" else set()
    for arg in op.args:
        found |= _quantifiers(arg)
    return found


def _text(op: _Op) -> str:
    if op.kind == "atom":
        return op.atom.text
    if op.kind == "natom":
        return f"not ({op.atom.text})"
    if op.kind in ("and", "or"):
        return "(" + f" {op.kind} ".join(_text(a) for a in op.args) + ")"
    if len(op.args) == 1:
        return f"{op.kind} {_text(op.args[0])}"
    return f"{op.kind[0]}[{_text(op.args[0])} {op.kind[1]} {_text(op.args[1])}]"


# ---------------------------------------------------------------------------------------
# the Kripke structure and the labelling algorithm


@dataclass(frozen=True)
class _Pass:
    """A transient mode as a state of a run: the product is in ``mode`` for an instant,
    on the way of a chain of urgent edges. ``chain`` names the chain: the index of the
    collapsed product edge whose chain passes here, or ("init", m, j) for the j-th
    initial chain into the initial mode m (:attr:`Product.initial_chains`); ``step``
    is the place in it (0: the chain's first transient mode)."""

    mode: ModeTuple
    chain: object
    step: int


def _mode_of(node) -> ModeTuple:
    return node.mode if isinstance(node, _Pass) else node


def _key(node) -> tuple:
    """A total order of nodes: modes as tuples, then the passes through them."""
    if isinstance(node, _Pass):
        return (node.mode, 1, str(node.chain), node.step)
    return (node, 0, "", 0)


class _Kripke:
    """Modes of the collapsed product; successors include the mode itself (time).

    With ``passes``, the transient modes are states too (docs/composition.md 4): each
    chain of urgent edges, which the collapsed product joins into one edge, is a path
    through one :class:`_Pass` node per transient mode on its way, with no self-loop
    (no time passes there), and an initial chain starts at its raw initial mode. This
    is the hybrid time domain's reading, in which a run is in a mode for an instant
    (UPPAAL's committed locations): `AG not P` fails when a chain passes through P."""

    def __init__(self, product: Product, passes: bool = False):
        self.product = product
        self.nodes: list = list(product.modes)
        self.index = {name: i for i, name in enumerate(product.components)}
        self.succ: dict = {m: {m} for m in self.nodes}
        self.pred: dict = {m: {m} for m in self.nodes}
        self.edges: dict[tuple, list[ProductEdge]] = {}
        self.initial: list = list(product.initial)
        for i, edge in enumerate(product.edges):
            steps = edge.chain or (edge,)
            if passes and len(steps) > 1:
                self._thread(edge.source, [_Pass(step.target, i, k)
                                           for k, step in enumerate(steps[:-1])],
                             edge.target)
                continue
            self._link(edge.source, edge.target)
            self.edges.setdefault((edge.source, edge.target), []).append(edge)
        if passes:
            self.initial = []
            for mode in product.initial:
                for j, (raw, chain) in enumerate(product.initial_chains[mode]):
                    if not chain:
                        first = mode
                    else:
                        stops = [raw] + [step.target for step in chain[:-1]]
                        way = [_Pass(m, ("init", mode, j), k) for k, m in enumerate(stops)]
                        self._thread(None, way, mode)
                        first = way[0]
                    if first not in self.initial:
                        self.initial.append(first)

    def _link(self, source, target) -> None:
        for node in (source, target):
            if node not in self.succ:
                self.nodes.append(node)
                self.succ[node], self.pred[node] = set(), set()
        self.succ[source].add(target)
        self.pred[target].add(source)

    def _thread(self, source, way: list, target) -> None:
        """Nodes ``way`` in a row from ``source`` (None: none) to ``target``."""
        chain = ([source] if source is not None else []) + way + [target]
        for before, after in zip(chain, chain[1:]):
            self._link(before, after)

    def holds(self, predicate, mode: ModeTuple) -> bool:
        if isinstance(predicate, ModePredicate):
            return mode[self.index[predicate.component]] in predicate.modes
        if isinstance(predicate, And):
            return all(self.holds(p, mode) for p in predicate.operands)
        if isinstance(predicate, Or):
            return any(self.holds(p, mode) for p in predicate.operands)
        if isinstance(predicate, Not):
            return not self.holds(predicate.operand, mode)
        raise TypeError(f"not a mode predicate: {predicate!r}")

    def sat(self, op: _Op) -> set[ModeTuple]:
        every = set(self.nodes)
        if op.kind == "atom":
            return {m for m in self.nodes if self.holds(op.atom, _mode_of(m))}
        if op.kind == "natom":
            return {m for m in self.nodes if not self.holds(op.atom, _mode_of(m))}
        sets = [self.sat(a) for a in op.args]
        if op.kind == "and":
            return set.intersection(*sets)
        if op.kind == "or":
            return set.union(*sets)
        if op.kind == "EF":
            return self._eu(every, sets[0])
        if op.kind == "EU":
            return self._eu(sets[0], sets[1])
        if op.kind == "EG":
            return self._eg(sets[0])
        if op.kind == "EW":
            return self._eu(sets[0], sets[1]) | self._eg(sets[0])
        if op.kind == "AF":
            return self._au(every, sets[0])
        if op.kind == "AU":
            return self._au(sets[0], sets[1])
        if op.kind == "AG":
            return every - self._eu(every, every - sets[0])
        if op.kind == "AW":  # A[f W g] = not E[not g U (not f and not g)]
            return every - self._eu(every - sets[1], (every - sets[0]) - sets[1])
        raise ValueError(op.kind)

    def _eu(self, left: set, right: set) -> set:
        found = set(right)
        queue = deque(right)
        while queue:
            mode = queue.popleft()
            for before in self.pred[mode]:
                if before not in found and before in left:
                    found.add(before)
                    queue.append(before)
        return found

    def _eg(self, inside: set) -> set:
        found = set(inside)
        changed = True
        while changed:
            changed = False
            for mode in list(found):
                if not (self.succ[mode] & found):
                    found.discard(mode)
                    changed = True
        return found

    def _au(self, left: set, right: set) -> set:
        found = set(right)
        changed = True
        while changed:
            changed = False
            for mode in self.nodes:
                if mode not in found and mode in left and self.succ[mode] <= found:
                    found.add(mode)
                    changed = True
        return found

    def path(self, start: ModeTuple, through: set, goal: set) -> list[ModeTuple] | None:
        """A shortest path from ``start`` to ``goal`` whose other modes are in ``through``."""
        parent = {start: None}
        queue = deque([start])
        while queue:
            mode = queue.popleft()
            if mode in goal:
                path = []
                while mode is not None:
                    path.append(mode)
                    mode = parent[mode]
                return path[::-1]
            if mode not in through:
                continue
            for after in sorted(self.succ[mode] - {mode}, key=_key):
                if after not in parent:
                    parent[after] = mode
                    queue.append(after)
        return None

    def witness(self, op: _Op, mode: ModeTuple) -> list[list[ModeTuple]] | None:
        """Paths from ``mode`` showing an existential ``op`` holds there; None when it
        needs a run that stays in a mode forever (not a finite witness)."""
        every = set(self.nodes)
        if op.kind in ("atom", "natom"):
            return [[mode]]
        if op.kind == "and":
            paths = []
            for arg in op.args:
                part = self.witness(arg, mode)
                if part is None:
                    return None
                paths.extend(part)
            return paths
        if op.kind == "or":          # the first disjunct that holds and has a finite one
            for arg in op.args:
                found = self.witness(arg, mode) if mode in self.sat(arg) else None
                if found is not None:
                    return found
            return None
        if op.kind in ("EF", "EU", "EW"):
            through = every if op.kind == "EF" else self.sat(op.args[0])
            goal = self.sat(op.args[-1])
            if op.kind == "EW" and mode not in self._eu(through, goal):
                return None  # holds by staying in op.args[0] forever
            path = self.path(mode, through, goal)
            rest = self.witness(op.args[-1], path[-1])
            if rest is None:
                return None
            return [path[:-1] + rest[0]] + [path[:-1] + p for p in rest[1:]]
        return None  # EG: a run that stays forever


def _edges_along(kripke: _Kripke, path: list[ModeTuple]) -> list[ProductEdge]:
    """An edge for each step of ``path``: a must edge if there is one, else the first."""
    chosen = []
    for source, target in zip(path, path[1:]):
        candidates = kripke.edges[(source, target)]
        chosen.append(next((e for e in candidates if e.must), candidates[0]))
    return chosen


def _replay(system: System, product: Product, kripke: _Kripke,
            path: list[ModeTuple], along: list[ProductEdge] | None = None) -> dict | None:
    """The zero-time run that takes ``path`` (by the edges ``along`` it, else by
    :func:`_edges_along`), as a witness, or None if none is found."""
    rest = along if along is not None else _edges_along(kripke, path)
    for raw_initial, chain in product.initial_chains[path[0]]:
        edges = list(chain) + rest
        decision = zero_time_run(system, raw_initial, edges)
        if decision.status is Emptiness.NONEMPTY:
            break
    else:
        return None
    layout = variable_layout(system)
    point, offset, state = decision.point, 0, {}
    for name, dim in layout.items():
        state[name] = [float(v) + 0.0 for v in point[offset:offset + dim]]   # no -0.0
        offset += dim
    components = product.components
    steps = [{"time_s": 0.0,
              "from": dict(zip(components, step.source)),
              "to": dict(zip(components, step.target)),
              "moves": [m.text for m in step.moves],
              "events": list(step.events)}
             for edge in edges for step in (edge.chain or (edge,))]
    return {"kind": "zero-time run", "initial_mode": dict(zip(components, raw_initial)),
            "initial_values": state, "steps": steps}


def _enabled_at_start(system: System, product: Product, mode: ModeTuple,
                      edges: list[ProductEdge]) -> bool:
    """For an initial mode that nothing enters and where every state is constant: does
    each initial state enable one of ``edges``? (Its states are then exactly Init's.)"""
    if mode not in product.initial or any(e.target == mode for e in product.edges):
        return False                  # entered later too (a self-loop counts)
    entries = product.initial_chains[mode]
    if any(chain for _raw, chain in entries) or not is_frozen(system, mode):
        return False                  # entered through resets: its states are not Init's
    return all(enabled_throughout_init(system, raw, [[e] for e in edges])
               for raw, _chain in entries)


_SIMULATED = ("simulated from the centre of the initial set with every disturbance at the "
              "centre of its bound, each edge taken as soon as its guard holds")


def _reached(run: dict) -> str:
    """When the simulated run enters its last mode."""
    return f" (it enters {run['run'][-1]['mode']} at t = {run['run'][-1]['from_s']:.4g} s)"


def _path_json(product: Product, path: list) -> list[dict]:
    return [dict(zip(product.components, _mode_of(mode))) for mode in path]


def _labels(path: list) -> str:
    """The modes of a path; a transient one (a :class:`_Pass`) is marked "at once"."""
    return " -> ".join("(" + ", ".join(_mode_of(m)) + (", at once)" if isinstance(m, _Pass)
                                                       else ")") for m in path)


# ---------------------------------------------------------------------------------------
# the analyses


def _result(model: Model, prop: Property, verdict: Verdict, start: float, message: str,
            witness=None, method: str = METHOD) -> Result:
    return Result(str(model.root), prop.system, prop.name, verdict, method,
                  time.perf_counter() - start, message, None, witness)


def _setup(model: Model, prop: Property, what: str):
    """The system, its collapsed product, the Kripke structure, the note every message
    starts with, and the method name."""
    system = model.system(prop.system)
    product = analysed_product(system)
    return system, product, _Kripke(product), _abstraction_note(product), f"{METHOD}, {what}"


def _no_run(model: Model, prop: Property, product: Product, start: float,
            method: str) -> Result | None:
    """Unknown when the product has no initial mode (NO_RUN): every property would hold
    vacuously. (A run that ends where time cannot pass, Product.dead_ends, is the
    runner's to weigh: :func:`hhv.check.runner.covering`.)"""
    if not product.initial:
        return _result(model, prop, Verdict.UNKNOWN, start, NO_RUN, method=method)
    return None


def _abstraction_note(product: Product) -> str:
    return (f"untimed abstraction: {len(product.modes)} product modes, "
            f"{len(product.edges)} edges, of {product.full_size} mode tuples")


def _at_instants(product: Product, prop: Property, op: _Op, universal: bool) -> str:
    """A note when the verdict that the graph decides (a universal formula proved, an
    existential one refuted) is the other way round if the transient modes count as
    states: the instants inside chains of urgent edges, which a run passes through
    without time passing (UPPAAL's committed locations; docs/composition.md 4). The
    verdict is about the modes where time passes, as the paper's Figure 14 reads its
    product; "" when both readings agree."""
    kripke = _Kripke(product, passes=True)
    sat = kripke.sat(op)
    failing = [m for m in kripke.initial if m not in sat]
    if universal and failing:
        found = kripke.witness(_nnf(prop.predicate, positive=False), failing[0])
        where = (f": a run passes through {_labels(found[0][-1:])} without time passing "
                 f"there, where it fails (by {_labels(found[0])})"
                 if found and isinstance(found[0][-1], _Pass) else "")
        return ("; it holds in every mode where time passes, not at every instant"
                f"{where}. UPPAAL's reading counts such an instant as a state (a committed "
                "location); the verdict is about the modes over time")
    holding = [m for m in kripke.initial if m in sat]
    if not universal and holding:
        found = kripke.witness(op, holding[0])
        path = f" (by {_labels(found[0])})" if found else ""
        return ("; it holds if the instants inside chains of urgent edges count as states"
                f"{path}, as in UPPAAL's reading (committed locations); the verdict is "
                "about the modes over time, in which a run is never in such a mode")
    return ""


def check_ctl(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    system, product, kripke, note, method = _setup(model, prop, "CTL")
    empty = _no_run(model, prop, product, start, method)
    if empty is not None:
        return empty
    op = _nnf(prop.predicate)
    quantifiers = _quantifiers(op)
    if quantifiers == {"A", "E"}:
        return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; the formula mixes "
                       "E and A path quantifiers, which the untimed abstraction decides in "
                       "neither direction", method=method)
    universal = quantifiers != {"E"}
    sat = kripke.sat(op)
    failing = [m for m in kripke.initial if m not in sat]
    if universal and not failing:
        return _result(model, prop, Verdict.PROVED, start, f"{note}; holds on every path of "
                       "the abstraction, which contains every run"
                       f"{_at_instants(product, prop, op, universal)}", method=method)
    if not universal and len(failing) == len(kripke.initial):
        return _result(model, prop, Verdict.VIOLATED, start, f"{note}; no path of the "
                       "abstraction, which contains every run, satisfies it from any "
                       "initial mode (the certificate is the exhaustive search; no single "
                       "run can show it)"
                       f"{_at_instants(product, prop, op, universal)}", method=method)
    # a counterexample from an initial mode where the formula fails (universal), or a
    # witness from one where it holds (existential: UPPAAL's E<>, some run from some
    # initial state); each a set of paths (one per E of a conjunction), all of which
    # must be runs from one initial state
    search = _nnf(prop.predicate, positive=not universal)
    what = "counterexample" if universal else "witness"
    verdict = Verdict.VIOLATED if universal else Verdict.PROVED
    starts = failing[:1] if universal else [m for m in kripke.initial if m in sat]
    first, apart = None, False
    for mode in starts:
        paths = kripke.witness(search, mode)
        if paths is None:
            continue
        first = first or paths[0]
        replays = [_replay(system, product, kripke, p) for p in paths]
        apart = apart or all(r is not None for r in replays) and not _one_start(replays)
        if all(r is not None for r in replays) and _one_start(replays):
            witness = replays[0] if len(replays) == 1 else {"kind": "runs", "runs": replays}
            return _result(model, prop, verdict, start, f"{note}; the {what} "
                           f"{_labels(paths[0])} is a run at time 0 (replayed from an "
                           "initial state found by LP)", witness, method=method)
        runs = [r if r is not None else timed_run(model, prop, p, _edges_along(kripke, p))
                for r, p in zip(replays, paths)]
        if all(r is not None for r in runs) and _one_start(runs):
            witness = runs[0] if len(runs) == 1 else {"kind": "runs", "runs": runs}
            timed = next(r for r in runs if r["kind"] == "simulated run")
            return _result(model, prop, verdict, start, f"{note}; the {what} "
                           f"{_labels(paths[0])} is a run: {_SIMULATED}{_reached(timed)}",
                           witness, method=f"{method}, simulated run")
    if first is None:
        return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; the {what} in the "
                       "abstraction stays in one mode forever; whether time allows that "
                       "needs reachability analysis", method=method)
    why = ("its paths are runs, but from different initial states, and one state must "
           "take them all" if apart else
           "only timing can tell whether it is a run (untimed abstraction)")
    return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; possible {what} "
                   f"{_labels(first)}: {why}", {"kind": "possible path",
                                                "modes": _path_json(product, first)},
                   method=method)


def _one_start(runs: list[dict]) -> bool:
    """Whether the runs of a witness start from one initial state: the paths of a
    conjunction (EF a and EF b) show it only from a state where each holds, so two
    runs from two initial states show nothing (an audit of 2026-12-22: a constant x
    in [0, 1] with a guard x <= 0.1 to a1 and x >= 0.9 to a2 proved EF a1 and EF a2)."""
    def start(run: dict) -> tuple:
        if run["kind"] == "zero-time run":
            return ("at time 0", tuple(sorted(run["initial_mode"].items())),
                    tuple(v for values in run["initial_values"].values() for v in values))
        return ("simulated", run["run"][0]["mode"], tuple(run["initial_state"]))
    return len({start(run) for run in runs}) <= 1


def check_deadlock_free(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    system, product, kripke, note, method = _setup(model, prop, "deadlock")
    empty = _no_run(model, prop, product, start, method)
    if empty is not None:
        return empty
    graph = product.graph()
    reachable = set(product.initial).union(*(nx.descendants(graph, m)
                                             for m in product.initial))
    nodes = [m for m in kripke.nodes if m in reachable]
    exempt = {m for m in nodes
              if prop.predicate is not None and kripke.holds(prop.predicate, m)}
    outgoing: dict[ModeTuple, list[ProductEdge]] = {m: [] for m in kripke.nodes}
    for edge in product.edges:
        outgoing[edge.source].append(edge)
    stuck = [m for m in nodes if m not in exempt and not outgoing[m]]
    if not stuck:
        unsure = [m for m in nodes if m not in exempt
                  and not any(e.must for e in outgoing[m])
                  and not _enabled_at_start(system, product, m, outgoing[m])]
        if not unsure:
            return _result(model, prop, Verdict.PROVED, start, f"{note}; every reachable mode "
                           "outside the exception has an edge that can be taken from each of "
                           "its states (no continuous guard and the target invariant implied; "
                           "or, in a start mode where nothing moves, checked by LP on the "
                           "whole initial set)", method=method)
        return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; the edges out of "
                       f"{_labels(unsure[:1])} have continuous guards; whether one is always "
                       "enabled needs reachability analysis", method=method)
    paths = [p for p in (kripke.path(i, set(kripke.nodes), {m})
                         for m in stuck for i in product.initial) if p]
    for path in sorted(paths, key=len):
        replay = _replay(system, product, kripke, path)
        if replay is not None:
            return _result(model, prop, Verdict.VIOLATED, start, f"{note}; deadlock in "
                           f"{_labels(path[-1:])}, reached at time 0 by {_labels(path)}",
                           replay, method=method)
    for path in sorted(paths, key=len):
        run = timed_run(model, prop, path, _edges_along(kripke, path))
        if run is not None:
            return _result(model, prop, Verdict.VIOLATED, start, f"{note}; deadlock in "
                           f"{_labels(path[-1:])}, reached by {_labels(path)}: "
                           f"{_SIMULATED}{_reached(run)}", run,
                           method=f"{method}, simulated run")
    if not paths:
        return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; possible deadlock in "
                       f"{_labels(stuck[:1])}, on no path of the abstraction found",
                       method=method)
    path = min(paths, key=len)
    return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; possible deadlock in "
                   f"{_labels(path[-1:])} after {_labels(path)}: only timing can tell whether "
                   "it is reached (untimed abstraction)",
                   {"kind": "possible path", "modes": _path_json(product, path)},
                   method=method)


def _entries(steps, kripke: _Kripke, predicate) -> list[ProductEdge]:
    """The steps (of an edge's chain of urgent edges, or of an initial chain) that
    enter the predicate's modes from outside them. A transient mode of a chain, left at
    the instant it is entered, is entered too: a chain that passes through the
    predicate's modes and out again enters them (an audit of 2026-12-22: such a chain
    was never examined, and `requires go` was proved of a step taken on run)."""
    return [step for step in steps if kripke.holds(predicate, step.target)
            and not kripke.holds(predicate, step.source)]


def _carries(step: ProductEdge, required: set, components: set[str]) -> bool:
    """The step's move into the predicate is taken on a required event, whichever way
    it is taken: a move of a component the predicate reads (``components``; another
    component's move in the same step is not the move into P) whose trigger reads a
    driver received one, or whose trigger or discrete condition (``on go`` or ``when
    ext == go``, the same condition: docs/composition.md, rule 2) allows only required
    values (``on {go, fault}`` may be taken on go). An event of a later step of the
    chain comes after the predicate holds. (Audit of 2026-12-22: another component's
    move on go proved `requires go`, and a `when` condition counted as no event.)"""
    def allowed(move, condition) -> set[str]:
        if condition is move.edge.trigger and move.received:
            return {move.received}
        return set(condition.values)
    return any(m.component in components
               and any(allowed(m, c) <= required for c in m.edge.conditions)
               for m in step.moves)


def _components(predicate) -> set[str]:
    """The components whose modes a mode predicate reads."""
    if isinstance(predicate, ModePredicate):
        return {predicate.component}
    if isinstance(predicate, Not):
        return _components(predicate.operand)
    return set().union(*(_components(p) for p in predicate.operands))


def check_entering(model: Model, prop: Property) -> Result:
    start = time.perf_counter()
    system, product, kripke, note, method = _setup(model, prop, "entering")
    empty = _no_run(model, prop, product, start, method)
    if empty is not None:
        return empty
    required = set(prop.events)
    reads = _components(prop.predicate)
    inside = {m for m in kripke.nodes if kripke.holds(prop.predicate, m)}
    # a run starts where it is at time 0 before any chain: in its raw initial mode (a
    # chain out of it enters P at its step into P, checked below)
    at_start = [raw for m in product.initial for raw, _chain in product.initial_chains[m]
                if kripke.holds(prop.predicate, raw)]
    if at_start:
        return _result(model, prop, Verdict.VIOLATED, start, f"{note}; the system starts in "
                       f"{_labels(at_start[:1])}, where the predicate already holds",
                       {"kind": "initial mode", "modes": _path_json(product, at_start[:1])},
                       method=method)
    bad = [e for e in product.edges
           if any(not _carries(step, required, reads)
                  for step in _entries(e.chain or (e,), kripke, prop.predicate))]
    at_once = [m for m in product.initial for _raw, chain in product.initial_chains[m]
               if any(not _carries(step, required, reads)
                      for step in _entries(chain, kripke, prop.predicate))]
    if at_once and not bad:
        return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; a chain of urgent "
                       f"edges at time 0 into {_labels(at_once[:1])} passes through it "
                       f"without {', '.join(sorted(required))}; whether Init lets it be "
                       "taken is not decided here", method=method)
    if not bad:
        return _result(model, prop, Verdict.PROVED, start, f"{note}; every edge of the "
                       f"abstraction that enters it carries {', '.join(sorted(required))}",
                       method=method)
    for edge in bad:
        path = next((p for p in (kripke.path(i, set(kripke.nodes) - inside, {edge.source})
                                 for i in product.initial) if p), None)
        if path is None:
            continue
        full, along = path + [edge.target], _edges_along(kripke, path) + [edge]
        replay = _replay(system, product, kripke, full, along)
        if replay is not None:
            return _result(model, prop, Verdict.VIOLATED, start, f"{note}; entered without "
                           f"{', '.join(sorted(required))} at time 0 by {_labels(full)}",
                           replay, method=method)
        run = timed_run(model, prop, full, along)
        if run is not None:
            return _result(model, prop, Verdict.VIOLATED, start, f"{note}; entered without "
                           f"{', '.join(sorted(required))} by {_labels(full)}: "
                           f"{_SIMULATED}{_reached(run)}", run,
                           method=f"{method}, simulated run")
    edge = bad[0]
    return _result(model, prop, Verdict.UNKNOWN, start, f"{note}; the edge "
                   f"{_labels([edge.source, edge.target])} enters it without "
                   f"{', '.join(sorted(required))}; only timing can tell whether it is taken "
                   "(untimed abstraction)", {"kind": "possible edge",
                                             "modes": _path_json(product, [edge.source,
                                                                           edge.target])},
                   method=method)


ANALYSES = {
    PropertyKind.CTL: check_ctl,
    PropertyKind.DEADLOCK_FREE: check_deadlock_free,
    PropertyKind.ENTERING: check_entering,
}

