"""The restitution that LAMMPS's time stepping actually gives, and the damping coefficient
that makes it the case's (docs/dem.md, "Time step and restitution").

LAMMPS integrates a contact with velocity Verlet (``fix nve/sphere``): half kick, drift,
force from the new positions and the *half-step* velocities, half kick. The spring-dashpot
normal force k delta + gamma delta' with gamma from e by (A 3) (``damping
coeff_restitution``) then dissipates more than the continuous oscillator: the damping force
jumps on at first contact and off at separation, and where the contact starts between two
steps decides by how much. Measured over the contact's starting phase (uniform, as in a
flow), a head-on collision at dt = 0.05 t_R returns e_out = 0.227 for e = 0.24, single
collisions anywhere in [0.204, 0.239]. :func:`discrete_restitution` reproduces LAMMPS's
sequence exactly for a head-on pair (tests hold it to LAMMPS), and :func:`calibrate` finds
the coefficient that LAMMPS must be given so that the phase-mean restitution of the mean
pair is the case's e.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

#: contact-onset phases sampled (uniform in one step)
PHASES = 64


def damping(e: float, k: float, m_eff: float) -> float:
    """(A 3): gamma_n = sqrt(4 m_eff k / (1 + (pi / ln e)^2))."""
    return math.sqrt(4 * m_eff * k / (1 + (math.pi / math.log(e)) ** 2))


def contact_time(e: float, k: float, m_eff: float) -> float:
    """The damped contact's duration, pi / omega_d."""
    return math.pi * math.sqrt(m_eff / k * (1 + (math.log(e) / math.pi) ** 2))


def discrete_restitution(e_coeff: float, dt: float, k: float, m_eff: float,
                         phases: int = PHASES, per_phase: bool = False):
    """Restitution of a head-on collision integrated as LAMMPS does, with ``e_coeff`` the
    value given to ``damping coeff_restitution``; the mean over ``phases`` uniform
    contact-onset phases (or every phase's value with ``per_phase``)."""
    gamma = damping(e_coeff, k, m_eff)
    v0 = 1.0
    phase = (np.arange(phases) + 0.5) / phases
    delta = -v0 * dt * phase  # the gap before the first drift (negative overlap)
    v = np.full(phases, v0)  # approach velocity d(delta)/dt
    f = np.zeros(phases)
    out = np.full(phases, np.nan)
    steps = int(10 * contact_time(e_coeff, k, m_eff) / dt) + 10
    for _ in range(steps):
        v = v + 0.5 * dt * f / m_eff
        delta = delta + dt * v
        f = np.where(delta > 0, -(k * delta + gamma * v), 0.0)
        v = v + 0.5 * dt * f / m_eff
        done = np.isnan(out) & (delta < 0) & (v < 0)
        out[done] = -v[done] / v0
        if not np.isnan(out).any():
            break
    return out if per_phase else float(np.mean(out))


def calibrate(e: float, dt: float, k: float, m_eff: float) -> float:
    """The ``coeff_restitution`` value whose phase-mean discrete restitution is ``e``."""
    if discrete_restitution(min(1.0 - 1e-9, e), dt, k, m_eff) >= e:
        return e  # already there (a small step)

    def gap(c):
        return discrete_restitution(c, dt, k, m_eff) - e

    hi = min(1.0 - 1e-9, e * 1.01)
    while gap(hi) < 0 and hi < 1.0 - 1e-9:
        hi = min(1.0 - 1e-9, hi * 1.1 + 1e-3)
    return brentq(gap, e, hi, xtol=1e-10)


__all__ = ["damping", "contact_time", "discrete_restitution", "calibrate"]
