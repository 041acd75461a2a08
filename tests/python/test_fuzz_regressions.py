"""Inputs the fuzzers once crashed the Python rig readers with (fuzz/regressions-python/):
each must now end in a RigFileError (a ValueError) naming the file."""

import pytest

import blendcore as bc
from conftest import REPO

REGRESSIONS = sorted((REPO / "fuzz" / "regressions-python").iterdir())


def test_there_are_regressions():
    assert len(REGRESSIONS) >= 2


@pytest.mark.parametrize("path", REGRESSIONS, ids=[p.name for p in REGRESSIONS])
def test_regression_is_a_clear_error(path):
    with pytest.raises(bc.RigFileError, match=path.name):
        bc.read_blendshapes(path)
