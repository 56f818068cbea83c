"""Scales (3.13)-(3.18), the Froude number, and dimensional round trips."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.model.channel import Parabola, Polynomial
from fvsolver.model.scales import dimensional_scales, froude_number, nondimensionalise

LAB = dict(flux=0.085, grain_diameter=150e-6, particle_density=2500.0, volume_fraction=0.6,
           gravity=9.81)


def test_parabola_scales_closed_form(reference_rheology):
    theta = math.radians(29.0)
    i_char = reference_rheology.characteristic_inertial_number(theta)
    radius = 0.1
    sc = dimensional_scales(Parabola(radius), theta, i_char, **LAB)
    # b = y^2/(2R): H = W^2/(8R); Q = phi rho_p I H^(5/2) W sqrt(phi g cos)/d
    # => H^3 = Q d / (phi rho_p I sqrt(8 R) sqrt(phi g cos theta))
    phi, g = LAB["volume_fraction"], LAB["gravity"]
    h3 = LAB["flux"] * LAB["grain_diameter"] / (
        phi * LAB["particle_density"] * i_char * math.sqrt(8 * radius)
        * math.sqrt(phi * g * math.cos(theta)))
    assert sc.H == pytest.approx(h3 ** (1 / 3), rel=1e-12)
    assert sc.W == pytest.approx(math.sqrt(8 * radius * sc.H), rel=1e-12)
    assert sc.bulk_density * sc.U * sc.H * sc.W == pytest.approx(LAB["flux"], rel=1e-12)


def test_froude_number_follows_from_the_velocity_scale(reference_rheology):
    theta = math.radians(29.0)
    i_char = reference_rheology.characteristic_inertial_number(theta)
    sc = dimensional_scales(Parabola(0.1), theta, i_char, **LAB)
    direct = sc.U / math.sqrt(sc.gravity * sc.H * math.cos(theta))
    assert sc.froude == pytest.approx(direct, rel=1e-13)
    assert froude_number(i_char, sc.H, sc.grain_diameter, sc.volume_fraction) == sc.froude
    # the expression printed after (3.26) is a different number
    printed = i_char * sc.W * math.sqrt(sc.volume_fraction * sc.epsilon) / sc.grain_diameter
    assert abs(printed / direct - 1) > 0.5


def test_scaled_channel_is_normalised(reference_rheology):
    theta = math.radians(29.0)
    i_char = reference_rheology.characteristic_inertial_number(theta)
    sc = dimensional_scales(Parabola(0.1), theta, i_char, **LAB)
    ch = nondimensionalise(Parabola(0.1), sc)
    np.testing.assert_allclose(ch.b(np.array([-0.5, 0.0, 0.5])), [1.0, 0.0, 1.0], rtol=1e-12,
                               atol=1e-15)
    np.testing.assert_allclose(ch.b_yy(0.3), 8.0, rtol=1e-12)  # b~ = 4 y~^2


@pytest.mark.parametrize("channel", [Parabola(0.1), Polynomial([0.004, 0.02, 3.0, 5.0])])
def test_dimensional_flux_round_trip(reference_rheology, channel):
    """Q from the dimensional Bagnold profile in metres equals the Q the scales were made from."""
    rh = reference_rheology
    theta = math.radians(29.0)
    i_char = rh.characteristic_inertial_number(theta)
    sc = dimensional_scales(channel, theta, i_char, **LAB)
    sol = solve_asymptotic(nondimensionalise(channel, sc), rh, theta, sc.epsilon, i_char)
    i0, c = sol.I0, sol.C
    phi, g, d = sc.volume_fraction, sc.gravity, sc.grain_diameter

    def depth_m(y_m):  # dimensional depth from the dimensionless solution
        return sc.H * float(sol.depth(y_m / sc.W))

    # dimensional Bagnold: int u dz = (2/5) (I0/d) sqrt(phi g cos(theta) / C) h^(5/2)
    q1, _ = quad(lambda y: depth_m(y) ** 2.5, sol.y_left * sc.W, sol.y_right * sc.W,
                 epsabs=0.0, epsrel=1e-12)
    flux = sc.bulk_density * 0.4 * (i0 / d) * math.sqrt(phi * g * math.cos(theta) / c) * q1
    assert flux == pytest.approx(LAB["flux"], rel=1e-9)
    assert sc.epsilon == pytest.approx(sc.H / sc.W)


def test_asymmetric_depth_scale_is_the_mean_of_the_two_sides(reference_rheology):
    """(3.17) for an asymmetric channel: b~(y_b - 1/2) + b~(y_b + 1/2) = 2 in units of H."""
    theta = math.radians(29.0)
    i_char = reference_rheology.characteristic_inertial_number(theta)
    channel = Polynomial([0.004, 0.02, 3.0, 5.0])
    sc = dimensional_scales(channel, theta, i_char, **LAB)
    ch = nondimensionalise(channel, sc)
    left, right = ch.b(ch.y_bottom - 0.5), ch.b(ch.y_bottom + 0.5)
    assert abs(left - right) > 0.05  # really asymmetric
    assert left + right == pytest.approx(2.0, rel=1e-12)
    assert ch.b(ch.y_bottom) == pytest.approx(0.0, abs=1e-14)
