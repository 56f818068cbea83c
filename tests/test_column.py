"""Flat-bed column: compiled residual vs NumPy reference, exact Bagnold profile, order."""

import math

import numpy as np
import pytest

from fvsolver.kernels import column as kc
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.column import (
    column_residual_reference,
    exact_bagnold,
    solve_column,
)

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)
RHEOLOGIES = {
    "constant-N": {"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1},
    "I-dependent-N": {"mu1": GLASS_BEADS, "N1": {"law": "linear", "a": 0.05, "b": 0.05},
                      "N2": {"law": "linear", "a": -0.02, "b": -0.05}},
    "barker-gray": {"mu1": {"law": "barker-gray", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279,
                            "mu_inf": 0.05, "alpha": 1.9}},
}


def _setup(name):
    rh = make_rheology(RHEOLOGIES[name])
    st = rh.steady_inertial_number(THETA)
    return rh, st, rh.characteristic_inertial_number(THETA)


@pytest.mark.parametrize("name", sorted(RHEOLOGIES))
def test_kernel_residual_equals_numpy_reference(name, rng):
    rh, _, i_char = _setup(name)
    n = 12
    dz = 1.0 / n
    u = np.cumsum(rng.uniform(0.0, 0.3, n))
    p = rng.uniform(0.0, 1.0, n)
    for delta in (0.0, 1e-3):
        res = np.empty(n)
        kc.column_residual(u, dz, p, *rh.kernel_args(), i_char, delta, math.tan(THETA), res)
        ref = column_residual_reference(u, dz, p, rh, i_char, delta, math.tan(THETA))
        np.testing.assert_allclose(res, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_tridiagonal_solver(rng):
    n = 9
    a, c = rng.normal(size=n), rng.normal(size=n)
    b = 4 + rng.uniform(size=n)
    m = np.diag(b) + np.diag(a[1:], -1) + np.diag(c[:-1], 1)
    d = rng.normal(size=n)
    x = np.empty(n)
    kc.solve_tridiagonal(a, b, c, d, x)
    np.testing.assert_allclose(m @ x, d, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("name", sorted(RHEOLOGIES))
def test_bagnold_profile_and_observed_order(name):
    """Max-norm order about 1.5 (u ~ (1-z)^(3/2) at the surface), L2 order about 2."""
    rh, st, i_char = _setup(name)
    c = float(rh.C(st.I0))
    ns = (16, 32, 64, 128)
    e_max, e_l2, its = [], [], []
    for n in ns:
        sol = solve_column(rh, THETA, i_char, n)
        err = sol.u - exact_bagnold(sol.z, st.I0 / i_char, c)
        e_max.append(np.abs(err).max())
        e_l2.append(np.sqrt(np.mean(err**2)))
        its.append(sol.iterations)
        assert sol.residual < 1e-11
    order_max = -np.polyfit(np.log(ns), np.log(e_max), 1)[0]
    order_l2 = -np.polyfit(np.log(ns), np.log(e_l2), 1)[0]
    assert 1.45 < order_max < 1.75, order_max
    assert 1.9 < order_l2 < 2.1, order_l2
    assert e_max[-1] < 1e-4 * np.max(exact_bagnold(1.0, st.I0 / i_char, c))
    assert max(its) <= 3 * min(its) + 6  # Newton: no growth with n


def test_regularisation_effect_is_small_and_measured():
    rh, st, i_char = _setup("constant-N")
    base = solve_column(rh, THETA, i_char, 64, delta=0.0).u
    changes = [np.abs(solve_column(rh, THETA, i_char, 64, delta=d).u - base).max()
               for d in (1e-6, 1e-4, 1e-2)]
    assert changes[0] < 1e-9  # the case default: invisible
    assert changes[0] < changes[1] < changes[2] < 0.05
