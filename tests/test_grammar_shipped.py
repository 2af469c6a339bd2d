"""The grammar in grammars/ is the one the installed package parses with."""

from importlib import resources
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_installed_grammar_equals_repository_grammar():
    installed = resources.files("hhv.grammars").joinpath("hhv.lark").read_bytes()
    assert installed == (REPO / "grammars" / "hhv.lark").read_bytes()


def test_parser_uses_the_installed_grammar():
    from hhv.lang.parser import _parser, grammar_text

    assert grammar_text() == (REPO / "grammars" / "hhv.lark").read_text(encoding="utf-8")
    assert _parser().options.parser == "lalr"
