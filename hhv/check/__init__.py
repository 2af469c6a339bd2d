"""Checking: run every analysis hhv has on the properties of spec files.

The runner (and through it every analysis, with scipy's optimisers and integrators) is
imported when one of its names is first used, so that ``hhv --help`` and the modules
that only need :mod:`hhv.check.verdict` do not pay for it.
"""

from hhv.check.verdict import Report, Result, Verdict

__all__ = ["Report", "Result", "Verdict", "check_file", "check_paths", "collect_spec_files"]

_RUNNER = ("check_file", "check_paths", "collect_spec_files")


def __getattr__(name: str):
    if name in _RUNNER:
        from hhv.check import runner
        return getattr(runner, name)
    raise AttributeError(f"module 'hhv.check' has no attribute {name!r}")
