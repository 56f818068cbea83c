"""The coarse-graining kernel: Lucy's polynomial (as MercuryCG), averaged over the periodic
length, in the (y, z) plane (docs/numerics.md section 15).

    W(r) = 5 / (pi c^2 L_x) (1 + 3 q) (1 - q)^3,   q = r / c < 1,

is C^2 and vanishes with its first two derivatives at the cut-off c, so the gradient of a
coarse-grained field is the exact derivative of a smooth field: no cut-off term is lost (a
Gaussian cut at 3 widths drops the jump there and gives gradients 5 % low). The width w is
the kernel's standard deviation along one axis, as for a Gaussian of width w: <r^2> =
(5/28) c^2 = 2 w^2, so c = sqrt(56/5) w = 3.347 w.

The 1-D kernel of the equivalent depth is Lucy's 1-D form 5 / (4 c) (1 + 3 q)(1 - q)^3.

Two coarse-grained fields of white noise at points Delta apart correlate as the kernel's
autocorrelation (W * W)(Delta) / (W * W)(0): :func:`correlation` (tabulated once), which
:func:`effective_cells` turns into the number of independent cells of a set of cells.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

#: the cut-off radius in widths: c^2 = (56/5) w^2
CUTOFF = math.sqrt(56.0 / 5.0)
NAME = ("Lucy polynomial 5/(pi c^2 Lx) (1 + 3q)(1 - q)^3, q = r/c, averaged over the "
        "periodic length; c = sqrt(56/5) w (w the standard deviation along one axis)")


def cutoff(width: float) -> float:
    return CUTOFF * width


def weights(points: np.ndarray, centres: np.ndarray, width: float, lx: float):
    """(point index, grain index, W, dW/dy, dW/dz) of every pair closer than the cut-off,
    per unit volume (1/m^3 and 1/m^4), for (n, 2) ``points`` and (m, 2) ``centres`` in
    (y, z); the derivatives are with respect to the point."""
    c = cutoff(width)
    tree_p, tree_c = cKDTree(points), cKDTree(centres)
    coo = tree_p.sparse_distance_matrix(tree_c, c, output_type="coo_matrix")
    row, col = coo.row, coo.col
    q = coo.data / c
    a = 5.0 / (math.pi * c**2 * lx)
    w = a * (1 + 3 * q) * (1 - q) ** 3
    g = -12.0 * a * (1 - q) ** 2 / c**2  # dW/dy = g (y - y_i)
    gy = g * (points[row, 0] - centres[col, 0])
    gz = g * (points[row, 1] - centres[col, 1])
    return row, col, w, gy, gz


def weights_1d(points: np.ndarray, centres: np.ndarray, width: float, lx: float):
    """(point index, grain index, W) of the 1-D kernel, per unit area (1/m^2)."""
    c = cutoff(width)
    tree_p, tree_c = cKDTree(points[:, None]), cKDTree(centres[:, None])
    coo = tree_p.sparse_distance_matrix(tree_c, c, output_type="coo_matrix")
    q = coo.data / c
    return coo.row, coo.col, 5.0 / (4.0 * c * lx) * (1 + 3 * q) * (1 - q) ** 3


@lru_cache(maxsize=1)
def _correlation_table(n: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """(W * W)(Delta) / (W * W)(0) for Delta / c in [0, 2], by quadrature on a grid of
    spacing c / 100 (the table to 1e-4)."""
    x = np.linspace(-1.0, 1.0, 201)
    xx, yy = np.meshgrid(x, x)
    r = np.hypot(xx, yy)
    w = np.where(r < 1, (1 + 3 * r) * (1 - r) ** 3, 0.0)
    shifts = np.linspace(0.0, 2.0, n)
    out = []
    for s in shifts:
        xs = xx - s
        rs = np.hypot(xs, yy)
        ws = np.where(rs < 1, (1 + 3 * rs) * (1 - rs) ** 3, 0.0)
        out.append(float(np.sum(w * ws)))
    out = np.asarray(out)
    return shifts, out / out[0]


def correlation(distance: np.ndarray, width: float) -> np.ndarray:
    """The correlation of two coarse-grained white-noise fields ``distance`` apart."""
    shifts, table = _correlation_table()
    return np.interp(np.asarray(distance) / cutoff(width), shifts, table, right=0.0)


def effective_cells(y: np.ndarray, z: np.ndarray, width: float) -> float:
    """N_eff = N^2 / sum_ij rho_ij of cells at (y, z): the number of independent values
    that the mean of the cells' coarse-grained noise has (N where the cells are more
    than two cut-offs apart, about one per kernel area where they are dense)."""
    pts = np.column_stack([np.ravel(y), np.ravel(z)])
    n = pts.shape[0]
    if n == 0:
        return 0.0
    tree = cKDTree(pts)
    coo = tree.sparse_distance_matrix(tree, 2 * cutoff(width), output_type="coo_matrix")
    # every pair once each way; the diagonal (rho = 1) once, whether or not the sparse
    # matrix stored its zero distances
    off = coo.row != coo.col
    total = n + float(np.sum(correlation(coo.data[off], width)))
    return n * n / total


__all__ = ["CUTOFF", "NAME", "cutoff", "weights", "weights_1d", "correlation",
           "effective_cells"]
