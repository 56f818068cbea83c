"""The rectilinear state's numba kernels (:mod:`fvsolver.verification.rectilinear.solver`): the
pressure that gives sigma_zz = -(s - z) for a rectilinear gradient (v = w = 0), and the
stresses on faces through the full stress kernel :func:`fvsolver.kernels.stress.stress`.
Plain arrays in, plain arrays out."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fvsolver.kernels.laws import LINEAR
from fvsolver.kernels.stress import XY, XZ, stress


@njit(cache=True)
def face_pressure(g2, m, c2, p2, i_char, delta):
    """p with sigma_zz = -m for the rectilinear gradient, g2 = eps^2 u_y^2 + u_z^2.

    With v = w = 0 the kernel gives sigma_yy = sigma_zz = -p (1 + f N1(I)/3), sigma_yz = 0,
    f = g2 / (g2 + 4 delta^2) (f = 1 without regularisation), I = k / sqrt(p) with
    k = I_char sqrt(g2 + 4 delta^2). For N1 = a + b I this is a quadratic in q = sqrt(p):
    (1 + f a/3) q^2 + (f b k/3) q - m = 0, solved exactly (positive root).
    """
    if m <= 0.0:
        return 0.0
    d2 = g2 + 4.0 * delta * delta
    f = g2 / d2 if d2 > 0.0 else 1.0
    a = p2[0]
    b = p2[1] if c2 == LINEAR else 0.0
    k = i_char * math.sqrt(d2)
    aa = 1.0 + f * a / 3.0
    bb = f * b * k / 3.0
    q = 2.0 * m / (bb + math.sqrt(bb * bb + 4.0 * aa * m))  # stable form of the root
    return q * q


@njit(cache=True)
def face_stresses(uy, uz, m, eps, c1, p1, c2, p2, c3, p3, i_char, delta, sxy, sxz, pf):
    """sigma_xy, sigma_xz and p on faces (flat arrays) through the full stress kernel.

    ``m`` is s - z at each face; faces with m <= 0 (the surface) carry no stress.
    """
    adv = np.zeros(6)
    out = np.empty(6)
    for i in range(uy.size):
        g2 = eps * eps * uy[i] * uy[i] + uz[i] * uz[i]
        p = face_pressure(g2, m[i], c2, p2, i_char, delta)
        pf[i] = p
        if p <= 0.0:
            sxy[i] = 0.0
            sxz[i] = 0.0
            continue
        stress(uy[i], uz[i], 0.0, 0.0, 0.0, 0.0, eps, adv, p, c1, p1, c2, p2, c3, p3, i_char,
               delta, out)
        sxy[i] = out[XY]
        sxz[i] = out[XZ]


@njit(cache=True)
def normal_stresses(uy, uz, m, eps, c1, p1, c2, p2, c3, p3, i_char, delta, out_all):
    """Full stress (xx, yy, zz, xy, xz, yz) at the pressure of :func:`face_pressure`.

    A check of the exact state: sigma_yy = sigma_zz = -m and sigma_yz = 0.
    """
    adv = np.zeros(6)
    out = np.empty(6)
    for i in range(uy.size):
        g2 = eps * eps * uy[i] * uy[i] + uz[i] * uz[i]
        p = face_pressure(g2, m[i], c2, p2, i_char, delta)
        stress(uy[i], uz[i], 0.0, 0.0, 0.0, 0.0, eps, adv, p, c1, p1, c2, p2, c3, p3, i_char,
               delta, out)
        for c in range(6):
            out_all[i, c] = out[c]
