"""The full problem's Jacobian dR/dx, assembled by coloured forward differences of the
residual (:meth:`fvsolver.solvers.full.problem.FullProblem.pattern` gives the colours), in
two ways that give the same matrix entry for entry: one numba pass
(:mod:`fvsolver.kernels.assemble`) and the NumPy reference (COO, drop zeros, tocsc). The
constraint row is analytic; the contact lines' columns are differenced densely."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from fvsolver.kernels.assemble import assemble_csc, coloured_layout

if TYPE_CHECKING:
    from fvsolver.solvers.full.problem import FullProblem


def assemble_numba(prob: FullProblem, x: np.ndarray, r0: np.ndarray) -> sp.csc_matrix:
    """FullProblem.jacobian, the sparse matrix written by one numba pass (the same
    differences as the NumPy assembly, the same matrix). The colouring and the layout are
    built for each Jacobian and dropped after it (at 512 x 128 they would keep 670 MB; the
    counting sort makes the layout O(entries))."""
    cached = prob._pattern is not None
    groups = prob.pattern()
    crow = prob.row_slices()["c"].start
    if prob.offsets["yl"][0] != prob.size - 2 or prob.offsets["yr"][0] != prob.size - 1:
        raise AssertionError("y_l, y_r must be the last two unknowns")
    offsets, colptr, src, rows = coloured_layout(groups, prob.size, crow)
    scale = prob.scales(x)
    buf = np.empty(int(offsets[-1]))
    g = 0
    for members, grows, _ in groups:
        if grows.size == 0:
            continue
        xp = x.copy()
        xp[members] += 1e-7 * scale[members]
        buf[offsets[g]:offsets[g + 1]] = (prob.residual(xp) - r0)[grows]
        g += 1
    if not cached:
        prob._pattern = groups = None
    dense = []
    for name in ("yl", "yr"):
        col = prob.offsets[name][0]
        d = 1e-7 * scale[col]
        xp = x.copy()
        xp[col] += d
        dense.append((prob.residual(xp) - r0) / d)
    grad = prob.constraint_gradient(x)
    cap = int(colptr[-1]) + 3 * prob.size
    data = np.empty(cap)
    indices = np.empty(cap, dtype=np.int32)
    indptr = np.empty(prob.size + 1, dtype=np.int32)
    nnz = assemble_csc(colptr, src, rows, buf, 1e-7 * scale, crow, grad, dense[0], dense[1],
                       data, indices, indptr)
    jac = sp.csc_matrix((data[:nnz].copy(), indices[:nnz].copy(), indptr),
                        shape=(prob.size, prob.size))
    jac.has_sorted_indices = True
    return jac


def assemble_numpy(prob: FullProblem, x: np.ndarray, r0: np.ndarray) -> sp.csc_matrix:
    """FullProblem.jacobian by the NumPy reference assembly: COO, drop zeros, tocsc."""
    scale = prob.scales(x)
    rows_all, cols_all, vals_all = [], [], []
    for members, rows, owners in prob.pattern():
        if rows.size == 0:
            continue
        rows_all.append(rows)
        cols_all.append(owners)
        vals_all.append(prob.coloured_entries(x, r0, scale, members, rows, owners))
    for name in ("yl", "yr"):
        col = prob.offsets[name][0]
        dx = 1e-7 * scale[col]
        xp = x.copy()
        xp[col] += dx
        dr = (prob.residual(xp) - r0) / dx
        nz = np.nonzero(dr)[0]
        rows_all.append(nz)
        cols_all.append(np.full(nz.size, col))
        vals_all.append(dr[nz])
    rows = np.concatenate(rows_all)
    cols = np.concatenate(cols_all)
    vals = np.concatenate(vals_all)
    # the constraint row (rc[0, 0]): replace the coloured entries by the exact gradient,
    # keeping the finite-difference columns of y_l and y_r
    crow = prob.row_slices()["c"].start
    keep = (rows != crow) | np.isin(cols, [prob.offsets["yl"][0], prob.offsets["yr"][0]])
    rows, cols, vals = rows[keep], cols[keep], vals[keep]
    g = prob.constraint_gradient(x)
    nz = np.nonzero(g)[0]
    rows = np.concatenate([rows, np.full(nz.size, crow)])
    cols = np.concatenate([cols, nz])
    vals = np.concatenate([vals, g[nz]])
    nz = vals != 0.0  # rows within reach that the unknown does not touch
    jac = sp.coo_matrix((vals[nz], (rows[nz], cols[nz])), shape=(prob.size, prob.size))
    return jac.tocsc()
