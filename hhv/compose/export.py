"""The product as Graphviz DOT and as JSON (the contract of docs/cli.md)."""

from __future__ import annotations

from hhv.compose.product import Product, ProductEdge


def product_json(product: Product) -> dict:
    """``{"system", "components", "modes", "edges", "pruned", "full_product_modes", ...}``."""
    ids = {mode: f"m{k}" for k, mode in enumerate(product.modes)}
    return {
        "system": product.system.name,
        "components": list(product.components),
        "modes": [{"id": ids[mode], "components": dict(zip(product.components, mode)),
                   "initial": mode in product.initial,
                   "transient": product.modes[mode] is not None}
                  for mode in product.modes],
        "edges": [_edge_json(ids, product.components, e) for e in product.edges],
        "pruned": {"modes": product.dropped_counts["mode"],
                   "edges": product.dropped_counts["edge"],
                   "reasons": [{"kind": d.kind, "item": d.item, "reason": d.reason}
                               for d in product.dropped]},
        "full_product_modes": product.full_size,
        "notes": list(product.notes),
        "dead_ends": list(product.dead_ends),
        "lp_solved": product.lp_solved,
        "time_s": round(product.time_s, 6),
    }


def _edge_json(ids, components, edge: ProductEdge) -> dict:
    return {
        "source": ids[edge.source],
        "target": ids[edge.target],
        "events": list(edge.events),
        "guard": edge.guard,
        "moves": [m.text for step in (edge.chain or (edge,)) for m in step.moves],
        "via": [dict(zip(components, mode)) for mode in edge.via],
        "continuous_part": None if edge.decision is None else edge.decision.status.value,
    }


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def product_dot(product: Product) -> str:
    """One node per product mode (its component modes), one edge per product edge."""
    ids = {mode: f"m{k}" for k, mode in enumerate(product.modes)}
    lines = [f"digraph {_quote(product.system.name)} {{",
             "  rankdir=LR;",
             '  node [shape=box, style=rounded, fontname="Helvetica"];',
             '  edge [fontname="Helvetica", fontsize=10];']
    for mode, urgent in product.modes.items():
        label = "\\n".join(mode)
        attributes = [f"label={_quote(label)}"]
        if mode in product.initial:
            attributes.append("penwidth=2")
        if urgent is not None:
            attributes.append('style="rounded,dashed"')
        lines.append(f"  {ids[mode]} [{', '.join(attributes)}];")
    for k, mode in enumerate(product.initial):
        lines.append(f'  init{k} [shape=point, label=""];')
        lines.append(f"  init{k} -> {ids[mode]};")
    for edge in product.edges:
        label = ", ".join(edge.events)
        if edge.guard.replace("true", "").strip("; "):
            label = (label + "\n" if label else "") + edge.guard
        lines.append(f"  {ids[edge.source]} -> {ids[edge.target]} [label={_quote(label)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"
