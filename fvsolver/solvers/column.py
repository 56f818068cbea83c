"""The flat-bed column (Bagnold) problem: driver, NumPy reference residual, exact solution.

The flat bed is the verification scene for the rheology and the vertical discretisation
(design brief, verification ladder step 3). On a bed of depth 1 the exact steady state is
I = I0 everywhere (4.13), p = (1 - z)/C and u = (2 I~0 / (3 sqrt C)) (1 - (1 - z)^(3/2)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fvsolver.errors import SolverError
from fvsolver.kernels import column as _col
from fvsolver.model.rheology import Rheology
from fvsolver.model.stress import stress_reference, velocity_gradient


def column_residual_reference(u, dz, p_faces, rheology, i_char, delta, tan_theta):
    """NumPy reference of :func:`fvsolver.kernels.column.column_residual`."""
    n = u.size
    g = np.empty(n)
    g[0] = u[0] / (0.5 * dz)
    g[1:] = np.diff(u) / dz
    tau = np.zeros(n + 1)  # faces 0..n; face n is the surface
    for k in range(n):
        sigma, _ = stress_reference(velocity_gradient(0, g[k], 0, 0, 0, 0, 1.0), np.zeros((3, 3)),
                                    p_faces[k], rheology, i_char, delta)
        tau[k] = sigma[0, 2]
    return (tau[1:] - tau[:-1]) / dz + tan_theta


@dataclass
class ColumnSolution:
    z: np.ndarray  # cell centres
    u: np.ndarray
    p_faces: np.ndarray
    iterations: int
    residual: float


def exact_bagnold(z, I0_scaled: float, C: float, depth: float = 1.0):
    """u of (4.16) on a flat bed of the given depth."""
    return 2 * I0_scaled / (3 * math.sqrt(C)) * (depth**1.5 - (depth - z) ** 1.5)


def solve_column(rheology: Rheology, theta: float, i_char: float, n: int, delta: float = 0.0,
                 tol: float = 1e-12, max_iter: int = 200, u0: np.ndarray | None = None
                 ) -> ColumnSolution:
    """Steady flat-bed column of depth 1 with n cells (dimensionless units).

    The face pressures follow from the normal balance sigma_zz = -(1 - z): in simple shear
    sigma_zz = -C(I) p, so p = (1 - z)/C(I), iterated with I (a fixed point; one pass when
    N1 and N2 are constant).
    """
    dz = 1.0 / n
    z = (np.arange(n) + 0.5) * dz
    z_faces = np.arange(n) * dz
    u = np.array(z * (2 - z), dtype=float) if u0 is None else np.array(u0, dtype=float)
    args = rheology.kernel_args()
    tan_t = math.tan(theta)
    p_faces = (1 - z_faces) / rheology.C(rheology.steady_inertial_number(theta).I0)
    history = np.zeros(max_iter)
    total = 0
    for _ in range(50):
        its = _col.column_newton(u, dz, p_faces, *args, i_char, delta, tan_t, tol, max_iter,
                                 history)
        total += its
        g = np.empty(n)
        _col.face_gradients(u, dz, g)
        inertial = i_char * np.sqrt(g**2 + 4 * delta**2) / np.sqrt(np.maximum(p_faces, 1e-300))
        p_new = (1 - z_faces) / rheology.C(inertial)
        change = np.max(np.abs(p_new - p_faces))
        p_faces = p_new
        if change < tol:
            break
    res = np.empty(n)
    _col.column_residual(u, dz, p_faces, *args, i_char, delta, tan_t, res)
    rnorm = float(np.max(np.abs(res)))
    if not np.all(np.isfinite(u)) or rnorm > 1e3 * tol:
        raise SolverError(f"flat-bed column: momentum residual {rnorm:.3e} after {total} Newton "
                          f"iterations (tolerance {tol:g})")
    return ColumnSolution(z=z, u=u, p_faces=p_faces, iterations=total, residual=rnorm)
