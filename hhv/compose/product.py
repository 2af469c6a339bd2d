"""The composition H_1 || ... || H_n of Definition 3.2, built on the fly from Init.

docs/composition.md states the semantics; in short:

* **Product modes** are tuples (v_1, ..., v_n), generated from the initial
  modes; the Cartesian product is built only by :func:`full_product`.
* **Inputs are replaced by outputs.** A connected signal input of H_i is the
  driving component's output map h_j(v_j, x_j) in the current product mode;
  a connected discrete input holds the value the driver's current mode sends
  (through the connection's value map), or no value.
* **Edges.** A product edge moves some components along one of their own
  edges; the others stay. Edges are read in the *source* product mode, as
  Def. 3.2 writes h_21(v_2, x_2): a component reacting to a command reacts
  to the command of the source mode, so a chain of commands takes a chain of
  product edges, all at the same instant.
* **Urgency.** An edge fired by a connected discrete input, whose discrete
  conditions all read connected inputs and with no continuous guard, is *urgent*:
  once its trigger holds it must be taken before time passes. A product mode
  where such an edge is enabled is *transient* (zero duration). Every other edge (fired by an external input, or guarded by
  the continuous state) is *spontaneous*: it may be taken. Run to completion:
  in a transient mode every component with an urgent edge takes one, all
  together, and nothing else moves; elsewhere one spontaneous move is taken at
  a time. A self-loop with the identity reset (the paper's (pc, pc), (vc, vc))
  changes nothing and is the same as staying.
* **Pruning.** An edge is dropped when a discrete trigger does not hold in the
  source mode, or when its continuous part (the guards, the source invariant
  and the target invariant after the reset, all after substitution) is empty
  by LP (scipy HiGHS, :mod:`hhv.sets.linear`). A mode is dropped when its
  invariant is empty, or when a condition of its invariant on a connected input
  is false there (the driver's output in that mode does not meet it). Nonlinear
  atoms are not decided: the item is kept.
* **Collapse.** Transient modes last no time; :meth:`Product.collapsed` removes
  them and joins each chain of edges through them into one edge, which is the
  paper's Figure 14.
"""

from __future__ import annotations

import functools
import gc
import itertools
import operator
import time
from dataclasses import dataclass, field
from typing import Callable, Iterable

import networkx as nx
import numpy as np

from hhv.errors import Code, Diagnostic, SpecError, UsageError
from hhv.model.automaton import (
    Atom,
    DiscreteCondition,
    Edge,
    HybridAutomaton,
    LinearConstraint,
    SetMembership,
)
from hhv.model.expr import Expr, Var, VarKind, affine_form, substitute
from hhv.model.system import System
from hhv.sets import Box, Point
from hhv.sets.linear import Decision, Emptiness, LinearSystem

#: A product mode: one mode name per component, in the system's order.
ModeTuple = tuple[str, ...]

_COUNT = operator.itemgetter(3)  # the number of disabled edges in a local options entry

#: The largest product ``--no-prune`` builds.
MAX_FULL_PRODUCT = 20_000
#: The most reachable modes of a (pruned) product: a larger one is HHV003 at the system.
MAX_PRODUCT_MODES = 500_000


@dataclass(frozen=True)
class Move:
    """Component ``component`` takes its edge ``edge``; ``urgent`` as in the module doc."""

    component: str
    edge: Edge
    urgent: bool
    received: str | None  # the value of the trigger's input when read from a driver

    @property
    def text(self) -> str:
        e = self.edge
        trigger = ""
        if e.trigger is not None:
            values = sorted(e.trigger.values)
            written = values[0] if len(values) == 1 else "{" + ", ".join(values) + "}"
            trigger = f" on {self.received or written}"
        guard = f" when {e.guard.text}" if e.guard.atoms else ""
        return f"{self.component}: {e.source} -> {e.target}{trigger}{guard}"

    @property
    def events(self) -> tuple[str, ...]:
        if self.edge.trigger is None:
            return ()
        return (self.received,) if self.received else self.edge.events


@dataclass(eq=False, slots=True)
class ProductEdge:
    """An edge of the product; ``via`` lists the transient modes a collapsed edge crosses.

    ``decision`` is what the LP said about the continuous part (None when it
    has none); ``must`` is true when the edge can be taken from every state of
    its source mode (no continuous guard, target invariant implied).
    """

    source: ModeTuple
    target: ModeTuple
    moves: tuple[Move, ...]
    decision: Decision | None
    must: bool
    via: tuple[ModeTuple, ...] = ()
    chain: tuple["ProductEdge", ...] = ()

    @property
    def events(self) -> tuple[str, ...]:
        steps = self.chain or (self,)
        return tuple(dict.fromkeys(e for step in steps for m in step.moves for e in m.events))

    @property
    def guard(self) -> str:
        """The composed guard's text; the guards of a chain are joined by ``;``."""
        steps = self.chain or (self,)
        texts = []
        for step in steps:
            parts = [f"{m.component}: {m.edge.guard.text}" for m in step.moves
                     if m.edge.guard.atoms]
            texts.append(" and ".join(parts) if parts else "true")
        return "; ".join(texts)


@dataclass(frozen=True)
class Dropped:
    """A mode or edge the composition dropped, and why (one reason per item)."""

    kind: str        # "mode" | "edge"
    item: str
    reason: str


@dataclass
class Product:
    """The product graph of a system, as far as it was built.

    ``modes`` maps each product mode to None when time may pass in it, or, when
    it is transient, to the urgent move that makes it so. ``dropped`` holds a
    reason per dropped item when built with ``explain``; ``dropped_counts``
    always counts them.
    """

    system: System
    components: tuple[str, ...]
    initial: list[ModeTuple]
    modes: dict[ModeTuple, Move | None]
    edges: list[ProductEdge]
    dropped: list[Dropped]
    dropped_counts: dict[str, int] = field(default_factory=lambda: {"mode": 0, "edge": 0})
    notes: list[str] = field(default_factory=list)
    full_size: int = 0
    time_s: float = 0.0
    lp_solved: int = 0
    #: For each initial mode, every way it is entered at time 0: (the initial mode of
    #: the uncollapsed product it comes from, the chain of edges from there to it; empty
    #: when it is that mode). Init in the initial mode is the union over all of them.
    initial_chains: dict[ModeTuple, list[tuple[ModeTuple, tuple[ProductEdge, ...]]]] = \
        field(default_factory=dict)
    #: Why some run ends at an instant where time cannot pass, without reaching a mode
    #: where it can (a time-lock, or a zero-time cycle): the collapse has no mode for
    #: its last state, so no analysis of the collapsed product covers it.
    dead_ends: list[str] = field(default_factory=list)

    def graph(self) -> nx.MultiDiGraph:
        """The product as a networkx graph; each edge carries its ProductEdge as ``edge``."""
        graph = nx.MultiDiGraph()
        for mode, urgent in self.modes.items():
            graph.add_node(mode, transient=urgent is not None, initial=mode in self.initial)
        for edge in self.edges:
            graph.add_edge(edge.source, edge.target, edge=edge)
        return graph

    def collapsed(self) -> "Product":
        """The product without its transient modes, chains of edges joined (Figure 14)."""
        return _collapse(self)


def full_product_size(system: System) -> int:
    """|V_1| x ... x |V_n|, without building anything."""
    size = 1
    for component in system.components:
        size *= len(component.modes)
    return size


# ---------------------------------------------------------------------------------------
# substitution of inputs by outputs


class _Context:
    """The system's wiring: who drives each input, and the variables of each cluster.

    Components linked by signal connections share continuous variables after
    substitution; a *cluster* is a connected set of them. Constraints of two
    clusters never share a variable, so emptiness is decided per cluster.
    """

    def __init__(self, system: System):
        self.system = system
        self.automata: tuple[HybridAutomaton, ...] = system.components
        self.names = tuple(c.name for c in self.automata)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.signal_driver: dict[tuple[str, str], tuple[int, str]] = {}
        self.event_driver: dict[tuple[str, str], tuple[int, Callable[[str], str], str]] = {}
        links = nx.Graph()
        links.add_nodes_from(range(len(self.automata)))
        for c in system.connections:
            source = self.index[c.source]
            if c.kind == "signal":
                self.signal_driver[(c.target, c.target_port)] = (source, c.source_port)
                links.add_edge(source, self.index[c.target])
            else:
                self.event_driver[(c.target, c.target_port)] = (source, c.translate,
                                                               c.source_port)
        self.cluster_of = {}
        self.clusters: list[tuple[int, ...]] = []
        for members in nx.connected_components(links):
            members = tuple(sorted(members))
            for i in members:
                self.cluster_of[i] = len(self.clusters)
            self.clusters.append(members)
        # the variables of each cluster, qualified "Component.name", with dimensions
        self.cluster_variables: list[dict[str, int]] = []
        for members in self.clusters:
            variables: dict[str, int] = {}
            for i in members:
                a = self.automata[i]
                for s in a.states:
                    variables[f"{a.name}.{s.name}"] = s.dim
                for p in a.signal_inputs:
                    if (a.name, p.name) not in self.signal_driver:
                        variables[f"{a.name}.{p.name}"] = p.dim
                for d in a.disturbances:
                    variables[f"{a.name}.{d.name}"] = d.dim
            self.cluster_variables.append(variables)
        # the invariants' conditions on external inputs, the only ones _external_values
        # weighs: (component, {mode: conditions}) for the components that have any
        self.external_invariant: list[tuple[int, dict[str, tuple[DiscreteCondition, ...]]]] = []
        for i, a in enumerate(self.automata):
            table = {name: conditions for name, mode in a.modes.items()
                     if (conditions := tuple(c for c in mode.invariant.discrete
                                             if not self.is_internal(i, c.port)))}
            if table:
                self.external_invariant.append((i, table))
        self._invariant_rows: dict[tuple, _Rows] = {}
        self.after_decisions: dict[tuple, bool] = {}   # enabled_after's, by local situation
        # the qualified states that each component's expressions can read once qualified:
        # its own, and through each connected signal input its driver's, transitively
        drivers = nx.DiGraph()
        drivers.add_nodes_from(range(len(self.automata)))
        drivers.add_edges_from((self.index[target], source)
                               for (target, _port), (source, _out) in self.signal_driver.items())
        self.reads: list[frozenset[str]] = [
            frozenset(f"{self.names[j]}.{s.name}" for j in nx.descendants(drivers, i) | {i}
                      for s in self.automata[j].states)
            for i in range(len(self.automata))]
        # the modes of each component's cluster, itself included, picked from a product
        # mode (itemgetter of one index gives a value, not a tuple: the key stays unique
        # per component all the same)
        self._cluster_modes = [operator.itemgetter(*self.clusters[self.cluster_of[i]])
                               for i in range(len(self.automata))]

    @functools.cached_property
    def _variables(self) -> dict[str, int]:
        variables: dict[str, int] = {}
        for cluster in self.cluster_variables:
            variables.update(cluster)
        return variables

    def members(self, clusters: Iterable[int]) -> list[int]:
        """The components of ``clusters``, in the system's order."""
        return sorted(i for k in clusters for i in self.clusters[k])

    def all_variables(self) -> dict[str, int]:
        """Every variable of the product, qualified, with its dimension (a fresh dict)."""
        return dict(self._variables)

    def invariant_rows(self, i: int, mode: ModeTuple) -> "_Rows":
        """The rows of component i's invariant in product mode ``mode`` over
        :meth:`all_variables`, read with no reset. They depend only on the modes of i's
        cluster (its inputs are its drivers' outputs), so they are derived once per
        combination of those (the time-lock checks read them for every edge)."""
        key = (i, self._cluster_modes[i](mode))
        rows = self._invariant_rows.get(key)
        if rows is None:
            rows = _Rows(self.all_variables())
            for atom in self.automata[i].modes[mode[i]].invariant.atoms:
                rows.add(atom, lambda e: self.qualified(i, e, mode))
            self._invariant_rows[key] = rows
        return rows

    def received(self, i: int, port: str, mode: ModeTuple) -> str | None:
        """The value input ``port`` of component i holds in product mode ``mode``."""
        source, translate, output = self.event_driver[(self.names[i], port)]
        value = self.automata[source].modes[mode[source]].event_outputs.get(output)
        return None if value is None else translate(value)

    def is_internal(self, i: int, port: str) -> bool:
        return (self.names[i], port) in self.event_driver

    def qualified(self, i: int, expr: Expr, mode: ModeTuple) -> Expr:
        """``expr`` of component i with names qualified and connected inputs replaced by
        the driver's output map in ``mode``."""
        name = self.names[i]

        def replace(var: Var) -> Expr | None:
            if var.kind is VarKind.INPUT and (name, var.name) in self.signal_driver:
                j, output = self.signal_driver[(name, var.name)]
                driver = self.automata[j]
                h = driver.modes[mode[j]].signal_outputs[output]
                return self.qualified(j, h, mode)  # h reads only the driver's states
            return Var((var.dim, 1), var.unit, f"{name}.{var.name}", var.kind, var.dim)

        return substitute(expr, replace)

    def reset_images(self, moves: Iterable[Move], mode: ModeTuple) -> dict[str, Expr]:
        """Qualified name of each state the moves reset -> its value after the resets
        (read in ``mode``)."""
        images: dict[str, Expr] = {}
        for move in moves:
            i = self.index[move.component]
            for state, value in move.edge.reset.items():
                images[f"{move.component}.{state}"] = self.qualified(i, value, mode)
        return images

    def reset_map(self, moves: Iterable[Move], mode: ModeTuple) -> Callable[[Var], Expr | None]:
        """:meth:`reset_images` as a substitution (None: a state the moves keep)."""
        images = self.reset_images(moves, mode)

        def replace(var: Var) -> Expr | None:
            return images.get(var.name)

        return replace


def _discrete_ok(context: _Context, i: int, condition: DiscreteCondition,
                 mode: ModeTuple) -> tuple[bool, str | None]:
    """Whether ``condition`` on an input of component i can hold in ``mode``, and the
    value received (None for an external input, which the environment sets)."""
    if not context.is_internal(i, condition.port):
        return True, None
    value = context.received(i, condition.port, mode)
    return value in condition.values, value


def _external_values(context: _Context, moves: Iterable[Move],
                     modes: Iterable[ModeTuple]) -> dict[tuple[int, str], set] | None:
    """Per external input (component, port) that the moves' triggers and conditions,
    or the invariants of ``modes``, read: the values they all allow at one instant; None
    when some input has none. The values hold from the moves through the chain of
    urgent edges after them: the environment acts again only when time can pass (run
    to completion, docs/composition.md rule 3)."""
    allowed: dict[tuple[int, str], set] = {}

    def need(i: int, condition: DiscreteCondition) -> bool:
        if context.is_internal(i, condition.port):
            return True
        key = (i, condition.port)
        allowed[key] = allowed.get(key, set(condition.values)) & set(condition.values)
        return bool(allowed[key])

    for move in moves:
        i = context.index[move.component]
        if not all(need(i, c) for c in move.edge.conditions):
            return None
    for mode in modes:
        for i, table in context.external_invariant:
            if not all(need(i, c) for c in table.get(mode[i], ())):
                return None
    return allowed


# ---------------------------------------------------------------------------------------
# constraints to LP rows


@dataclass
class _Rows:
    """Rows of a linear system over a cluster's variables, and atoms left undecided."""

    variables: dict[str, int]
    rows: list = field(default_factory=list)
    equalities: list = field(default_factory=list)
    undecided: list[str] = field(default_factory=list)

    def add(self, atom: Atom, expr_of: Callable[[Expr], Expr]) -> None:
        """Add ``atom`` after mapping its expressions with ``expr_of``."""
        if isinstance(atom, DiscreteCondition):
            return
        if isinstance(atom, LinearConstraint):
            difference = affine_form(expr_of(atom.lhs)), affine_form(expr_of(atom.rhs))
            if difference[0] is None or difference[1] is None or atom.op == "!=":
                self.undecided.append(atom.text)
                return
            form = difference[0].plus(difference[1].scaled(-np.ones((1, 1))))
            a, c = form.matrix(self.variables)[0], float(form.constant[0, 0])
            if atom.op in ("<", "<="):
                self.rows.append((a, -c, atom.op == "<"))
            elif atom.op in (">", ">="):
                self.rows.append((-a, c, atom.op == ">"))
            else:
                self.equalities.append((a, -c))
            return
        if isinstance(atom, SetMembership):
            form = affine_form(expr_of(atom.operand))
            bound = atom.set
            if form is None or not isinstance(bound, (Box, Point)):
                self.undecided.append(atom.text)
                return
            dense = form.matrix(self.variables)
            for k in range(form.rows):
                a = dense[k]
                c = float(form.constant[k, 0])
                if isinstance(bound, Point):
                    self.equalities.append((a, bound.c[k] - c))
                else:
                    self.rows.append((a, bound.high[k] - c, False))
                    self.rows.append((-a, c - bound.low[k], False))

    def extend(self, other: "_Rows") -> None:
        """Add the rows, equalities and undecided atoms of ``other`` (same variables)."""
        self.rows += other.rows
        self.equalities += other.equalities
        self.undecided += other.undecided

    def system(self) -> LinearSystem:
        return LinearSystem.of(sum(self.variables.values()), self.rows, self.equalities)

    def decide(self) -> Decision | None:
        """The LP's decision, or None when no atom became a row."""
        if not self.rows and not self.equalities:
            return None
        return self.system().decide()


# ---------------------------------------------------------------------------------------
# the on-the-fly construction


class Composer:
    """Builds the product of ``system`` from its initial modes.

    ``on_mode`` is called with each product mode when it is constructed (the
    counting hook of the tests); ``explain`` keeps a reason for every dropped
    item (only counts otherwise).
    """

    def __init__(self, system: System, explain: bool = True,
                 on_mode: Callable[[ModeTuple], None] | None = None):
        self.context = _Context(system)
        self.system = system
        self.explain = explain
        self.on_mode = on_mode
        self.lp_solved = 0
        self._block_cache: dict[tuple, object] = {}  # per cluster: decisions, (decision, must)
        self._edges_from = [
            {m: [e for e in a.edges if e.source == m] for m in a.modes}
            for a in system.components]
        self.dropped: list[Dropped] = []
        self.dropped_counts = {"mode": 0, "edge": 0}
        # for each component, the discrete inputs it reads from a driver: (driver index,
        # table from the driver's mode to the value received)
        self._readers = []
        for i, a in enumerate(system.components):
            readers = []
            for port in a.event_inputs:
                if self.context.is_internal(i, port.name):
                    j = self.context.event_driver[(a.name, port.name)][0]
                    driver = system.components[j]
                    table = {}
                    for m in driver.modes:
                        probe = tuple(m if k == j else None for k in range(len(system.components)))
                        table[m] = self.context.received(i, port.name, probe)
                    readers.append((j, table))
            self._readers.append(tuple(readers))
        self._dependents = [[i for i, readers in enumerate(self._readers)
                             if any(j == d for d, _table in readers)]
                            for j in range(len(system.components))]
        self._local_cache: dict = {}
        self._pending: dict[ModeTuple, list] = {}  # local options of modes not yet expanded
        self._cluster_by_name = {name: self.context.cluster_of[i]
                                 for i, name in enumerate(self.context.names)}
        # the modes of a cluster's members, picked out of a product mode
        self._local_modes = [operator.itemgetter(*members) for members in self.context.clusters]
        self._lp_cache: dict[tuple, Decision] = {}

    # -- decisions per cluster -----------------------------------------------------------
    def _invariant_block(self, k: int, mode: ModeTuple) -> Decision | None:
        members = self.context.clusters[k]
        key = ("inv", k, self._local_modes[k](mode))  # edge keys start with an int
        if key not in self._block_cache:
            rows = _Rows(self.context.cluster_variables[k])
            for i in members:
                a = self.context.automata[i]
                for atom in a.modes[mode[i]].invariant.atoms:
                    rows.add(atom, lambda e, i=i: self.context.qualified(i, e, mode))
            self._block_cache[key] = self._solve(rows)
        return self._block_cache[key]

    def _edge_block(self, k: int, source: ModeTuple, target: ModeTuple,
                    moves: tuple[Move, ...]) -> tuple[Decision | None, bool]:
        """The LP decision on the continuous part of ``moves`` (all in cluster k), and
        whether they are *must* there (no continuous guard; each row of the target invariant
        after the reset is a row of the source invariant)."""
        members = self.context.clusters[k]
        if len(moves) == 1:
            key = (k, self._local_modes[k](source), id(moves[0].edge))
        else:
            key = (k, self._local_modes[k](source), *[id(m.edge) for m in moves])
        found = self._block_cache.get(key)
        if found is None:
            context = self.context
            variables = context.cluster_variables[k]
            rows, before, after = _Rows(variables), _Rows(variables), _Rows(variables)
            reset = context.reset_map(moves, source)
            for move in moves:
                i = context.index[move.component]
                for atom in move.edge.guard.atoms:
                    rows.add(atom, lambda e, i=i: context.qualified(i, e, source))
            for i in members:
                a = context.automata[i]
                for atom in a.modes[source[i]].invariant.atoms:
                    before.add(atom, lambda e, i=i: context.qualified(i, e, source))
                for atom in a.modes[target[i]].invariant.atoms:
                    after.add(atom, lambda e, i=i: substitute(
                        context.qualified(i, e, target), reset))
            known = {_row_key(r) for r in before.rows}
            must = (not any(m.edge.guard.continuous for m in moves) and not after.undecided
                    and not after.equalities and all(_row_key(r) in known for r in after.rows))
            combined = _Rows(variables, rows.rows + before.rows + after.rows,
                             rows.equalities + before.equalities + after.equalities,
                             rows.undecided + before.undecided + after.undecided)
            found = self._block_cache[key] = (self._solve(combined), must)
        return found

    def _solve(self, rows: _Rows) -> Decision | None:
        decision = None
        if rows.rows or rows.equalities:
            system = rows.system()
            key = system.key()
            decision = self._lp_cache.get(key)
            if decision is None:
                decision = self._lp_cache[key] = system.decide()
                self.lp_solved += 1
        if decision is not None:
            if rows.undecided and decision.status is not Emptiness.EMPTY:
                decision = Decision(Emptiness.UNDECIDED, decision.point, decision.margin,
                                    "not decided: nonlinear or non-polyhedral atom "
                                    f"{rows.undecided[0]}")
        elif rows.undecided:
            decision = Decision(Emptiness.UNDECIDED, None, None, "not decided: nonlinear or "
                                f"non-polyhedral atom {rows.undecided[0]}")
        return decision

    @staticmethod
    def _combine(decisions: list[Decision | None]) -> Decision | None:
        present = [d for d in decisions if d is not None]
        if not present:
            return None
        for status in (Emptiness.EMPTY, Emptiness.UNDECIDED):
            for d in present:
                if d.status is status:
                    return d
        return present[0]

    # -- steps ----------------------------------------------------------------------------
    def _drop(self, kind: str, item: str, reason: str) -> None:
        self.dropped_counts[kind] += 1
        if self.explain:
            self.dropped.append(Dropped(kind, item, reason))

    def _local(self, i: int, mode: ModeTuple):
        """Component i's (urgent, spontaneous, disabled) in ``mode``, cached by its local
        view: its own mode and the values its discrete inputs receive."""
        readers = self._readers[i]
        if not readers:
            local = (i, mode[i])
        elif len(readers) == 1:
            j, table = readers[0]
            local = (i, mode[i], table[mode[j]])
        elif len(readers) == 2:
            (j, table), (k, other) = readers
            local = (i, mode[i], table[mode[j]], other[mode[k]])
        else:
            local = (i, mode[i], *[table[mode[j]] for j, table in readers])
        found = self._local_cache.get(local)
        if found is None:
            found = self._local_cache[local] = self._local_options(i, mode)
        return found

    def _entries(self, mode: ModeTuple, parent: ModeTuple | None = None,
                 moves: tuple[Move, ...] = ()) -> list:
        """The local options of every component in ``mode``; from a parent mode only the
        components that moved, or read a component that moved, are looked up again."""
        if parent is None:
            return [self._local(i, mode) for i in range(len(mode))]
        entries = list(self._pending[parent])
        changed = set()
        for move in moves:
            j = self.context.index[move.component]
            changed.add(j)
            changed.update(self._dependents[j])
        for i in changed:
            entries[i] = self._local(i, mode)
        return entries

    def options(self, mode: ModeTuple, entries: list) -> tuple[list, list[Move]]:
        """Per component, its enabled urgent moves; and all enabled spontaneous moves."""
        urgent = [entry[0] for entry in entries if entry[0]]
        spontaneous = [move for entry in entries if entry[1] for move in entry[1]]
        self.dropped_counts["edge"] += sum(map(_COUNT, entries))
        if self.explain:
            for i, (_forced, _free, disabled, _count) in enumerate(entries):
                for edge, condition, value in disabled:
                    self.dropped.append(Dropped(
                        "edge", f"{self.context.names[i]}: {edge.source} -> {edge.target} "
                        f"from {_label(mode)}", f"{condition.port} "
                        f"{'has no value' if value is None else 'is ' + value} here; the "
                        f"edge needs {_needs(condition)}"))
        return urgent, spontaneous

    def _local_options(self, i: int, mode: ModeTuple):
        """Component i's urgent and spontaneous moves, its disabled edges and their count,
        which depend only on its mode and the values its discrete inputs receive."""
        context = self.context
        a = context.automata[i]
        forced: list[Move] = []
        free: list[Move] = []
        disabled = []
        for edge in self._edges_from[i][mode[i]]:
            ok, received = True, None
            sent: dict[str, set] = {}    # per external port, the values every condition allows
            for condition in edge.conditions:
                holds, value = _discrete_ok(context, i, condition, mode)
                if not context.is_internal(i, condition.port):
                    allowed = sent.setdefault(condition.port, set(condition.values))
                    allowed &= set(condition.values)
                    if not allowed:      # one port holds one value at a time
                        holds, value = False, "needed at another value at once"
                if condition is edge.trigger:
                    received = value
                if not holds:
                    ok = False
                    disabled.append((edge, condition, value))
                    break
            if not ok or (edge.source == edge.target and not edge.reset):
                continue  # disabled, or an identity self-loop: the same as staying
            move = Move(a.name, edge, _statically_urgent(context, i, edge), received)
            (forced if move.urgent else free).append(move)
        return tuple(forced), tuple(free), tuple(disabled), len(disabled)

    def successors(self, mode: ModeTuple) -> Iterable[tuple[ModeTuple, tuple[Move, ...]]]:
        """Candidate product edges from ``mode``, (target, moves), before the LP.

        Run to completion: where urgent moves are enabled, every component that has
        one takes one (all together) and nothing else moves; elsewhere one
        spontaneous move is taken at a time.
        """
        forced, spontaneous = self.options(mode, self._pending[mode])
        index = self.context.index
        steps = itertools.product(*forced) if forced else ((move,) for move in spontaneous)
        for moves in steps:
            target = list(mode)
            for move in moves:
                target[index[move.component]] = move.edge.target
            yield tuple(target), moves

    def _target_invariant(self, target: ModeTuple, moves: tuple[Move, ...]) -> Decision | None:
        """The invariant of ``target`` in the clusters the moves touch; the other clusters
        keep their modes, whose invariants were nonempty in the source."""
        if len(moves) == 1:
            return self._invariant_block(self._cluster_by_name[moves[0].component], target)
        clusters = sorted({self._cluster_by_name[m.component] for m in moves})
        return self._combine([self._invariant_block(k, target) for k in clusters])

    def edge_info(self, source: ModeTuple, target: ModeTuple,
                  moves: tuple[Move, ...]) -> tuple[Decision | None, bool]:
        """The LP decision on the edge's continuous part and whether it is a must edge."""
        if len(moves) == 1:
            return self._edge_block(self._cluster_by_name[moves[0].component], source, target,
                                    moves)
        groups: dict[int, list[Move]] = {}
        for move in moves:
            groups.setdefault(self._cluster_by_name[move.component], []).append(move)
        parts = [self._edge_block(k, source, target, tuple(group))
                 for k, group in sorted(groups.items())]
        return self._combine([d for d, _must in parts]), all(must for _d, must in parts)

    def build(self) -> Product:
        """Explore from Init; returns the product of reachable, nonempty modes.

        The cyclic garbage collector is paused meanwhile: the exploration only
        allocates objects it keeps, and the collector's passes over them cost a
        fifth of the time on large products (benchmarks/bench_compose.py).
        """
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._build()
        finally:
            if collecting:
                gc.enable()

    def _build(self) -> Product:
        start = time.perf_counter()
        context = self.context
        initial: list[ModeTuple] = []
        outside: dict[ModeTuple, str] = {}
        for combination in itertools.product(*(a.init for a in context.automata)):
            mode = tuple(c.mode for c in combination)
            failed = self._discrete_invariant(mode)
            decision = self._initial_decision(mode, combination) if failed is None else None
            if failed is not None:
                outside.setdefault(mode, failed)
            elif decision is not None and decision.status is Emptiness.EMPTY:
                outside.setdefault(mode, decision.reason)
            elif mode not in initial:
                initial.append(mode)
        for mode, reason in outside.items():
            if mode not in initial:
                self._drop("mode", _label(mode), f"initial sets outside the invariant: {reason}")
        modes: dict[ModeTuple, Move | None] = {}
        edges: list[ProductEdge] = []
        rejected: dict[ModeTuple, str] = {}
        frontier = list(initial)
        for mode in frontier:
            modes[mode] = None
            self._pending[mode] = self._entries(mode)
            if self.on_mode:
                self.on_mode(mode)
        position = 0
        while position < len(frontier):
            mode = frontier[position]
            position += 1
            urgent = None
            for target, moves in self.successors(mode):
                if urgent is None and moves[0].urgent:
                    urgent = moves[0]
                if target in rejected:
                    self._drop("edge", _edge_label(mode, target, moves),
                               f"target mode dropped: {rejected[target]}")
                    continue
                if target not in modes and target not in rejected:
                    failed = self._discrete_invariant(target)
                    if failed is not None:
                        rejected[target] = f"invariant false ({failed})"
                        self._drop("mode", _label(target), rejected[target])
                        self._drop("edge", _edge_label(mode, target, moves),
                                   f"target mode dropped: {rejected[target]}")
                        continue
                if target not in modes:
                    decision = self._target_invariant(target, moves)
                    if decision is not None and decision.status is Emptiness.EMPTY:
                        rejected[target] = f"invariant empty ({decision.reason})"
                        self._drop("mode", _label(target), rejected[target])
                        self._drop("edge", _edge_label(mode, target, moves),
                                   f"target mode dropped: {rejected[target]}")
                        continue
                if _external_values(context, moves, [mode, target]) is None:
                    self._drop("edge", _edge_label(mode, target, moves), "an external input "
                               "would need two values at once: the edge's and an "
                               "invariant's (the source's, before the jump, or the "
                               "target's, after it)")
                    continue
                decision, must = self.edge_info(mode, target, moves)
                if decision is not None and decision.status is Emptiness.EMPTY:
                    self._drop("edge", _edge_label(mode, target, moves),
                               "guard empty within the source invariant and the target "
                               f"invariant after the reset: {decision.reason}")
                    continue
                edges.append(ProductEdge(mode, target, moves, decision, must))
                if target not in modes:
                    if len(modes) == MAX_PRODUCT_MODES:
                        raise SpecError([Diagnostic(
                            Code.TOO_LARGE, f"the product of '{self.system.name}' has more "
                            f"than {MAX_PRODUCT_MODES:,} reachable modes", self.system.span)])
                    modes[target] = None
                    self._pending[target] = self._entries(target, mode, moves)
                    frontier.append(target)
                    if self.on_mode:
                        self.on_mode(target)
            modes[mode] = urgent
            del self._pending[mode]
        product = Product(self.system, context.names, initial, modes, edges, self.dropped,
                          dict(self.dropped_counts), full_size=full_product_size(self.system),
                          lp_solved=self.lp_solved)
        product.time_s = time.perf_counter() - start
        return product

    def _discrete_invariant(self, mode: ModeTuple) -> str | None:
        """Why the discrete part of an invariant is false in the product mode (a
        condition on a connected input that its driver's output does not meet there),
        or None. A condition on an external input is the environment's to keep."""
        for i, a in enumerate(self.context.automata):
            for condition in a.modes[mode[i]].invariant.discrete:
                holds, value = _discrete_ok(self.context, i, condition, mode)
                if not holds:
                    return (f"{a.name}: {condition.port} "
                            f"{'has no value' if value is None else 'is ' + value} here; "
                            f"the invariant needs {_needs(condition)}")
        return None

    def _initial_decision(self, mode: ModeTuple, conditions) -> Decision | None:
        decisions = []
        for k, members in enumerate(self.context.clusters):
            rows = _Rows(self.context.cluster_variables[k])
            for i in members:
                a = self.context.automata[i]
                for atom in a.modes[mode[i]].invariant.atoms:
                    rows.add(atom, lambda e, i=i: self.context.qualified(i, e, mode))
                for state, bound in conditions[i].sets.items():
                    s = a.state(state)
                    var = Var((s.dim, 1), None, state, VarKind.STATE, s.dim)
                    rows.add(SetMembership(var, bound, f"{a.name}.{state} in Init",
                                           conditions[i].span),
                             lambda e, i=i: self.context.qualified(i, e, mode))
            decisions.append(self._solve(rows))
        return self._combine(decisions)


def _row_key(row) -> tuple:
    """A row (a, b, strict), compared exactly: the same atom read in two modes gives the
    same floats; rows that are only equivalent compare unequal (the safe side)."""
    a, b, strict = row
    return (a.tobytes(), float(b), bool(strict))


def _edge_label(source: ModeTuple, target: ModeTuple, moves: tuple[Move, ...]) -> str:
    return f"{_label(source)} -> {_label(target)} [{' | '.join(m.text for m in moves)}]"


def _needs(condition: DiscreteCondition) -> str:
    values = sorted(condition.values)
    if len(values) == 1:
        return f"{condition.port} = {values[0]}"
    return f"{condition.port} in {{{', '.join(values)}}}"


def _label(mode: ModeTuple) -> str:
    return "(" + ", ".join(mode) + ")"


def compose(system: System, explain: bool = True, collapse: bool = True,
            on_mode: Callable[[ModeTuple], None] | None = None) -> Product:
    """The pruned product of ``system``; without transient modes when ``collapse``.
    Either way its ``dead_ends`` are those the collapse finds."""
    product = Composer(system, explain, on_mode).build()
    collapsed = product.collapsed()
    if collapse:
        return collapsed
    product.dead_ends = collapsed.dead_ends
    return product


@functools.lru_cache(maxsize=32)
def analysed_product(system: System) -> Product:
    """The collapsed product without explanations, as the checks read it: built once
    per system and shared (a Product is not changed after it is built)."""
    return compose(system, explain=False)


def _collapse(product: Product) -> Product:
    """Remove transient modes; join each chain of edges through them into one edge.

    Every run of the product spends zero time in transient modes, so the
    timed behaviours (the mode occupied and the state at each time t > 0, and
    at t = 0 after the initial chain) are those of the collapsed product.
    """
    start = time.perf_counter()
    graph = product.graph()
    stable = [m for m, urgent in product.modes.items() if urgent is None]
    transient = [m for m, urgent in product.modes.items() if urgent is not None]
    notes = list(product.notes)
    # A cycle of urgent moves alone repeats forever at one instant (Zeno); cycles that
    # need spontaneous moves need the environment to act infinitely often at once.
    region = nx.DiGraph()
    region.add_nodes_from(transient)
    region.add_edges_from((e.source, e.target) for e in product.edges
                          if product.modes[e.source] is not None
                          and product.modes[e.target] is not None
                          and all(m.urgent for m in e.moves))
    if not nx.is_directed_acyclic_graph(region):
        cycle = nx.find_cycle(region)
        notes.append("zero-time cycle of urgent edges (Zeno behaviour) through "
                     + " -> ".join(_label(u) for u, _v in cycle))

    def chains(origin: ModeTuple) -> list[tuple[ModeTuple, tuple[ProductEdge, ...]]]:
        """Every chain of edges from transient ``origin`` to a stable mode: (the stable
        mode, the chain), shortest first. Chains differ in their guards and resets, so
        all are kept; a chain does not visit a transient mode twice."""
        found = []
        stack = [(origin, (), frozenset([origin]))]
        while stack:
            mode, chain, visited = stack.pop()
            for _u, target, data in graph.out_edges(mode, data=True):
                step = chain + (data["edge"],)
                if product.modes[target] is None:
                    found.append((target, step))
                elif target not in visited:
                    stack.append((target, step, visited | {target}))
        return sorted(found, key=lambda item: len(item[1]))

    reach = {t: chains(t) for t in transient}
    dead_ends = _dead_ends(product, graph, transient)
    for mode in product.initial:    # at time 0, Init is known: every state must get out
        if product.modes[mode] is not None and reach[mode] and not enabled_throughout_init(
                product.system, mode, [list(chain) for _target, chain in reach[mode]
                                       if _inputs_throughout(product, (), [mode], chain)]):
            dead_ends.append(f"a possible time-lock at time 0 in {_label(mode)} (the check "
                             "cannot show that each initial state enables a chain of urgent "
                             "edges out of it)")
    for edge in product.edges:      # later: from the states a run can have there
        only_at_start = edge.source in product.initial and graph.in_degree(edge.source) == 0
        if (product.modes[edge.source] is None and product.modes[edge.target] is not None
                and reach[edge.target] and not enabled_after(
                    product.system, edge,
                    [chain for _target, chain in reach[edge.target]
                     if _inputs_throughout(product, edge.moves, [edge.source, edge.target],
                                           chain)],
                    only_at_start)):
            dead_ends.append(f"a possible time-lock in {_label(edge.target)} after "
                             f"{_label(edge.source)} -> {_label(edge.target)} (the check "
                             "cannot show that each state and input value the edge can "
                             "bring there enables a chain of urgent edges out of it; the "
                             "states of "
                             f"{_label(edge.source)} are "
                             f"bounded by {'Init and ' if only_at_start else ''}its "
                             "invariant only: one that implies the chain's guards and "
                             "invariants lets the check pass)")
    initial: list[ModeTuple] = []
    initial_chains: dict[ModeTuple, list[tuple[ModeTuple, tuple[ProductEdge, ...]]]] = {}
    context = _context(product.system)
    for mode in product.initial:
        found = [(mode, ())] if product.modes[mode] is None else reach[mode]
        for target, chain in found:
            if _external_values(context, (), [mode] + [s.target for s in chain]) is None:
                continue            # an external input would need two values at once
            if target not in initial:
                initial.append(target)
            initial_chains.setdefault(target, []).append((mode, chain))
    edges: list[ProductEdge] = []
    for edge in product.edges:
        if product.modes[edge.source] is not None:
            continue
        if product.modes[edge.target] is None:
            edges.append(edge)
            continue
        targets = reach[edge.target]
        if not targets:
            notes.append(f"time-lock: {_label(edge.source)} -> {_label(edge.target)} leads "
                         "only to modes where time cannot pass")
        for target, chain in targets:
            steps = (edge,) + chain
            if _external_values(context, edge.moves,
                                [edge.source] + [step.target for step in steps]) is None:
                continue            # an external input would need two values at once
            via = tuple(step.target for step in steps[:-1])
            decision = Composer._combine([step.decision for step in steps])
            must = all(step.must for step in steps)
            edges.append(ProductEdge(edge.source, target, edge.moves, decision, must,
                                     via, steps))
    dropped = list(product.dropped)
    counts = dict(product.dropped_counts)
    for mode in transient:
        counts["mode"] += 1
        dropped.append(Dropped("mode", _label(mode), "transient: no time passes here, "
                               f"the urgent edge {product.modes[mode].text} is enabled"))
    collapsed = Product(product.system, product.components, initial,
                        {m: None for m in stable}, edges, dropped, counts, notes,
                        product.full_size, product.time_s, product.lp_solved)
    collapsed.initial_chains = initial_chains
    collapsed.dead_ends = dead_ends
    collapsed.time_s += time.perf_counter() - start
    return collapsed


def _inputs_throughout(product: Product, moves, entered: list[ModeTuple], chain) -> bool:
    """Do the invariants on ``chain`` (urgent edges from the transient mode entered
    last, at one instant) hold for every value of the external inputs that a run can
    have on entering it: those that ``moves`` (the entry's, none at time 0) and the
    invariants of ``entered`` (the entry's source and the transient mode; at time 0,
    the initial mode) allow? An input they leave free may have any value, or none."""
    context = _context(product.system)
    domain = _external_values(context, moves, entered)
    if domain is None:
        return False
    for step in chain:
        for i, a in enumerate(context.automata):
            for condition in a.modes[step.target[i]].invariant.discrete:
                if context.is_internal(i, condition.port):
                    continue
                values = domain.get((i, condition.port))
                if values is None or not values <= set(condition.values):
                    return False
    return True


NO_RUN = ("no initial state satisfies the invariants (or each one leads only to an "
          "instant where time cannot pass): the system has no run, and every property "
          "would hold vacuously; check Init against the initial modes' invariants")
"""Why every analysis of a collapsed product with no initial mode is unknown."""


def _dead_ends(product: Product, graph: nx.MultiDiGraph, transient: list) -> list[str]:
    """The transient modes that a run can enter (at the start, or by an edge from a
    mode where time passes) and from which it can reach, through transient modes only,
    one with no edge out (a time-lock) or a cycle (a zero-time loop)."""
    entered = set(product.initial) & set(transient)
    entered |= {e.target for e in product.edges
                if product.modes[e.source] is None and product.modes[e.target] is not None}
    # a copy, not a view: a view filters every adjacency again in each traversal
    zero_time = nx.DiGraph(graph.subgraph(transient))
    reachable = set(entered)
    for m in entered:
        reachable |= nx.descendants(zero_time, m)
    found = [f"time-lock in {_label(m)}" for m in reachable if graph.out_degree(m) == 0]
    region = zero_time.subgraph(reachable)
    if not nx.is_directed_acyclic_graph(region):
        cycle = nx.find_cycle(region)
        found.append("zero-time cycle through " + " -> ".join(_label(u) for u, *_ in cycle))
    return found


def full_product(system: System) -> Product:
    """Every tuple of modes and every tuple of edges, with no check at all (``--no-prune``).

    Each product edge moves a nonempty set of components along their edges and
    leaves the others; identity self-loops count as staying, as in the pruned
    product, of which this is a supergraph.
    """
    start = time.perf_counter()
    size = full_product_size(system)
    if size > MAX_FULL_PRODUCT:
        raise UsageError(f"the full product of '{system.name}' has {size} modes, more than "
                         f"{MAX_FULL_PRODUCT}; compose without --no-prune")
    context = _context(system)
    per_mode = []
    for i, a in enumerate(system.components):
        table = {}
        for m in a.modes:
            table[m] = [None] + [
                Move(a.name, e, _statically_urgent(context, i, e), None)
                for e in a.edges if e.source == m and not (e.target == m and not e.reset)]
        per_mode.append(table)
    modes: dict[ModeTuple, Move | None] = {}
    edges: list[ProductEdge] = []
    for mode in itertools.product(*(list(a.modes) for a in system.components)):
        modes[mode] = None
        for choice in itertools.product(*(per_mode[i][m] for i, m in enumerate(mode))):
            moves = tuple(m for m in choice if m is not None)
            if not moves:
                continue
            target = tuple(m.edge.target if m is not None else mode[i]
                           for i, m in enumerate(choice))
            edges.append(ProductEdge(mode, target, moves, None, False))
    initial = list(dict.fromkeys(tuple(c.mode for c in combination) for combination in
                                 itertools.product(*(a.init for a in system.components))))
    return Product(system, context.names, initial, modes, edges, [], full_size=size,
                   time_s=time.perf_counter() - start)


def _statically_urgent(context: _Context, i: int, edge: Edge) -> bool:
    """Urgent (the module docstring): a discrete condition, every one of them on a
    connected input (an external one may never come), and no continuous guard."""
    return (bool(edge.conditions)
            and all(context.is_internal(i, c.port) for c in edge.conditions)
            and not edge.guard.continuous)


def composed_flows(system: System, mode: ModeTuple) -> dict[str, Expr]:
    """f(v, x, u) of Def. 3.2 in product mode ``mode``: each qualified state vector's
    flow, with every connected input replaced by its driver's output map."""
    context = _context(system)
    flows: dict[str, Expr] = {}
    for i, a in enumerate(system.components):
        for state, flow in a.modes[mode[i]].flows.items():
            flows[f"{a.name}.{state}"] = context.qualified(i, flow.rhs, mode)
    return flows


def is_frozen(system: System, mode: ModeTuple) -> bool:
    """Whether every state is constant in ``mode`` (all composed flows are zero)."""
    return all(_is_zero(flow) for flow in composed_flows(system, mode).values())


def _is_zero(flow: Expr) -> bool:
    """Whether the flow's right-hand side is zero whatever its variables."""
    form = affine_form(flow)
    return form is not None and not np.any(form.constant) and not any(
        np.any(c) for c in form.coefficients.values())


def composed_invariant(system: System, mode: ModeTuple) -> list[tuple[str, Atom, Expr, Expr]]:
    """Inv of Def. 3.2 in ``mode``: (component, atom, lhs, rhs) with inputs replaced."""
    context = _context(system)
    found = []
    for i, a in enumerate(system.components):
        for atom in a.modes[mode[i]].invariant.continuous:
            if isinstance(atom, LinearConstraint):
                found.append((a.name, atom, context.qualified(i, atom.lhs, mode),
                              context.qualified(i, atom.rhs, mode)))
    return found


def initial_conditions(system: System, mode: ModeTuple) -> list[tuple]:
    """Init in the product mode, as the combinations of the components' `initial`
    declarations of their modes (one InitialCondition per component in each). A
    component may declare its mode more than once (docs/language.md 5.6), so Init
    there is the union of the combinations' sets: a property of every initial state
    must hold in each combination, a run needs one."""
    return list(itertools.product(*([c for c in a.init if c.mode == mode[i]]
                                    for i, a in enumerate(system.components))))


def _path_rows(system: System, initial: ModeTuple, conditions: tuple | None,
               edges: Iterable[ProductEdge], entry: int = 0,
               held: set[str] | None = None,
               clusters: set[int] | None = None) -> tuple[_Rows, _Rows]:
    """The constraints of starting in ``initial`` from the combination ``conditions``
    of :func:`initial_conditions` (None: from any state of its invariant) and taking
    ``edges`` at once.

    Returns (domain, path) over the product's variables at the start: domain is
    that part of Init (of the qualified states in ``held`` only, if given), the
    initial mode's invariant, the disturbance bounds and the constraints of the
    first ``entry`` steps; path is every guard and every target invariant of the
    later steps, each read after the resets before it. ``clusters``: only the
    components of these clusters (:class:`_Context`) are read (None: all).
    """
    context = _context(system)
    variables = context.all_variables()
    domain, path = _Rows(variables), _Rows(variables)
    seen: set[int] = set()      # the invariant blocks read so far (context.invariant_rows)
    read = range(len(system.components)) if clusters is None else context.members(clusters)
    for i in read:
        a = system.components[i]

        def here(e: Expr, i=i) -> Expr:
            return context.qualified(i, e, initial)

        condition = conditions[i] if conditions is not None else None
        for state, bound in condition.sets.items() if condition else ():
            if held is not None and f"{a.name}.{state}" not in held:
                continue
            s = a.state(state)
            var = Var((s.dim, 1), None, state, VarKind.STATE, s.dim)
            domain.add(SetMembership(var, bound, f"{a.name}.{state} in Init", condition.span),
                       here)
        block = context.invariant_rows(i, initial)
        domain.extend(block)
        seen.add(id(block))
        for d in a.disturbances:
            var = Var((d.dim, 1), None, d.name, VarKind.DISTURBANCE, d.dim)
            domain.add(SetMembership(var, d.bound, f"{a.name}.{d.name} in its bound", d.span),
                       here)
    now: dict[str, Expr] = {}   # each state after the resets so far, in time-0 variables
    steps = [step for edge in edges for step in edge.chain or (edge,)]
    for k, step in enumerate(steps):
        rows = domain if k < entry else path
        before = _lookup(now)
        for move in step.moves:
            i = context.index[move.component]
            for atom in move.edge.guard.atoms:
                rows.add(atom, lambda e, i=i, m=step.source, r=before: substitute(
                    context.qualified(i, e, m), r))
        for name, image in context.reset_images(step.moves, step.source).items():
            now[name] = substitute(image, before)
        current = _lookup(dict(now))
        for i in read:
            a = system.components[i]
            if context.reads[i].isdisjoint(now):       # nothing to substitute: read once
                block = context.invariant_rows(i, step.target)
                if id(block) not in seen or block.equalities or block.undecided:
                    rows.extend(block)      # a block read before adds only the same rows
                    seen.add(id(block))
                continue
            for atom in a.modes[step.target[i]].invariant.atoms:
                rows.add(atom, lambda e, i=i, m=step.target, r=current: substitute(
                    context.qualified(i, e, m), r))
    return domain, path


_CONTEXTS: dict[int, tuple[System, _Context]] = {}
CONTEXTS_KEPT = 8
"""Systems whose :class:`_Context` (with its cached rows and decisions) is kept."""


def _context(system: System) -> _Context:
    """The :class:`_Context` of ``system``, built once while it is among the
    CONTEXTS_KEPT systems asked for last (an entry keeps its system, so the id is not
    reused while it is cached)."""
    entry = _CONTEXTS.pop(id(system), None)
    if entry is None or entry[0] is not system:
        entry = (system, _Context(system))
    _CONTEXTS[id(system)] = entry                 # the most recent last
    while len(_CONTEXTS) > CONTEXTS_KEPT:
        del _CONTEXTS[next(iter(_CONTEXTS))]
    return entry[1]


def _lookup(images: dict[str, Expr]) -> Callable[[Var], Expr | None]:
    frozen = dict(images)
    return lambda var: frozen.get(var.name)


def zero_time_run(system: System, initial: ModeTuple,
                  edges: Iterable[ProductEdge]) -> Decision:
    """Can the product start in ``initial`` and take ``edges`` one after the other at
    time 0? Nonempty when some initial state (and input value) satisfies Init, every
    invariant on the way and every guard, each read after the resets before it;
    its point is then the initial state of a run that replays the path. Init is a
    union (:func:`initial_conditions`): the first part that decides nonempty answers,
    else an undecided part, else empty."""
    edges = list(edges)
    found = []
    for conditions in initial_conditions(system, initial):
        found.append(_zero_time_run(system, initial, conditions, edges))
        if found[-1].status is Emptiness.NONEMPTY:
            return found[-1]
    return next((d for d in found if d.status is Emptiness.UNDECIDED), found[-1])


def _zero_time_run(system: System, initial: ModeTuple, conditions: tuple,
                   edges: list[ProductEdge]) -> Decision:
    domain, path = _path_rows(system, initial, conditions, edges)
    rows = _Rows(domain.variables, domain.rows + path.rows, domain.equalities + path.equalities,
                 domain.undecided + path.undecided)
    decision = rows.decide()
    if decision is None:
        return Decision(Emptiness.NONEMPTY, np.zeros(sum(rows.variables.values())), None,
                        "no continuous constraint on the way")
    if rows.undecided and decision.status is Emptiness.NONEMPTY:
        return Decision(Emptiness.UNDECIDED, decision.point, decision.margin,
                        f"not decided: nonlinear or non-polyhedral atom {rows.undecided[0]}")
    if decision.status is Emptiness.NONEMPTY and not rows.system().holds_exactly(
            decision.point):
        return Decision(Emptiness.UNDECIDED, decision.point, decision.margin,
                        "the LP's point breaks a constraint by rounding: not a witness")
    return decision


def enabled_throughout_init(system: System, initial: ModeTuple,
                            alternatives: list[list[ProductEdge]]) -> bool:
    """Can one of ``alternatives`` (each a list of edges taken one after the other)
    be taken at once from each initial state?

    True when each state of the domain of :func:`_path_rows` (Init within the initial
    invariant, any disturbance in its bound) satisfies every guard and every
    invariant on the way of some alternative, as :func:`_covered` decides. Init is a
    union (:func:`initial_conditions`): every part must pass.
    """
    clusters = _moved_clusters(system, alternatives)
    return all(_covered([_path_rows(system, initial, conditions, edges, clusters=clusters)
                         for edges in alternatives])
               for conditions in initial_conditions(system, initial))


def _moved_clusters(system: System, paths: list[list[ProductEdge]]) -> set[int]:
    """The clusters (:class:`_Context`) of the components that some step of ``paths``
    moves. The constraints of every other cluster are the same before and after the
    paths (no state of theirs is reset and no input of theirs changes), and they share
    no variable with the rest, so the coverage checks leave them out: that only
    enlarges the domain, on which each path must then still be enabled."""
    context = _context(system)
    return {context.cluster_of[context.index[move.component]]
            for path in paths for edge in path for step in edge.chain or (edge,)
            for move in step.moves}


def enabled_after(system: System, entry: ProductEdge,
                  chains: list[Iterable[ProductEdge]], only_at_start: bool) -> bool:
    """Is one of ``chains`` enabled at once from each state that ``entry`` can bring?

    ``entry`` leaves a mode where time passes for a transient mode, where each chain
    starts. The domain is every state of the source's invariant (any disturbance in
    its bound) that satisfies ``entry``'s guard and whose image satisfies the
    transient mode's invariant; True when every state of it lies in the region of
    some chain, where all its later guards and invariants hold (:func:`_covered`).
    The domain contains every state a run can be in there, so True is sound; False
    may be pessimistic. When the source is entered only at the start, from Init
    (``only_at_start``), a state whose flow is zero in it still has its initial
    value, so Init's constraints on those states are added (for each part of Init).
    """
    paths = [[entry, *chain] for chain in chains]
    clusters = _moved_clusters(system, paths)
    if not only_at_start:
        # The rows read depend only on the moved clusters' modes and on the moves, the
        # same for every combination of the other components' modes: decided once.
        context = _context(system)
        local = operator.itemgetter(*context.members(clusters))
        key = tuple(tuple((local(step.source), local(step.target), step.moves)
                          for edge in steps for step in edge.chain or (edge,))
                    for steps in paths)
        found = context.after_decisions.get(key)
        if found is None:
            found = context.after_decisions[key] = _covered(
                [_path_rows(system, entry.source, None, steps, entry=1, clusters=clusters)
                 for steps in paths])
        return found
    held = {name for name, flow in composed_flows(system, entry.source).items()
            if _is_zero(flow)}
    return all(_covered([_path_rows(system, entry.source, conditions, steps, entry=1,
                                    held=held, clusters=clusters) for steps in paths])
               for conditions in initial_conditions(system, entry.source))


COVER_CHOICES = 256
"""The most choices of one row per chain that :func:`_covered` checks (an LP each)."""


def _covered(pairs: list[tuple[_Rows, _Rows]]) -> bool:
    """Does each state of the domain satisfy every row of some path? ``pairs`` are the
    (domain, path) of :func:`_path_rows` for each path, with one domain; none gives
    False. First each path alone (:func:`_implied`). Else, with R_i
    the rows of path i that some state of the domain breaks, a state outside every
    path's region breaks one row of each: the domain is covered when, for every choice
    of one row from each R_i, no state of it breaks all the chosen rows (an LP each;
    more than COVER_CHOICES choices give False). A path with an undecided atom or an
    equality counts as enabled nowhere."""
    if not pairs:
        return False
    domain = pairs[0][0]
    usable = [path for _domain, path in pairs if not path.undecided and not path.equalities]
    known = _Known(domain)
    if any(_implied(domain, path, known) for path in usable):
        return True
    if len(usable) < 2:
        return False
    base = known.base
    broken = [[row for row in path.rows if not _implied(domain, _Rows(
        domain.variables, [row]), known)] for path in usable]
    if np.prod([len(rows) for rows in broken], dtype=float) > COVER_CHOICES:
        return False
    for choice in itertools.product(*broken):
        outside = LinearSystem(np.vstack([base.A] + [-a[None, :] for a, _b, _s in choice]),
                               np.append(base.b, [-b for _a, b, _s in choice]),
                               np.append(base.strict, [not s for _a, _b, s in choice]),
                               base.E, base.f)
        if outside.decide().status is not Emptiness.EMPTY:
            return False
    return True


def _implied(domain: _Rows, path: _Rows, known: "_Known | None" = None) -> bool:
    """Does every row of ``path`` hold on the whole of ``domain``? For each constraint
    ``a x < b`` (or ``<=``) the LP finds the domain with ``a x >= b`` (or ``>``) empty.
    A row that is a row of the domain, or one weakened, needs no LP (the invariants of
    modes on the way repeat the source's). A domain atom that gave no row is left out,
    which only enlarges the domain. A path constraint that reads a free input, an
    equality on the path, or a set that is not a point or box gives False. ``known``:
    the domain's :class:`_Known`, when the caller asks about one domain many times."""
    if path.undecided or path.equalities:
        return False
    known = known or _Known(domain)
    for a, b, strict in path.rows:
        if known.weaker(a, b, strict):
            continue
        base = known.base
        violated = LinearSystem(np.vstack([base.A, -a[None, :]]), np.append(base.b, -b),
                                np.append(base.strict, not strict), base.E, base.f)
        if violated.decide().status is not Emptiness.EMPTY:
            return False
    return True


class _Known:
    """A domain's rows by their left-hand side, and its linear system, built once."""

    def __init__(self, domain: _Rows):
        self.domain = domain

    @functools.cached_property
    def rows(self) -> dict[bytes, list[tuple[float, bool]]]:
        found: dict[bytes, list[tuple[float, bool]]] = {}
        for a, b, strict in self.domain.rows:
            found.setdefault(a.tobytes(), []).append((b, strict))
        return found

    @functools.cached_property
    def base(self) -> LinearSystem:
        return LinearSystem.of(sum(self.domain.variables.values()), self.domain.rows,
                               self.domain.equalities)

    def weaker(self, a: np.ndarray, b: float, strict: bool) -> bool:
        """Whether a x < b (``strict``) or a x <= b is a row of the domain or weaker."""
        for b0, strict0 in self.rows.get(a.tobytes(), ()):
            if b0 < b or (b0 == b and (strict0 or not strict)):
                return True
        return False


def variable_layout(system: System) -> dict[str, int]:
    """The qualified variables of the product and their dimensions, in the order of the
    points :func:`zero_time_run` returns."""
    return _context(system).all_variables()
