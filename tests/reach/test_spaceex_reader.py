"""The benchmark harness's SpaceEx reader, on the shared ARCH models when they are present."""

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT.parent / "shared" / "benchmarks" / "spaceex"
sys.path.insert(0, str(ROOT / "benchmarks"))

pytestmark = pytest.mark.skipif(not MODELS.is_dir(), reason="no SpaceEx models beside the checkout")


def test_reads_the_building_as_ARCH_defines_it():
    import spaceex

    model = spaceex.read(MODELS / "building48" / "BLDF01.xml",
                         MODELS / "building48" / "BLDF01-BDS01.cfg")
    assert len(model.states) == 48 and model.inputs == ["u1"] and model.outputs == ["y1"]
    assert model.horizon == 20.0
    assert model.u_low.tolist() == [0.8] and model.u_high.tolist() == [1.0]
    assert np.array_equal(model.C[0], np.eye(48)[24])            # y1 = x25
    assert model.x_low[0] == 2e-4 and model.x_high[24] == 1e-4
    assert np.max(np.linalg.eigvals(model.A).real) < 0
