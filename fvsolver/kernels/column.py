"""One column of the downslope momentum balance: finite volumes in sigma, Newton in u.

This is the vertical operator of the full solver and, on its own, the flat-bed (Bagnold)
problem. Column of depth h, n cells of height h/n; u at cell centres; faces k + 1/2.

    R_k = (tau_{k+1/2} - tau_{k-1/2}) / dz + tan(theta) = 0,

with tau = sigma_xz from :func:`fvsolver.kernels.stress.stress` at the face, the face
gradient g = (u_{k+1} - u_k)/dz, no slip on the base (g_{-1/2} = u_0 / (dz/2)) and zero
shear stress at the surface (tau_{n-1/2} = 0). Face pressures are given.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .laws import law_derivative, law_value
from .stress import I_CAP, XZ, stress


@njit(cache=True)
def face_gradients(u, dz, g):
    """g[0] = base face, g[k] = face between cells k-1 and k; the surface face is not stored."""
    n = u.size
    g[0] = u[0] / (0.5 * dz)
    for k in range(1, n):
        g[k] = (u[k] - u[k - 1]) / dz


@njit(cache=True)
def shear_stress(g, p, c1, p1, c2, p2, c3, p3, i_char, delta, adv, out):
    """sigma_xz of simple shear u_z = g at pressure p, through the full stress kernel.

    ``adv`` (zeros) and ``out`` are work arrays of length 6.
    """
    stress(0.0, g, 0.0, 0.0, 0.0, 0.0, 1.0, adv, p, c1, p1, c2, p2, c3, p3, i_char, delta, out)
    return out[XZ]


@njit(cache=True)
def shear_stress_slope(g, p, c1, p1, i_char, delta):
    """d(tau)/dg for simple shear: p [mu1'(I) dI/dg g/(2|D|) + mu1 delta^2 / (2 |D|^3)]."""
    nd = math.sqrt(0.25 * g * g + delta * delta)
    if p <= 0.0 or nd == 0.0:
        return 0.0
    sqp = math.sqrt(p)
    inertial = i_char * 2.0 * nd / sqp
    if inertial >= I_CAP:
        return 0.0
    di = i_char * 0.5 * g / (nd * sqp)
    mu = law_value(c1, p1, inertial)
    dmu = law_derivative(c1, p1, inertial)
    return p * (dmu * di * 0.5 * g / nd + mu * delta * delta / (2.0 * nd * nd * nd))


@njit(cache=True)
def column_residual(u, dz, p_faces, c1, p1, c2, p2, c3, p3, i_char, delta, tan_theta, res):
    """Fill ``res`` with R_k; ``p_faces[k]`` is the pressure on face k - 1/2 (k = 0..n-1)."""
    n = u.size
    g = np.empty(n)
    adv = np.zeros(6)
    out = np.empty(6)
    face_gradients(u, dz, g)
    tau_below = shear_stress(g[0], p_faces[0], c1, p1, c2, p2, c3, p3, i_char, delta, adv, out)
    for k in range(n):
        if k + 1 < n:
            tau_above = shear_stress(g[k + 1], p_faces[k + 1], c1, p1, c2, p2, c3, p3,
                                     i_char, delta, adv, out)
        else:
            tau_above = 0.0
        res[k] = (tau_above - tau_below) / dz + tan_theta
        tau_below = tau_above


@njit(cache=True)
def solve_tridiagonal(a, b, c, d, x):
    """Thomas algorithm: a_k x_{k-1} + b_k x_k + c_k x_{k+1} = d_k (a_0, c_{n-1} unused)."""
    n = d.size
    cp = np.empty(n)
    dp = np.empty(n)
    cp[0] = c[0] / b[0]
    dp[0] = d[0] / b[0]
    for k in range(1, n):
        m = b[k] - a[k] * cp[k - 1]
        cp[k] = c[k] / m
        dp[k] = (d[k] - a[k] * dp[k - 1]) / m
    x[n - 1] = dp[n - 1]
    for k in range(n - 2, -1, -1):
        x[k] = dp[k] - cp[k] * x[k + 1]


@njit(cache=True)
def column_newton(u, dz, p_faces, c1, p1, c2, p2, c3, p3, i_char, delta, tan_theta, tol,
                  max_iter, history):
    """Newton iterations with backtracking on max|R|; returns the iteration count.

    ``history[i]`` receives max|R| after iteration i. The Jacobian is tridiagonal.
    """
    n = u.size
    res = np.empty(n)
    trial = np.empty(n)
    res_trial = np.empty(n)
    g = np.empty(n)
    a = np.empty(n)
    b = np.empty(n)
    c = np.empty(n)
    du = np.empty(n)
    column_residual(u, dz, p_faces, c1, p1, c2, p2, c3, p3, i_char, delta, tan_theta, res)
    rnorm = np.max(np.abs(res))
    it = 0
    while it < max_iter and rnorm > tol:
        face_gradients(u, dz, g)
        inv2 = 1.0 / (dz * dz)
        for k in range(n):
            s_below = shear_stress_slope(g[k], p_faces[k], c1, p1, i_char, delta)
            s_above = 0.0
            if k + 1 < n:
                s_above = shear_stress_slope(g[k + 1], p_faces[k + 1], c1, p1, i_char, delta)
            dg_below = 2.0 if k == 0 else 1.0  # base face: g = u_0 / (dz/2)
            a[k] = s_below * inv2
            b[k] = -(s_above + dg_below * s_below) * inv2
            c[k] = s_above * inv2
        for k in range(n):
            res_trial[k] = -res[k]
        solve_tridiagonal(a, b, c, res_trial, du)
        step = 1.0
        accepted = False
        for _ in range(30):
            for k in range(n):
                trial[k] = u[k] + step * du[k]
            column_residual(trial, dz, p_faces, c1, p1, c2, p2, c3, p3, i_char, delta,
                            tan_theta, res_trial)
            new = np.max(np.abs(res_trial))
            if new < rnorm or new <= tol:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        for k in range(n):
            u[k] = trial[k]
            res[k] = res_trial[k]
        rnorm = new
        history[it] = rnorm
        it += 1
    return it
