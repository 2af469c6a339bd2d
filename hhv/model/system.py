"""Systems (``A || B || C``), their connections, and the loaded model."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from hhv.lang.ast import Span
from hhv.model.automaton import HybridAutomaton
from hhv.model.property import Property


@dataclass(frozen=True)
class Connection:
    """Output ``source_port`` of ``source`` feeds input ``target_port`` of ``target``.

    For discrete ports, ``value_map`` renames output values to input values
    (``cmd_p -> cmd_P``); values it omits keep their name.
    """

    source: str
    source_port: str
    target: str
    target_port: str
    kind: str  # "event" | "signal"
    value_map: Mapping[str, str]
    explicit: bool
    span: Span

    def __post_init__(self):
        object.__setattr__(self, "value_map", MappingProxyType(dict(self.value_map)))

    def translate(self, value: str) -> str:
        """The input value received when the output sends ``value``."""
        return self.value_map.get(value, value)


@dataclass(frozen=True, eq=False)
class System:
    """The composition H_1 || ... || H_n of the paper's Definition 3.2, before building it."""

    name: str
    components: tuple[HybridAutomaton, ...]
    connections: tuple[Connection, ...]
    span: Span

    def component(self, name: str) -> HybridAutomaton:
        return next(c for c in self.components if c.name == name)


@dataclass(frozen=True, eq=False)
class Model:
    """Everything a spec file and its imports declare, elaborated.

    ``root`` is the file that was loaded; ``origin`` maps each automaton,
    system and property name to the file that declares it.
    """

    root: Path
    automata: tuple[HybridAutomaton, ...]
    systems: tuple[System, ...]
    properties: tuple[Property, ...]
    origin: Mapping[str, Path]
    files: tuple[Path, ...]

    def automaton(self, name: str) -> HybridAutomaton:
        return next(a for a in self.automata if a.name == name)

    def system(self, name: str) -> System:
        return next(s for s in self.systems if s.name == name)

    def own_properties(self) -> tuple[Property, ...]:
        """Properties declared in the root file itself."""
        return tuple(p for p in self.properties if p.span.path == self.root)
