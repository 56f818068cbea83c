"""The lattice of the NumPy reference residual (:mod:`fvsolver.verification.reference`): the
geometry of docs/numerics.md section 12 on the fine lattice of half-cell spacing, K = 0..2n
(sigma), J = 0..2ny (xi), and the unknowns u, v, w, p placed on it point by point, literally,
with Python loops (tiny grids only). Lattice entries that section 12 leaves undefined (and
never uses) hold NaN.
"""

from __future__ import annotations

import math

import numpy as np

# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------


def lattice_geometry(s, y_left: float, y_right: float, channel, n: int,
                     clustering: float = 0.0) -> dict:
    """y_J, b_J, b'_J, S_J, h_J, s'_J, sigma_K and z_y(K, J) on the fine lattice.

    The lattice columns sit at xi_J = zeta_J - a sin(2 pi zeta_J) / (2 pi), zeta_J = J/(2ny),
    a = ``clustering``; every xi-difference at J divides by the local spacing
    ``dxi[J]`` = xi_{J+1} - xi_{J-1} (one-sided half steps: xi_2 - xi_1 at J = 1 and
    xi_{2ny-1} - xi_{2ny-2} at J = 2ny - 1). s'_J and z_y are defined for 1 <= J <= 2ny-1 only
    (NaN at the contact lines).
    """
    s = np.asarray(s, dtype=float)
    ny = s.size
    length = y_right - y_left
    nj = 2 * ny + 1
    nk = 2 * n + 1
    zeta = np.arange(nj) / (2 * ny)
    xi = zeta - clustering * np.sin(2 * math.pi * zeta) / (2 * math.pi)
    xi[0], xi[-1] = 0.0, 1.0
    dxi = np.full(nj, np.nan)
    dxi[1:-1] = xi[2:] - xi[:-2]
    sig = np.arange(nk) / (2 * n)
    y = y_left + length * xi
    b = np.asarray(channel.b(y), dtype=float)
    b_y = np.asarray(channel.b_y(y), dtype=float)

    big_s = np.full(nj, np.nan)
    for j in range(ny):
        big_s[2 * j + 1] = s[j]
    for j in range(ny - 1):
        big_s[2 * j + 2] = 0.5 * (s[j] + s[j + 1])
    big_s[0] = float(channel.b(y_left))
    big_s[2 * ny] = float(channel.b(y_right))
    h = big_s - b
    h[0] = 0.0  # exactly zero at the contact lines
    h[2 * ny] = 0.0

    s_prime = np.full(nj, np.nan)
    for jj in range(1, 2 * ny):
        s_prime[jj] = (big_s[jj + 1] - big_s[jj - 1]) / (length * dxi[jj])

    z_y = np.full((nk, nj), np.nan)
    for kk in range(nk):
        for jj in range(1, 2 * ny):
            z_y[kk, jj] = (1 - sig[kk]) * b_y[jj] + sig[kk] * s_prime[jj]

    return {"n": n, "ny": ny, "L": length, "dxi": dxi, "dsigma": 1.0 / n, "xi": xi,
            "sigma": sig, "y": y, "b": b, "b_y": b_y, "S": big_s, "h": h,
            "s_prime": s_prime, "z_y": z_y}


# --------------------------------------------------------------------------------------------
# fields on the lattice
# --------------------------------------------------------------------------------------------


def lattice_u(u, n: int, ny: int) -> np.ndarray:
    """U: centres, then interior even J (mean over J +- 1), then even K."""
    big = np.full((2 * n + 1, 2 * ny + 1), np.nan)
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            big[kk, 2 * j + 1] = u[k, j]
        for jj in range(2, 2 * ny, 2):
            big[kk, jj] = 0.5 * (big[kk, jj - 1] + big[kk, jj + 1])
        big[kk, 0] = 0.0
        big[kk, 2 * ny] = 0.0
    for kk in range(2, 2 * n, 2):
        big[kk, :] = 0.5 * (big[kk - 1, :] + big[kk + 1, :])
    big[0, :] = 0.0
    big[2 * n, :] = 1.5 * big[2 * n - 1, :] - 0.5 * big[2 * n - 3, :]  # linear extrapolation
    return big


def lattice_v(v, n: int, ny: int) -> np.ndarray:
    """V: interior xi-faces, zero at the contact lines, odd J by the mean, then even K."""
    big = np.full((2 * n + 1, 2 * ny + 1), np.nan)
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny - 1):
            big[kk, 2 * j + 2] = v[k, j]
        big[kk, 0] = 0.0
        big[kk, 2 * ny] = 0.0
        for jj in range(1, 2 * ny, 2):
            big[kk, jj] = 0.5 * (big[kk, jj - 1] + big[kk, jj + 1])
    for kk in range(2, 2 * n, 2):
        big[kk, :] = 0.5 * (big[kk - 1, :] + big[kk + 1, :])
    big[0, :] = 0.0
    big[2 * n, :] = 1.5 * big[2 * n - 1, :] - 0.5 * big[2 * n - 3, :]
    return big


def lattice_w(w, big_v: np.ndarray, geo: dict, eps: float, wsurf=None) -> np.ndarray:
    """W: interior sigma-faces, 0 at the base, kinematic at the surface, then odd K, even J;
    ``wsurf`` (transient): the surface rate s_t of each column, added at the surface."""
    n, ny = geo["n"], geo["ny"]
    big = np.full((2 * n + 1, 2 * ny + 1), np.nan)
    for j in range(ny):
        jj = 2 * j + 1
        for k in range(n - 1):
            big[2 * k + 2, jj] = w[k, j]
        big[0, jj] = 0.0
        big[2 * n, jj] = eps * geo["s_prime"][jj] * big_v[2 * n, jj]  # (3.28)
        if wsurf is not None:
            big[2 * n, jj] += wsurf[j]
        for kk in range(1, 2 * n, 2):
            big[kk, jj] = 0.5 * (big[kk - 1, jj] + big[kk + 1, jj])
    for jj in range(2, 2 * ny, 2):
        big[:, jj] = 0.5 * (big[:, jj - 1] + big[:, jj + 1])
    big[:, 0] = 0.0
    big[:, 2 * ny] = 0.0
    return big


def lattice_p(p, n: int, ny: int) -> np.ndarray:
    """P: centres, interior even J, interior even K; base extrapolated, surface 0.

    Section 12 defines no P at the contact lines (J = 0, 2ny); it is never used (NaN here).
    """
    big = np.full((2 * n + 1, 2 * ny + 1), np.nan)
    for k in range(n):
        kk = 2 * k + 1
        for j in range(ny):
            big[kk, 2 * j + 1] = p[k, j]
        for jj in range(2, 2 * ny, 2):
            big[kk, jj] = 0.5 * (big[kk, jj - 1] + big[kk, jj + 1])
    inner = slice(1, 2 * ny)
    for kk in range(2, 2 * n, 2):
        big[kk, inner] = 0.5 * (big[kk - 1, inner] + big[kk + 1, inner])
    big[0, inner] = 2 * big[1, inner] - big[2, inner]
    big[2 * n, inner] = 0.0
    return big
