"""The a-priori estimate of where the steady branch in Fr ends (fvsolver/asymptotic/edge.py)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from scipy.optimize import minimize_scalar

from fvsolver.asymptotic import edge
from fvsolver.front.cli import main
from fvsolver.io.case import load_case
from fvsolver.model.rheology import make_rheology

ROOT = Path(__file__).resolve().parents[1]
THETA = math.radians(29.0)


def _linear(x):
    """mu1 = a + b I with mu1(1) = C tan(theta) and slope x at I0 = 1 (N1 = 0.1, N2 = -0.1)."""
    m = (1 + 0.2 / 3) * math.tan(THETA)
    return {"law": "linear", "a": m * (1 - x), "b": m * x}


def _rheology(mu1):
    return make_rheology({"mu1": mu1, "N1": {"law": "constant", "value": 0.1},
                          "N2": {"law": "constant", "value": -0.1}})


def test_growth_reserve_of_a_linear_law_is_a_quarter_of_its_slope_at_twice_I0():
    # mu1 = a + b I with mu1(I0) = C tan(theta), b = C tan(theta) x / I0:
    # max over I of b (I - I0) (I0/I)^2 / C is b I0 / (4 C) = tan(theta) x / 4 at I = 2 I0
    for x in (0.07, 0.2, 0.7):
        g, q = edge.growth_reserve(_rheology(_linear(x)), THETA)
        assert g == pytest.approx(math.tan(THETA) * x / 4, rel=1e-9)
        assert q == pytest.approx(2.0, rel=1e-5)


def test_growth_reserve_of_jop_is_the_maximum_a_bounded_search_finds():
    rh = _rheology({"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279})
    i0 = rh.steady_inertial_number(THETA).I0
    c, m0 = float(rh.C(i0)), float(rh.mu1(i0))
    best = minimize_scalar(lambda q: -(float(rh.mu1(i0 * q)) - m0) / (c * q * q),
                           bounds=(1.0, 50.0), method="bounded", options={"xatol": 1e-12})
    g, q = edge.growth_reserve(rh, THETA)
    assert g == pytest.approx(-best.fun, rel=1e-9)
    assert q == pytest.approx(best.x, rel=1e-4)
    # below the surface-layer reserve sup mu1 / C - tan(theta), since (I0/I)^2 <= 1
    assert 0 < g < 0.643 / c - math.tan(THETA)


def test_sup_of_the_laws():
    assert edge.mu1_sup(_rheology({"law": "jop", "mu_s": 0.382, "mu_2": 0.643,
                                   "I_0": 0.279}).mu1) == 0.643
    assert edge.mu1_sup(_rheology(_linear(0.2)).mu1) == math.inf
    bg = {"law": "barker-gray", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279, "alpha": 1.9}
    assert edge.mu1_sup(_rheology({**bg, "mu_inf": 0.05}).mu1) == math.inf
    assert edge.mu1_sup(_rheology({**bg, "mu_inf": 0.0}).mu1) == pytest.approx(0.643)


def test_no_secondary_flow_no_limit():
    # N2 = 0: the asymptotic solution has no vortices, nothing decelerates u
    case = load_case(ROOT / "cases" / "parabola-29deg", ["rheology.N2=0"])
    limit = edge.predicted_froude_limit(case)
    assert limit.froude == math.inf and limit.demand <= 0
    assert limit.text().startswith("inf")


def test_check_prints_the_estimate_and_it_brackets_the_reference_fold(capsys):
    assert main(["check", str(ROOT / "cases" / "parabola-29deg")]) == 0
    out = capsys.readouterr().out
    m = re.search(r"Fr limit : ([0-9.]+) \(estimate", out)
    assert m, out
    # the grid-converged fold of the reference scene is 3.714 (docs/fold-study.md, by
    # pseudo-arclength continuation on 64x16 ... 256x64 and Richardson); the line says
    # computed folds at eps = 0.09 lie at 0.75-1.4 times the estimate
    assert 0.75 <= 3.714 / float(m.group(1)) <= 1.4
