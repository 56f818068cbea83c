"""Rheology laws as numba kernels: one scalar function per quantity, dispatched on a law code.

A law is a pair ``(code, p)``: an integer code and a float64 parameter array, packed by
:class:`fvsolver.model.rheology.Law`. The NumPy implementation in
:mod:`fvsolver.model.rheology` is the reference; ``tests/test_rheology.py`` holds
these kernels to it.

Parameter layouts (``p``):

- ``CONSTANT``: ``[value]``
- ``LINEAR``: ``[a, b]``, value = a + b I
- ``JOP``: ``[mu_s, mu_2, I_0]``
- ``BARKER_GRAY``: ``[mu_s, mu_2, I_0, mu_inf, alpha, I_N, A]`` (I_N and A precomputed)
- ``SATURATING``: ``[a, b, I_s]``, value = a + b I / (1 + I/I_s) (tends to a + b I_s)
"""

from __future__ import annotations

import math

from numba import njit

CONSTANT = 0
LINEAR = 1
JOP = 2
BARKER_GRAY = 3
SATURATING = 4


@njit(cache=True, error_model="numpy")
def law_value(code, p, inertial):
    """Value of the law at the inertial number ``inertial`` (a float >= 0)."""
    if code == CONSTANT:
        return p[0]
    if code == LINEAR:
        return p[0] + p[1] * inertial
    if code == JOP:
        return p[0] + (p[1] - p[0]) * inertial / (p[2] + inertial)
    if code == SATURATING:
        return p[0] + p[1] * inertial / (1.0 + inertial / p[2])
    # BARKER_GRAY
    if inertial >= p[5]:
        return (p[0] * p[2] + p[1] * inertial + p[3] * inertial * inertial) / (p[2] + inertial)
    if inertial <= 0.0:
        return 0.0
    return math.sqrt(p[4] / math.log(p[6] / inertial))


@njit(cache=True, error_model="numpy")
def law_derivative(code, p, inertial):
    """Derivative d(value)/dI of the law at ``inertial``."""
    if code == CONSTANT:
        return 0.0
    if code == LINEAR:
        return p[1]
    if code == JOP:
        return (p[1] - p[0]) * p[2] / ((p[2] + inertial) * (p[2] + inertial))
    if code == SATURATING:
        q = 1.0 + inertial / p[2]
        return p[1] / (q * q)
    if inertial >= p[5]:
        num = p[0] * p[2] + p[1] * inertial + p[3] * inertial * inertial
        den = p[2] + inertial
        return ((p[1] + 2.0 * p[3] * inertial) * den - num) / (den * den)
    if inertial <= 0.0:
        return 0.0
    ell = math.log(p[6] / inertial)
    return 0.5 * math.sqrt(p[4] / ell) / (inertial * ell)


@njit(cache=True, error_model="numpy")
def law_value_array(code, p, inertial, out):
    """Fill ``out`` with the law evaluated at every entry of ``inertial`` (any shape, flat)."""
    flat_in = inertial.ravel()
    flat_out = out.ravel()
    for k in range(flat_in.size):
        flat_out[k] = law_value(code, p, flat_in[k])
