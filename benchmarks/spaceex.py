"""A small reader for single-location affine SpaceEx models (benchmarks only).

It reads the first ``<location>`` of a component: the flow ``x' == affine(x, u)``,
the invariant's equalities ``y == affine(x)`` (outputs) and its bounds on inputs,
and, from the scenario ``.cfg``, the bounds of ``initially`` on states and
inputs and the time horizon. Enough for the ARCH-COMP building, ISS and the
28-variable helicopter; not a SpaceEx importer (no networks, no jumps).
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_NUMBER = r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?"
_TOKEN = re.compile(rf"\s*(?:({_NUMBER})|([A-Za-z_]\w*)|(.))")


@dataclass
class AffineModel:
    """x' = A x + B u, outputs y = C x; X0 and U as boxes (low, high); horizon T."""

    states: list[str]
    inputs: list[str]
    outputs: list[str]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    x_low: np.ndarray
    x_high: np.ndarray
    u_low: np.ndarray
    u_high: np.ndarray
    horizon: float


def _linear(text: str) -> dict[str, float]:
    """Coefficients of a linear expression ('1' for the constant): sums of products of
    numbers and at most one variable, with parentheses and unary signs."""
    tokens = [(m.group(1), m.group(2), m.group(3)) for m in _TOKEN.finditer(text)
              if m.group(0).strip()]
    position = 0

    def peek():
        return tokens[position] if position < len(tokens) else (None, None, None)

    def sum_() -> dict[str, float]:
        nonlocal position
        total = product()
        while peek()[2] in ("+", "-"):
            sign = 1.0 if peek()[2] == "+" else -1.0
            position += 1
            for name, value in product().items():
                total[name] = total.get(name, 0.0) + sign * value
        return total

    def product() -> dict[str, float]:
        nonlocal position
        left = factor()
        while peek()[2] == "*":
            position += 1
            right = factor()
            if set(left) == {"1"}:
                left = {k: left["1"] * v for k, v in right.items()}
            elif set(right) == {"1"}:
                left = {k: right["1"] * v for k, v in left.items()}
            else:
                raise ValueError(f"not linear: {text[:80]}")
        return left

    def factor() -> dict[str, float]:
        nonlocal position
        number, name, symbol = peek()
        position += 1
        if number is not None:
            return {"1": float(number)}
        if name is not None:
            return {name: 1.0}
        if symbol == "-":
            return {k: -v for k, v in factor().items()}
        if symbol == "+":
            return factor()
        if symbol == "(":
            inner = sum_()
            position += 1  # ')'
            return inner
        raise ValueError(f"unexpected {symbol!r} in {text[:80]}")

    return sum_()


def _conjuncts(text: str) -> list[str]:
    return [part.strip() for part in html.unescape(text).replace("&amp;", "&").split("&")
            if part.strip()]


def _bounds(parts: list[str]) -> dict[str, list[float]]:
    found: dict[str, list[float]] = {}
    for part in parts:
        match = re.fullmatch(rf"(\w+)\s*(==|>=|<=)\s*({_NUMBER})", part)
        if not match:
            continue
        name, op, value = match.group(1), match.group(2), float(match.group(3))
        low, high = found.setdefault(name, [-np.inf, np.inf])
        if op in ("==", ">="):
            found[name][0] = value
        if op in ("==", "<="):
            found[name][1] = value
    return found


def read(model: Path, scenario: Path) -> AffineModel:
    text = model.read_text(encoding="iso-8859-1")
    location = re.search(r"<location.*?>(.*?)</location>", text, flags=re.S).group(1)
    flow = re.search(r"<flow>(.*?)</flow>", location, flags=re.S).group(1)
    invariant = re.search(r"<invariant>(.*?)</invariant>", location, flags=re.S)
    equations = {}
    for part in _conjuncts(flow):
        left, right = part.split("==", 1)
        name = left.strip().rstrip("'").strip()
        if name != "t":
            equations[name] = _linear(right)
    states = list(equations)
    parts = _conjuncts(invariant.group(1)) if invariant else []
    outputs = {}
    for part in parts:
        match = re.fullmatch(r"(\w+)\s*==\s*(.+)", part, flags=re.S)
        if match and not re.fullmatch(_NUMBER, match.group(2).strip()):
            outputs[match.group(1)] = _linear(match.group(2))
    config = scenario.read_text()
    initially = re.search(r'^initially\s*=\s*"(.*?)"', config, flags=re.S | re.M).group(1)
    bounds = _bounds(_conjuncts(initially)) | {
        k: v for k, v in _bounds(parts).items() if k not in _bounds(_conjuncts(initially))}
    # parameters that the network binds to a number (<map key="u1">0</map>)
    for key, value in re.findall(rf'<map key="(\w+)">\s*({_NUMBER})\s*</map>', text):
        bounds.setdefault(key, [float(value), float(value)])
    horizon = float(re.search(rf"^time-horizon\s*=\s*({_NUMBER})", config, flags=re.M).group(1))
    used = {v for coefficients in equations.values() for v in coefficients}
    inputs = sorted((v for v in used if v not in states and v != "1" and v in bounds),
                    key=lambda v: (len(v), v))
    index = {name: k for k, name in enumerate(states)}
    A = np.zeros((len(states), len(states)))
    B = np.zeros((len(states), len(inputs)))
    for row, name in enumerate(states):
        for variable, value in equations[name].items():
            if variable in index:
                A[row, index[variable]] = value
            elif variable in inputs:
                B[row, inputs.index(variable)] = value
            elif variable != "1" and value != 0:
                raise ValueError(f"{variable} in the flow of {name} has no bounds")
    C = np.zeros((len(outputs), len(states)))
    for row, coefficients in enumerate(outputs.values()):
        for variable, value in coefficients.items():
            if variable in index:
                C[row, index[variable]] = value
    x = np.array([bounds.get(s, [0.0, 0.0]) for s in states])
    u = np.array([bounds[v] for v in inputs]).reshape(-1, 2)
    return AffineModel(states, inputs, list(outputs), A, B, C, x[:, 0], x[:, 1], u[:, 0],
                       u[:, 1], horizon)
