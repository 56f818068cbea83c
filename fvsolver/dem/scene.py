"""The grain-scale scene of a case: the ``[dem]`` settings, the scales in metres, the fill,
and the contact model of the paper's Appendix A (docs/dem.md).

Contact model (Appendix A): spring-dashpot normal force k_n delta + gamma_n delta_dot with

    gamma_n = sqrt(4 m_eff k_n / (1 + (pi / ln e)^2))                       (A 3)

(LAMMPS's ``damping coeff_restitution`` of the ``hooke`` normal model is exactly this, per
pair, with m_eff = m_i m_j / (m_i + m_j), and m_eff = m_i against a frozen base grain),
Coulomb tangential friction with history, k_t = 2/7 k_n, gamma_t = tangential_damping *
gamma_n. The grain mass is the sphere's, rho_p (4/3) pi (d/2)^3 (the paper's (d/2)^2 is a
misprint). The time step is dt = 0.05 t_R with t_R the duration of one damped contact of two
mean grains (m_eff = m(d)/2), the half period of the damped oscillator:

    t_R = pi sqrt(m_eff / k_n (1 + (ln e / pi)^2)).

(A 5) as printed has ln(e/pi)^2 in place of (ln e / pi)^2: with Table 1 it gives 1.0e-5 s,
2.5 times our 4.0e-6 s, and it is what makes the paper's 5e7 dt last 25 s; we keep the
contact duration, so dt resolves each contact in 20 steps.)

At that step LAMMPS's velocity Verlet returns a lower restitution than (A 3) promises (0.227
for 0.24, averaged over where the contact starts between two steps): the coefficient given
to LAMMPS is calibrated (:mod:`fvsolver.dem.contact`) so that the mean pair's restitution is
the case's e; ``restitution_spread`` gives the extreme pairs'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fvsolver.dem.contact import calibrate, contact_time, damping, discrete_restitution
from fvsolver.errors import InputError
from fvsolver.io.schema import SCHEMA

#: the rigid-grain bound k_n / (P d) of Favier de Coulomb et al. (2017)
RIGID_BOUND = 1e4
#: dt / t_R (Appendix A)
DT_FACTOR = 0.05
#: mean of (d_i/d)^3 for d_i uniform in [0.8 d, 1.2 d]
MEAN_CUBE = (1.2**4 - 0.8**4) / (4 * 0.4)
ONLY_DIMENSIONLESS = ("depth_grains", "grain_diameter_m", "particle_density_kg_m3",
                      "volume_fraction")


@dataclass(frozen=True)
class Scene:
    """Everything the input writer needs, in SI units (and the case's scales)."""

    d: float  # m, mean grain diameter
    rho_p: float  # kg/m^3
    phi: float
    g: float
    theta: float
    H: float  # m, depth scale
    W: float  # m, width scale
    U: float  # m/s, velocity scale
    P: float  # Pa, pressure scale phi rho_p g H cos(theta)
    h_max: float  # m, deepest flow (asymptotic surface)
    k_n: float  # N/m
    rigidity: float  # k_n / (P_base d), P_base = phi rho_p g h_max cos(theta)
    restitution: float  # the case's e (the two-grain restitution the run must have)
    restitution_coeff: float  # what LAMMPS is given so that its steps return e (contact.py)
    friction: float
    tangential_damping: float
    t_R: float  # s
    dt: float  # s
    length: float  # m, periodic length downslope
    steps: int
    dump_every: int
    seed: int
    area: float  # m^2, cross-section of the flow (asymptotic)
    n_flow: int  # flowing grains
    asymptotic: object  # the case's section-4 solution (for the fill and the first guess)

    @property
    def mass(self) -> float:
        """Mass of a grain of the mean diameter d."""
        return self.rho_p * math.pi / 6 * self.d**3

    def gamma_n(self, m_eff: float) -> float:
        """(A 3) with the calibrated coefficient (what LAMMPS computes)."""
        return damping(self.restitution_coeff, self.k_n, m_eff)

    def restitution_spread(self) -> dict[str, float]:
        """The phase-mean restitution LAMMPS's steps give for the extreme pairs of the size
        range (0.8 d with 0.8 d, 1.2 d against the frozen base) and the mean pair."""
        m = self.mass
        pairs = {"0.8d-0.8d": 0.5 * 0.8**3 * m, "d-d": 0.5 * m, "d-base": m,
                 "1.2d-base": 1.2**3 * m}
        return {k: discrete_restitution(self.restitution_coeff, self.dt, self.k_n, v)
                for k, v in pairs.items()}

    def rigid_statement(self) -> str:
        p_base = self.k_n / (self.rigidity * self.d)
        return (f"k_n / (P d) = {self.rigidity:.4g} >= {RIGID_BOUND:g} (rigid grains; P = "
                f"phi rho_p g h_max cos(theta) = {p_base:.4g} Pa at the deepest point, "
                f"h_max = {self.h_max / self.d:.3g} d)")


def dem_settings(case) -> dict:
    """The ``[dem]`` values with their defaults filled in; refuses dimensional keys in a
    dimensional case (it has its own d, rho_p, phi and H)."""
    given = {k: v for k, v in vars(case.settings.dem).items() if v is not None}
    if case.dimensional:
        for key in ONLY_DIMENSIONLESS:
            if key in given:
                raise InputError(f"{given[key]!r}: a dimensional case takes this from [flow] "
                                 "(and H from the flux); remove it", key=f"dem.{key}",
                                 file=case.file)
    elif "depth_grains" not in given:
        raise InputError("missing: a dimensionless case needs the depth in grains, H/d, as "
                         "[dem] depth_grains (e.g. 10)", key="dem.depth_grains", file=case.file)
    out = {}
    for key, spec in SCHEMA["dem"].items():
        if key in given:
            out[key] = given[key]
        elif key not in ("depth_grains", "stiffness_N_m"):
            out[key] = spec.default
    return out


def fill_area(asym, area: float | None) -> tuple[float, float]:
    """(dimensionless cross-section of the flow, max depth) of the asymptotic surface, or
    of the fill level whose flow has cross-section ``area`` ([solver] control = "area")."""
    from scipy.integrate import quad
    from scipy.optimize import brentq

    ch = asym.channel

    def section(level):
        yl, yr = ch.contact_lines(level)
        val, _ = quad(lambda y: max(level - float(ch.b(y)), 0.0), yl, yr, limit=200)
        return (1 - asym.r) * val

    level = asym.fill_level
    if area is not None:
        b0 = ch.b_bottom
        hi = b0 + 1.0
        while section(hi) < area and hi - b0 < 1e3:
            hi = b0 + 2 * (hi - b0)
        level = brentq(lambda c: section(c) - area, b0 + 1e-9, hi, xtol=1e-13)
    return section(level), (1 - asym.r) * (level - ch.b_bottom)


def build_scene(case) -> Scene:
    """The scene of ``case`` (refusing soft grains: exit 2)."""
    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.model.scales import velocity_scale

    if not case.channel.bounded:
        raise InputError("the flat bed has no side walls; give a bounded channel",
                         key="channel.shape", file=case.file)
    dem = dem_settings(case)
    theta = case.theta
    if case.dimensional:
        sc = case.scales
        d, rho_p, phi, g = sc.grain_diameter, sc.particle_density, sc.volume_fraction, sc.gravity
        H, W, U = sc.H, sc.W, sc.U
    else:
        d, rho_p, phi = dem["grain_diameter_m"], dem["particle_density_kg_m3"], \
            dem["volume_fraction"]
        g = case.settings.flow.gravity_m_s2 or SCHEMA["flow"]["gravity_m_s2"].default
        H = dem["depth_grains"] * d
        W = H / case.epsilon
        U = velocity_scale(case.I_char, H, d, phi, g, theta)
    asym = solve_asymptotic(case.channel, case.rheology, theta, case.epsilon, case.I_char)
    area = case.settings.solver.area if case.settings.solver.control == "area" else None
    a_scaled, h_scaled = fill_area(asym, area)
    h_max = h_scaled * H
    p_base = phi * rho_p * g * h_max * math.cos(theta)
    if "stiffness_N_m" in dem:
        k_n = dem["stiffness_N_m"]
        rigidity = k_n / (p_base * d)
        if rigidity < RIGID_BOUND:
            raise InputError(
                f"{k_n!r} N/m gives k_n / (P d) = {rigidity:.4g} < {RIGID_BOUND:g} (P = "
                f"{p_base:.4g} Pa at the deepest point): the grains are not rigid; allowed: "
                f"k_n >= {RIGID_BOUND * p_base * d:.4g} N/m", key="dem.stiffness_N_m",
                file=case.file)
    else:
        rigidity = dem["rigidity"]
        k_n = rigidity * p_base * d
    m = rho_p * math.pi / 6 * d**3
    t_r = contact_time(dem["restitution"], k_n, 0.5 * m)
    dt = DT_FACTOR * t_r
    e_coeff = calibrate(dem["restitution"], dt, k_n, 0.5 * m)
    steps = max(1, int(round(dem["duration_s"] / dt)))
    every = max(1, int(round(dem["output_interval_s"] / dt)))
    length = dem["periodic_length"] * d
    area_m = a_scaled * H * W
    n_flow = int(round(phi * area_m * length / (math.pi / 6 * MEAN_CUBE * d**3)))
    if n_flow < 1:
        raise InputError(f"the flow holds {n_flow} grains: deepen it", key="dem.depth_grains",
                         file=case.file)
    return Scene(d=d, rho_p=rho_p, phi=phi, g=g, theta=theta, H=H, W=W, U=U,
                 P=phi * rho_p * g * H * math.cos(theta), h_max=h_max, k_n=k_n,
                 rigidity=rigidity, restitution=dem["restitution"],
                 restitution_coeff=e_coeff, friction=dem["friction"],
                 tangential_damping=dem["tangential_damping"], t_R=t_r, dt=dt,
                 length=length, steps=steps, dump_every=every, seed=dem["seed"],
                 area=area_m, n_flow=n_flow, asymptotic=asym)


def base_grains(scene: Scene, y_walls: tuple[float, float], rng: np.random.Generator):
    """The rough base (Appendix A): a regular array spaced 0.7 d along x and along the arc
    of b(y) over ``y_walls`` (metres), the centres half a mean diameter below the bed along
    its normal, each moved by U(-0.4 d, 0.4 d) in every direction; diameters U(0.8, 1.2) d.
    Returns (x, y, z, diameter) with z = 0 at the bed's lowest point."""
    d, H, W = scene.d, scene.H, scene.W
    ch = scene.asymptotic.channel
    b0 = ch.b_bottom
    ys = np.linspace(y_walls[0], y_walls[1], 4001)
    bs = (np.asarray(ch.b(ys / W)) - b0) * H
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(ys), np.diff(bs)))])
    n_arc = max(2, int(arc[-1] / (0.7 * d)) + 1)
    y0 = np.interp(np.linspace(0.0, arc[-1], n_arc), arc, ys)
    z0 = (np.asarray(ch.b(y0 / W)) - b0) * H
    slope = np.asarray(ch.b_y(y0 / W)) * H / W
    norm = np.hypot(1.0, slope)
    yc, zc = y0 + 0.5 * d * slope / norm, z0 - 0.5 * d / norm  # half a d below, along -n
    nx = max(1, int(round(scene.length / (0.7 * d))))
    xs = (np.arange(nx) + 0.5) * scene.length / nx
    x = np.repeat(xs, yc.size)
    y = np.tile(yc, nx)
    z = np.tile(zc, nx)
    jitter = rng.uniform(-0.4 * d, 0.4 * d, size=(3, x.size))
    x = np.mod(x + jitter[0], scene.length)
    diam = rng.uniform(0.8 * d, 1.2 * d, size=x.size)
    return x, y + jitter[1], z + jitter[2], diam
