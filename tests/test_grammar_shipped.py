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


def test_parser_tables_are_cached_in_a_folder_of_the_user_only(tmp_path, monkeypatch):
    # lark loads its cache with pickle: the file must not be where another user can
    # write it (the shared temporary folder), and a folder that cannot be made means no
    # cache, not an error
    from hhv.lang import parser

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    path = Path(parser._cache_file())
    assert path.parent == tmp_path / "cache" / "hhv"
    assert path.parent.stat().st_mode & 0o777 == 0o700
    parser._parser.cache_clear()
    try:
        parser._parser()
        assert path.is_file()                       # written by the first build
        parser._parser.cache_clear()
        assert parser._parser().options.parser == "lalr"    # loaded from it
        (tmp_path / "file").write_text("")
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))
        assert parser._cache_file() is False
        (tmp_path / "open" / "hhv").mkdir(parents=True)
        (tmp_path / "open" / "hhv").chmod(0o777)
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "open"))
        assert parser._cache_file() is False          # others may write there
        parser._parser.cache_clear()
        assert parser._parser().options.parser == "lalr"
    finally:
        parser._parser.cache_clear()
