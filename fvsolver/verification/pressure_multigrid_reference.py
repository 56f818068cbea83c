"""NumPy reference of the multigrid operator and smoother
(fvsolver/solvers/full/pressure_multigrid.py).

An independent transcription of the operator in flux form (the kernel assembles a stencil):
face fluxes are computed from phi directly, vectorised, then differenced. The smoother
reference solves each column's equations with the other columns held fixed, by a dense
solve of the column block of the matrix.
"""

from __future__ import annotations

import numpy as np


def geometry(n, ny, L, b_by, S):
    """h on the lattice columns and z_y on the lattice (surface slope by central differences
    of S)."""
    b, by = np.asarray(b_by[0], float), np.asarray(b_by[1], float)
    S = np.asarray(S, float)
    h = S - b
    sy = np.zeros(2 * ny + 1)
    sy[1:-1] = (S[2:] - S[:-2]) * ny / L
    sg = np.arange(2 * n + 1)[:, None] / (2.0 * n)
    zy = (1.0 - sg) * by[None, :] + sg * sy[None, :]
    return h, zy


def centre_derivatives(phi):
    """(d phi/d sigma, d phi/d xi) at the centres, as the module docstring states."""
    n, ny = phi.shape
    ds, dx = 1.0 / n, 1.0 / ny
    ps = np.empty_like(phi)
    ps[1:-1] = (phi[2:] - phi[:-2]) / (2 * ds)
    if n >= 3:
        ps[0] = (-3 * phi[0] + 4 * phi[1] - phi[2]) / (2 * ds)
    else:
        ps[0] = (phi[1] - phi[0]) / ds
    ps[-1] = -(phi[-2] / 3 + phi[-1]) / ds  # quadratic through phi = 0 on the surface
    px = np.empty_like(phi)
    px[:, 1:-1] = (phi[:, 2:] - phi[:, :-2]) / (2 * dx)
    px[:, 0] = (-3 * phi[:, 0] + 4 * phi[:, 1] - phi[:, 2]) / (2 * dx)
    px[:, -1] = (3 * phi[:, -1] - 4 * phi[:, -2] + phi[:, -3]) / (2 * dx)
    return ps, px


def apply_reference(phi, L, eps, b_by, S, kappa=None):
    n, ny = phi.shape
    ds, dx = 1.0 / n, 1.0 / ny
    h, zy = geometry(n, ny, L, b_by, S)
    kap = np.ones((2 * n + 1, 2 * ny + 1)) if kappa is None else np.asarray(kappa, float)
    ps, px = centre_derivatives(phi)
    e2 = eps**2
    # xi-faces J = 0, 2, ..., 2ny at rows K = 1, 3, ...
    fx = np.zeros((n, ny + 1))
    kx = kap[1::2, 2:-1:2]
    zx = zy[1::2, 2:-1:2]
    hx = h[2:-1:2][None, :]
    fx[:, 1:-1] = kx * (e2 * hx / L * (phi[:, 1:] - phi[:, :-1]) / dx
                        - e2 * zx * 0.5 * (ps[:, 1:] + ps[:, :-1]))
    # sigma-faces K = 0, 2, ..., 2n at columns J = 1, 3, ...
    fs = np.zeros((n + 1, ny))
    ks = kap[2::2, 1::2]
    zs = zy[2::2, 1::2]
    hs = h[1::2][None, :]
    a22 = ks * L * (1 + e2 * zs**2) / hs
    a12 = -ks * e2 * zs
    fs[1:-1] = (a22[:-1] * (phi[1:] - phi[:-1]) / ds + a12[:-1] * 0.5 * (px[1:] + px[:-1]))
    fs[-1] = a22[-1] * (0.0 - phi[-1]) / (ds / 2)
    return (fx[:, 1:] - fx[:, :-1]) / dx + (fs[1:] - fs[:-1]) / ds


def zebra_reference(A, phi, f, sweeps=1):
    """Zebra line Gauss-Seidel with the dense matrix A (rows/cols ordered k * ny + j)."""
    n, ny = phi.shape
    x = phi.ravel().copy()
    fv = np.asarray(f, float).ravel()
    for _ in range(sweeps):
        for colour in (0, 1):
            for j in range(colour, ny, 2):
                idx = np.arange(n) * ny + j
                rest = fv[idx] - A[idx] @ x + A[np.ix_(idx, idx)] @ x[idx]
                x[idx] = np.linalg.solve(A[np.ix_(idx, idx)], rest)
    return x.reshape(n, ny)
