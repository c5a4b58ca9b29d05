"""Shared fixtures for the bayesmap test suite."""

from __future__ import annotations

import os

# The suite multiplies many tiny matrices.  Multi-threaded OpenBLAS gains nothing there and,
# on a busy two-core machine, its spinning threads turn millisecond SVDs into seconds.  This
# must run before numpy is first imported; a value set by the user wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh generator with the suite's seed in every test, so tests do not depend on order."""
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def sim(tmp_path_factory: pytest.TempPathFactory):
    """Files written by ``bayesmap simulate`` with the small set-up of ``_sim.CLI_SIM``."""
    from _sim import CLI_SIM

    from bayesmap.cli import commands as cli

    d = tmp_path_factory.mktemp("sim")
    assert cli.main(["simulate", "--out", str(d), *CLI_SIM]) == 0
    return d
