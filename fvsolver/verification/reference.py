"""NumPy reference of the full solver's discrete steady residual (docs/numerics.md, section 12).

This is a plain, literal transcription of section 12 ("The full solver"): every quantity is
placed on the fine lattice of half-cell spacing, K = 0..2n (sigma), J = 0..2ny (xi), point by
point with Python loops, and the stress comes from :func:`fvsolver.model.stress.stress_reference`
(the matrix transcription of section 7). It favours clarity over speed and is meant for tiny
grids only. The tests hold the numba kernel (``fvsolver/kernels/full.py``) to it. The
geometry and the placement of the unknowns on the lattice are in
:mod:`fvsolver.verification.reference_lattice`.

Index conventions: lattice arrays are ``[K, J]``; unknowns are ``[k, j]`` = (sigma, xi) with
u, p at centres (2k+1, 2j+1), v at interior xi-faces (2k+1, 2j+2) and w at interior
sigma-faces (2k+2, 2j+1). Stress matrices are indexed x = 0, y = 1, z = 2. Lattice entries
that section 12 leaves undefined (and never uses) hold NaN.
"""

from __future__ import annotations

import math

import numpy as np

from fvsolver.model.stress import stress_reference, velocity_gradient
from fvsolver.verification.reference_lattice import (
    lattice_geometry,
    lattice_p,
    lattice_u,
    lattice_v,
    lattice_w,
)

X, Y, Z = 0, 1, 2


# --------------------------------------------------------------------------------------------
# derivatives
# --------------------------------------------------------------------------------------------


def xi_sigma_derivative(f: np.ndarray, kk: int, jj: int, geo: dict,
                        one_sided_xi: bool = False):
    """(F_xi, F_sigma) of a lattice field at (K, J), 0 <= K <= 2n, 1 <= J <= 2ny-1.

    ``f`` may carry trailing axes (a lattice of 3x3 matrices). ``one_sided_xi`` is the rule
    for D: half-spacing one-sided xi-differences at J = 1 and J = 2ny-1.
    """
    n, ny = geo["n"], geo["ny"]
    dxi, dsig = geo["dxi"], geo["dsigma"]
    if kk == 0:
        f_s = (f[1, jj] - f[0, jj]) / (dsig / 2)
    elif kk == 2 * n:
        f_s = (f[2 * n, jj] - f[2 * n - 1, jj]) / (dsig / 2)
    else:
        f_s = (f[kk + 1, jj] - f[kk - 1, jj]) / dsig
    xi = geo["xi"]
    if one_sided_xi and jj == 1:
        f_x = (f[kk, 2] - f[kk, 1]) / (xi[2] - xi[1])
    elif one_sided_xi and jj == 2 * ny - 1:
        f_x = (f[kk, 2 * ny - 1] - f[kk, 2 * ny - 2]) / (xi[2 * ny - 1] - xi[2 * ny - 2])
    else:
        f_x = (f[kk, jj + 1] - f[kk, jj - 1]) / dxi[jj]
    return f_x, f_s


def physical_derivative(f: np.ndarray, kk: int, jj: int, geo: dict,
                        one_sided_xi: bool = False):
    """(F_y, F_z) at (K, J): F_z = F_sigma/h, F_y = F_xi/L - (z_y/h) F_sigma."""
    f_x, f_s = xi_sigma_derivative(f, kk, jj, geo, one_sided_xi)
    h = geo["h"][jj]
    f_y = f_x / geo["L"] - (geo["z_y"][kk, jj] / h) * f_s
    f_z = f_s / h
    return f_y, f_z


# --------------------------------------------------------------------------------------------
# the lattice state: fields, gradients, strain rate, its advection, stress
# --------------------------------------------------------------------------------------------


def lattice_stress(u, v, w, p, s, y_left, y_right, *, channel, rheology, eps, i_char,
                   delta, clustering: float = 0.0, wsurf=None) -> dict:
    """Everything section 12 places on the fine lattice, as a dict of arrays.

    Keys: the geometry of :func:`lattice_geometry`; ``U``, ``V``, ``W``, ``P`` (2n+1, 2ny+1);
    ``dU``, ``dV``, ``dW`` (2n+1, 2ny+1, 2) holding (F_y, F_z); ``grad``, ``D``
    (2n+1, 2ny+1, 3, 3) for 0 <= K <= 2n; ``adv`` and ``stress`` (2n, 2ny+1, 3, 3) and ``I``
    (2n, 2ny+1) for 0 <= K <= 2n-1; ``sp_yy``, ``sp_zz`` (sigma'_yy, sigma'_zz, at centres)
    and ``sp_yy_corner`` (sigma'_yy at corners 0 <= K <= 2n-2, interior even J). Entries
    outside 1 <= J <= 2ny-1, or not defined by the spec, are NaN.
    """
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    p = np.asarray(p, dtype=float)
    n, ny = u.shape
    if n < 2 or ny < 2:
        raise ValueError(f"the reference needs n >= 2 and ny >= 2 (got n = {n}, ny = {ny})")
    if v.shape != (n, ny - 1) or w.shape != (n - 1, ny) or p.shape != (n, ny):
        raise ValueError(f"shapes u {u.shape}, v {v.shape}, w {w.shape}, p {p.shape} do not "
                         "form a staggered grid")
    if np.asarray(s).shape != (ny,):
        raise ValueError(f"s has shape {np.asarray(s).shape}; expected ({ny},)")
    geo = lattice_geometry(s, y_left, y_right, channel, n, clustering)
    nk, nj = 2 * n + 1, 2 * ny + 1

    big_u = lattice_u(u, n, ny)
    big_v = lattice_v(v, n, ny)
    big_w = lattice_w(w, big_v, geo, eps, wsurf)
    big_p = lattice_p(p, n, ny)

    d_u = np.full((nk, nj, 2), np.nan)
    d_v = np.full((nk, nj, 2), np.nan)
    d_w = np.full((nk, nj, 2), np.nan)
    grad = np.full((nk, nj, 3, 3), np.nan)
    for kk in range(nk):
        for jj in range(1, 2 * ny):
            d_u[kk, jj] = physical_derivative(big_u, kk, jj, geo)
            d_v[kk, jj] = physical_derivative(big_v, kk, jj, geo)
            d_w[kk, jj] = physical_derivative(big_w, kk, jj, geo)
            grad[kk, jj] = velocity_gradient(d_u[kk, jj, 0], d_u[kk, jj, 1],
                                             d_v[kk, jj, 0], d_v[kk, jj, 1],
                                             d_w[kk, jj, 0], d_w[kk, jj, 1], eps)
    d_mat = 0.5 * (grad + np.swapaxes(grad, -1, -2))

    adv = np.full((nk - 1, nj, 3, 3), np.nan)
    sigma = np.full((nk - 1, nj, 3, 3), np.nan)
    inertial = np.full((nk - 1, nj), np.nan)
    n1_zero = rheology.N1.is_zero
    for kk in range(nk - 1):
        for jj in range(1, 2 * ny):
            if n1_zero:
                adv[kk, jj] = 0.0
            else:
                d_y, d_z = physical_derivative(d_mat, kk, jj, geo, one_sided_xi=True)
                adv[kk, jj] = eps * big_v[kk, jj] * d_y + big_w[kk, jj] * d_z
            sigma[kk, jj], inertial[kk, jj] = stress_reference(
                grad[kk, jj], adv[kk, jj], float(big_p[kk, jj]), rheology, i_char, delta)

    # hydrostatic split at the centres, P_h = (1 - sigma_K) h_J
    sp_yy = np.full((nk, nj), np.nan)
    sp_zz = np.full((nk, nj), np.nan)
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            jj = 2 * j + 1
            p_h = (1 - geo["sigma"][kk]) * geo["h"][jj]
            sp_yy[kk, jj] = sigma[kk, jj, Y, Y] + p_h
            sp_zz[kk, jj] = sigma[kk, jj, Z, Z] + p_h
    # sigma'_yy at corners: mean of the four centres; base corners extrapolated
    sp_yy_corner = np.full((nk, nj), np.nan)
    for jj in range(2, 2 * ny, 2):
        for kk in range(2, 2 * n - 1, 2):
            sp_yy_corner[kk, jj] = 0.25 * (sp_yy[kk - 1, jj - 1] + sp_yy[kk - 1, jj + 1]
                                           + sp_yy[kk + 1, jj - 1] + sp_yy[kk + 1, jj + 1])
        c1 = 0.5 * (sp_yy[1, jj - 1] + sp_yy[1, jj + 1])
        c3 = 0.5 * (sp_yy[3, jj - 1] + sp_yy[3, jj + 1])
        sp_yy_corner[0, jj] = 1.5 * c1 - 0.5 * c3

    geo.update(U=big_u, V=big_v, W=big_w, P=big_p, dU=d_u, dV=d_v, dW=d_w, grad=grad,
               D=d_mat, adv=adv, stress=sigma, I=inertial, sp_yy=sp_yy, sp_zz=sp_zz,
               sp_yy_corner=sp_yy_corner)
    return geo


# --------------------------------------------------------------------------------------------
# residuals
# --------------------------------------------------------------------------------------------


def reference_residual(u, v, w, p, s, y_left, y_right, *, channel, rheology, theta, eps,
                       froude, i_char, delta, control="flux", area=None,
                       clustering: float = 0.0, wsurf=None) -> dict:
    """The discrete steady residual of section 12, point by point.

    Returns ``{"x": (n, ny), "y": (n, ny-1), "z": (n, ny), "c": (n, ny), "constraint": float,
    "edges": array([left, right])}``. ``"c"[0, 0]`` is the continuity residual itself (the
    solver replaces it by ``"constraint"``); ``"z"[n-1]`` is the top half cell. ``wsurf``
    (transient, docs/numerics.md section 14): the surface rate s_t of each column, so that
    W = s_t + eps s_y V at the surface and the surface flux of continuity is L s_t.
    """
    st = lattice_stress(u, v, w, p, s, y_left, y_right, channel=channel, rheology=rheology,
                        eps=eps, i_char=i_char, delta=delta, clustering=clustering,
                        wsurf=wsurf)
    u = np.asarray(u, dtype=float)
    s = np.asarray(s, dtype=float)
    n, ny = u.shape
    length, dxi, dsig = st["L"], st["dxi"], st["dsigma"]
    h, z_y, s_prime = st["h"], st["z_y"], st["s_prime"]
    sigma, sp_yy, sp_zz, sp_c = st["stress"], st["sp_yy"], st["sp_zz"], st["sp_yy_corner"]
    big_v, big_w = st["V"], st["W"]
    d_u, d_v, d_w = st["dU"], st["dV"], st["dW"]
    fr2 = froude**2
    tan_theta = math.tan(theta)
    top = 2 * n

    def contact(jj):
        return jj == 0 or jj == 2 * ny

    # x-momentum at the centres
    r_x = np.zeros((n, ny))
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            jj = 2 * j + 1

            def f_xi(jf, kk=kk):
                return 0.0 if contact(jf) else h[jf] * eps * sigma[kk, jf, X, Y]

            def f_s(kf, jj=jj):
                if kf == top:
                    return 0.0  # (3.29)
                return length * (sigma[kf, jj, X, Z] - eps * z_y[kf, jj] * sigma[kf, jj, X, Y])

            div = ((f_xi(jj + 1) - f_xi(jj - 1)) / dxi[jj]
                   + (f_s(kk + 1) - f_s(kk - 1)) / dsig)
            inertia = eps * big_v[kk, jj] * d_u[kk, jj, 0] + big_w[kk, jj] * d_u[kk, jj, 1]
            r_x[k, j] = div / (length * h[jj]) + tan_theta - fr2 * inertia

    # y-momentum at the interior xi-faces
    r_y = np.zeros((n, ny - 1))
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny - 1):
            jj = 2 * j + 2

            def g_xi(jc, kk=kk):
                return h[jc] * eps * sp_yy[kk, jc]

            def g_s(kc, jj=jj):
                if kc == top:
                    return 0.0  # (3.30) with P_h = 0
                return length * (sigma[kc, jj, Y, Z] - eps * z_y[kc, jj] * sp_c[kc, jj])

            div = ((g_xi(jj + 1) - g_xi(jj - 1)) / dxi[jj]
                   + (g_s(kk + 1) - g_s(kk - 1)) / dsig)
            inertia = eps * big_v[kk, jj] * d_v[kk, jj, 0] + big_w[kk, jj] * d_v[kk, jj, 1]
            r_y[k, j] = div / (length * h[jj]) - eps * s_prime[jj] - fr2 * inertia

    # z-momentum at the interior sigma-faces, and the top half cell at the top centres
    def h_xi(kf, jf):
        return 0.0 if contact(jf) else h[jf] * eps * sigma[kf, jf, Y, Z]

    def h_s(kc, jc):
        return length * (sp_zz[kc, jc] - eps * z_y[kc, jc] * sigma[kc, jc, Y, Z])

    r_z = np.zeros((n, ny))
    for j in range(ny):
        jj = 2 * j + 1
        for k in range(n - 1):
            kk = 2 * k + 2
            div = ((h_xi(kk, jj + 1) - h_xi(kk, jj - 1)) / dxi[jj]
                   + (h_s(kk + 1, jj) - h_s(kk - 1, jj)) / dsig)
            inertia = eps * big_v[kk, jj] * d_w[kk, jj, 0] + big_w[kk, jj] * d_w[kk, jj, 1]
            r_z[k, j] = div / (length * h[jj]) - fr2 * inertia
        kk = 2 * n - 1  # top half cell, height dsigma/2, H_s = 0 at the surface (3.31)
        div = ((h_xi(kk, jj + 1) - h_xi(kk, jj - 1)) / dxi[jj] - h_s(kk, jj) / (dsig / 2))
        inertia = eps * big_v[kk, jj] * d_w[kk, jj, 0] + big_w[kk, jj] * d_w[kk, jj, 1]
        r_z[n - 1, j] = div / (length * h[jj]) - fr2 * inertia

    # continuity at the centres (not divided by the Jacobian)
    def e_xi(kk, jf):
        return 0.0 if contact(jf) else eps * h[jf] * big_v[kk, jf]

    def e_s(kf, jj):
        if kf == 0:
            return 0.0  # base
        if kf == top:  # surface, by the kinematic condition: L (w - eps s_y v) = L s_t
            return 0.0 if wsurf is None else length * wsurf[(jj - 1) // 2]
        return length * (big_w[kf, jj] - eps * z_y[kf, jj] * big_v[kf, jj])

    r_c = np.zeros((n, ny))
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            jj = 2 * j + 1
            r_c[k, j] = ((e_xi(kk, jj + 1) - e_xi(kk, jj - 1)) / dxi[jj]
                         + (e_s(kk + 1, jj) - e_s(kk - 1, jj)) / dsig)

    # the constraint: flux or area
    depth = s - np.asarray(channel.b(st["y"][1::2]), dtype=float)
    width = st["xi"][2::2] - st["xi"][:-2:2]  # of each column, in xi
    if control == "flux":
        constraint = length * dsig * float(np.sum((width * depth)[None, :] * u)) - 1.0
    elif control == "area":
        if area is None:
            raise ValueError("control = 'area' needs area")
        constraint = length * float(np.sum(width * depth)) - area
    else:
        raise ValueError(f"control = {control!r}: expected 'flux' or 'area'")

    # contact lines: the surface extrapolated to the edge faces meets the base
    edges = np.array([(3 * s[0] - s[1]) / 2 - float(channel.b(y_left)),
                      (3 * s[ny - 1] - s[ny - 2]) / 2 - float(channel.b(y_right))])

    return {"x": r_x, "y": r_y, "z": r_z, "c": r_c, "constraint": float(constraint),
            "edges": edges}
