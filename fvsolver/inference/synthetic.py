"""Synthetic profiles for tests, scripts and the shipped examples: noise-free ``(y, s, b,
truth)`` of a dimensional parabolic channel from the asymptotic solution
(:func:`forward_profile`, built from the package's own rheology, scales and asymptotics) or
from the full solver (:func:`full_forward_profile`)."""

from __future__ import annotations

import math

import numpy as np

from fvsolver.inference.full_fit import GRID, surface_in_metres


def parabola_scene(theta_deg: float, flux_kg_s: float, radius_m: float, rheology: dict,
                   grain_diameter_m: float, particle_density_kg_m3: float,
                   volume_fraction: float, gravity_m_s2: float):
    """(rheology, theta, I_char, channel, scales, dimensionless channel) of a dimensional
    parabolic channel b = y^2 / (2 R): the set-up of the synthetic forward models."""
    from fvsolver.model.channel import Parabola
    from fvsolver.model.rheology import make_rheology
    from fvsolver.model.scales import dimensional_scales, nondimensionalise

    rheo = make_rheology(rheology)
    theta = math.radians(theta_deg)
    i_char = rheo.characteristic_inertial_number(theta)
    channel = Parabola(radius_m)
    sc = dimensional_scales(channel, theta, i_char, flux_kg_s, grain_diameter_m,
                            particle_density_kg_m3, volume_fraction, gravity_m_s2)
    return rheo, theta, i_char, channel, sc, nondimensionalise(channel, sc)


def forward_profile(theta_deg: float, flux_kg_s: float, radius_m: float, rheology: dict, *,
                    grain_diameter_m: float = 150e-6, particle_density_kg_m3: float = 2500.0,
                    volume_fraction: float = 0.6, gravity_m_s2: float = 9.81,
                    y: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                          dict]:
    """Noise-free ``(y, s, b, truth)`` in metres from the asymptotic solution of a dimensional
    parabolic channel b = y^2 / (2 R): the package's rheology, scales (3.15)-(3.18) and
    section-4 solution; s = b + H h~(y / W) with h~ the dimensionless depth (dry: s = b).

    ``rheology`` is a ``[rheology]`` table, e.g. ``{"mu1": {...}, "N1": 0.1, "N2": {...}}``;
    ``y`` defaults to -40 mm ... 40 mm every 0.1 mm. ``truth`` holds I0, N1, N2, C, mu1, r, the
    scales, the contact lines and S.
    """
    from fvsolver.asymptotic.solution import solve_asymptotic

    rheo, theta, i_char, channel, sc, nd = parabola_scene(
        theta_deg, flux_kg_s, radius_m, rheology, grain_diameter_m, particle_density_kg_m3,
        volume_fraction, gravity_m_s2)
    asy = solve_asymptotic(nd, rheo, theta, sc.epsilon, i_char)
    if y is None:
        y = np.linspace(-0.04, 0.04, 801)
    y = np.asarray(y, dtype=float)
    b = channel.b(y)
    s = b + sc.H * asy.depth(y / sc.W)
    yl, yr = asy.y_left * sc.W, asy.y_right * sc.W
    if yl <= y[0] or yr >= y[-1]:
        raise ValueError(f"the flow ({yl:.4g} m ... {yr:.4g} m) does not fit in the profile "
                         f"({y[0]:.4g} m ... {y[-1]:.4g} m)")
    truth = {"I": asy.I0, "N1": asy.N1, "N2": asy.N2, "C": asy.C, "mu1": asy.mu,
             "surface_ratio": asy.r, "I_char": i_char, "H_m": sc.H, "W_m": sc.W,
             "epsilon": sc.epsilon, "y_left_m": yl, "y_right_m": yr,
             "max_depth_m": float(sc.H * asy.depth(nd.y_bottom)),
             "S_integral": float(sc.H**2.5 * sc.W * 5 * math.sqrt(asy.C)
                                 / (2 * asy.I0_scaled))}
    return y, s, b, truth


def full_forward_profile(theta_deg: float, flux_kg_s: float, radius_m: float, rheology: dict,
                         *, grain_diameter_m: float = 150e-6,
                         particle_density_kg_m3: float = 2500.0, volume_fraction: float = 0.6,
                         gravity_m_s2: float = 9.81, y: np.ndarray | None = None,
                         grid=GRID, clustering: float | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Noise-free ``(y, s, b, truth)`` in metres made by the full solver (not the asymptotics)
    for a dimensional parabolic channel b = y^2 / (2 R): synthetic data for the correction,
    on the columns the correction solves on (``clustering``: default, the same)."""
    from fvsolver.inference.full_fit import CLUSTERING
    from fvsolver.options import SolverSettings
    from fvsolver.solvers.full import solve_full

    rheo, theta, i_char, channel, sc, nd = parabola_scene(
        theta_deg, flux_kg_s, radius_m, rheology, grain_diameter_m, particle_density_kg_m3,
        volume_fraction, gravity_m_s2)
    sol = solve_full(nd, rheo, theta, sc.epsilon, sc.froude, ny=grid[0], nsigma=grid[1],
                     I_char=i_char, tol=1e-10,
                     settings=SolverSettings(clustering=CLUSTERING if clustering is None
                                             else clustering))
    if y is None:
        y = np.linspace(-0.04, 0.04, 801)
    y = np.asarray(y, dtype=float)
    b = channel.b(y)
    s = surface_in_metres(sol, nd, sc, y, b)
    st = sol.state
    truth = {"N2": float(rheo.N2(sol.asymptotic.I0)), "epsilon": sc.epsilon,
             "froude": sc.froude, "H_m": sc.H, "W_m": sc.W,
             "y_left_m": float(st["yl"] * sc.W), "y_right_m": float(st["yr"] * sc.W)}
    return y, s, b, truth
