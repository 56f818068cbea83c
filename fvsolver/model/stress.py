"""NumPy reference of the second-order stress (2.4)/(3.6), written with matrix algebra.

This is deliberately the plain transcription: D, W and D^2 as 3x3 matrices. The compiled
kernel :func:`fvsolver.kernels.stress.stress` must agree with it (``tests/test_stress.py``).
"""

from __future__ import annotations

import numpy as np

from fvsolver.kernels.stress import I_CAP
from fvsolver.model.rheology import Rheology

#: (i, j) index of each component in the order xx, yy, zz, xy, xz, yz
COMPONENTS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def velocity_gradient(uy, uz, vy, vz, wy, wz, eps) -> np.ndarray:
    """The matrix of (3.27): rows u, v, w; columns d/dx, d/dy, d/dz."""
    return np.array([[0.0, eps * uy, uz], [0.0, eps * vy, vz], [0.0, eps * wy, wz]])


def stress_reference(grad: np.ndarray, adv: np.ndarray, p: float, rheology: Rheology,
                     i_char: float, delta: float) -> tuple[np.ndarray, float]:
    """sigma (3x3) and the local inertial number, for one point."""
    eye = np.eye(3)
    d = 0.5 * (grad + grad.T)
    w = 0.5 * (grad - grad.T)
    d2 = d @ d
    norm2 = 0.5 * np.trace(d2) + delta**2
    norm = np.sqrt(norm2)
    inertial = I_CAP if p <= 0 else min(i_char * 2 * norm / np.sqrt(p), I_CAP)
    p = max(p, 0.0)  # a negative pressure carries no stress
    mu1 = rheology.mu1(inertial)
    n1 = rheology.N1(inertial)
    n2 = rheology.N2(inertial)
    if norm2 == 0:  # no deformation and no regularisation: isotropic (a rigid zone)
        return -p * eye, float(inertial)
    sigma = p * (-eye + mu1 / norm * (d - np.trace(d) / 3 * eye)
                 + (n1 / 2 + n2) / norm2 * (d2 - np.trace(d2) / 3 * eye)
                 - n1 / (4 * norm2) * (adv + d @ w - w @ d))
    return sigma, float(inertial)
