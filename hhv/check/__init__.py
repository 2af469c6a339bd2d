"""Checking: run every analysis hhv has on the properties of spec files."""

from hhv.check.runner import check_file, check_paths, collect_spec_files
from hhv.check.verdict import Report, Result, Verdict

__all__ = ["Report", "Result", "Verdict", "check_file", "check_paths", "collect_spec_files"]
