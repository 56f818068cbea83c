"""The constant law: value = ``value`` for every I."""

from __future__ import annotations

import numpy as np
from numba import njit

from fvsolver.laws.base import LawType
from fvsolver.spec import Spec


@njit(cache=True, error_model="numpy")
def value_kernel(p, inertial):
    return p[0]


@njit(cache=True, error_model="numpy")
def derivative_kernel(p, inertial):
    return 0.0


class Constant(LawType):
    name = "constant"
    parameters = {"value": Spec("float", doc="the value")}
    scaled_parameters = ("value",)
    value_kernel = value_kernel
    derivative_kernel = derivative_kernel

    @classmethod
    def value(cls, law, i):
        return np.full_like(i, law.params["value"])

    @classmethod
    def derivative(cls, law, i):
        return np.zeros_like(i)

    @classmethod
    def inverse(cls, law, value):
        return None

    @classmethod
    def asymptote(cls, q):
        return q["value"], 0.0

    @classmethod
    def is_constant(cls, q):
        return True
