"""The ``hhv`` command: parse arguments, call the library, render the result.

No analysis happens here. Exit codes are those of docs/cli.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import traceback
import warnings
from pathlib import Path

import hhv._blas  # noqa: F401  (first: it sets the BLAS threads before numpy loads)
from hhv import __version__
from hhv.check.verdict import EXIT_INTERNAL, EXIT_INVALID
from hhv.errors import SpecError, UsageError, render

EXIT_INTERRUPTED = 130   # 128 + SIGINT, as shells report a command stopped by Ctrl-C

# Each command imports what it needs when it runs (the checker pulls in most of scipy):
# `hhv --help` and a usage error answer at once.


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors exit 2, as argparse does, with our format
        self.print_usage(sys.stderr)
        sys.stderr.write(f"hhv: error: {message}\n")
        raise SystemExit(EXIT_INVALID)


def _jobs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes, at least 1 "
                                         f"(got {text!r})")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hhv", description="Verify hierarchical hybrid control systems.")
    parser.add_argument("--version", action="version", version=f"hhv {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show a traceback on internal errors")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    show = commands.add_parser("show", help="print the typed model of a spec file")
    show.add_argument("file")
    show.add_argument("--format", choices=("text", "json"), default="text")
    show.add_argument("-o", "--output", help="write to this file instead of standard output")
    show.add_argument("--import-root", help="folder imports may not leave "
                      "(default: the folder of FILE)")

    compose = commands.add_parser("compose", help="build the product of a system "
                                  "(Definition 3.2) as Graphviz DOT or JSON")
    compose.add_argument("file")
    compose.add_argument("--system", help="the system to compose (default: the only one, "
                         "or the last one FILE declares)")
    compose.add_argument("--format", choices=("dot", "json"), default="dot")
    compose.add_argument("-o", "--output", help="write to this file instead of standard output")
    compose.add_argument("--import-root", help="folder imports may not leave "
                         "(default: the folder of FILE)")
    compose.add_argument("--explain", action="store_true",
                         help="list every dropped mode and edge with its reason (on standard "
                         "error; in JSON always)")
    compose.add_argument("--no-prune", action="store_true",
                         help="build the full product: every tuple of modes and edges, "
                         "nothing checked")
    compose.add_argument("--keep-transient", action="store_true",
                         help="keep the zero-duration product modes instead of joining the "
                         "edges through them")

    check = commands.add_parser("check", help="check the properties of spec files")
    check.add_argument("paths", nargs="+", metavar="PATH")
    check.add_argument("--format", choices=("text", "json"), default="text")
    check.add_argument("-o", "--output", help="write the report to this file")
    check.add_argument("--import-root", help="folder imports may not leave "
                       "(default: the folder of each file)")
    check.add_argument("--allow-unknown", action="store_true",
                       help="exit 0 rather than 3 when some verdicts are unknown")
    check.add_argument("-j", "--jobs", type=_jobs, default=None, metavar="N",
                       help="check the properties in up to N processes (default: one per "
                       "usable processor; 1: in this process)")
    return parser


def _output_target(output: str) -> Path:
    """The file that ``-o output`` writes (through a symbolic link), checked before any
    work is done: UsageError, naming ``output``, where it cannot be a file."""
    if not output:
        raise UsageError("-o: the output path is empty")
    target = Path(os.path.realpath(output))
    if target.is_dir():
        raise UsageError(f"cannot write {output}: it is a folder")
    if not target.parent.is_dir():
        raise UsageError(f"cannot write {output}: no folder {target.parent}")
    return target


def _write(text: str, output: str | None) -> None:
    """Write to standard output, or atomically to ``output`` (never half a file)."""
    if output is None:
        sys.stdout.write(text)
        return
    target = _output_target(output)
    try:
        handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                             suffix=".tmp")
    except OSError as error:
        raise UsageError(f"cannot write {output}: {error.strerror or error}") from None
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)     # as open() would make it, not mkstemp's 0600
        os.replace(temporary, target)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise UsageError(f"cannot write {output}: {error.strerror or error}") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _print_diagnostics(diagnostics) -> None:
    for diagnostic in diagnostics:
        sys.stderr.write(render(diagnostic) + "\n")
    count = len(diagnostics)
    sys.stderr.write(f"{count} error{'s' if count != 1 else ''}\n")


def _show(args) -> int:
    from hhv.lang.loader import load
    from hhv.report import dumps, model_json, model_text

    model = load(args.file, import_root=args.import_root)
    text = dumps(model_json(model)) if args.format == "json" else model_text(model)
    _write(text, args.output)
    return 0


def _compose(args) -> int:
    from hhv.compose.export import product_dot, product_json
    from hhv.compose.product import compose, full_product
    from hhv.lang.loader import load
    from hhv.report import dumps

    model = load(args.file, import_root=args.import_root)
    system = _pick_system(model, args.system)
    if args.no_prune:
        product = full_product(system)
    else:
        product = compose(system, explain=True, collapse=not args.keep_transient)
    if args.explain:
        for dropped in product.dropped:
            sys.stderr.write(f"dropped {dropped.kind} {dropped.item}: {dropped.reason}\n")
        for note in product.notes:
            sys.stderr.write(f"note: {note}\n")
        for dead_end in product.dead_ends:
            sys.stderr.write(f"dead end: {dead_end}\n")
        sys.stderr.write(f"{len(product.modes)} modes and {len(product.edges)} edges kept; "
                         f"{product.dropped_counts['mode']} modes and "
                         f"{product.dropped_counts['edge']} edges dropped; full product "
                         f"{product.full_size} modes\n")
    text = dumps(product_json(product)) if args.format == "json" else product_dot(product)
    _write(text, args.output)
    return 0


def _pick_system(model, name: str | None):
    own = [s for s in model.systems if s.span.path == model.root] or list(model.systems)
    if name is not None:
        found = next((s for s in model.systems if s.name == name), None)
        if found is None:
            known = ", ".join(s.name for s in model.systems) or "none"
            raise UsageError(f"{model.root}: no system '{name}' (systems: {known})")
        return found
    if not own:
        raise UsageError(f"{model.root}: declares no system to compose")
    return own[-1]


def _check(args) -> int:
    from hhv.check.runner import check_paths, usable_cpus
    from hhv.report import dumps, report_json, report_text

    root = Path(args.import_root) if args.import_root else None
    report = check_paths(args.paths, import_root=root,
                         jobs=usable_cpus() if args.jobs is None else args.jobs)
    for result in report.results:
        if result.diagnostics:
            _print_diagnostics(result.diagnostics)
    text = dumps(report_json(report)) if args.format == "json" else report_text(report)
    _write(text, args.output)
    return report.exit_code(allow_unknown=args.allow_unknown)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if getattr(args, "output", None) is not None:
        try:
            _output_target(args.output)     # before the work, which may take minutes
        except UsageError as error:
            sys.stderr.write(f"hhv: error: {error}\n")
            return EXIT_INVALID
    if not args.debug:
        # numpy's and scipy's overflow warnings name library lines; what they mean reaches
        # the verdict (an unknown that says why), so they are shown with --debug only
        warnings.simplefilter("ignore", RuntimeWarning)
    try:
        if args.command == "show":
            return _show(args)
        if args.command == "compose":
            return _compose(args)
        return _check(args)
    except SpecError as error:
        _print_diagnostics(error.diagnostics)
        return EXIT_INVALID
    except UsageError as error:
        sys.stderr.write(f"hhv: error: {error}\n")
        return EXIT_INVALID
    except OSError as error:
        sys.stderr.write(f"hhv: error: {error}\n")
        return EXIT_INVALID
    except KeyboardInterrupt:
        sys.stderr.write("hhv: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - the last line of defence
        if args.debug:
            traceback.print_exc()
        sys.stderr.write(f"hhv: internal error: {type(error).__name__}: {error}\n"
                         "please report this with the spec that caused it (--debug shows a "
                         "traceback)\n")
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
