"""Parse spec text into the syntax tree of :mod:`hhv.lang.ast`.

The grammar is ``grammars/hhv.lark`` (shipped in the wheel as
``hhv/grammars/hhv.lark``). One lark Transformer builds the tree; no semantic
check happens here. Lark's own exceptions never reach the user: they are
turned into :class:`hhv.errors.Diagnostic` values with code, line and column.
"""

from __future__ import annotations

import functools
import os
from importlib import resources
from pathlib import Path

import lark
from lark import Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from hhv.errors import Code, Diagnostic, SpecError
from hhv.lang import ast

#: Largest spec file accepted, in bytes.
MAX_FILE_BYTES = 2_000_000
#: Deepest nesting of brackets accepted.
MAX_NESTING = 64


def grammar_text() -> str:
    """Return the text of the grammar shipped with the package.

    An installed hhv reads ``hhv/grammars/hhv.lark``; hhv imported from a source
    checkout (``python -m hhv`` in the repository) reads ``grammars/hhv.lark``.
    """
    try:
        shipped = resources.files("hhv.grammars").joinpath("hhv.lark")
    except ModuleNotFoundError:
        shipped = Path(__file__).resolve().parents[2] / "grammars" / "hhv.lark"
    return shipped.read_text(encoding="utf-8")


def _cache_file() -> str | bool:
    """Where lark keeps the parser's LALR tables between processes: a folder of the
    user's own (``$XDG_CACHE_HOME/hhv``, else ``~/.cache/hhv``, mode 0700), never the
    shared temporary folder, since lark loads the file with pickle. False (no cache)
    when that folder cannot be made, or when others may write in it. lark stores the
    hash of the grammar, its options and its version in the file, and builds the
    tables again when they differ."""
    try:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        folder = Path(base) / "hhv"
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        status = folder.stat()
    except (OSError, RuntimeError):      # RuntimeError: no home folder is known
        return False
    if status.st_mode & 0o022 or (hasattr(os, "getuid") and status.st_uid != os.getuid()):
        return False             # a folder that someone else made, or others may write
    return str(folder / "parser.lark")


@functools.lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    return lark.Lark(
        grammar_text(),
        parser="lalr",
        lexer="contextual",
        propagate_positions=True,
        maybe_placeholders=False,
        cache=_cache_file(),
    )


def parse(text: str, path: Path) -> ast.Module:
    """Parse the text of one spec file.

    Raises
    ------
    SpecError
        On text that is too large, nested too deeply, or not in the grammar.
    """
    if len(text.encode("utf-8", errors="replace")) > MAX_FILE_BYTES:
        raise SpecError([Diagnostic(
            Code.TOO_LARGE,
            f"file is larger than {MAX_FILE_BYTES} bytes",
            ast.Span(path, 1, 1, 1, 2),
        )])
    _check_nesting(text, path)
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as error:
        raise SpecError([_syntax_diagnostic(error, text, path)]) from None
    try:
        items = _ToAst(path).transform(tree)
    except lark.exceptions.VisitError as error:
        if isinstance(error.orig_exc, SpecError):
            raise error.orig_exc from None
        if isinstance(error.orig_exc, RecursionError):
            _too_deep("expression is nested too deeply (split long sums into constants)",
                      path, *_deepest_item(tree))
        raise
    except RecursionError:
        _too_deep("expression is nested too deeply (split long sums into constants)",
                  path, *_deepest_item(tree))
    return ast.Module(path=path, items=tuple(items), source=text)


def _deepest_item(tree: lark.Tree) -> tuple[int, int]:
    """The line and column of the declaration whose syntax tree is deepest (where a
    transform ran out of stack), its depth counted without recursion."""
    deepest, where = -1, (1, 1)
    for item in tree.children:
        if not isinstance(item, lark.Tree):
            continue
        depth, stack = 0, [(item, 1)]
        while stack:
            node, level = stack.pop()
            depth = max(depth, level)
            stack.extend((child, level + 1) for child in node.children
                         if isinstance(child, lark.Tree))
        if depth > deepest:
            deepest, where = depth, (item.meta.line, item.meta.column)
    return where


def _check_nesting(text: str, path: Path) -> None:
    """Reject bracket nesting deeper than :data:`MAX_NESTING` before parsing.

    Unary minus and transpose chains nest too; they count as one level each.
    """
    depth = 0
    run = 0  # unary operators in a row, outside comments and strings
    i, n = 0, len(text)

    def where(index: int) -> tuple[int, int]:
        return text.count("\n", 0, index) + 1, index - text.rfind("\n", 0, index)

    while i < n:
        ch = text[i]
        if ch == "/" and text.startswith("//", i):
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        elif ch == "/" and text.startswith("/*", i):
            end = text.find("*/", i + 2)
            i = n if end < 0 else end + 2
            continue
        elif ch == '"':
            end = text.find('"', i + 1)
            i = n if end < 0 else end + 1
            continue
        elif ch in "([{":
            depth += 1
            if depth > MAX_NESTING:
                _too_deep(f"brackets nested deeper than {MAX_NESTING} levels", path, *where(i))
        elif ch in ")]}":
            depth = max(0, depth - 1)
        if ch in "-'":
            run += 1
            if run > MAX_NESTING:
                _too_deep(f"more than {MAX_NESTING} unary operators in a row", path, *where(i))
        elif not ch.isspace():
            run = 0
        i += 1


def _too_deep(message: str, path: Path, line: int, column: int) -> None:
    raise SpecError([Diagnostic(Code.TOO_DEEP, message, ast.Span(path, line, column, line,
                                                                 column + 1))])


_TOKEN_DESCRIPTIONS = {
    "NAME": "a name", "NUMBER": "a number", "INT": "an integer", "STRING": "a string",
    "SEMICOLON": "';'", "LBRACE": "'{'", "RBRACE": "'}'", "LPAR": "'('", "RPAR": "')'",
    "LSQB": "'['", "RSQB": "']'", "COMMA": "','", "EQUAL": "'='", "COLON": "':'",
    "COMP": "a comparison", "STAR": "'*'", "MINUS": "'-'", "PLUS": "'+'",
    "$END": "end of file",
}


def _describe(expected: set[str]) -> str:
    names = sorted({_TOKEN_DESCRIPTIONS.get(t, t.lower().strip("_").replace("_", " ")
                                           if not t.startswith("__") else t)
                    for t in expected if not t.startswith("__ANON")})
    if not names:
        return ""
    if len(names) > 8:
        names = names[:8] + ["..."]
    return "; expected " + ", ".join(names)


def _syntax_diagnostic(error: UnexpectedInput, text: str, path: Path) -> Diagnostic:
    line = getattr(error, "line", None) or 1
    column = getattr(error, "column", None) or 1
    if line < 1:
        line = text.count("\n") + 1
        column = len(text.rsplit("\n", 1)[-1]) + 1
    if isinstance(error, UnexpectedCharacters):
        char = text[error.pos_in_stream] if error.pos_in_stream < len(text) else "?"
        message = f"unexpected character {char!r}"
        code = Code.BAD_CHARACTER
        width = 1
    elif isinstance(error, UnexpectedToken):
        token = error.token
        if token.type == "$END":
            message = "unexpected end of file"
            line = text.count("\n") + 1
            column = len(text.rsplit("\n", 1)[-1]) + 1
            width = 1
        else:
            message = f"unexpected {token.value!r}"
            width = max(1, len(str(token.value)))
        message += _describe(set(error.expected))
        code = Code.SYNTAX
    elif isinstance(error, UnexpectedEOF):
        message = "unexpected end of file" + _describe(set(error.expected))
        line = text.count("\n") + 1
        column = len(text.rsplit("\n", 1)[-1]) + 1
        code, width = Code.SYNTAX, 1
    else:  # pragma: no cover - lark has no other kinds
        message, code, width = "syntax error", Code.SYNTAX, 1
    return Diagnostic(code, message, ast.Span(path, line, column, line, column + width))


def _span(path: Path, meta) -> ast.Span:
    if getattr(meta, "empty", True):
        return ast.Span(path, 1, 1, 1, 2)
    return ast.Span(path, meta.line, meta.column, meta.end_line, meta.end_column)


def _token_span(path: Path, token: Token) -> ast.Span:
    return ast.Span(path, token.line, token.column, token.end_line or token.line,
                    token.end_column or token.column + len(token))


@v_args(meta=True)
class _ToAst(Transformer):
    """Build :mod:`hhv.lang.ast` nodes from lark's parse tree."""

    def __init__(self, path: Path):
        super().__init__(visit_tokens=True)
        self.path = path

    # ---- tokens -----------------------------------------------------------
    def NAME(self, token: Token) -> ast.Name:  # noqa: N802 - lark's naming
        return ast.Name(str(token), _token_span(self.path, token))

    def STAR(self, token: Token) -> None:  # noqa: N802
        return None

    def _s(self, meta) -> ast.Span:
        return _span(self.path, meta)

    # ---- file -------------------------------------------------------------
    def start(self, meta, items):
        return list(items)

    def import_spec(self, meta, children):
        return ast.ImportSpec(self._string(children[0]), self._s(meta))

    def import_data(self, meta, children):
        return ast.ImportData(self._string(children[0]), tuple(children[1]), self._s(meta))

    def name_list(self, meta, names):
        return list(names)

    def const_decl(self, meta, children):
        return ast.ConstDecl(children[0], children[1], self._s(meta))

    def let_decl(self, meta, children):
        return ast.LetDecl(children[0], children[1], self._s(meta))

    def _string(self, token: Token) -> ast.String:
        return ast.String(str(token)[1:-1], _token_span(self.path, token))

    # ---- units and shapes -------------------------------------------------
    def unit(self, meta, children):
        return children[0]

    def unit_factor(self, meta, children):
        power = int(children[1]) if len(children) > 1 else 1
        return ast.UnitFactor(children[0], power)

    def unit_expr(self, meta, children):
        return self._unit(meta, children, start_sign=1)

    def unit_expr_one(self, meta, children):
        if str(children[0]) != "1":
            raise SpecError([Diagnostic(Code.SYNTAX, "a unit may start with '1' only, as in [1/s]",
                                        _token_span(self.path, children[0]))])
        return self._unit(meta, children[2:], start_sign=-1 if str(children[1]) == "/" else 1)

    def _unit(self, meta, children, start_sign):
        factors = []
        sign = start_sign
        for child in children:
            if isinstance(child, Token):
                sign = -1 if str(child) == "/" else 1
            else:
                factors.append(ast.UnitFactor(child.name, child.power * sign))
        text = _unit_text(factors)
        return ast.UnitExpr(tuple(factors), text, self._s(meta))

    def component(self, meta, children):
        return ast.Component(children[0], children[1] if len(children) > 1 else None)

    def components(self, meta, children):
        return ast.Shape(tuple(children), None, None, self._s(meta))

    def sized(self, meta, children):
        return ast.Shape(None, int(children[0]), None, self._s(meta))

    def scalar(self, meta, children):
        return ast.Shape(None, None, children[0] if children else None, self._s(meta))

    # ---- automata ---------------------------------------------------------
    def automaton(self, meta, children):
        return ast.AutomatonDecl(children[0], tuple(children[1:]), self._s(meta))

    def state_decl(self, meta, children):
        return ast.StateDecl(children[0], children[1], self._s(meta))

    def value_set(self, meta, names):
        return tuple(names)

    def input_event(self, meta, children):
        return ast.InputEvent(children[0], children[1], self._s(meta))

    def input_signal(self, meta, children):
        return ast.InputSignal(children[0], children[1], self._s(meta))

    def input_disturbance(self, meta, children):
        return ast.InputDisturbance(children[0], children[1], children[2], self._s(meta))

    def output_event(self, meta, children):
        return ast.OutputEvent(children[0], children[1], self._s(meta))

    def output_mode(self, meta, children):
        return ast.OutputEvent(children[0], None, self._s(meta))

    def output_signal(self, meta, children):
        return ast.OutputSignal(children[0], children[1], None, self._s(meta))

    def output_signal_fixed(self, meta, children):
        return ast.OutputSignal(children[0], children[1], children[2], self._s(meta))

    def mode_decl(self, meta, children):
        return ast.ModeDecl(children[0], tuple(children[1:]), self._s(meta))

    def flow_block(self, meta, children):
        return ast.FlowBlock(tuple(children), self._s(meta))

    def inv_block(self, meta, children):
        return ast.InvBlock(tuple(children), self._s(meta))

    def output_block(self, meta, children):
        return ast.OutputBlock(tuple(children), self._s(meta))

    def flow_eq(self, meta, children):
        return ast.FlowEq(children[0], children[1], self._s(meta))

    def output_eq(self, meta, children):
        return ast.OutputEq(children[0], children[1], self._s(meta))

    def initial_decl(self, meta, children):
        return ast.InitialDecl(children[0], tuple(children[1:]), self._s(meta))

    def init_eq(self, meta, children):
        return ast.InitEq(children[0], children[1], self._s(meta))

    def edge_source(self, meta, children):
        return children[0]

    def trigger(self, meta, children):
        first = children[0]
        return ("trigger", first if isinstance(first, tuple) else (first,))

    def guard(self, meta, children):
        return ("guard", tuple(children))

    def reset(self, meta, children):
        pairs = [ast.ResetEq(children[i], children[i + 1],
                             _join(self.path, children[i].span, _expr_span(children[i + 1])))
                 for i in range(0, len(children), 2)]
        return ("reset", tuple(pairs))

    def edge_decl(self, meta, children):
        source, target, *parts = children
        found = dict(parts)
        return ast.EdgeDecl(source, target, found.get("trigger", ()), found.get("guard", ()),
                            found.get("reset", ()), self._s(meta))

    # ---- constraints ------------------------------------------------------
    def compare(self, meta, children):
        operands = tuple(children[0::2])
        ops = tuple(ast.Name(str(t), _token_span(self.path, t)) for t in children[1::2])
        return ast.Compare(operands, ops, self._s(meta))

    def port_in(self, meta, children):
        return ast.PortIn(children[0], children[1], self._s(meta))

    def member(self, meta, children):
        return ast.Member(children[0], children[1], self._s(meta))

    # ---- systems ----------------------------------------------------------
    def system(self, meta, children):
        name, *components, connections = children
        return ast.SystemDecl(name, tuple(components), tuple(connections), self._s(meta))

    def no_body(self, meta, children):
        return ()

    def body(self, meta, children):
        return tuple(children)

    def connection(self, meta, children):
        return ast.Connection(children[0], children[1], (), self._s(meta))

    def connection_mapped(self, meta, children):
        return ast.Connection(children[0], children[1], tuple(children[2:]), self._s(meta))

    def value_map(self, meta, children):
        return (children[0], children[1])

    # ---- properties -------------------------------------------------------
    def property(self, meta, children):
        name, system, (kind, predicate, within, *extra), *rest = children
        options = rest[0] if rest else ()
        events = tuple(extra[0]) if kind == "entering" else ()
        linearised = kind == "always" and bool(extra)
        loop = extra[0] if extra and kind not in ("entering", "always") else None
        return ast.PropertyDecl(name, system, kind, predicate, within, options, self._s(meta),
                                events, loop, linearised)

    def hinf(self, meta, children):
        ref, disturbance, output, bound, *flag = children
        component, mode = self._mode_ref(ref)
        return ("hinf", None, None, ast.LoopDecl(component, (mode,), (), output, disturbance,
                                                 bound, bool(flag), self._s(meta)))

    def bounded(self, meta, children):
        ref, *rest = children
        given = rest.pop(0) if rest and isinstance(rest[0], list) else []
        predicate, *flag = rest
        component, mode = self._mode_ref(ref)
        return ("bounded", predicate, None, ast.LoopDecl(component, (mode,), tuple(given), None,
                                                         None, None, bool(flag), self._s(meta)))

    def stable_switching(self, meta, children):
        component, modes, *flag = children
        return ("stable_switching", None, None, ast.LoopDecl(
            component, tuple(modes), (), None, None, None, bool(flag), self._s(meta)))

    def given(self, meta, children):
        return [(children[i], children[i + 1]) for i in range(0, len(children), 2)]

    def linearised(self, meta, children):
        return True

    @staticmethod
    def _mode_ref(ref: ast.Ref):
        if len(ref.parts) != 2:
            raise SpecError([Diagnostic(Code.WRONG_KIND, "name the mode as Component.mode",
                                        ref.span)])
        return ref.parts[0], ref.parts[1]

    def ctl(self, meta, children):
        return ("ctl", children[0], None)

    def deadlock_free(self, meta, children):
        return ("deadlock_free", None, None)

    def deadlock_free_except(self, meta, children):
        return ("deadlock_free", children[0], None)

    def entering(self, meta, children):
        return ("entering", children[0], None, children[1])

    def event_names(self, meta, children):
        return tuple(children)

    def c_or(self, meta, children):
        return children[0] if len(children) == 1 else ast.CtlOr(tuple(children), self._s(meta))

    def c_and(self, meta, children):
        return children[0] if len(children) == 1 else ast.CtlAnd(tuple(children), self._s(meta))

    def c_not(self, meta, children):
        return ast.CtlNot(children[0], self._s(meta))

    def c_temporal(self, meta, children):
        return ast.CtlTemporal(str(children[0]), children[1], self._s(meta))

    def c_until(self, meta, children):
        return ast.CtlUntil(str(children[0]), children[1], children[2], self._s(meta))

    def c_atom(self, meta, children):
        return ast.CtlAtom(children[0], self._s(meta))

    def always(self, meta, children):
        return ("always", children[0], None, *children[1:])

    def never(self, meta, children):
        return ("never", children[0], None)

    def eventually_within(self, meta, children):
        return ("eventually", children[0], children[1])

    def options(self, meta, children):
        return tuple(ast.Option(children[i], children[i + 1]) for i in range(0, len(children), 2))

    def p_implies(self, meta, children):
        """``P implies Q`` is ``not P or Q``."""
        if len(children) == 1:
            return children[0]
        premise, conclusion = children
        return ast.POr((ast.PNot(premise, premise.span), conclusion), self._s(meta))

    def p_or(self, meta, children):
        return children[0] if len(children) == 1 else ast.POr(tuple(children), self._s(meta))

    def p_and(self, meta, children):
        return children[0] if len(children) == 1 else ast.PAnd(tuple(children), self._s(meta))

    def p_not(self, meta, children):
        return ast.PNot(children[0], self._s(meta))

    # ---- expressions ------------------------------------------------------
    def number(self, meta, children):
        token = children[0]
        unit = children[1] if len(children) > 1 else None
        return ast.Number(float(token), str(token), unit, self._s(meta))

    def string(self, meta, children):
        return self._string(children[0])

    def ref(self, meta, names):
        return ast.Ref(tuple(names), self._s(meta))

    def call(self, meta, children):
        return ast.Call(children[0], tuple(children[1:]), self._s(meta))

    def matrix_row(self, meta, children):
        return tuple(children)

    def matrix(self, meta, rows):
        return ast.MatrixLiteral(tuple(rows), self._s(meta))

    def _binop(self, op, meta, children):
        return ast.BinOp(op, children[0], children[1], self._s(meta))

    def add(self, meta, children):
        return self._binop("+", meta, children)

    def sub(self, meta, children):
        return self._binop("-", meta, children)

    def mul(self, meta, children):
        return self._binop("*", meta, children)

    def div(self, meta, children):
        return self._binop("/", meta, children)

    def neg(self, meta, children):
        return ast.Neg(children[0], self._s(meta))

    def transpose(self, meta, children):
        return ast.Transpose(children[0], self._s(meta))


def _unit_text(factors) -> str:
    num = [f for f in factors if f.power > 0]
    den = [f for f in factors if f.power < 0]

    def show(f, power):
        return f.name.text if power == 1 else f"{f.name.text}^{power}"

    text = "*".join(show(f, f.power) for f in num) or "1"
    for f in den:
        text += "/" + show(f, -f.power)
    return text


def _expr_span(node) -> ast.Span:
    return node.span


def _join(path: Path, first: ast.Span, last: ast.Span) -> ast.Span:
    return ast.Span(path, first.line, first.column, last.end_line, last.end_column)
