"""Render models and check reports as text or JSON (the formats of docs/cli.md)."""

from __future__ import annotations

import json
import math

from hhv import __version__
from hhv.check.verdict import Report
from hhv.model.automaton import HybridAutomaton
from hhv.model.system import Model


def _automaton_json(automaton: HybridAutomaton) -> dict:
    def events(ports):
        return [v for p in ports for v in p.values]

    return {
        "name": automaton.name,
        "modes": list(automaton.modes),
        "initial_modes": list(automaton.initial_modes),
        "states": {s.name: s.dim for s in automaton.states},
        "inputs": {
            "events": events(automaton.event_inputs),
            "signals": {p.name: p.dim for p in automaton.signal_inputs},
            "event_ports": {p.name: list(p.values) for p in automaton.event_inputs},
            "disturbances": {d.name: d.dim for d in automaton.disturbances},
        },
        "outputs": {
            "events": events(automaton.event_outputs),
            "signals": {p.name: p.dim for p in automaton.signal_outputs},
            "event_ports": {p.name: list(p.values) for p in automaton.event_outputs},
        },
        "edges": [{
            "source": e.source, "target": e.target, "events": list(e.events),
            "guard": e.guard.text, "reset": e.reset_text,
        } for e in automaton.edges],
    }


def model_json(model: Model) -> dict:
    """The typed model in the JSON shape of ``hhv show --format json``."""
    return {
        "automata": [_automaton_json(a) for a in model.automata],
        "systems": [{
            "name": s.name,
            "components": [c.name for c in s.components],
            "connections": [{
                "source": f"{c.source}.{c.source_port}", "target": f"{c.target}.{c.target_port}",
                "kind": c.kind, "explicit": c.explicit, "value_map": dict(c.value_map),
            } for c in s.connections],
        } for s in model.systems],
        "properties": [{"name": p.name, "system": p.system, "kind": p.kind.value}
                       for p in model.properties],
    }


def model_text(model: Model) -> str:
    """A readable listing of the typed model, in the order of the paper's tuple."""
    lines: list[str] = []
    for a in model.automata:
        lines.append(f"automaton {a.name}  ({model.origin.get(a.name, '?')})")
        lines.append(f"  V     modes: {', '.join(a.modes)}; initial: {', '.join(a.initial_modes)}")
        for s in a.states:
            units = [str(u) if u else "-" for u in s.units]
            comps = ", ".join(f"{c} [{u}]" for c, u in zip(s.components, units))
            lines.append(f"  X     {s.name} ({s.dim}): {comps}")
        for p in a.event_inputs:
            lines.append(f"  U_D   {p.name}: {{{', '.join(p.values)}}}")
        for p in a.signal_inputs:
            lines.append(f"  U_C   {p.name} ({p.dim})")
        for d in a.disturbances:
            lines.append(f"  W     {d.name} ({d.dim}) in {type(d.bound).__name__}")
        for p in a.event_outputs:
            what = "current mode" if p.is_mode else "{" + ", ".join(p.values) + "}"
            lines.append(f"  Y_D   {p.name}: {what}")
        for p in a.signal_outputs:
            lines.append(f"  Y_C   {p.name} ({p.dim})")
        for mode in a.modes.values():
            lines.append(f"  mode {mode.name}")
            for flow in mode.flows.values():
                kind = "affine" if flow.affine() is not None else "nonlinear"
                lines.append(f"    f    {flow.text}   [{kind}]")
            lines.append(f"    Inv  {mode.invariant.text}")
            for port, value in mode.event_outputs.items():
                lines.append(f"    h    {port} = {value}")
        for e in a.edges:
            trigger = f" on {', '.join(e.events)}" if e.events else ""
            lines.append(f"  E     {e.source} -> {e.target}{trigger}  when {e.guard.text}"
                         f"  reset {e.reset_text}")
        lines.append("")
    for s in model.systems:
        lines.append(f"system {s.name} = {' || '.join(c.name for c in s.components)}")
        for c in s.connections:
            mapped = f"  {dict(c.value_map)}" if c.value_map else ""
            how = "explicit" if c.explicit else "by name"
            lines.append(f"  {c.source}.{c.source_port} -> {c.target}.{c.target_port}"
                         f"  ({c.kind}, {how}){mapped}")
        lines.append("")
    for p in model.properties:
        lines.append(f"property {p.name} on {p.system}: {p.kind.value}")
    return "\n".join(lines).rstrip() + "\n"


def report_json(report: Report) -> dict:
    """The report in the JSON shape of ``hhv check --format json``."""
    return {
        "hhv_version": __version__,
        "results": [r.as_json() for r in report.results],
        "summary": report.summary(),
        "files": report.files,
    }


def report_text(report: Report) -> str:
    lines = []
    for r in report.results:
        name = r.property or "-"
        system = r.system or "-"
        lines.append(f"{r.verdict.value:9s} {r.file}  {system}.{name}  [{r.method}]  "
                     f"{r.message}")
    counts = report.summary()
    approximate = (f" ({counts['approximate']} of the proved and violated about a named "
                   "approximation, `linearised`, not the model)" if counts["approximate"] else "")
    lines.append(f"{len(report.files)} files: {counts['proved']} proved, {counts['violated']} "
                 f"violated, {counts['unknown']} unknown, {counts['error']} error{approximate}")
    return "\n".join(lines) + "\n"


def dumps(data: dict) -> str:
    """JSON text; a number that is not finite (a bound that no certificate gives) is
    written as null, which JSON has, rather than Infinity, which it has not."""
    return json.dumps(_finite(data), indent=2, allow_nan=False) + "\n"


def _finite(value):
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
