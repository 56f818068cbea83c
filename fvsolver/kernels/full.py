"""The steady residual of the full solver on the staggered (xi, sigma) grid, as numba kernels.

docs/numerics.md section 12 is the specification, term by term; the NumPy reference
:func:`fvsolver.verification.reference.reference_residual` transcribes the same text independently,
and ``tests/test_full.py`` holds the two together.

Everything is placed on the half-cell lattice K = 0..2n, J = 0..2ny: centres (odd, odd),
xi-faces (odd, even), sigma-faces (even, odd), corners (even, even).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .stress import stress

# gradient components on the lattice
UY, UZ, VY, VZ, WY, WZ = 0, 1, 2, 3, 4, 5
# stress components (as the stress kernel)
XX, YY, ZZ, XY, XZ, YZ = 0, 1, 2, 3, 4, 5


@njit(cache=True, error_model="numpy")
def _fill_lattice(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, U, V, W, P, S, H, SY,
                  wsurf=None):
    n, ny = u.shape
    nk = 2 * n + 1
    nj = 2 * ny + 1
    L = yr - yl
    # geometry
    S[0] = b_f[0]
    S[nj - 1] = b_f[nj - 1]
    for j in range(ny):
        S[2 * j + 1] = s[j]
    for j in range(ny - 1):
        S[2 * j + 2] = 0.5 * (s[j] + s[j + 1])
    for jj in range(nj):
        H[jj] = S[jj] - b_f[jj]
    H[0] = 0.0
    H[nj - 1] = 0.0
    SY[0] = 0.0
    SY[nj - 1] = 0.0
    for jj in range(1, nj - 1):
        SY[jj] = (S[jj + 1] - S[jj - 1]) / (L * (xi_f[jj + 1] - xi_f[jj - 1]))
    # zero everything
    for kk in range(nk):
        for jj in range(nj):
            U[kk, jj] = 0.0
            V[kk, jj] = 0.0
            W[kk, jj] = 0.0
            P[kk, jj] = 0.0
    # U and P: centres, then xi-faces on odd rows
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            U[kk, 2 * j + 1] = u[k, j]
            P[kk, 2 * j + 1] = p[k, j]
        for j in range(ny - 1):
            U[kk, 2 * j + 2] = 0.5 * (u[k, j] + u[k, j + 1])
            P[kk, 2 * j + 2] = 0.5 * (p[k, j] + p[k, j + 1])
        # V on odd rows
        for j in range(ny - 1):
            V[kk, 2 * j + 2] = v[k, j]
        for j in range(ny):
            V[kk, 2 * j + 1] = 0.5 * (V[kk, 2 * j] + V[kk, 2 * j + 2])
    # even rows of U, V, P
    for jj in range(nj):
        for k in range(1, n):
            kk = 2 * k
            U[kk, jj] = 0.5 * (U[kk - 1, jj] + U[kk + 1, jj])
            V[kk, jj] = 0.5 * (V[kk - 1, jj] + V[kk + 1, jj])
            P[kk, jj] = 0.5 * (P[kk - 1, jj] + P[kk + 1, jj])
        # surface: linear extrapolation from the two top rows of centres
        U[nk - 1, jj] = 1.5 * U[nk - 2, jj] - 0.5 * U[nk - 4, jj]
        V[nk - 1, jj] = 1.5 * V[nk - 2, jj] - 0.5 * V[nk - 4, jj]
        P[0, jj] = 2.0 * P[1, jj] - P[2, jj]
        P[nk - 1, jj] = 0.0
    # W: sigma-faces, surface (kinematic), odd rows, then even columns
    for j in range(ny):
        jj = 2 * j + 1
        for k in range(n - 1):
            W[2 * k + 2, jj] = w[k, j]
        W[nk - 1, jj] = eps * SY[jj] * V[nk - 1, jj]
        if wsurf is not None:  # the surface's own rate (transient: W = s_t + eps s_y V)
            W[nk - 1, jj] += wsurf[j]
        for k in range(n):
            kk = 2 * k + 1
            W[kk, jj] = 0.5 * (W[kk - 1, jj] + W[kk + 1, jj])
    for kk in range(nk):
        for j in range(ny - 1):
            jj = 2 * j + 2
            W[kk, jj] = 0.5 * (W[kk, jj - 1] + W[kk, jj + 1])


@njit(cache=True, error_model="numpy")
def _zy(kk, jj, n, by_f, SY):
    """Slope z_y of the sigma line through lattice point (kk, jj)."""
    sg = kk / (2.0 * n)
    return (1.0 - sg) * by_f[jj] + sg * SY[jj]


@njit(cache=True, error_model="numpy")
def _inertia(fr2, eps, V, W, G, cy, cz, kk, jj):
    """Fr^2 (eps v f_y + w f_z) at lattice point (kk, jj), f the field whose y- and
    z-derivatives are the gradient components cy, cz; zero (and skipped) when Fr = 0."""
    if fr2 == 0.0:
        return 0.0
    return fr2 * (eps * V[kk, jj] * G[cy, kk, jj] + W[kk, jj] * G[cz, kk, jj])


@njit(cache=True, error_model="numpy")
def _d_sigma(F, kk, jj, nk, dsig):
    if kk == 0:
        return (F[1, jj] - F[0, jj]) / (0.5 * dsig)
    if kk == nk - 1:
        return (F[nk - 1, jj] - F[nk - 2, jj]) / (0.5 * dsig)
    return (F[kk + 1, jj] - F[kk - 1, jj]) / dsig


@njit(cache=True, error_model="numpy")
def lattice_stress(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, c1, p1, c2, p2, c3, p3,
                   i_char, delta, has_n1, U, V, W, P, S, H, SY, G, D, SIG, INERT, wsurf=None):
    """Fill the lattice fields, gradients G, strain rates D, stress SIG and inertial number.

    ``wsurf`` (ny, optional): the Eulerian surface rate s_t of each column, added to W at the
    surface (the transient solver; None, the steady problem, is bit-identical)."""
    n, ny = u.shape
    nk = 2 * n + 1
    nj = 2 * ny + 1
    L = yr - yl
    dsig = 1.0 / n
    _fill_lattice(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, U, V, W, P, S, H, SY, wsurf)
    for kk in range(nk):
        sg = kk / (2.0 * n)
        for jj in range(1, nj - 1):
            h = H[jj]
            zy = (1.0 - sg) * by_f[jj] + sg * SY[jj]
            us = _d_sigma(U, kk, jj, nk, dsig)
            vs = _d_sigma(V, kk, jj, nk, dsig)
            ws = _d_sigma(W, kk, jj, nk, dsig)
            dxi = xi_f[jj + 1] - xi_f[jj - 1]
            ux = (U[kk, jj + 1] - U[kk, jj - 1]) / dxi
            vx = (V[kk, jj + 1] - V[kk, jj - 1]) / dxi
            wx = (W[kk, jj + 1] - W[kk, jj - 1]) / dxi
            G[UZ, kk, jj] = us / h
            G[VZ, kk, jj] = vs / h
            G[WZ, kk, jj] = ws / h
            G[UY, kk, jj] = ux / L - zy / h * us
            G[VY, kk, jj] = vx / L - zy / h * vs
            G[WY, kk, jj] = wx / L - zy / h * ws
            D[XX, kk, jj] = 0.0
            D[YY, kk, jj] = eps * G[VY, kk, jj]
            D[ZZ, kk, jj] = G[WZ, kk, jj]
            D[XY, kk, jj] = 0.5 * eps * G[UY, kk, jj]
            D[XZ, kk, jj] = 0.5 * G[UZ, kk, jj]
            D[YZ, kk, jj] = 0.5 * (G[VZ, kk, jj] + eps * G[WY, kk, jj])
    adv = np.zeros(6)
    out = np.zeros(6)
    for kk in range(nk - 1):
        sg = kk / (2.0 * n)
        for jj in range(1, nj - 1):
            if has_n1:
                h = H[jj]
                zy = (1.0 - sg) * by_f[jj] + sg * SY[jj]
                for c in range(6):
                    if kk == 0:
                        ds = (D[c, 1, jj] - D[c, 0, jj]) / (0.5 * dsig)
                    else:
                        ds = (D[c, kk + 1, jj] - D[c, kk - 1, jj]) / dsig
                    if jj == 1:
                        dx = (D[c, kk, 2] - D[c, kk, 1]) / (xi_f[2] - xi_f[1])
                    elif jj == nj - 2:
                        dx = ((D[c, kk, nj - 2] - D[c, kk, nj - 3])
                              / (xi_f[nj - 2] - xi_f[nj - 3]))
                    else:
                        dx = (D[c, kk, jj + 1] - D[c, kk, jj - 1]) / (xi_f[jj + 1] - xi_f[jj - 1])
                    dz = ds / h
                    dy = dx / L - zy / h * ds
                    adv[c] = eps * V[kk, jj] * dy + W[kk, jj] * dz
            INERT[kk, jj] = stress(G[UY, kk, jj], G[UZ, kk, jj], G[VY, kk, jj], G[VZ, kk, jj],
                                   G[WY, kk, jj], G[WZ, kk, jj], eps, adv, P[kk, jj],
                                   c1, p1, c2, p2, c3, p3, i_char, delta, out)
            for c in range(6):
                SIG[c, kk, jj] = out[c]


#: lattice planes (2n+1, 2ny+1) of the residual's work array: U, V, W, P, G (6), D (6),
#: SIG (6), INERT, SYYP, SZZP; and rows (2ny+1) of the small one: S, H, SY
WORK_PLANES = 25
WORK_ROWS = 3


@njit(cache=True, error_model="numpy")
def residual(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, tan_theta, fr2, c1, p1, c2, p2, c3,
             p3, i_char, delta, has_n1, control, area, rx, ry, rz, rc, edges):
    """Fill rx (n, ny), ry (n, ny-1), rz (n, ny), rc (n, ny) and edges (2); return the
    constraint (flux - 1 for control 0, area - target for control 1).

    ``b_f``, ``by_f`` are b and b_y at the lattice columns y_J = y_l + L xi_J, ``xi_f`` the
    lattice's xi_J (J/(2 ny) on a uniform grid; :mod:`fvsolver.model.columns`). rc[0, 0] is
    the continuity residual itself; the caller substitutes the constraint. Allocates its
    work arrays; :func:`residual_into` takes them from the caller.
    """
    n, ny = u.shape
    work = np.empty((WORK_PLANES, 2 * n + 1, 2 * ny + 1))
    small = np.empty((WORK_ROWS, 2 * ny + 1))
    return residual_into(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, tan_theta, fr2, c1, p1,
                         c2, p2, c3, p3, i_char, delta, has_n1, control, area, rx, ry, rz, rc,
                         edges, work, small)


@njit(cache=True, error_model="numpy")
def residual_into(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, tan_theta, fr2, c1, p1, c2, p2,
                  c3, p3, i_char, delta, has_n1, control, area, rx, ry, rz, rc, edges, work,
                  small, wsurf=None):
    """:func:`residual` with its work arrays given: ``work`` (WORK_PLANES, 2n+1, 2ny+1) and
    ``small`` (WORK_ROWS, 2ny+1), any contents (overwritten; reused from call to call).
    ``wsurf``: see :func:`lattice_stress` (the top continuity flux becomes L wsurf)."""
    n, ny = u.shape
    nk = 2 * n + 1
    nj = 2 * ny + 1
    L = yr - yl
    dsig = 1.0 / n
    U = work[0]
    V = work[1]
    W = work[2]
    P = work[3]
    G = work[4:10]
    D = work[10:16]
    SIG = work[16:22]
    INERT = work[22]
    SYYP = work[23]
    SZZP = work[24]
    # no zeroing: every entry read is written first (tests/test_kernel_work.py: NaN-filled work)
    S = small[0]
    H = small[1]
    SY = small[2]
    lattice_stress(u, v, w, p, s, yl, yr, b_f, by_f, xi_f, eps, c1, p1, c2, p2, c3, p3, i_char,
                   delta, has_n1, U, V, W, P, S, H, SY, G, D, SIG, INERT, wsurf)
    # primed normal stresses at the centres: sigma + P_h, P_h = (1 - sigma) h
    for k in range(n):
        kk = 2 * k + 1
        ph_f = 1.0 - kk / (2.0 * n)
        for j in range(ny):
            jj = 2 * j + 1
            SYYP[kk, jj] = SIG[YY, kk, jj] + ph_f * H[jj]
            SZZP[kk, jj] = SIG[ZZ, kk, jj] + ph_f * H[jj]

    # x-momentum at the centres
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            jj = 2 * j + 1
            fe = 0.0
            fw = 0.0
            if jj + 1 < nj - 1:
                fe = H[jj + 1] * eps * SIG[XY, kk, jj + 1]
            if jj - 1 > 0:
                fw = H[jj - 1] * eps * SIG[XY, kk, jj - 1]
            fn = 0.0
            if kk + 1 < nk - 1:
                zy = _zy(kk + 1, jj, n, by_f, SY)
                fn = L * (SIG[XZ, kk + 1, jj] - eps * zy * SIG[XY, kk + 1, jj])
            zy = _zy(kk - 1, jj, n, by_f, SY)
            fs = L * (SIG[XZ, kk - 1, jj] - eps * zy * SIG[XY, kk - 1, jj])
            r = ((fe - fw) / (xi_f[jj + 1] - xi_f[jj - 1]) + (fn - fs) / dsig) / (L * H[jj])
            r += tan_theta
            r -= _inertia(fr2, eps, V, W, G, UY, UZ, kk, jj)
            rx[k, j] = r
    # y-momentum at the interior xi-faces
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny - 1):
            jj = 2 * j + 2
            ge = H[jj + 1] * eps * SYYP[kk, jj + 1]
            gw = H[jj - 1] * eps * SYYP[kk, jj - 1]
            gn = 0.0
            if kk + 1 < nk - 1:
                syyc = 0.25 * (SYYP[kk, jj - 1] + SYYP[kk, jj + 1] + SYYP[kk + 2, jj - 1]
                               + SYYP[kk + 2, jj + 1])
                gn = L * (SIG[YZ, kk + 1, jj] - eps * _zy(kk + 1, jj, n, by_f, SY) * syyc)
            if kk - 1 == 0:
                c1m = 0.5 * (SYYP[1, jj - 1] + SYYP[1, jj + 1])
                c3m = 0.5 * (SYYP[3, jj - 1] + SYYP[3, jj + 1])
                syyc = 1.5 * c1m - 0.5 * c3m
            else:
                syyc = 0.25 * (SYYP[kk, jj - 1] + SYYP[kk, jj + 1] + SYYP[kk - 2, jj - 1]
                               + SYYP[kk - 2, jj + 1])
            gs = L * (SIG[YZ, kk - 1, jj] - eps * _zy(kk - 1, jj, n, by_f, SY) * syyc)
            r = ((ge - gw) / (xi_f[jj + 1] - xi_f[jj - 1]) + (gn - gs) / dsig) / (L * H[jj])
            r -= eps * SY[jj]
            r -= _inertia(fr2, eps, V, W, G, VY, VZ, kk, jj)
            ry[k, j] = r
    # z-momentum at the interior sigma-faces, and the top half cell
    for j in range(ny):
        jj = 2 * j + 1
        for k in range(n):
            if k < n - 1:
                kk = 2 * k + 2
                half = False
            else:
                kk = 2 * n - 1
                half = True
            dxi = xi_f[jj + 1] - xi_f[jj - 1]
            he = 0.0
            hw = 0.0
            if jj + 1 < nj - 1:
                he = H[jj + 1] * eps * SIG[YZ, kk, jj + 1]
            if jj - 1 > 0:
                hw = H[jj - 1] * eps * SIG[YZ, kk, jj - 1]
            if half:
                hs = L * (SZZP[kk, jj] - eps * _zy(kk, jj, n, by_f, SY) * SIG[YZ, kk, jj])
                r = ((he - hw) / dxi - hs / (0.5 * dsig)) / (L * H[jj])
            else:
                zy = _zy(kk + 1, jj, n, by_f, SY)
                hn = L * (SZZP[kk + 1, jj] - eps * zy * SIG[YZ, kk + 1, jj])
                zy = _zy(kk - 1, jj, n, by_f, SY)
                hs = L * (SZZP[kk - 1, jj] - eps * zy * SIG[YZ, kk - 1, jj])
                r = ((he - hw) / dxi + (hn - hs) / dsig) / (L * H[jj])
            r -= _inertia(fr2, eps, V, W, G, WY, WZ, kk, jj)
            rz[k, j] = r
    # continuity at the centres
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            jj = 2 * j + 1
            ee = eps * H[jj + 1] * V[kk, jj + 1]
            ew = eps * H[jj - 1] * V[kk, jj - 1]
            en = L * (W[kk + 1, jj] - eps * _zy(kk + 1, jj, n, by_f, SY) * V[kk + 1, jj])
            es = L * (W[kk - 1, jj] - eps * _zy(kk - 1, jj, n, by_f, SY) * V[kk - 1, jj])
            rc[k, j] = (ee - ew) / (xi_f[jj + 1] - xi_f[jj - 1]) + (en - es) / dsig
    edges[0] = 0.5 * (3.0 * s[0] - s[1]) - b_f[0]
    edges[1] = 0.5 * (3.0 * s[ny - 1] - s[ny - 2]) - b_f[nj - 1]
    if control == 0:
        q = 0.0
        for k in range(n):
            for j in range(ny):
                q += (xi_f[2 * j + 2] - xi_f[2 * j]) * H[2 * j + 1] * u[k, j]
        return L * dsig * q - 1.0
    a = 0.0
    for j in range(ny):
        a += (xi_f[2 * j + 2] - xi_f[2 * j]) * H[2 * j + 1]
    return L * a - area
