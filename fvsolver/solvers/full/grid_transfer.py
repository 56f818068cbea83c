"""Transfers between two FullProblems of the grid sequence (n x ny fine, nc x nyc coarse,
nested: coarse lattice points are fine lattice points, docs/projection.md, "Newton-multigrid
with rediscretised coarse grids").

- :func:`prolongation`: the matrix of :func:`fvsolver.solvers.full.starts.prolong` (bilinear
  in (sigma, xi) with the known boundary values, zero for the corrections it carries, as
  points; linear extrapolation beyond them; s linear in xi; the contact lines copied).
- :func:`state_restriction`: cell averages of the children (u, p: the 2 x 2 or 1 x 2 fine
  cells; v: injected in xi at the coincident faces, averaged in sigma; w: injected in sigma,
  averaged in xi; s: the mean of the two columns), contact lines injected.
- :func:`row_restriction`: residual rows (pointwise difference quotients, docs/numerics.md
  section 12) to coarse rows, the transpose of the matching interpolation normalised to
  weights summing to 1 (full weighting); the flux/area constraint (row c[0, 0]) and the
  contact-line rows injected.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def interp_matrix(src, tgt, lo=None, hi=None) -> sp.csr_matrix:
    """Linear interpolation from values at ``src`` (increasing) to ``tgt``, with optional
    fixed zero values at the points ``lo`` (below src) and ``hi`` (above); linear
    extrapolation beyond the outermost points. Columns: the src values only."""
    src = np.asarray(src, dtype=float)
    tgt = np.asarray(tgt, dtype=float)
    pts, idx = src, np.arange(src.size)
    if lo is not None:
        pts, idx = np.concatenate([[lo], pts]), np.concatenate([[-1], idx])
    if hi is not None:
        pts, idx = np.concatenate([pts, [hi]]), np.concatenate([idx, [-1]])
    a = np.clip(np.searchsorted(pts, tgt) - 1, 0, pts.size - 2)
    wb = (tgt - pts[a]) / (pts[a + 1] - pts[a])
    rows = np.concatenate([np.arange(tgt.size)] * 2)
    cols = np.concatenate([idx[a], idx[a + 1]])
    vals = np.concatenate([1.0 - wb, wb])
    keep = (cols >= 0) & (vals != 0.0)
    return sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(tgt.size, src.size))


def _sig(n):
    return (np.arange(n) + 0.5) / n, np.arange(1, n) / n


def _fields(coarse, fine):
    """The 1-D interpolations (sigma, xi) of each field, as prolong uses them."""
    sc, sfc = _sig(coarse.nsigma)
    tc, tfc = _sig(fine.nsigma)
    xc, xfc = coarse.xi_centres, coarse.xi_faces
    tx, txf = fine.xi_centres, fine.xi_faces
    return {"u": (interp_matrix(sc, tc, lo=0.0), interp_matrix(xc, tx, 0.0, 1.0)),
            "v": (interp_matrix(sc, tc, lo=0.0), interp_matrix(xfc, txf, 0.0, 1.0)),
            "w": (interp_matrix(sfc, tfc, lo=0.0), interp_matrix(xc, tx, 0.0, 1.0)),
            "p": (interp_matrix(sc, tc, hi=1.0), interp_matrix(xc, tx)),
            "c": (interp_matrix(sc, tc), interp_matrix(xc, tx))}


def prolongation(coarse, fine) -> sp.csr_matrix:
    """Fine unknowns <- coarse unknowns: the linear map of ``starts.prolong``."""
    f = _fields(coarse, fine)
    blocks = [sp.kron(*f[k]) for k in ("u", "v", "w", "p")]
    blocks += [f["p"][1], sp.identity(2)]
    return sp.block_diag(blocks, format="csr")


def _normalised_transpose(p):
    r = sp.csr_matrix(p.T)
    s = np.asarray(r.sum(axis=1)).ravel()
    s[s == 0.0] = 1.0
    return sp.diags(1.0 / s) @ r


def row_restriction(coarse, fine) -> sp.csr_matrix:
    """Coarse residual rows <- fine rows (full weighting; constraint and edges injected)."""
    f = _fields(coarse, fine)
    x = sp.kron(*f["u"])
    y = sp.kron(*f["v"])
    # z rows: faces k + 1/2 (k < n - 1) as w; the top half-cell row (the surface condition on
    # p) as a row of its own, in xi only
    zf = sp.block_diag([sp.kron(*f["w"]), f["p"][1]], format="csr")
    # the flux constraint (continuity row (0, 0)) feeds the coarse constraint only
    c = sp.kron(*f["c"], format="coo")
    off = (c.row != 0) & (c.col != 0)
    c = sp.csr_matrix((np.concatenate([c.data[off], [1.0]]),
                       (np.concatenate([c.row[off], [0]]), np.concatenate([c.col[off], [0]]))),
                      shape=c.shape)
    p_rows = sp.block_diag([x, y, zf.tocsr(), c.tocsr(), sp.identity(2)], format="csr")
    return _normalised_transpose(p_rows).tocsr()


_CACHE: dict = {}


def transfers(coarse, fine) -> tuple:
    """(prolongation, row restriction, state restriction) of the pair, cached by the grids
    (they do not depend on the state)."""
    key = (fine.nsigma, fine.ny, coarse.nsigma, coarse.ny, fine.clustering, coarse.clustering)
    if key not in _CACHE:
        if len(_CACHE) > 32:
            _CACHE.clear()
        _CACHE[key] = (prolongation(coarse, fine), row_restriction(coarse, fine),
                       state_restriction(coarse, fine))
    return _CACHE[key]


def half_transfers(coarse, fine) -> tuple:
    """:func:`transfers` between two HalfProblems (left halves of mirror-symmetric
    problems): the whole-domain maps between the mirrored states, P_h = S_f P E_c (S: the
    half unknowns of a whole state, E: the mirror expansion), R_h = (kept rows)_c R M_f (M:
    the half rows mirrored, ``HalfProblem.row_mirror``), the state restriction S_c Q E_f.
    Exact on mirror-symmetric states and residuals, since the whole-domain maps preserve the
    mirror symmetry (the column lattices are symmetric and the fine half has an even number
    of columns, so no coarse column straddles the centreline)."""
    if fine.columns % 2:
        raise ValueError(f"a half problem of {fine.columns} columns cannot be coarsened "
                         "(an even number is needed)")
    key = ("half", fine.full.nsigma, fine.full.ny, coarse.full.nsigma, coarse.full.ny,
           fine.full.clustering, coarse.full.clustering)
    if key not in _CACHE:
        p, r, q = transfers(coarse.full, fine.full)
        _CACHE[key] = ((fine.selection() @ p @ coarse.E).tocsr(),
                       (r[coarse.rows] @ fine.row_mirror()).tocsr(),
                       (coarse.selection() @ q @ fine.E).tocsr())
    return _CACHE[key]


def _pairs(nf, nc):
    """Averaging nf fine cells (or faces in one direction) into nc coarse: the mean of the
    two children when nf = 2 nc, the identity when nf = nc."""
    if nf == nc:
        return sp.identity(nc, format="csr")
    if nf != 2 * nc:
        raise ValueError(f"grids {nf} and {nc} are not nested (ratio 1 or 2)")
    r = np.repeat(np.arange(nc), 2)
    return sp.csr_matrix((np.full(nf, 0.5), (r, np.arange(nf))), shape=(nc, nf))


def _inject(nf_faces, nc_faces):
    """Interior faces (nf - 1 fine, nc - 1 coarse): coarse face K at fine face 2K (or K)."""
    if nf_faces == nc_faces:
        return sp.identity(nc_faces, format="csr")
    cols = 2 * np.arange(1, nc_faces + 1) - 1
    return sp.csr_matrix((np.ones(nc_faces), (np.arange(nc_faces), cols)),
                         shape=(nc_faces, nf_faces))


def state_restriction(coarse, fine) -> sp.csr_matrix:
    """Coarse unknowns <- fine unknowns (cell averages, injection at coincident faces)."""
    n, ny = fine.nsigma, fine.ny
    nc, nyc = coarse.nsigma, coarse.ny
    cs, cx = _pairs(n, nc), _pairs(ny, nyc)
    fs, fx = _inject(n - 1, nc - 1), _inject(ny - 1, nyc - 1)
    blocks = [sp.kron(cs, cx), sp.kron(cs, fx), sp.kron(fs, cx), sp.kron(cs, cx), cx,
              sp.identity(2)]
    return sp.block_diag(blocks, format="csr")
