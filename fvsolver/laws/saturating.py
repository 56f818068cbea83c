"""The saturating law: value = a + b I / (1 + I/I_s), linear for I << I_s, tending to a + b I_s."""

from __future__ import annotations

from numba import njit

from fvsolver.laws.base import LawType
from fvsolver.spec import Spec


@njit(cache=True, error_model="numpy")
def value_kernel(p, inertial):
    return p[0] + p[1] * inertial / (1.0 + inertial / p[2])


@njit(cache=True, error_model="numpy")
def derivative_kernel(p, inertial):
    q = 1.0 + inertial / p[2]
    return p[1] / (q * q)


class Saturating(LawType):
    name = "saturating"
    parameters = {"a": Spec("float", doc="the value at I = 0"),
                  "b": Spec("float", doc="the slope at I = 0"),
                  "I_s": Spec("float", doc="the saturation inertial number (> 0)")}
    scaled_parameters = ("a", "b")
    value_kernel = value_kernel
    derivative_kernel = derivative_kernel

    @classmethod
    def value(cls, law, i):
        q = law.params
        return q["a"] + q["b"] * i / (1 + i / q["I_s"])

    @classmethod
    def derivative(cls, law, i):
        q = law.params
        return q["b"] / (1 + i / q["I_s"]) ** 2

    @classmethod
    def asymptote(cls, q):
        return q["a"] + q["b"] * q["I_s"], 0.0

    @classmethod
    def check(cls, q):
        if not q["I_s"] > 0:
            return (f"I_s = {q['I_s']}: must be > 0 (the law a + b I/(1 + I/I_s) saturates at "
                    "a + b I_s for I >> I_s)")
        return None

    @classmethod
    def is_constant(cls, q):
        return q["b"] == 0.0
