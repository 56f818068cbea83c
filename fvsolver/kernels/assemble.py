"""The full solver's Jacobian as a CSC matrix in one pass, from the coloured differences.

:meth:`fvsolver.full.FullProblem.jacobian` differences the residual once per colour group;
group g determines the entries (rows_g[i], owners_g[i]) = (R(x + dx_g) - R(x))[rows_g[i]] /
dx[owners_g[i]]. The columns of y_l and y_r (the last two unknowns) are differenced one by
one (dense columns), and the constraint row ``crow`` is replaced by its exact gradient
(except in the y_l, y_r columns, where the difference is kept). Exact zeros are dropped.

:func:`coloured_layout` (NumPy, once per problem) puts the coloured entries, less the
constraint row, in CSC order; :func:`assemble_csc` (numba) then writes data, indices and
indptr directly, in sorted row order within each column: the canonical CSC matrix that the
NumPy steps (COO, drop zeros, ``tocsc``) give, entry for entry
(``tests/test_assemble.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def coloured_layout(groups, size: int, crow: int):
    """The CSC layout of the coloured entries, less the constraint row ``crow``.

    ``groups``: [(members, rows, owners)] as FullProblem.pattern(); groups without rows are
    skipped (their residual is not evaluated). Returns (offsets, colptr, src, rows): group g
    stores its values buf[offsets[g]:offsets[g + 1]] = dR[rows_g]; the entries of column c
    are e = colptr[c] .. colptr[c + 1] - 1, at row rows[e], value buf[src[e]] / dx[c].
    """
    used = [g for g in groups if g[1].size]
    sizes = np.array([g[1].size for g in used], dtype=np.int64)
    offsets = np.zeros(len(used) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    r = np.concatenate([g[1] for g in used]).astype(np.int64)
    c = np.concatenate([g[2] for g in used]).astype(np.int64)
    flat = np.arange(r.size, dtype=np.int64)
    keep = r != crow
    r, c, flat = r[keep], c[keep], flat[keep]
    key = c * size + r
    order = np.argsort(key)
    key, r, flat = key[order], r[order], flat[order]
    if key.size > 1 and np.any(np.diff(key) == 0):
        raise ValueError("two colour groups determine the same Jacobian entry")
    colptr = np.zeros(size + 1, dtype=np.int64)
    np.cumsum(np.bincount(key // size, minlength=size), out=colptr[1:])
    return offsets, colptr, flat, r.astype(np.int32)


@njit(cache=True)
def assemble_csc(colptr, src, rows, buf, dx, crow, grad, dyl, dyr, data, indices, indptr):
    """Fill the CSC arrays (data, indices of length >= the entries, indptr of size + 1);
    return the number of entries.

    Columns c < size - 2: the coloured entries buf[src[e]] / dx[c] with the constraint row's
    grad[c] put in its row order; the last two columns (y_l, y_r): the dense differences
    ``dyl``, ``dyr``. Exact zeros are left out.
    """
    size = indptr.size - 1
    nnz = 0
    indptr[0] = 0
    for c in range(size - 2):
        g = grad[c]
        placed = g == 0.0
        d = dx[c]
        for e in range(colptr[c], colptr[c + 1]):
            r = rows[e]
            if not placed and r > crow:
                data[nnz] = g
                indices[nnz] = crow
                nnz += 1
                placed = True
            val = buf[src[e]] / d
            if val != 0.0:
                data[nnz] = val
                indices[nnz] = r
                nnz += 1
        if not placed:
            data[nnz] = g
            indices[nnz] = crow
            nnz += 1
        indptr[c + 1] = nnz
    for c in range(size - 2, size):
        col = dyl if c == size - 2 else dyr
        for r in range(size):
            if col[r] != 0.0:
                data[nnz] = col[r]
                indices[nnz] = r
                nnz += 1
        indptr[c + 1] = nnz
    return nnz
