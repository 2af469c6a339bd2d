"""Load a spec file with its imports and data files, and elaborate it.

Spec files are data: nothing in them is executed. An ``import`` resolves
relative to the importing file and only inside the *import root* (the folder
of the file that started the run, unless the caller widens it). Imports form
a tree; a cycle is an error that names the chain.
"""

from __future__ import annotations

import hashlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from hhv.errors import Code, Diagnostic, SpecError
from hhv.lang import ast
from hhv.lang.datafile import DataFile, data_value, read_data_file
from hhv.lang.elaborate import (
    AutomatonBinding,
    Binding,
    ConstBinding,
    Elaborator,
    Poison,
    SystemBinding,
)
from hhv.lang.parser import MAX_FILE_BYTES, parse
from hhv.model import expr as E
from hhv.model.system import Model

#: Deepest chain of imports accepted.
MAX_IMPORT_DEPTH = 32
#: Python recursion limit while loading (parse trees of long sums are deep).
RECURSION_LIMIT = 8_000
#: Parsed modules by (resolved path, text hash); parsing is pure, so this is safe to share.
_PARSE_CACHE: dict[tuple[Path, str], ast.Module] = {}


@dataclass
class _Loaded:
    module: ast.Module | None
    exports: dict[str, Binding]
    elaborator: Elaborator | None


def load(path: str | os.PathLike, import_root: str | os.PathLike | None = None,
         text: str | None = None) -> Model:
    """Parse and elaborate the spec at ``path`` and everything it imports.

    Parameters
    ----------
    path : path-like
        The ``.hhv`` file to load. Diagnostics name files as given here.
    import_root : path-like, optional
        Folder that imports may not leave; the folder of ``path`` by default.
    text : str, optional
        Use this text instead of reading ``path`` (tests, fuzzing).

    Raises
    ------
    SpecError
        With every diagnostic found, in this file and in the files it imports; HHV005
        if ``path`` cannot be read or is not UTF-8.
    """
    display = Path(path)
    resolved = display.resolve()
    root = Path(import_root).resolve() if import_root is not None else resolved.parent
    if text is None:
        try:
            text = _read(resolved)
        except OSError as error:
            raise SpecError([Diagnostic(Code.FILE_NOT_FOUND, "cannot read: "
                                        f"{(error.strerror or str(error)).lower()}",
                                        ast.Span(display, 1, 1, 1, 1))]) from None
        except UnicodeDecodeError as error:
            line, column = _where(error)
            raise SpecError([Diagnostic(Code.FILE_NOT_FOUND, _not_utf8(error, located=True),
                                        ast.Span(display, line, column, line, column + 1))]
                            ) from None
    session = _Session(root)
    # Expression trees are as deep as a sum is long; allow long sums, within MAX_FILE_BYTES.
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, RECURSION_LIMIT))
    try:
        session.load_module(display, resolved, text, stack=())
    finally:
        sys.setrecursionlimit(limit)
    if session.diagnostics:
        raise SpecError(session.diagnostics)
    automata, systems, properties, origin = {}, {}, [], {}
    for _, item in session.done.items():
        if item.elaborator is None:
            continue
        for name, binding in item.elaborator.exports.items():
            if isinstance(binding, AutomatonBinding):
                automata.setdefault(name, binding.automaton)
                origin.setdefault(name, item.module.path)
            elif isinstance(binding, SystemBinding):
                systems.setdefault(name, binding.system)
                origin.setdefault(name, item.module.path)
        properties.extend(item.elaborator.properties)
    return Model(root=display, automata=tuple(automata.values()), systems=tuple(systems.values()),
                 properties=tuple(properties), origin=origin,
                 files=tuple(item.module.path for item in session.done.values() if item.module))


def _read(path: Path) -> str:
    """The text of a spec file: UTF-8, a leading byte-order mark dropped, and line ends
    read as newlines (CRLF and CR too). Raises OSError, or UnicodeDecodeError over the
    whole file (its ``start`` is the first bad byte's offset)."""
    with path.open("rb") as stream:
        data = stream.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        # let the parser report it with a location
        text = data.decode("utf-8", errors="replace")
    else:
        text = data.decode("utf-8")
    return _normalised(text)


def _normalised(text: str) -> str:
    """``text`` without a leading byte-order mark, its CRLF and CR line ends newlines."""
    return text.removeprefix("\ufeff").replace("\r\n", "\n").replace("\r", "\n")


def _where(error: UnicodeDecodeError) -> tuple[int, int]:
    """The line and column (from 1) of the first byte that is not UTF-8."""
    before = _normalised(error.object[:error.start].decode("utf-8"))
    return before.count("\n") + 1, len(before) - before.rfind("\n")


def _not_utf8(error: UnicodeDecodeError, located: bool = False) -> str:
    """Why a file is not text; where, unless the diagnostic's span says it
    (``located``)."""
    byte = f"not UTF-8 text (byte 0x{error.object[error.start]:02x}"
    if located:
        return byte + ")"
    line, column = _where(error)
    return byte + f" at line {line}, column {column})"


class _Session:
    def __init__(self, root: Path):
        self.root = root
        self.diagnostics: list[Diagnostic] = []
        self.done: dict[Path, _Loaded] = {}
        self.data: dict[Path, DataFile | Diagnostic] = {}

    def _inside_root(self, resolved: Path) -> bool:
        try:
            resolved.relative_to(self.root)
            return True
        except ValueError:
            return False

    def load_module(self, display: Path, resolved: Path, text: str,
                    stack: tuple[Path, ...]) -> _Loaded:
        key = (resolved, hashlib.sha256(text.encode("utf-8", "replace")).hexdigest())
        try:
            module = _PARSE_CACHE.get(key) or parse(text, display)
        except SpecError as error:
            self.diagnostics.extend(error.diagnostics)
            result = _Loaded(None, {}, None)
            self.done[resolved] = result
            return result
        if module.path != display:
            module = ast.Module(display, module.items, module.source)
        if len(_PARSE_CACHE) > 256:
            _PARSE_CACHE.clear()
        _PARSE_CACHE[key] = module
        stack = (*stack, resolved)
        imported: dict[str, Binding] = {}
        data: dict[str, Binding] = {}
        incomplete = False  # an import failed, so unknown names may be its declarations
        for item in module.items:
            if isinstance(item, ast.ImportSpec):
                child = self._import(display, item, stack)
                if child is None or child.module is None:
                    incomplete = True
                    continue
                for name, binding in child.exports.items():
                    if name in imported and imported[name] is not binding:
                        self.diagnostics.append(Diagnostic(
                            Code.DUPLICATE_NAME, f"'{name}' is declared both in "
                            f"{imported[name].span.path} and in {binding.span.path}",
                            item.path.span))
                    imported.setdefault(name, binding)
            elif isinstance(item, ast.ImportData):
                for name, binding in self._import_data(display, item).items():
                    if name in data or name in imported:
                        self.diagnostics.append(Diagnostic(
                            Code.DUPLICATE_NAME, f"'{name}' is imported twice", binding.span))
                    data.setdefault(name, binding)
        elaborator = Elaborator(module, imported, data)
        try:
            elaborator.run()
        except RecursionError:
            where = getattr(elaborator.item, "span", None) or ast.Span(display, 1, 1, 1, 2)
            elaborator.diagnostics.append(Diagnostic(
                Code.TOO_DEEP, "expression is nested too deeply (split long sums into "
                "constants)", ast.Span(where.path, where.line, where.column, where.line,
                                       where.column + 1)))
        if incomplete:
            self.diagnostics.extend(d for d in elaborator.diagnostics
                                    if d.code not in (Code.UNKNOWN_NAME, Code.UNKNOWN_COMPONENT))
        else:
            self.diagnostics.extend(elaborator.diagnostics)
        result = _Loaded(module, elaborator.exports, elaborator)
        self.done[resolved] = result
        return result

    def _target(self, importer: Path, literal: ast.String) -> tuple[Path, Path] | None:
        relative = Path(literal.value)
        display = Path(os.path.normpath(importer.parent / relative))
        resolved = (importer.resolve().parent / relative).resolve()
        if display.resolve() != resolved:
            # '..' after a symbolic link: the lexical path names another file
            display = resolved
        if relative.is_absolute() or not self._inside_root(resolved):
            self.diagnostics.append(Diagnostic(
                Code.IMPORT_OUTSIDE_ROOT, f"'{literal.value}' is outside the import root "
                f"{self.root}", literal.span, hint="widen it with --import-root DIR"))
            return None
        return display, resolved

    def _import(self, importer: Path, item: ast.ImportSpec,
                stack: tuple[Path, ...]) -> _Loaded | None:
        found = self._target(importer, item.path)
        if found is None:
            return None
        display, resolved = found
        if resolved in stack:
            chain = " -> ".join(p.name for p in (*stack[stack.index(resolved):], resolved))
            self.diagnostics.append(Diagnostic(Code.IMPORT_CYCLE, f"import cycle: {chain}",
                                               item.path.span))
            return None
        if resolved in self.done:
            return self.done[resolved]
        if len(stack) >= MAX_IMPORT_DEPTH:
            self.diagnostics.append(Diagnostic(Code.TOO_DEEP, f"imports nested deeper than "
                                               f"{MAX_IMPORT_DEPTH} files", item.path.span))
            return None
        try:
            text = _read(resolved)
        except (OSError, UnicodeDecodeError) as error:
            reason = _not_utf8(error) if isinstance(error, UnicodeDecodeError) else \
                (error.strerror or str(error)).lower()
            self.diagnostics.append(Diagnostic(Code.FILE_NOT_FOUND, f"cannot import "
                                               f"'{item.path.value}': {reason}", item.path.span))
            return None
        return self.load_module(display, resolved, text, stack)

    def _import_data(self, importer: Path, item: ast.ImportData) -> dict[str, Binding]:
        found = self._target(importer, item.path)
        bindings: dict[str, Binding] = {}
        if found is None:
            return {n.text: Poison(n.span) for n in item.names}
        display, resolved = found
        if resolved not in self.data:
            self.data[resolved] = read_data_file(resolved, display)
        data = self.data[resolved]
        if isinstance(data, Diagnostic):
            if data.code == Code.FILE_NOT_FOUND:
                data = Diagnostic(Code.FILE_NOT_FOUND, f"cannot import '{item.path.value}': "
                                  f"{data.message.split(': ', 1)[-1]}", item.path.span)
            self.diagnostics.append(data)
            self.data[resolved] = Diagnostic(data.code, data.message, data.span)
            return {n.text: Poison(n.span) for n in item.names}
        for name in item.names:
            if name.text in bindings:
                self.diagnostics.append(Diagnostic(Code.DUPLICATE_NAME, f"'{name.text}' is "
                                                   "imported twice", name.span))
                continue
            value = data_value(data, name.text)
            if isinstance(value, Diagnostic):
                if value.code == Code.UNKNOWN_NAME:
                    value = Diagnostic(value.code, value.message, name.span, value.hint)
                self.diagnostics.append(value)
                bindings[name.text] = Poison(name.span)
            else:
                bindings[name.text] = ConstBinding(E.Const(value.shape, None, value), name.span)
        return bindings
