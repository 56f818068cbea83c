"""The compiled stress kernel against the NumPy matrix reference and hand-derived states."""

import math

import numpy as np
import pytest

from fvsolver.kernels.stress import stress
from fvsolver.model.rheology import make_rheology
from fvsolver.model.stress import COMPONENTS, stress_reference, velocity_gradient

from .conftest import GLASS_BEADS

RHEOLOGIES = {
    "jop-constant": {"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1},
    "barker-gray-linear": {
        "mu1": {"law": "barker-gray", "mu_s": 0.342, "mu_2": 0.557, "I_0": 0.069,
                "mu_inf": 0.05, "alpha": 1.9},
        "N1": {"law": "linear", "a": 0.05, "b": 0.2},
        "N2": {"law": "linear", "a": -0.02, "b": -0.15}},
    "first-order": {"mu1": {"law": "linear", "a": 0.3, "b": 0.4}},
}
I_CHAR = 0.54


def kernel(rh, g, adv, p, eps, delta=0.0):
    """Call the kernel with a (3.27) gradient given by its six entries g."""
    out = np.empty(6)
    args = []
    for law in (rh.mu1, rh.N1, rh.N2):
        args += [law.code, law.packed]
    adv6 = np.array([adv[i, j] for i, j in COMPONENTS])
    inertial = stress(*g, eps, adv6, p, *args, I_CHAR, delta, out)
    return out, inertial


@pytest.mark.parametrize("name", sorted(RHEOLOGIES))
def test_kernel_equals_reference(name, rng):
    rh = make_rheology(RHEOLOGIES[name])
    for _ in range(50):
        g = rng.normal(size=6)
        eps = rng.uniform(0.01, 0.5)
        a = rng.normal(size=(3, 3))
        adv = a + a.T
        p = rng.uniform(0.01, 2.0)
        delta = rng.choice([0.0, 1e-3])
        out, inertial = kernel(rh, g, adv, p, eps, delta)
        ref, ref_i = stress_reference(velocity_gradient(*g, eps), adv, p, rh, I_CHAR, delta)
        assert np.allclose(ref, ref.T, rtol=0, atol=1e-14 * np.abs(ref).max())
        np.testing.assert_allclose(out, [ref[i, j] for i, j in COMPONENTS], rtol=1e-12,
                                   atol=1e-13 * np.abs(ref).max())
        assert inertial == pytest.approx(ref_i, rel=1e-14)


def test_simple_shear_gives_A_B_C():
    rh = make_rheology(RHEOLOGIES["barker-gray-linear"])
    uz, p = 1.3, 0.7
    out, inertial = kernel(rh, [0, uz, 0, 0, 0, 0], np.zeros((3, 3)), p, 0.1)
    assert inertial == pytest.approx(I_CHAR * uz / math.sqrt(p), rel=1e-14)  # (3.33)
    np.testing.assert_allclose(out[:3], -p * np.array([rh.A(inertial), rh.B(inertial),
                                                       rh.C(inertial)]), rtol=1e-13)
    assert out[4] == pytest.approx(p * rh.mu1(inertial), rel=1e-14)
    assert out[3] == 0 and out[5] == 0


@pytest.mark.parametrize("n2", [-0.15, 0.0])
def test_rectilinear_shear_in_closed_form(n2, rng):
    """v = w = 0, u(y, z): derived by hand (docs/numerics.md, design fact 1)."""
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.12, "N2": n2})
    for _ in range(20):
        uy, uz, eps, p = rng.normal(), rng.normal(), rng.uniform(0.05, 0.5), rng.uniform(0.1, 1)
        out, inertial = kernel(rh, [uy, uz, 0, 0, 0, 0], np.zeros((3, 3)), p, eps)
        g2 = (eps * uy) ** 2 + uz**2
        mu1 = rh.mu1(inertial)
        assert out[1] - out[2] == pytest.approx(n2 * p * ((eps * uy) ** 2 - uz**2) / g2,
                                                abs=1e-14)
        assert out[5] == pytest.approx(n2 * p * eps * uy * uz / g2, abs=1e-14)
        assert out[3] == pytest.approx(mu1 * p * eps * uy / math.sqrt(g2), rel=1e-13)
        assert out[4] == pytest.approx(mu1 * p * uz / math.sqrt(g2), rel=1e-13)
        assert out[0] + out[1] + out[2] == pytest.approx(-3 * p, rel=1e-14)
        if n2 == 0:  # N2 = 0: isotropic in the cross-section, the exact rectilinear state
            assert out[1] == pytest.approx(out[2], rel=1e-15) and out[5] == 0


def test_first_order_shear_stress_matches_4_18():
    """sigma_yz = eps (p0/u0_z)(N2 u0_y + mu1 v1_z) + O(eps^2), with v = eps v1."""
    rh = make_rheology(RHEOLOGIES["jop-constant"])
    uy, uz, v1z, p = 0.4, 1.1, 0.3, 0.6
    for eps in (1e-3, 1e-4):
        out, inertial = kernel(rh, [uy, uz, 0.0, eps * v1z, 0, 0], np.zeros((3, 3)), p, eps)
        expected = eps * p / uz * (-0.1 * uy + rh.mu1(inertial) * v1z)
        assert out[5] == pytest.approx(expected, rel=10 * eps)


def test_zero_pressure_is_finite():
    rh = make_rheology(RHEOLOGIES["barker-gray-linear"])
    out, inertial = kernel(rh, [0.1, 1.0, 0, 0, 0, 0], np.zeros((3, 3)), 0.0, 0.1)
    assert np.all(out == 0) and np.isfinite(inertial)


def test_rest_without_regularisation_is_isotropic_not_nan():
    rh = make_rheology(RHEOLOGIES["jop-constant"])
    out, _ = kernel(rh, [0.0] * 6, np.zeros((3, 3)), 0.5, 0.1, delta=0.0)
    np.testing.assert_array_equal(out, [-0.5, -0.5, -0.5, 0, 0, 0])
    ref, _ = stress_reference(np.zeros((3, 3)), np.zeros((3, 3)), 0.5, rh, I_CHAR, 0.0)
    np.testing.assert_array_equal(ref, -0.5 * np.eye(3))
