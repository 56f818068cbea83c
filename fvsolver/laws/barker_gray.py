"""Barker & Gray (2017): a Jop-like friction rising at large I, regularised below I_N.

For I >= I_N: mu = (mu_s I_0 + mu_2 I + mu_inf I^2) / (I_0 + I); below it the well-posed
branch mu = sqrt(alpha / ln(A / I)), with I_N the lowest root of their well-posedness
function (eq. 3.9) and A chosen so that the two branches meet at I_N. Packed:
``[mu_s, mu_2, I_0, mu_inf, alpha, I_N, A]`` (I_N and A precomputed).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fvsolver.errors import InputError
from fvsolver.laws.base import I_MIN, LawType, bracket_roots
from fvsolver.laws.jop import check_friction
from fvsolver.spec import Spec


@njit(cache=True, error_model="numpy")
def value_kernel(p, inertial):
    if inertial >= p[5]:
        return (p[0] * p[2] + p[1] * inertial + p[3] * inertial * inertial) / (p[2] + inertial)
    if inertial <= 0.0:
        return 0.0
    return math.sqrt(p[4] / math.log(p[6] / inertial))


@njit(cache=True, error_model="numpy")
def derivative_kernel(p, inertial):
    if inertial >= p[5]:
        num = p[0] * p[2] + p[1] * inertial + p[3] * inertial * inertial
        den = p[2] + inertial
        return ((p[1] + 2.0 * p[3] * inertial) * den - num) / (den * den)
    if inertial <= 0.0:
        return 0.0
    ell = math.log(p[6] / inertial)
    return 0.5 * math.sqrt(p[4] / ell) / (inertial * ell)


def upper(q, i):
    return (q["mu_s"] * q["I_0"] + q["mu_2"] * i + q["mu_inf"] * i**2) / (q["I_0"] + i)


def upper_derivative(q, i):
    num = q["mu_s"] * q["I_0"] + q["mu_2"] * i + q["mu_inf"] * i**2
    den = q["I_0"] + i
    return ((q["mu_2"] + 2 * q["mu_inf"] * i) * den - num) / den**2


def well_posedness(q: dict, inertial):
    """Barker & Gray (2017) eq. (3.9): F = 4x^2 - 4x + mu^2 (1 - x/2)^2, x = I mu'/mu.

    Evaluated with the unregularised law (the I >= I_N branch). The law is well-posed where
    F < 0; I_N is the lowest root, where F changes sign from + to -.
    """
    i = np.asarray(inertial, dtype=float)
    mu = upper(q, i)
    x = i * upper_derivative(q, i) / mu
    return 4 * x**2 - 4 * x + mu**2 * (1 - x / 2) ** 2


def constants(q: dict) -> tuple[float, float]:
    """I_N (lowest root of the well-posedness function) and A of the regularised branch."""
    roots = bracket_roots(lambda i: well_posedness(q, i), I_MIN, 10.0)
    falling = [r for r in roots if well_posedness(q, r * 1.001) < 0]
    if not falling:
        raise InputError(
            f"barker-gray parameters {q} give no well-posed range of I "
            "(4x^2 - 4x + mu^2 (1 - x/2)^2 never becomes negative for 1e-9 < I < 10)",
            key="rheology.mu1",
        )
    i_n = falling[0]
    mu_n = float(upper(q, i_n))
    big_a = i_n * math.exp(q["alpha"] * (q["I_0"] + i_n) ** 2 / (mu_n * (q["I_0"] + i_n)) ** 2)
    return i_n, big_a


class BarkerGray(LawType):
    name = "barker-gray"
    parameters = {"mu_s": Spec("float", doc="the friction of the Jop part at I = 0 (> 0)"),
                  "mu_2": Spec("float", doc="> mu_s"),
                  "I_0": Spec("float", doc="> 0"),
                  "mu_inf": Spec("float", doc="the slope at large I (>= 0)"),
                  "alpha": Spec("float", doc="the regularisation constant (> 0)")}
    coefficients = ("mu1",)
    value_kernel = value_kernel
    derivative_kernel = derivative_kernel

    @classmethod
    def value(cls, law, i):
        q = law.params
        i_n, big_a = law.packed[5], law.packed[6]
        up = upper(q, i)
        with np.errstate(divide="ignore", invalid="ignore"):
            lower = np.sqrt(q["alpha"] / np.log(big_a / np.maximum(i, 1e-300)))
        return np.where(i >= i_n, up, np.where(i > 0, lower, 0.0))

    @classmethod
    def derivative(cls, law, i):
        q = law.params
        i_n, big_a = law.packed[5], law.packed[6]
        up = upper_derivative(q, i)
        with np.errstate(divide="ignore", invalid="ignore"):
            ell = np.log(big_a / np.maximum(i, 1e-300))
            lower = 0.5 * np.sqrt(q["alpha"] / ell) / (i * ell)
        return np.where(i >= i_n, up, np.where(i > 0, lower, 0.0))

    @classmethod
    def asymptote(cls, q):
        return (q["mu_inf"], 1.0) if q["mu_inf"] > 0 else (q["mu_2"], 0.0)

    @classmethod
    def check(cls, q):
        why = check_friction(q)
        if why:
            return why
        if not q["mu_inf"] >= 0:
            return f"mu_inf = {q['mu_inf']}: must be >= 0"
        if not q["alpha"] > 0:
            return f"alpha = {q['alpha']}: must be > 0"
        return None

    @classmethod
    def pack(cls, q):
        i_n, big_a = constants(q)
        return np.append(super().pack(q), [i_n, big_a])
