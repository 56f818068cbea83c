"""The second-order stress (2.4)/(3.6) at one point, as a numba kernel.

Inputs are the dimensionless velocity gradient of (3.27),

    L = [[0, eps u_y, u_z],
         [0, eps v_y, v_z],
         [0, eps w_y, w_z]]      (row: velocity component, column: derivative x, y, z),

the advective derivative (u.grad)D of the strain rate (symmetric, six components), the
pressure p, the three laws and the regularisation delta. With D = (L + L^T)/2,
W = (L - L^T)/2, |D|_d^2 = tr(D^2)/2 + delta^2 and the local inertial number
I = I_char * 2 |D|_d / sqrt(p) (3.33):

    sigma / p = -1 + mu1(I) D'/|D|_d + (N1/2 + N2) [D^2 - tr(D^2) 1/3] / |D|_d^2
                   - (N1/4) [(u.grad)D + D W - W D] / |D|_d^2,

with D' = D - tr(D)/3 1 (equal to D when the flow is incompressible, as in (3.6)).

Components are returned in the order xx, yy, zz, xy, xz, yz. The NumPy reference is
:func:`fvsolver.model.stress.stress_reference`; ``tests/test_stress.py`` holds the two together.
"""

from __future__ import annotations

import math

from numba import njit

from .laws import law_value

XX, YY, ZZ, XY, XZ, YZ = 0, 1, 2, 3, 4, 5
I_CAP = 1e4


@njit(cache=True, error_model="numpy")
def stress(uy, uz, vy, vz, wy, wz, eps, adv, p, c1, p1, c2, p2, c3, p3, i_char, delta, out):
    """Fill ``out[6]`` with sigma; ``adv[6]`` is (u.grad)D; (c, p) pairs are mu1, N1, N2.

    Returns the local inertial number I (physical, not scaled by I_char).
    """
    # L: rows u, v, w; columns x, y, z (x-derivatives vanish)
    l01 = eps * uy
    l02 = uz
    l11 = eps * vy
    l12 = vz
    l21 = eps * wy
    l22 = wz
    # D (symmetric) and W (antisymmetric): only the non-zero entries
    dxx = 0.0
    dyy = l11
    dzz = l22
    dxy = 0.5 * l01
    dxz = 0.5 * l02
    dyz = 0.5 * (l12 + l21)
    wxy = 0.5 * l01  # W_xy = (L_xy - L_yx)/2 with L_yx = 0
    wxz = 0.5 * l02
    wyz = 0.5 * (l12 - l21)
    # D^2 (symmetric)
    sxx = dxx * dxx + dxy * dxy + dxz * dxz
    syy = dxy * dxy + dyy * dyy + dyz * dyz
    szz = dxz * dxz + dyz * dyz + dzz * dzz
    sxy = dxx * dxy + dxy * dyy + dxz * dyz
    sxz = dxx * dxz + dxy * dyz + dxz * dzz
    syz = dxy * dxz + dyy * dyz + dyz * dzz
    trd2 = sxx + syy + szz
    norm2 = 0.5 * trd2 + delta * delta
    norm = math.sqrt(norm2)
    # C = D W - W D = D W + (D W)^T (W antisymmetric): symmetric
    # (D W)_ij = sum_k D_ik W_kj, with W_yx = -wxy, W_zx = -wxz, W_zy = -wyz
    dw_xx = dxy * (-wxy) + dxz * (-wxz)
    dw_yy = dxy * wxy + dyz * (-wyz)
    dw_zz = dxz * wxz + dyz * wyz
    dw_xy = dxx * wxy + dxz * (-wyz)
    dw_yx = dyy * (-wxy) + dyz * (-wxz)
    dw_xz = dxx * wxz + dxy * wyz
    dw_zx = dyz * (-wxy) + dzz * (-wxz)
    dw_yz = dxy * wxz + dyy * wyz
    dw_zy = dxz * wxy + dzz * (-wyz)
    cxx = 2.0 * dw_xx
    cyy = 2.0 * dw_yy
    czz = 2.0 * dw_zz
    cxy = dw_xy + dw_yx
    cxz = dw_xz + dw_zx
    cyz = dw_yz + dw_zy
    pp = p if p > 0.0 else 0.0
    sqp = math.sqrt(pp)
    # I is capped at I_CAP (the edge of the root search): at p = 0 it is infinite
    inertial = I_CAP
    if sqp > 0.0:
        inertial = min(i_char * 2.0 * norm / sqp, I_CAP)
    mu = law_value(c1, p1, inertial)
    n1 = law_value(c2, p2, inertial)
    n2 = law_value(c3, p3, inertial)
    if norm2 == 0.0:  # no deformation and no regularisation: isotropic (a rigid zone)
        a = 0.0
        b = 0.0
        c = 0.0
    else:
        a = mu / norm
        b = (0.5 * n1 + n2) / norm2
        c = -0.25 * n1 / norm2
    trd3 = (dxx + dyy + dzz) / 3.0
    trs3 = trd2 / 3.0
    p = pp  # a negative pressure (a transient of an iteration) carries no stress
    out[XX] = p * (-1.0 + a * (dxx - trd3) + b * (sxx - trs3) + c * (adv[XX] + cxx))
    out[YY] = p * (-1.0 + a * (dyy - trd3) + b * (syy - trs3) + c * (adv[YY] + cyy))
    out[ZZ] = p * (-1.0 + a * (dzz - trd3) + b * (szz - trs3) + c * (adv[ZZ] + czz))
    out[XY] = p * (a * dxy + b * sxy + c * (adv[XY] + cxy))
    out[XZ] = p * (a * dxz + b * sxz + c * (adv[XZ] + cxz))
    out[YZ] = p * (a * dyz + b * syz + c * (adv[YZ] + cyz))
    return inertial
