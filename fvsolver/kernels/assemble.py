"""The full solver's Jacobian as a CSC matrix in one pass, from the coloured differences.

:meth:`fvsolver.full.FullProblem.jacobian` differences the residual once per colour group;
group g determines the entries (rows_g[i], owners_g[i]) = (R(x + dx_g) - R(x))[rows_g[i]] /
dx[owners_g[i]]. The columns of y_l and y_r (the last two unknowns) are differenced one by
one (dense columns), and the constraint row ``crow`` is replaced by its exact gradient
(except in the y_l, y_r columns, where the difference is kept). Exact zeros are dropped.

:func:`coloured_layout` (a counting sort in numba, O(entries)) puts the coloured entries,
less the constraint row, in CSC order; :func:`assemble_csc` (numba) then writes data, indices and
indptr directly, in sorted row order within each column: the canonical CSC matrix that the
NumPy steps (COO, drop zeros, ``tocsc``) give, entry for entry
(``tests/test_assemble.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


def coloured_layout(groups, size: int, crow: int, sort: str = "counting"):
    """The CSC layout of the coloured entries, less the constraint row ``crow``.

    ``groups``: [(members, rows, owners)] as FullProblem.pattern(); groups without rows are
    skipped (their residual is not evaluated). Returns (offsets, colptr, src, rows): group g
    stores its values buf[offsets[g]:offsets[g + 1]] = dR[rows_g]; the entries of column c
    are e = colptr[c] .. colptr[c + 1] - 1, at row rows[e], value buf[src[e]] / dx[c].
    ``sort``: "counting" (:func:`counting_layout`: O(entries + size)) or "argsort" (NumPy's
    argsort of the key column * size + row: the reference); the keys are distinct, so both
    give the one order (tests/test_assemble.py).
    """
    used = [g for g in groups if g[1].size]
    sizes = np.array([g[1].size for g in used], dtype=np.int64)
    offsets = np.zeros(len(used) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    r = np.concatenate([g[1] for g in used]).astype(np.int64)
    c = np.concatenate([g[2] for g in used]).astype(np.int64)
    if sort == "counting":
        colptr = np.zeros(size + 1, dtype=np.int64)
        src = np.empty(r.size, dtype=np.int64)
        rows = np.empty(r.size, dtype=np.int32)
        m = counting_layout(r, c, size, crow, colptr, src, rows)
        if m < 0:
            raise ValueError("two colour groups determine the same Jacobian entry")
        return offsets, colptr, src[:m].copy(), rows[:m].copy()
    if sort != "argsort":
        raise ValueError(f"sort {sort!r}; allowed: 'counting', 'argsort'")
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
def counting_layout(r, c, size, crow, colptr, src, rows):
    """The entries (r[e], c[e]) with r[e] != crow in (column, row) order: one stable counting
    sort by column, then an insertion sort by row of any column whose rows are not already
    increasing (a colour group lists its rows in increasing order and every column belongs to
    one group, so FullProblem's columns already are: O(entries + size)). Writes colptr
    (size + 1), src[:m] (the entries' positions e) and rows[:m]; returns m, or -1 when two
    entries share a (row, column)."""
    n = r.size
    colptr[:] = 0
    for e in range(n):
        if r[e] != crow:
            colptr[c[e] + 1] += 1
    for i in range(size):
        colptr[i + 1] += colptr[i]
    m = colptr[size]
    fill = colptr[:size].copy()
    for e in range(n):
        if r[e] != crow:
            q = fill[c[e]]
            src[q] = e
            rows[q] = r[e]
            fill[c[e]] += 1
    for col in range(size):
        lo, hi = colptr[col], colptr[col + 1]
        for q in range(lo + 1, hi):
            if rows[q] > rows[q - 1]:
                continue
            rq, sq, i = rows[q], src[q], q  # insertion sort of this column's rows
            while i > lo and rows[i - 1] > rq:
                rows[i] = rows[i - 1]
                src[i] = src[i - 1]
                i -= 1
            rows[i] = rq
            src[i] = sq
        for q in range(lo + 1, hi):
            if rows[q] == rows[q - 1]:
                return -1
    return m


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
