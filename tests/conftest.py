"""Shared test set-up (py-pde's practice): strict floating point, Agg, closed figures, rng."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run slow tests")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: needs --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _strict_numpy():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


GLASS_BEADS = {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}


@pytest.fixture
def reference_rheology():
    """The reference scene's rheology: Jop glass beads, N1 = 0.1, N2 = -0.1."""
    from fvsolver.model.rheology import make_rheology

    return make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
