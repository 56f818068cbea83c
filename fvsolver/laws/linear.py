"""The linear law: value = a + b I (unbounded for b != 0)."""

from __future__ import annotations

import numpy as np
from numba import njit

from fvsolver.laws.base import LawType
from fvsolver.spec import Spec


@njit(cache=True, error_model="numpy")
def value_kernel(p, inertial):
    return p[0] + p[1] * inertial


@njit(cache=True, error_model="numpy")
def derivative_kernel(p, inertial):
    return p[1]


class Linear(LawType):
    name = "linear"
    parameters = {"a": Spec("float", doc="the value at I = 0"),
                  "b": Spec("float", doc="the slope d(value)/dI")}
    scaled_parameters = ("a", "b")
    value_kernel = value_kernel
    derivative_kernel = derivative_kernel

    @classmethod
    def value(cls, law, i):
        q = law.params
        return q["a"] + q["b"] * i

    @classmethod
    def derivative(cls, law, i):
        return np.full_like(i, law.params["b"])

    @classmethod
    def inverse(cls, law, value):
        q = law.params
        if q["b"] == 0.0:
            return None
        i = (value - q["a"]) / q["b"]
        return i if i > 0 else None

    @classmethod
    def asymptote(cls, q):
        return (q["b"], 1.0) if q["b"] != 0.0 else (q["a"], 0.0)

    @classmethod
    def is_constant(cls, q):
        return q["b"] == 0.0
