"""Shared fixtures: the bundled case-study specs."""

import os
from pathlib import Path

if os.environ.get("PYTEST_XDIST_WORKER"):
    # one BLAS thread per test worker (`pytest -n auto` runs one worker per core)
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(variable, "1")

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
