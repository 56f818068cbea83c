"""Slopes just above the flow threshold: static zones and the regularisation ladder."""

import math

import numpy as np
import pytest

from fvsolver.model.channel import Parabola
from fvsolver.model.rheology import make_rheology
from fvsolver.model.wellposed import static_zones_expected, threshold_margin
from fvsolver.solvers.full import solve_full
from fvsolver.solvers.full.driver import regularisation_ladder

from .conftest import GLASS_BEADS

BG = {**GLASS_BEADS, "law": "barker-gray", "mu_inf": 0.05, "alpha": 1.9}


def test_the_ladder_goes_down_by_decades_to_the_case_value():
    assert regularisation_ladder(1e-6) == pytest.approx([1e-3, 1e-4, 1e-5, 1e-6])
    assert regularisation_ladder(1e-3) == [1e-3]
    assert regularisation_ladder(3e-5) == pytest.approx([1e-3, 1e-4, 3e-5])
    assert regularisation_ladder(0.0)[-2:] == pytest.approx([1e-9, 0.0])


def test_static_zones_are_expected_just_above_the_threshold_of_a_yield_law():
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
    # mu1(0)/C(0) = 0.382/1.0667 = 0.3581: tan(20 deg) = 0.3640 is 1.6 % above it
    assert threshold_margin(rh, math.radians(20)) == pytest.approx(
        1 - 0.382 / ((1 + 0.2 / 3) * math.tan(math.radians(20))), rel=1e-12)
    assert static_zones_expected(rh, math.radians(20))
    assert not static_zones_expected(rh, math.radians(29))
    bg = make_rheology({"mu1": BG, "N1": 0.1, "N2": -0.1})  # mu1(0) = 0: creeps, no yield
    assert threshold_margin(bg, math.radians(20)) is None


@pytest.fixture(scope="module")
def threshold_scene():
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
    theta = math.radians(20.0)
    i_char = rh.steady_inertial_number(theta).I0
    kw = dict(ny=32, nsigma=8, I_char=i_char, max_iter=400, delta=1e-6)
    ladder = solve_full(Parabola(), rh, theta, 0.09, **kw, ladder=True)
    direct = solve_full(Parabola(), rh, theta, 0.09, **kw, ladder=False)
    return rh, i_char, ladder, direct


def test_the_ladder_reaches_the_same_steady_state_as_a_direct_solve(threshold_scene):
    _, _, ladder, direct = threshold_scene
    assert ladder.counts["regularisation_ladder"] == pytest.approx([1e-3, 1e-4, 1e-5, 1e-6])
    assert ladder.problem.delta == 1e-6 and ladder.residual <= 1e-8
    scale = np.max(np.abs(direct.x))
    assert np.max(np.abs(ladder.x - direct.x)) < 1e-6 * scale


def test_the_grains_stop_at_the_base_of_the_deep_centre(threshold_scene):
    """Lateral shear carries part of the deep centre's weight to the shallow sides, so the
    basal stress ratio there falls below the yield ratio mu_s/C: a flowing layer rides on
    a static core (docs/numerics.md section 13), while the shallow sides flow fast."""
    _, i0, ladder, _ = threshold_scene
    _, f = ladder.fields()
    inertial = f["inertial_number"]
    static = inertial < 1e-2 * i0  # I set by the regularisation, not by the flow
    assert 0.05 < static.mean() < 0.5
    ny = inertial.shape[1]
    centre = slice(ny // 4, ny - ny // 4)
    outer = np.r_[0:ny // 8, ny - ny // 8:ny]
    assert static[:2, centre].mean() > 0.5  # the base of the centre is static
    assert not static[:, outer].any() and not static[-2:].any()  # sides and surface flow
    assert np.max(f["u"][static]) < 1e-2 * np.max(f["u"])  # a regularised creep
