"""Jop, Forterre & Pouliquen (2006): mu = mu_s + (mu_2 - mu_s) I / (I_0 + I), bounded by mu_2."""

from __future__ import annotations

from numba import njit

from fvsolver.laws.base import LawType
from fvsolver.spec import Spec


@njit(cache=True, error_model="numpy")
def value_kernel(p, inertial):
    return p[0] + (p[1] - p[0]) * inertial / (p[2] + inertial)


@njit(cache=True, error_model="numpy")
def derivative_kernel(p, inertial):
    return (p[1] - p[0]) * p[2] / ((p[2] + inertial) * (p[2] + inertial))


def check_friction(q: dict) -> str | None:
    """mu_s > 0, mu_2 > mu_s, I_0 > 0 (Jop and Barker-Gray)."""
    if not q["mu_s"] > 0:
        return f"mu_s = {q['mu_s']}: must be > 0"
    if not q["mu_2"] > q["mu_s"]:
        return f"mu_2 = {q['mu_2']}: must be > mu_s = {q['mu_s']}"
    if not q["I_0"] > 0:
        return f"I_0 = {q['I_0']}: must be > 0"
    return None


class Jop(LawType):
    name = "jop"
    parameters = {"mu_s": Spec("float", doc="the friction at I = 0 (> 0)"),
                  "mu_2": Spec("float", doc="the friction as I -> infinity (> mu_s)"),
                  "I_0": Spec("float", doc="the inertial number of the mid value (> 0)")}
    coefficients = ("mu1",)
    value_kernel = value_kernel
    derivative_kernel = derivative_kernel

    @classmethod
    def value(cls, law, i):
        q = law.params
        return q["mu_s"] + (q["mu_2"] - q["mu_s"]) * i / (q["I_0"] + i)

    @classmethod
    def derivative(cls, law, i):
        q = law.params
        return (q["mu_2"] - q["mu_s"]) * q["I_0"] / (q["I_0"] + i) ** 2

    @classmethod
    def inverse(cls, law, value):
        q = law.params
        if not q["mu_s"] < value < q["mu_2"]:
            return None
        return q["I_0"] * (value - q["mu_s"]) / (q["mu_2"] - value)

    @classmethod
    def asymptote(cls, q):
        return q["mu_2"], 0.0

    @classmethod
    def check(cls, q):
        return check_friction(q)
