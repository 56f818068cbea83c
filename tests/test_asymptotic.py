"""The section-4 solution satisfies the equations it came from, checked independently.

Every identity is evaluated with numerical derivatives (4th-order central differences) and
adaptive quadrature, not with the formulas under test; tolerances are the stated accuracy
of those (relative to the field's size).
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.model.channel import Cosine, Parabola, Polynomial, Power, Table
from fvsolver.model.rheology import make_rheology

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)
BG = {"law": "barker-gray", "mu_s": 0.342, "mu_2": 0.557, "I_0": 0.069, "mu_inf": 0.05,
      "alpha": 1.9}


def _table_channel():
    y = np.linspace(-0.9, 0.9, 361)
    return Table(y, 0.2 + 3 * y**2 + 4 * y**4, smoothing=1e-14)


SCENES = {
    "parabola": (Parabola, {"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1}, 29.0),
    "polynomial-asymmetric": (lambda: Polynomial([0.3, 0.5, 4.0, 1.0]),
                              {"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1}, 29.0),
    "cosine-barker-gray-I-dependent": (
        lambda: Cosine(2.0),
        {"mu1": BG, "N1": {"law": "linear", "a": 0.05, "b": 0.2},
         "N2": {"law": "linear", "a": -0.02, "b": -0.15}}, 22.0),
    "power-positive-N2": (lambda: Power(3.0), {"mu1": GLASS_BEADS, "N2": 0.15}, 27.0),
    "table": (_table_channel, {"mu1": GLASS_BEADS, "N1": 0.05, "N2": -0.2}, 28.0),
}
TOL = {"table": 1e-6}  # cubic-spline base: C2 only, so finite differences lose accuracy


@pytest.fixture(scope="module", params=sorted(SCENES))
def scene(request):
    make_channel, rheo, theta_deg = SCENES[request.param]
    sol = solve_asymptotic(make_channel(), make_rheology(rheo), math.radians(theta_deg), 0.09)
    rng = np.random.default_rng(7)
    w = sol.width
    ys = rng.uniform(sol.y_left + 0.08 * w, sol.y_right - 0.08 * w, 12)
    sig = rng.uniform(0.05, 0.95, 12)
    b, s = sol.channel.b(ys), sol.s(ys)
    zs = b + sig * (s - b)
    return request.param, sol, ys, zs


def _dy(f, y, z, h=1e-4):
    return (-f(y + 2 * h, z) + 8 * f(y + h, z) - 8 * f(y - h, z) + f(y - 2 * h, z)) / (12 * h)


def _dz(f, y, z, h=1e-4):
    return (-f(y, z + 2 * h) + 8 * f(y, z + h) - 8 * f(y, z - h) + f(y, z - 2 * h)) / (12 * h)


def _tol(name):
    return TOL.get(name, 1e-8)


def test_continuity_w2_equals_minus_integral_of_dv1_dy(scene):
    name, sol, ys, zs = scene
    scale = np.max(np.abs(sol.w2(ys, zs)))
    for y, z in zip(ys, zs):
        b = float(sol.channel.b(y))
        integral, _ = quad(lambda zz, y=y: float(_dy(sol.v1, y, zz)), b, z, epsabs=0,
                           epsrel=1e-11)
        assert float(sol.w2(y, z)) == pytest.approx(-integral, abs=_tol(name) * scale)


def test_printed_w2_equals_minus_dpsi_dy(scene):
    name, sol, ys, zs = scene
    scale = np.max(np.abs(sol.w2(ys, zs)))
    np.testing.assert_allclose(sol.w2(ys, zs), sol.w2_from_psi(ys, zs), rtol=0,
                               atol=1e-12 * scale)
    np.testing.assert_allclose(sol.w2(ys, zs), -_dy(sol.psi, ys, zs), rtol=0,
                               atol=_tol(name) * scale)
    np.testing.assert_allclose(sol.v1(ys, zs), _dz(sol.psi, ys, zs), rtol=0,
                               atol=1e-8 * np.max(np.abs(sol.v1(ys, zs))))


def test_zero_cross_stream_flux(scene):
    name, sol, ys, _ = scene
    for y in ys:
        b, s = float(sol.channel.b(y)), float(sol.s(y))
        size, _ = quad(lambda z, y=y: abs(float(sol.v1(y, z))), b, s, epsabs=0, epsrel=1e-12)
        flux, _ = quad(lambda z, y=y: float(sol.v1(y, z)), b, s, epsabs=1e-13 * size, epsrel=0)
        assert abs(flux) < 1e-10 * size
        assert abs(float(sol.cross_stream_flux(y))) < 1e-12 * size


def test_boundary_conditions(scene):
    name, sol, ys, _ = scene
    b, s = sol.channel.b(ys), sol.s(ys)
    w_scale = np.max(np.abs(sol.w2(ys, (b + s) / 2)))
    # kinematic condition (4.29) at the surface
    np.testing.assert_allclose(sol.w2(ys, s), sol.v1(ys, s) * sol.s_y(ys), rtol=0,
                               atol=1e-12 * w_scale)
    # no slip on the base, zero pressure at the surface
    np.testing.assert_allclose(sol.u0(ys, b), 0, atol=1e-14)
    np.testing.assert_allclose(sol.v1(ys, b), 0, atol=1e-14)
    np.testing.assert_allclose(sol.w2(ys, b), 0, atol=1e-12 * w_scale)
    np.testing.assert_allclose(sol.p0(ys, s), 0, atol=1e-15)
    np.testing.assert_allclose(sol.psi(ys, b), 0, atol=1e-15)
    np.testing.assert_allclose(sol.psi(ys, s), 0, atol=1e-12)


def test_contact_lines_at_one_base_height(scene):
    _, sol, _, _ = scene
    ends = np.array([sol.y_left, sol.y_right])
    np.testing.assert_allclose(sol.channel.b(ends), sol.fill_level, rtol=1e-13)
    np.testing.assert_allclose(sol.s(ends), sol.channel.b(ends), rtol=1e-13)
    assert sol.width == pytest.approx(sol.y_right - sol.y_left)


def test_flux_is_one_by_double_quadrature(scene):
    _, sol, _, _ = scene

    def column(y):
        b, s = float(sol.channel.b(y)), float(sol.s(y))
        return quad(lambda z: float(sol.u0(y, z)), b, s, epsabs=0, epsrel=1e-12)[0]

    flux, _ = quad(column, sol.y_left, sol.y_right, epsabs=0, epsrel=1e-10, limit=200)
    assert flux == pytest.approx(1.0, rel=1e-9)
    assert sol.flux == pytest.approx(1.0, rel=1e-12)


def test_leading_order_momentum(scene):
    """(4.12) -C p0_z = 1 and (4.14) u0_z = I~0 sqrt(p0), by differences."""
    name, sol, ys, zs = scene
    np.testing.assert_allclose(-sol.C * _dz(sol.p0, ys, zs), 1.0, rtol=1e-9)
    np.testing.assert_allclose(_dz(sol.u0, ys, zs), sol.I0_scaled * np.sqrt(sol.p0(ys, zs)),
                               rtol=1e-7)
    # (4.13): mu1(I0) / C(I0) = tan(theta)
    assert sol.mu / sol.C == pytest.approx(math.tan(sol.theta), rel=1e-13)


def test_cross_stream_momentum(scene):
    """(4.21) integrated: mu1 v1_z = (B/C) s_y (z - s) u0_z / p0 - N2 u0_y, by differences.

    Catches a B/C slip in (4.25): the B of (4.21) and the C of (4.25) are linked by
    N2 - B = -C.
    """
    name, sol, ys, zs = scene
    lhs = sol.mu * _dz(sol.v1, ys, zs)
    rhs = (sol.B / sol.C * sol.s_y(ys) * (zs - sol.s(ys)) * _dz(sol.u0, ys, zs) / sol.p0(ys, zs)
           - sol.N2 * _dy(sol.u0, ys, zs))
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=_tol(name) * 1e2 * np.max(np.abs(lhs)))


def _parabola(n1, n2):
    return solve_asymptotic(Parabola(), make_rheology({"mu1": GLASS_BEADS, "N1": n1, "N2": n2}),
                            THETA, 0.09)


def test_parabola_closure_in_closed_form():
    sol = _parabola(0.1, -0.1)
    c = 1 + 0.2 / 3
    r = -0.5 / (-0.5 + 4 * c)
    t = c * math.tan(THETA)
    i0 = 0.279 * (t - 0.382) / (0.643 - t)
    i_char = 0.279 * (math.tan(THETA) - 0.382) / (0.643 - math.tan(THETA))
    fill = (16 * math.sqrt(c) / (math.pi * (i0 / i_char) * (1 - r) ** 2.5)) ** (1 / 3)
    assert sol.C == pytest.approx(c, rel=1e-14)
    assert sol.r == pytest.approx(r, rel=1e-14)
    assert sol.I0 == pytest.approx(i0, rel=1e-12)
    assert sol.fill_level == pytest.approx(fill, rel=1e-11)
    assert sol.y_right == pytest.approx(math.sqrt(fill) / 2, rel=1e-11)
    assert sol.y_left == pytest.approx(-math.sqrt(fill) / 2, rel=1e-11)
    assert sol.width == pytest.approx(math.sqrt(fill), rel=1e-11)


def test_negative_N2_raises_the_centre_and_downwells_there():
    sol = _parabola(0.1, -0.1)
    assert sol.r < 0
    assert sol.s(0.0) > sol.s(0.4 * sol.y_right) > sol.s(sol.y_right)  # surface bulges up
    mid = 0.5 * (sol.channel.b(0.0) + sol.s(0.0))
    assert sol.w2(0.0, mid) < 0  # downwelling at the centre
    assert sol.w2(0.8 * sol.y_right, 0.5 * (sol.channel.b(0.8 * sol.y_right)
                                            + sol.s(0.8 * sol.y_right))) > 0  # up on the sides
    y, z = -0.25, 0.5 * (sol.channel.b(-0.25) + sol.s(-0.25))
    assert sol.psi(y, z) < 0 < sol.psi(-y, z)  # left cell clockwise, right anticlockwise
    assert sol.v1(-0.25, sol.s(-0.25) - 1e-3) > 0  # surface flow towards the centre


def test_positive_N2_reverses_everything():
    pos, neg = _parabola(0.0, 0.1), _parabola(0.0, -0.1)
    assert pos.r > 0 and pos.s(0.0) < pos.s(0.4 * pos.y_right)
    mid = 0.5 * (pos.channel.b(0.0) + pos.s(0.0))
    assert pos.w2(0.0, mid) > 0
    assert np.sign(pos.psi(-0.25, 0.8)) == -np.sign(neg.psi(-0.25, 0.8))


def test_no_second_normal_stress_gives_no_secondary_flow():
    sol = _parabola(0.3, 0.0)
    ys = np.linspace(-0.4, 0.4, 9)
    zs = 0.5 * (sol.channel.b(ys) + sol.s(ys))
    assert sol.r == 0
    np.testing.assert_array_equal(sol.s_y(ys), 0)
    np.testing.assert_array_equal(sol.v1(ys, zs), 0)
    np.testing.assert_allclose(sol.w2(ys, zs), 0, atol=1e-15)


def test_fields_on_the_grid_are_scaled_by_epsilon():
    sol = _parabola(0.1, -0.1)
    g, f = sol.fields(16, 6)
    assert f["v"].shape == (6, 16)
    np.testing.assert_array_equal(f["v"], 0.09 * f["v1"])
    np.testing.assert_array_equal(f["w"], 0.09**2 * f["w2"])
    assert np.all(g.z[0] > g.b) and np.all(g.z[-1] < g.s)
    np.testing.assert_allclose(f["inertial_number"], sol.I0)
