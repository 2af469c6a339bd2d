"""Shared fixtures: the bundled case-study specs."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SPECS = REPO / "specs" / "helicopter"


@pytest.fixture(scope="session")
def specs_dir() -> Path:
    return SPECS


@pytest.fixture(scope="session")
def mission():
    from hhv.lang.loader import load

    return load(SPECS / "mission.hhv")


@pytest.fixture(scope="session")
def formation():
    from hhv.lang.loader import load

    return load(SPECS / "formation.hhv")


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO
