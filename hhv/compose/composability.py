"""Composability of hybrid automata, the paper's Definition 3.1.

H_1, ..., H_n are composable if (1) their outputs Y_i, modes V_i and states
X_i are pairwise disjoint, and (2) no component reads its own output
(U_i and Y_i disjoint: the causality condition; the paper prints it as
``U_i \\ Y_i = Ø``, which can only mean the intersection).

Names are compared as written: two components may not both declare a mode
``Hover``, a state ``x`` or an output ``cmd``.
"""

from __future__ import annotations

from hhv.errors import Code, Diagnostic
from hhv.model.automaton import HybridAutomaton
from hhv.model.system import Connection


def composability_violations(components: tuple[HybridAutomaton, ...],
                             connections: tuple[Connection, ...]) -> list[Diagnostic]:
    """Every breach of Definition 3.1, each pointing at both declarations."""
    found: list[Diagnostic] = []
    kinds = (
        ("mode", lambda c: [(m.name, m.span) for m in c.modes.values()]),
        ("state", lambda c: [(s.name, s.span) for s in c.states]),
        ("output", lambda c: [(p.name, p.span)
                              for p in (*c.event_outputs, *c.signal_outputs)]),
    )
    for kind, declared in kinds:
        first: dict[str, tuple[HybridAutomaton, object]] = {}
        for component in components:
            for name, span in declared(component):
                if name in first and first[name][0] is not component:
                    other, other_span = first[name]
                    found.append(Diagnostic(
                        Code.NOT_COMPOSABLE,
                        f"{kind} '{name}' is declared by both '{other.name}' and "
                        f"'{component.name}': components of a composition need disjoint "
                        f"{kind}s (Definition 3.1)",
                        span, hint=f"rename one of the two {kind}s",
                        notes=((f"'{other.name}' declares {kind} '{name}' here", other_span),)))
                else:
                    first.setdefault(name, (component, span))
    by_name = {c.name: c for c in components}
    for connection in connections:
        if connection.source == connection.target:
            component = by_name[connection.source]
            output = next(p for p in (*component.event_outputs, *component.signal_outputs)
                          if p.name == connection.source_port)
            found.append(Diagnostic(
                Code.READS_OWN_OUTPUT,
                f"'{component.name}' would read its own output '{output.name}' through "
                f"input '{connection.target_port}': a component may not read its own output "
                "(causality, Definition 3.1)",
                connection.span,
                notes=((f"output '{output.name}' is declared here", output.span),)))
    return found
