"""Characteristic scales (3.13)-(3.18) and the dimensionless numbers eps and Fr.

From (3.16), U = I_char H^(3/2) sqrt(phi g cos theta) / d, so

    Fr = U / sqrt(g H cos theta) = I_char (H / d) sqrt(phi).

(The expression printed after (3.26), I_char W sqrt(phi eps) / d, is not what (3.16) gives.)

For a dimensional case, H and W solve (3.17)-(3.18):

    H(W) = [b(y_b - W/2) + b(y_b + W/2)] / 2 - b(y_b),    Q = rho U H W,   rho = phi rho_p,

with y_b the lowest point of the section: for a symmetric channel this is H = b(W/2) of
(3.17); for an asymmetric one it is the mean of the two sides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fvsolver.errors import InputError
from fvsolver.model.channel import Channel


@dataclass(frozen=True)
class Scales:
    """Dimensional scales of a dimensional case (SI units)."""

    H: float  # m, depth scale (3.17)
    W: float  # m, width scale (3.18)
    U: float  # m/s, velocity scale (3.16)
    P: float  # Pa, pressure scale rho g H cos(theta) (3.14)
    flux: float  # kg/s
    grain_diameter: float
    particle_density: float
    volume_fraction: float
    gravity: float
    theta: float
    I_char: float

    @property
    def epsilon(self) -> float:
        return self.H / self.W

    @property
    def froude(self) -> float:
        return froude_number(self.I_char, self.H, self.grain_diameter, self.volume_fraction)

    @property
    def bulk_density(self) -> float:
        return self.volume_fraction * self.particle_density


def froude_number(i_char: float, depth: float, grain_diameter: float, volume_fraction: float):
    """Fr = I_char (H/d) sqrt(phi), from (3.16)."""
    return i_char * depth / grain_diameter * math.sqrt(volume_fraction)


def velocity_scale(i_char, depth, grain_diameter, volume_fraction, gravity, theta):
    """U of (3.16)."""
    return (i_char * depth**1.5 / grain_diameter
            * math.sqrt(volume_fraction * gravity * math.cos(theta)))


def depth_of_width(channel: Channel, width: float) -> float:
    """H(W) of (3.17), the mean of the two sides for an asymmetric channel."""
    yb = channel.y_bottom
    return float(
        0.5 * (channel.b(yb - width / 2) + channel.b(yb + width / 2)) - channel.b_bottom
    )


def dimensional_scales(channel: Channel, theta: float, i_char: float, flux: float,
                       grain_diameter: float, particle_density: float, volume_fraction: float,
                       gravity: float = 9.81) -> Scales:
    """Solve (3.17)-(3.18) for W (then H, U) by bracketing: Q(W) increases with W."""
    rho = volume_fraction * particle_density

    def q_of_w(w):
        h = depth_of_width(channel, w)
        u = velocity_scale(i_char, h, grain_diameter, volume_fraction, gravity, theta)
        return rho * u * h * w

    lo, hi = channel.domain
    w_max = 2 * min(channel.y_bottom - lo, hi - channel.y_bottom)
    if math.isinf(w_max):
        w_max = 1e3
    w_lo = 1e-9 * min(1.0, w_max)
    if q_of_w(w_max) < flux:
        raise InputError(
            f"flux_kg_s = {flux:g}: this channel cannot carry it within its described width "
            f"({w_max:g} m would carry {q_of_w(w_max):.4g} kg/s)",
            key="flow.flux_kg_s",
        )
    w = brentq(lambda w: q_of_w(w) - flux, w_lo, w_max, xtol=1e-15, rtol=1e-14)
    h = depth_of_width(channel, w)
    u = velocity_scale(i_char, h, grain_diameter, volume_fraction, gravity, theta)
    return Scales(H=h, W=w, U=u, P=rho * gravity * h * math.cos(theta), flux=flux,
                  grain_diameter=grain_diameter, particle_density=particle_density,
                  volume_fraction=volume_fraction, gravity=gravity, theta=theta,
                  I_char=i_char)


@dataclass
class ScaledChannel(Channel):
    """b~(y~) = (b(W y~) - b_ref) / H: a dimensional channel in the paper's units."""

    base: Channel
    W: float
    H: float
    b_ref: float

    def __post_init__(self):
        self.name = self.base.name
        self.symmetric = self.base.symmetric
        self.bounded = self.base.bounded
        self.y_bottom = self.base.y_bottom / self.W
        lo, hi = self.base.domain
        self.domain = (lo / self.W, hi / self.W)

    def b(self, y):
        return (self.base.b(self.W * np.asarray(y)) - self.b_ref) / self.H

    def b_y(self, y):
        return self.base.b_y(self.W * np.asarray(y)) * self.W / self.H

    def b_yy(self, y):
        return self.base.b_yy(self.W * np.asarray(y)) * self.W**2 / self.H


def nondimensionalise(channel: Channel, scales: Scales) -> ScaledChannel:
    """The channel in units of (W, H), with its lowest point at b = 0 (y is not shifted)."""
    return ScaledChannel(channel, scales.W, scales.H, channel.b_bottom)
