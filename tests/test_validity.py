"""The validity map's building blocks and one property of the map that can fail.

The scaled problem depends on eps^2 only (parity of the components of D and W with one y
index; derivation in scripts/validity.py), so on a fixed grid a full-solver quantity is
Q_h(eps) = Q_h(0) + a_h eps^2 + O(eps^4): the successive differences over eps, 2 eps, 4 eps
have the ratio 4 (observed order 2), whatever the grid's own error, which cancels in the
differences. An O(eps) term (a broken parity, e.g. a sign error in a y-odd stress component)
would give the ratio 2 (order 1). And the eps -> 0 limit Q_h(0) = Q_h(eps) - (Q_h(2 eps) -
Q_h(eps))/3 differs from section 4 only by a discretisation error, which must shrink when the
grid is refined.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

# the validity map's helpers live with the script that makes the map
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from validity import (  # noqa: E402
    crossing,
    fit_inverse_x,
    fit_power,
    law_for,
    measure,
    overrides_for,
    slope_x,
    strength,
)

from fvsolver.model.rheology import make_law  # noqa: E402

EPS = (0.005, 0.01, 0.02)
#: the steepest law of the map: the eps^4 term is smallest there (its coefficient ~ 1/x)
LAW = ("linear", 0.7)
N2 = -0.1


@pytest.mark.parametrize("family,x", [("jop", 0.07), ("jop", 0.2), ("barker-gray", 0.4),
                                      ("linear", 0.7)])
@pytest.mark.parametrize("n2", [-0.03, -0.3])
def test_tuned_law_has_its_slope(family, x, n2):
    """x = I mu1'/mu1 at the steady I0 by a centred difference of the law (not its analytic
    derivative), and I0 solving mu1/C = tan(theta) with C = 1 + (N1 - N2)/3 by hand."""
    law = make_law(law_for(family, x, n2), "mu1")
    m = (1 + (0.1 - n2) / 3) * math.tan(math.radians(29.0))
    i0 = law.inverse(m)
    assert abs(law(i0) - m) < 1e-12
    h = 1e-6 * i0
    x_fd = i0 * (law(i0 + h) - law(i0 - h)) / (2 * h) / law(i0)
    assert abs(x_fd - x) < 1e-6
    assert abs(slope_x(law, i0) - x) < 1e-9


def test_crossing_and_fits_on_known_data():
    eps = np.array([0.01, 0.02, 0.04, 0.08])
    assert crossing(eps, 3 * eps**2, 3 * 0.03**2) == pytest.approx(0.03, rel=1e-12)
    assert crossing(eps, 3 * eps**2, 1.0) is None
    assert crossing(eps, [1.0, 0.5, -0.5, -1.0], 0.0, log_values=False) == pytest.approx(
        math.sqrt(0.02 * 0.04))
    e, x = np.meshgrid(eps, [0.1, 0.3, 0.7])
    f = fit_power(e.ravel(), x.ravel(), 2.5 * e.ravel() ** 2 * x.ravel() ** -0.8, n_boot=50)
    assert (f.c, f.p, f.q) == pytest.approx((2.5, 2.0, -0.8), rel=1e-9)
    g = fit_inverse_x(e.ravel(), x.ravel(), e.ravel() ** 2 * (1.5 + 0.4 / x.ravel()))
    assert (g.a, g.b) == pytest.approx((1.5, 0.4), rel=1e-6)


def test_strength_is_the_dominant_signed_cell():
    assert strength({"full_psi_over_eps_max_right": 0.02,
                     "full_psi_over_eps_min_right": -1e-6}) == 0.02
    assert strength({"full_psi_over_eps_max_right": 1e-6,
                     "full_psi_over_eps_min_right": -0.004}) == -0.004


def _series(ny, nsigma):
    law = law_for(*LAW, N2)
    return [measure(overrides_for(law, N2, e, ny, nsigma)).row for e in EPS]


@pytest.fixture(scope="module")
def coarse():
    return _series(16, 4)


@pytest.fixture(scope="module")
def fine():
    return _series(32, 8)


@pytest.mark.parametrize("key", ["full_surface_ratio_fit", "full_width"])
def test_full_solution_departs_from_its_limit_like_eps_squared(fine, key):
    q = [r[key] for r in fine]
    order = math.log2((q[2] - q[1]) / (q[1] - q[0]))
    assert abs(order - 2.0) < 0.15, order  # order 1 (an O(eps) term) gives 1


def test_the_eps_to_zero_limit_is_the_asymptotic_solution(coarse, fine):
    """The limit's distance from r of (4.33) is a discretisation error: it shrinks from
    16x4 to 32x8 at least as fast as a first-order error would (factor 1/2)."""
    def limit_error(rows):
        q = [r["full_surface_ratio_fit"] for r in rows]
        return abs((q[0] - (q[1] - q[0]) / 3) / rows[0]["surface_ratio"] - 1)

    e16, e32 = limit_error(coarse), limit_error(fine)
    assert e32 < 0.5 * e16, (e16, e32)
