"""Admissibility of the laws for the full problem (design fact 8) and Barker-Gray's criterion."""

import math
import re

import numpy as np
import pytest

from fvsolver.front.cli import main
from fvsolver.kernels.stress import I_CAP
from fvsolver.model.rheology import make_law, make_rheology
from fvsolver.model.wellposed import (
    analyse,
    first_order_criterion,
    first_order_window,
    ill_posed_flag,
)

from .conftest import GLASS_BEADS


def _jop_linear_n1_roots(a, b, theta):
    """Both roots of mu1(I) = tan(theta) C(I) for Jop mu1 and N1 = a + b I, N2 = 0, by hand.

    (mu_s (I_0 + I) + (mu_2 - mu_s) I) = t (1 + (a + b I)/3)(I_0 + I) is the quadratic
    (t b/3) I^2 + (t (1 + a/3) + t b I_0/3 - mu_2) I + (t (1 + a/3) - mu_s) I_0 = 0.
    """
    t = math.tan(theta)
    ms, m2, i0 = GLASS_BEADS["mu_s"], GLASS_BEADS["mu_2"], GLASS_BEADS["I_0"]
    qa = t * b / 3
    qb = t * (1 + a / 3) + t * b * i0 / 3 - m2
    qc = (t * (1 + a / 3) - ms) * i0
    disc = math.sqrt(qb * qb - 4 * qa * qc)
    return sorted(((-qb - disc) / (2 * qa), (-qb + disc) / (2 * qa)))


@pytest.mark.parametrize("a, b, theta_deg", [(0.1, 0.3, 27.0), (0.05, 0.05, 25.0)])
def test_the_falling_root_is_where_mu1_over_C_drops_below_tan_theta(a, b, theta_deg):
    theta = math.radians(theta_deg)
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": {"law": "linear", "a": a, "b": b}})
    i0 = rh.steady_inertial_number(theta).I0
    lo, hi = _jop_linear_n1_roots(a, b, theta)
    assert i0 == pytest.approx(lo, rel=1e-10)
    an = analyse(rh, theta, i0)
    assert not an.well_posed
    assert an.I_fall == pytest.approx(hi, rel=1e-8)
    assert lo < an.I_peak < hi and an.ratio_peak > 1
    assert an.I_C_zero is None
    msg = an.refusal()
    assert "falls below tan(theta)" in msg and f"{hi:.4g}" in msg and "saturating" in msg


def test_bounded_jop_with_constant_normal_stresses_is_admissible():
    theta = math.radians(29.0)
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
    an = analyse(rh, theta, rh.steady_inertial_number(theta).I0)
    assert an.well_posed and not an.fixes
    c = 1 + (0.1 + 0.1) / 3
    assert an.ratio_cap == pytest.approx(float(rh.mu1(I_CAP)) / (c * math.tan(theta)), rel=1e-12)
    assert an.ratio_min_tail == pytest.approx(an.ratio_cap, rel=1e-12)  # rises to the cap


def test_C_reaching_zero_is_refused():
    theta = math.radians(25.0)
    rh = make_rheology({"mu1": {"law": "linear", "a": 0.3, "b": 1.0},
                        "N2": {"law": "linear", "a": 0.1, "b": 0.5}})
    an = analyse(rh, theta, rh.steady_inertial_number(theta).I0)
    assert an.I_C_zero == pytest.approx((3 - 0.1) / 0.5, rel=1e-10)  # 1 - N2/3 = 0
    assert not an.well_posed and "C(I)" in an.reason()


def test_the_suggested_fixes_are_admissible():
    theta = math.radians(26.0)
    laws = {"mu1": GLASS_BEADS, "N1": 0.1, "N2": {"law": "linear", "a": -0.02, "b": -0.15}}
    rh = make_rheology(laws)
    an = analyse(rh, theta, rh.steady_inertial_number(theta).I0)
    assert not an.well_posed and len(an.fixes) == 2
    i_s = float(re.search(r"I_s = ([0-9.e+-]+) \}", an.fixes[0]).group(1))
    fixed = make_rheology({**laws, "N2": {"law": "saturating", "a": -0.02, "b": -0.15,
                                          "I_s": i_s}})
    fa = analyse(fixed, theta, fixed.steady_inertial_number(theta).I0)
    assert fa.well_posed and fa.ratio_min_tail >= 1.05
    mu_inf = float(re.search(r"mu_inf = ([0-9.e+-]+),", an.fixes[1]).group(1))
    bg = make_rheology({**laws, "mu1": {**GLASS_BEADS, "law": "barker-gray", "mu_inf": mu_inf,
                                        "alpha": 1.9}})
    assert analyse(bg, theta, bg.steady_inertial_number(theta).I0).well_posed


def test_first_order_criterion_limits():
    # a constant friction is ill-posed everywhere (x = 0: F = mu^2 > 0)
    const = make_law({"law": "constant", "value": 0.5}, "mu1")
    assert first_order_window(const) == []
    np.testing.assert_allclose(first_order_criterion(const, [0.1, 1.0]), 0.25, rtol=1e-15)
    # Barker-Gray's regularised branch below I_N is well-posed: F = x (4x - 4 + 2 alpha
    # (1 - x/2)^2) with x = mu^2/(2 alpha) there, negative for alpha = 1.9
    bg = make_law({"law": "barker-gray", **{k: GLASS_BEADS[k] for k in ("mu_s", "mu_2", "I_0")},
                   "mu_inf": 0.05, "alpha": 1.9}, "mu1")
    i_n = bg.packed[5]
    low = np.logspace(-8, math.log10(i_n) - 1e-6, 50)
    x = bg(low) ** 2 / (2 * 1.9)
    np.testing.assert_allclose(first_order_criterion(bg, low),
                               x * (4 * x - 4 + 2 * 1.9 * (1 - x / 2) ** 2), rtol=1e-9)
    assert np.all(first_order_criterion(bg, low) < 0)
    # Jop: well-posed only in an intermediate window (Barker et al. 2015); outside it, flagged
    jop = make_law(GLASS_BEADS, "mu1")
    (lo, hi), = first_order_window(jop)
    assert 1e-3 < lo < 0.1 < 0.5 < hi < 2
    flag = ill_posed_flag(jop, np.array([lo / 2, math.sqrt(lo * hi), 2 * hi, np.inf]))
    np.testing.assert_array_equal(flag, [1, 0, 1, 1])


LAB = """
title = "lab"
[channel]
shape = "parabola"
[flow]
theta_deg = 26.0
epsilon = 0.06
[rheology]
mu1 = { law = "jop", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }
N1 = 0.1
N2 = { law = "linear", a = -0.02, b = -0.15 }
[grid]
ny = 16
nsigma = 4
[output]
figures = false
"""


@pytest.fixture
def lab_case(tmp_path):
    d = tmp_path / "lab"
    d.mkdir()
    (d / "case.toml").write_text(LAB)
    return d


def test_check_and_run_refuse_inadmissible_laws(lab_case, capsys):
    for cmd in ("check", "run", "compare"):
        assert main([cmd, str(lab_case), "--quiet"][: 2 if cmd == "check" else 3]) == 2
        err = capsys.readouterr().err
        assert str(lab_case / "case.toml") in err and "rheology" in err
        assert "falls below tan(theta)" in err and "saturating" in err
    assert not (lab_case / "output" / "solution.nc").exists()
    assert not (lab_case / "output" / "asymptotic.nc").exists()  # refused before any output


def test_the_asymptotic_method_runs_inadmissible_laws_with_a_warning(lab_case, capsys):
    assert main(["asymptotic", str(lab_case), "--quiet"]) == 0
    assert "the full solver refuses these laws" in (lab_case / "output" / "log.txt").read_text()
    assert main(["check", str(lab_case), "--set", "solver.method=\"asymptotic\""]) == 0
    assert "NOT admissible" in capsys.readouterr().out


def test_admissibility_warn_runs_the_full_solver_anyway(lab_case, capsys):
    assert main(["check", str(lab_case), "--set", "solver.admissibility=\"warn\""]) == 0
    assert main(["run", str(lab_case), "--quiet", "--set", "solver.admissibility=\"warn\""]) == 0
    log = (lab_case / "output" / "log.txt").read_text()
    assert "admissibility = \"warn\"" in log and "falls below tan(theta)" in log


def test_the_flat_bed_is_exempt(tmp_path):
    d = tmp_path / "flat"
    d.mkdir()
    (d / "case.toml").write_text(LAB.replace('"parabola"', '"flat"').replace("ny = 16", "ny = 1"))
    assert main(["check", str(d)]) == 0  # u_y = 0: I stays at I0 up to the surface


def test_regularisation_out_of_range_is_refused(lab_case, capsys):
    assert main(["check", str(lab_case), "--set", "solver.regularisation=1.0"]) == 2
    assert "solver.regularisation" in capsys.readouterr().err


@pytest.mark.parametrize("b", [-1e-3, -1e-5, -1e-7])
def test_jop_with_n2_linear_in_i_is_refused_for_every_negative_slope(b):
    """mu1/C -> 0 as I -> infinity (Jop bounded, C ~ -b I/3): no steady state, however small
    |b|, even where mu1/C falls below tan(theta) only beyond the kernel's cap I = 1e4."""
    theta = math.radians(29.0)
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": {"law": "linear", "a": -0.1,
                                                                "b": b}})
    i0 = rh.steady_inertial_number(theta).I0
    an = analyse(rh, theta, i0)
    # C = 1 + (N1 - N2)/3 = 1 + (0.2 - b I)/3: the quadratic of _jop_linear_n1_roots with
    # a = 0.2 and slope -b, its roots in the cancellation-free form (qa is tiny)
    t, ms, m2, i_0 = math.tan(theta), GLASS_BEADS["mu_s"], GLASS_BEADS["mu_2"], GLASS_BEADS["I_0"]
    qa, qb = -t * b / 3, t * (1 + 0.2 / 3) - t * b * i_0 / 3 - m2
    qc = (t * (1 + 0.2 / 3) - ms) * i_0
    q = -0.5 * (qb - math.sqrt(qb * qb - 4 * qa * qc))  # qb < 0
    lo, hi = sorted((qc / q, q / qa))
    assert i0 == pytest.approx(lo, rel=1e-10)
    assert not an.well_posed and an.ratio_limit == 0.0
    assert an.I_fall == pytest.approx(hi, rel=1e-8)
    assert an.beyond_cap == (hi > I_CAP)
    assert "falls below tan(theta)" in an.refusal()


def test_a_bounded_limit_above_tan_theta_is_admissible_and_below_it_refused():
    """Barker-Gray mu1 ~ mu_inf I against C ~ (b1 - b2) I/3: mu1/C -> 3 mu_inf/(b1 - b2)."""
    theta = math.radians(27.0)
    laws = {"mu1": {"law": "barker-gray", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279,
                    "mu_inf": 0.05, "alpha": 1.9},
            "N1": {"law": "linear", "a": 0.05, "b": 0.1},
            "N2": {"law": "linear", "a": -0.02, "b": -0.15}}
    rh = make_rheology(laws)
    an = analyse(rh, theta, rh.steady_inertial_number(theta).I0)
    assert an.ratio_limit == pytest.approx(3 * 0.05 / 0.25 / math.tan(theta), rel=1e-12)
    assert an.well_posed  # 0.6 > tan(27 deg) = 0.5095
    laws["N2"] = {"law": "linear", "a": -0.02, "b": -0.25}  # limit 3 * 0.05 / 0.35 = 0.43
    rh = make_rheology(laws)
    an = analyse(rh, theta, rh.steady_inertial_number(theta).I0)
    assert an.ratio_limit < 1 and not an.well_posed


def test_check_refuses_the_issue_21_case(capsys):
    code = main(["check", "cases/parabola-29deg", "--set",
                 'rheology.N2={law="linear",a=-0.1,b=-1e-5}'])
    err = capsys.readouterr()
    assert code == 2, err
    assert "beyond the kernel's cap I = 10000" in err.out + err.err
