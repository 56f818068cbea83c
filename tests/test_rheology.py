"""Rheology laws, their derivatives, the numba kernels, and the root of (4.13)."""

import math

import numpy as np
import pytest

from fvsolver.errors import InputError, PhysicsError
from fvsolver.kernels import laws as k
from fvsolver.model.rheology import (
    barker_gray_well_posedness,
    make_law,
    make_rheology,
)

from .conftest import GLASS_BEADS

LAWS = {
    "constant": {"law": "constant", "value": 0.3},
    "linear": {"law": "linear", "a": 0.2, "b": 0.5},
    "jop": GLASS_BEADS,
    "barker-gray": {"law": "barker-gray", "mu_s": 0.342, "mu_2": 0.557, "I_0": 0.069,
                    "mu_inf": 0.05, "alpha": 1.9},
    "saturating": {"law": "saturating", "a": -0.02, "b": -0.15, "I_s": 2.0},
}
GRID = np.logspace(-7, 1.5, 301)


@pytest.fixture(scope="module", params=sorted(LAWS))
def law(request):
    return make_law(LAWS[request.param], "mu1")


def test_values_match_the_formulas_by_hand():
    jop = make_law(GLASS_BEADS, "mu1")
    assert jop(0.279) == pytest.approx((0.382 + 0.643) / 2, rel=1e-15)
    assert jop(0.0) == 0.382
    assert make_law(LAWS["linear"], "N2")(2.0) == pytest.approx(1.2, rel=1e-15)
    sat = make_law(LAWS["saturating"], "N2")
    assert sat(2.0) == pytest.approx(-0.02 - 0.15 * 2.0 / 2.0, rel=1e-15)
    assert sat(1e12) == pytest.approx(-0.02 - 0.15 * 2.0, rel=1e-9)  # the plateau a + b I_s
    assert sat(1e-8) == pytest.approx(-0.02 - 0.15e-8, rel=1e-15)  # linear for I << I_s
    bg = make_law(LAWS["barker-gray"], "mu1")
    i = 0.5  # above I_N: the unregularised quadratic-over-linear form
    assert bg(i) == pytest.approx((0.342 * 0.069 + 0.557 * i + 0.05 * i**2) / (0.069 + i))


def test_derivative_matches_central_differences(law):
    i = GRID[(GRID > 1e-5) & (GRID < 20)]
    if law.name == "barker-gray":  # the kink at I_N is not differentiable
        i = i[np.abs(i / law.packed[5] - 1) > 1e-3]
    h = 1e-6 * i
    fd = (law(i + h) - law(i - h)) / (2 * h)
    np.testing.assert_allclose(law.derivative(i), fd, rtol=1e-6, atol=1e-12)


def test_numba_kernels_equal_the_numpy_reference(law):
    vals = np.array([k.law_value(law.code, law.packed, x) for x in GRID])
    ders = np.array([k.law_derivative(law.code, law.packed, x) for x in GRID])
    np.testing.assert_allclose(vals, law(GRID), rtol=1e-14, atol=0)
    np.testing.assert_allclose(ders, law.derivative(GRID), rtol=1e-13, atol=1e-300)
    out = np.empty((3, GRID.size))
    k.law_value_array(law.code, law.packed, np.tile(GRID, (3, 1)), out)
    np.testing.assert_array_equal(out[1], vals)


@pytest.mark.parametrize("name", ["linear", "jop", "barker-gray"])
def test_inverse_round_trip(name):
    law = make_law(LAWS[name], "mu1")
    for i in (1e-3, 0.05, 0.3, 2.0):
        assert law.inverse(law(i)) == pytest.approx(i, rel=1e-10)


def test_jop_inverse_outside_range_is_none():
    jop = make_law(GLASS_BEADS, "mu1")
    assert jop.inverse(0.3) is None and jop.inverse(0.7) is None


def test_barker_gray_constants():
    q = LAWS["barker-gray"]
    bg = make_law(q, "mu1")
    i_n, big_a = bg.packed[5], bg.packed[6]
    # I_N is a root of the well-posedness function, which is negative (well-posed) above it
    assert abs(barker_gray_well_posedness(q, i_n)) < 1e-12
    assert barker_gray_well_posedness(q, i_n * 0.99) > 0 > barker_gray_well_posedness(q, i_n * 1.01)
    # the regularised branch joins the unregularised one continuously at I_N
    lower = math.sqrt(q["alpha"] / math.log(big_a / (i_n * (1 - 1e-12))))
    assert lower == pytest.approx(bg(i_n), rel=1e-9)
    # below I_N it falls below mu_s and keeps falling (to zero, logarithmically) as I -> 0
    low = np.logspace(-12, np.log10(i_n), 50)[:-1]
    assert np.all(np.diff(bg(low)) > 0) and bg(low[0]) < q["mu_s"]


def test_coefficients_A_B_C(reference_rheology):
    rh = reference_rheology
    assert rh.A(1.0) == pytest.approx(1 - (0.2 - 0.1) / 3)
    assert rh.B(1.0) == pytest.approx(1 + (0.1 - 0.2) / 3)
    assert rh.C(1.0) == pytest.approx(1 + 0.2 / 3)
    # normal stress differences of (4.9)-(4.10): sigma_xx - sigma_zz = N1 p, zz - yy = N2 p
    assert rh.C(1.0) - rh.A(1.0) == pytest.approx(0.1)
    assert rh.B(1.0) - rh.C(1.0) == pytest.approx(-0.1)


def test_I0_jop_with_constant_normal_stresses_is_analytic(reference_rheology):
    theta = math.radians(29.0)
    c = 1 + (0.1 + 0.1) / 3
    t = c * math.tan(theta)
    expected = 0.279 * (t - 0.382) / (0.643 - t)
    steady = reference_rheology.steady_inertial_number(theta)
    assert steady.I0 == pytest.approx(expected, rel=1e-12)
    assert steady.other_roots == ()
    # design fact 4: C - 1 = 0.067 moves I0 from I_char = 0.54 to 1.13
    assert reference_rheology.characteristic_inertial_number(theta) == pytest.approx(
        0.279 * (math.tan(theta) - 0.382) / (0.643 - math.tan(theta)), rel=1e-14)
    assert round(steady.I0, 2) == 1.13


def test_two_roots_are_found_and_the_rising_one_is_chosen():
    # C grows like N1 = b I while mu1 saturates: mu1/C rises above tan(theta), then falls
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": {"law": "linear", "a": 0.0, "b": 1.0}})
    theta = math.atan(0.45)
    st = rh.steady_inertial_number(theta)
    assert len(st.roots) == 2
    ratio = lambda i: rh.mu1(i) / rh.C(i)  # noqa: E731
    for r in st.roots:
        assert ratio(r) == pytest.approx(0.45, rel=1e-12)
    assert st.I0 == min(st.roots)
    assert ratio(st.I0 * 1.01) > 0.45  # crossing from below
    assert "2 roots" in st.note


def test_no_root_is_a_clear_error():
    rh = make_rheology({"mu1": GLASS_BEADS})
    with pytest.raises(PhysicsError, match="no steady uniform flow"):
        rh.steady_inertial_number(math.radians(35))  # tan 35 = 0.70 > mu_2
    with pytest.raises(PhysicsError, match="I_char"):
        rh.characteristic_inertial_number(math.radians(35))
    with pytest.raises(PhysicsError, match="I_char"):
        make_rheology({"mu1": {"law": "constant", "value": 0.5}}).characteristic_inertial_number(
            math.radians(25))


def test_5N2_plus_4C_not_positive_is_an_error():
    rh = make_rheology({"mu1": GLASS_BEADS, "N2": -1.2})  # C = 1.4, 5 N2 + 4 C = -0.4
    with pytest.raises(PhysicsError, match="5 N2 \\+ 4 C") as err:
        rh.steady_inertial_number(math.radians(20))
    assert err.value.key == "rheology.N2"


@pytest.mark.parametrize(
    "spec, coefficient, match",
    [
        ({"law": "jopp", "mu_s": 1}, "mu1", "did you mean 'jop'"),
        ({"law": "jop", "mu_s": 0.4, "mu_2": 0.3, "I_0": 0.3}, "mu1", "mu_2"),
        ({"law": "jop", "mu_s": 0.4, "mu_2": 0.6}, "mu1", "needs I_0"),
        ({"law": "jop", "mu_s": 0.4, "mu_2": 0.6, "I_0": 0.3, "mu_3": 1}, "mu1",
         "unknown parameter"),
        ({"law": "barker-gray", "mu_s": 0.4, "mu_2": 0.6, "I_0": 0.3, "mu_inf": 0.05,
          "alpha": -1}, "mu1", "alpha"),
        ({"law": "jop", "mu_s": 0.4, "mu_2": 0.6, "I_0": 0.3}, "N2", "not allowed for N2"),
        ({"value": 0.1}, "N1", "missing 'law'"),
        ({"law": "constant", "value": "x"}, "N1", "finite number"),
        ("jop", "mu1", "not a law table"),
        ({"law": "saturating", "a": 0.0, "b": -0.1, "I_s": 0.0}, "N2", "I_s = 0.0: must be > 0"),
    ],
)
def test_bad_laws_are_rejected_with_the_key(spec, coefficient, match):
    with pytest.raises(InputError, match=match) as err:
        make_law(spec, coefficient)
    assert err.value.key == f"rheology.{coefficient}"
