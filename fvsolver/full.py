"""The full solver: steady flow, free surface and contact lines from (3.23)-(3.33).

The discrete steady equations of docs/numerics.md section 12 (staggered finite volumes on the
terrain-following (xi, sigma) grid, the full second-order stress) are evaluated by the numba
kernel :func:`fvsolver.kernels.full.residual`. They are driven to steady state by implicit
pseudo-time stepping (pseudo-transient continuation, Kelley & Keyes 1998): each step solves

    (M / dtau - dR/dx) dx = R(x),

M = 1 on the momentum rows (u, v, w) and 0 on continuity, the top pressure rows, the contact
lines and the flux constraint, so continuity and the kinematic condition hold exactly at
every pseudo-time step (the coupled solve is the projection). dtau grows by switched
evolution relaxation (dtau <- dtau max(|R_old| / |R_new|, 2), |R| the RMS residual) until
the step is a Newton step. The
Jacobian dR/dx is assembled by coloured finite differences of the kernel (one residual per
colour) and factorised by :mod:`fvsolver.linear` (SuperLU, or PARDISO where the optional
pypardiso is installed). The fixed point does not depend on dtau.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import linear
from .asymptotic import Asymptotic, Grid, solve_asymptotic
from .channel import Channel
from .errors import InputError, SolverError
from .kernels import full as kfull
from .kernels.assemble import assemble_csc, coloured_layout
from .rheology import Rheology
from .wellposed import static_zones_expected, threshold_margin

#: offsets (k_row - k_col, j_row - j_col) through which each unknown reaches the residual
#: rows (min, max in k; min, max in j), measured from a dense finite-difference Jacobian
#: on a 10 x 14 grid with every term on (N1, N2, Fr != 0, asymmetric base); they fix the
#: colouring, and tests/test_full.py holds the coloured Jacobian to the dense one
REACH = {"u": (-2, 2, -2, 2), "v": (-2, 2, -2, 3), "w": (-2, 2, -2, 2), "p": (-1, 1, -1, 1),
         "s": (0, 0, -3, 3)}


@dataclass
class FullProblem:
    """One discrete steady problem: channel, rheology, parameters and grid size."""

    channel: Channel
    rheology: Rheology
    theta: float
    epsilon: float
    froude: float
    I_char: float
    nsigma: int
    ny: int
    delta: float = 1e-6
    control: str = "flux"
    area: float | None = None
    #: flux of the constraint (3.32): 1 in the paper's scaling
    flux_target: float = 1.0
    #: optional source terms {"x", "y", "z"} added to the momentum residuals (manufactured
    #: solutions); arrays shaped like the residual blocks
    sources: dict | None = None

    def __post_init__(self):
        n, ny = self.nsigma, self.ny
        if n < 2 or ny < 4:
            raise InputError(f"grid {n} x {ny}: the full solver needs nsigma >= 2 and ny >= 4",
                             key="grid.ny")
        if self.control not in ("flux", "area"):
            raise InputError(f"control {self.control!r}; allowed: 'flux', 'area'",
                             key="solver.control")
        if self.control == "area" and not (self.area and self.area > 0):
            raise InputError("control = 'area' needs area > 0", key="solver.area")
        self.shapes = {"u": (n, ny), "v": (n, ny - 1), "w": (n - 1, ny), "p": (n, ny),
                       "s": (ny,), "yl": (), "yr": ()}
        self.offsets = {}
        off = 0
        for name, shape in self.shapes.items():
            size = int(np.prod(shape)) if shape else 1
            self.offsets[name] = (off, off + size)
            off += size
        self.size = off
        self.laws = self.rheology.kernel_args()
        self.has_n1 = not self.rheology.N1.is_zero
        self.tan_theta = math.tan(self.theta)
        self.fr2 = self.froude**2
        self._pattern = None

    # ---- packing -----------------------------------------------------------------------
    def unpack(self, x: np.ndarray) -> dict:
        out = {}
        for name, (a, b) in self.offsets.items():
            shape = self.shapes[name]
            out[name] = x[a:b].reshape(shape) if shape else float(x[a])
        return out

    def expand(self, x: np.ndarray) -> np.ndarray:
        """The whole state (the identity here; see HalfProblem)."""
        return x

    def pack(self, u, v, w, p, s, yl, yr) -> np.ndarray:
        return np.concatenate([np.ravel(u), np.ravel(v), np.ravel(w), np.ravel(p), np.ravel(s),
                               [yl], [yr]]).astype(float)

    # ---- geometry ----------------------------------------------------------------------
    def lattice_columns(self, yl: float, yr: float) -> tuple[np.ndarray, np.ndarray]:
        """b and b_y at the lattice columns y_J = y_l + L J / (2 ny)."""
        y = yl + (yr - yl) * np.arange(2 * self.ny + 1) / (2 * self.ny)
        return (np.asarray(self.channel.b(y), dtype=float),
                np.asarray(self.channel.b_y(y), dtype=float))

    def centres(self, yl: float, yr: float) -> np.ndarray:
        return yl + (yr - yl) * (np.arange(self.ny) + 0.5) / self.ny

    # ---- residual ----------------------------------------------------------------------
    def blocks(self, x: np.ndarray) -> dict:
        """All residual blocks of the state x (rc[0, 0] is continuity, not the constraint)."""
        f = self.unpack(x)
        n, ny = self.nsigma, self.ny
        b_f, by_f = self.lattice_columns(f["yl"], f["yr"])
        rx = np.empty((n, ny))
        ry = np.empty((n, ny - 1))
        rz = np.empty((n, ny))
        rc = np.empty((n, ny))
        edges = np.empty(2)
        control = 0 if self.control == "flux" else 1
        area = 0.0 if self.area is None else float(self.area)
        work = getattr(self, "_work", None)
        if work is None:  # the kernel's work arrays, reused from call to call
            work = self._work = (np.empty((kfull.WORK_PLANES, 2 * n + 1, 2 * ny + 1)),
                                 np.empty((kfull.WORK_ROWS, 2 * ny + 1)))
        constraint = kfull.residual_into(
            f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"], b_f, by_f,
            self.epsilon, self.tan_theta, self.fr2, *self.laws, self.I_char, self.delta,
            self.has_n1, control, area, rx, ry, rz, rc, edges, *work)
        if control == 0:
            constraint += 1.0 - self.flux_target
        if self.sources is not None:
            rx += self.sources["x"]
            ry += self.sources["y"]
            rz += self.sources["z"]
        return {"x": rx, "y": ry, "z": rz, "c": rc, "constraint": constraint, "edges": edges}

    def residual(self, x: np.ndarray) -> np.ndarray:
        """The residual vector (R_x, R_y, R_z, R_c, contact lines), rows as row_slices();
        R_c[0, 0] holds the constraint (flux or area)."""
        r = self.blocks(x)
        rc = r["c"].copy()
        rc[0, 0] = r["constraint"]
        return np.concatenate([r["x"].ravel(), r["y"].ravel(), r["z"].ravel(), rc.ravel(),
                               r["edges"]])

    def row_slices(self) -> dict:
        n, ny = self.nsigma, self.ny
        sizes = {"x": n * ny, "y": n * (ny - 1), "z": n * ny, "c": n * ny, "edges": 2}
        out, off = {}, 0
        for k, s in sizes.items():
            out[k] = slice(off, off + s)
            off += s
        return out

    def residual_norms(self, x: np.ndarray) -> dict[str, float]:
        r = self.blocks(x)
        rc = r["c"].copy()
        rc[0, 0] = 0.0
        return {"x-momentum": float(np.max(np.abs(r["x"]))),
                "y-momentum": float(np.max(np.abs(r["y"]))),
                "z-momentum": float(np.max(np.abs(r["z"]))),
                "continuity": float(np.max(np.abs(rc))),
                self.control: float(abs(r["constraint"])),
                "contact lines": float(np.max(np.abs(r["edges"])))}

    # ---- Jacobian ----------------------------------------------------------------------
    def _positions(self):
        """(k, j) position of every unknown and residual row, for the colouring."""
        n, ny = self.nsigma, self.ny

        def grid(shape):
            k, j = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
            return k.ravel(), j.ravel()

        uk, uj = grid((n, ny))
        vk, vj = grid((n, ny - 1))
        wk, wj = grid((n - 1, ny))
        cols = {"u": (uk, uj), "v": (vk, vj), "w": (wk, wj), "p": (uk, uj)}
        rk = np.concatenate([uk, vk, uk, uk, [0, 0]])
        rj = np.concatenate([uj, vj, uj, uj, [0, ny - 1]])
        return cols, rk, rj

    def pattern(self):
        """Colour groups: (members, rows, owner columns) of the entries each one determines.

        Two unknowns of one block share a colour when their (k, j) agree modulo the width of
        the block's reach, so no residual row sees two of them; a row's owner is the member
        whose offset to the row lies in the reach.
        """
        if self._pattern is not None:
            return self._pattern
        cols, rk, rj = self._positions()
        groups = []
        for name in ("u", "v", "w", "p", "s"):
            a, _ = self.offsets[name]
            k0, k1, j0, j1 = REACH[name]
            mk, mj = k1 - k0 + 1, j1 - j0 + 1
            if name == "s":
                nk_b, nj_b = 1, self.ny
                ck, cj = np.zeros(self.ny, dtype=int), np.arange(self.ny)
                rkk = np.zeros_like(rk)
            else:
                nk_b, nj_b = self.shapes[name]
                ck, cj = cols[name]
                rkk = rk
            for c0 in range(mk):
                for c1 in range(mj):
                    members = a + np.nonzero((ck % mk == c0) & (cj % mj == c1))[0]
                    if members.size == 0:
                        continue
                    # owner: k_row - k0 - m_k + 1 <= k_own <= k_row - k0, k_own = c0 (mod m_k)
                    base_k = rkk - k1
                    own_k = base_k + (c0 - base_k) % mk
                    base_j = rj - j1
                    own_j = base_j + (c1 - base_j) % mj
                    ok = (own_k >= 0) & (own_k < nk_b) & (own_j >= 0) & (own_j < nj_b)
                    rows = np.nonzero(ok)[0]
                    groups.append((members, rows, a + own_k[ok] * nj_b + own_j[ok]))
        self._pattern = groups
        return groups

    def jacobian(self, x: np.ndarray, r0: np.ndarray | None = None,
                 assembly: str = "numba") -> sp.csc_matrix:
        """dR/dx by coloured forward differences; the constraint row analytically.

        ``assembly``: "numba" (one pass, :mod:`fvsolver.kernels.assemble`) or "numpy" (the
        reference: COO, drop zeros, tocsc); the two give the same matrix, entry for entry.
        """
        if r0 is None:
            r0 = self.residual(x)
        if assembly == "numba":
            return _jacobian_numba(self, x, r0)
        scale = self._scales(x)
        rows_all, cols_all, vals_all = [], [], []
        for members, rows, owners in self.pattern():
            if rows.size == 0:
                continue
            dx = 1e-7 * scale[members]
            xp = x.copy()
            xp[members] += dx
            dr = self.residual(xp) - r0
            step = np.zeros(self.size)
            step[members] = dx
            rows_all.append(rows)
            cols_all.append(owners)
            vals_all.append(dr[rows] / step[owners])
        for name in ("yl", "yr"):
            col = self.offsets[name][0]
            dx = 1e-7 * scale[col]
            xp = x.copy()
            xp[col] += dx
            dr = (self.residual(xp) - r0) / dx
            nz = np.nonzero(dr)[0]
            rows_all.append(nz)
            cols_all.append(np.full(nz.size, col))
            vals_all.append(dr[nz])
        rows = np.concatenate(rows_all)
        cols = np.concatenate(cols_all)
        vals = np.concatenate(vals_all)
        # the constraint row (rc[0, 0]): replace the coloured entries by the exact gradient,
        # keeping the finite-difference columns of y_l and y_r
        crow = self.row_slices()["c"].start
        keep = (rows != crow) | np.isin(cols, [self.offsets["yl"][0], self.offsets["yr"][0]])
        rows, cols, vals = rows[keep], cols[keep], vals[keep]
        g = self.constraint_gradient(x)
        nz = np.nonzero(g)[0]
        rows = np.concatenate([rows, np.full(nz.size, crow)])
        cols = np.concatenate([cols, nz])
        vals = np.concatenate([vals, g[nz]])
        nz = vals != 0.0  # rows within reach that the unknown does not touch
        jac = sp.coo_matrix((vals[nz], (rows[nz], cols[nz])), shape=(self.size, self.size))
        return jac.tocsc()

    def constraint_gradient(self, x: np.ndarray) -> np.ndarray:
        """d(constraint)/d(u, s); zero elsewhere (y_l, y_r are differenced)."""
        f = self.unpack(x)
        n, ny = self.nsigma, self.ny
        L = f["yr"] - f["yl"]
        b = np.asarray(self.channel.b(self.centres(f["yl"], f["yr"])), dtype=float)
        h = f["s"] - b
        g = np.zeros(self.size)
        a, e = self.offsets["u"]
        s0, s1 = self.offsets["s"]
        if self.control == "flux":
            g[a:e] = np.broadcast_to(L * h / (n * ny), (n, ny)).ravel()
            g[s0:s1] = L * f["u"].sum(axis=0) / (n * ny)
        else:
            g[s0:s1] = L / ny
        return g

    def _scales(self, x: np.ndarray) -> np.ndarray:
        f = self.unpack(x)
        typ = {"u": max(1.0, float(np.max(np.abs(f["u"])))), "v": self.epsilon,
               "w": self.epsilon**2, "p": 1.0, "s": 1.0, "yl": 1.0, "yr": 1.0}
        scale = np.empty(self.size)
        for name, (a, b) in self.offsets.items():
            scale[a:b] = np.abs(x[a:b]) + typ[name]
        return scale

    def mass(self) -> np.ndarray:
        """1 on the momentum rows paired with an unknown velocity, 0 elsewhere."""
        m = np.zeros(self.size)
        n, ny = self.nsigma, self.ny
        rs = self.row_slices()
        m[rs["x"]] = 1.0
        m[rs["y"]] = 1.0
        mz = np.zeros((n, ny))
        mz[: n - 1] = 1.0
        m[rs["z"]] = mz.ravel()
        return m

    # ---- diagnostics -------------------------------------------------------------------
    def fields(self, x: np.ndarray) -> tuple[Grid, dict[str, np.ndarray]]:
        """u, v, w, p and I at the cell centres, on the output grid (same as asymptotic)."""
        f = self.unpack(x)
        n, ny = self.nsigma, self.ny
        nk, nj = 2 * n + 1, 2 * ny + 1
        b_f, by_f = self.lattice_columns(f["yl"], f["yr"])
        arrs = [np.empty((nk, nj)) for _ in range(4)]
        S, H, SY = np.empty(nj), np.empty(nj), np.empty(nj)
        G, D, SIG = (np.zeros((6, nk, nj)) for _ in range(3))
        INERT = np.zeros((nk, nj))
        kfull.lattice_stress(f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"], b_f,
                             by_f, self.epsilon, *self.laws, self.I_char, self.delta,
                             self.has_n1, *arrs, S, H, SY, G, D, SIG, INERT)
        U, V, W, P = arrs
        c = (slice(1, nk, 2), slice(1, nj, 2))
        y = self.centres(f["yl"], f["yr"])
        b = np.asarray(self.channel.b(y), dtype=float)
        grid = Grid(y=y, sigma=(np.arange(n) + 0.5) / n, b=b, s=f["s"].copy())
        out = {"u": U[c].copy(), "v": V[c].copy(), "w": W[c].copy(), "p": P[c].copy(),
               "inertial_number": INERT[c].copy()}
        return grid, out

    def flux(self, x: np.ndarray) -> float:
        f = self.unpack(x)
        y = self.centres(f["yl"], f["yr"])
        h = f["s"] - np.asarray(self.channel.b(y), dtype=float)
        return float((f["yr"] - f["yl"]) * np.sum(h[None, :] * f["u"]) / (self.nsigma * self.ny))

    def cross_stream_flux(self, x: np.ndarray) -> np.ndarray:
        """int v dz through each interior xi-face (zero at steady state)."""
        f = self.unpack(x)
        b_f, _ = self.lattice_columns(f["yl"], f["yr"])
        s = f["s"]
        hf = 0.5 * (s[:-1] + s[1:]) - b_f[2:-1:2]
        return hf * f["v"].sum(axis=0) / self.nsigma

    def area_of(self, x: np.ndarray) -> float:
        f = self.unpack(x)
        y = self.centres(f["yl"], f["yr"])
        h = f["s"] - np.asarray(self.channel.b(y), dtype=float)
        return float((f["yr"] - f["yl"]) * np.sum(h) / self.ny)


#: the CSC layout of the coloured entries by grid size (nsigma, ny), the last 8 grids
_CSC_LAYOUTS: dict = {}


def _jacobian_numba(prob: FullProblem, x: np.ndarray, r0: np.ndarray) -> sp.csc_matrix:
    """FullProblem.jacobian, the sparse matrix written by one numba pass (the same
    differences as the NumPy assembly, the same matrix)."""
    groups = prob.pattern()
    crow = prob.row_slices()["c"].start
    if prob.offsets["yl"][0] != prob.size - 2 or prob.offsets["yr"][0] != prob.size - 1:
        raise AssertionError("y_l, y_r must be the last two unknowns")
    key = (prob.nsigma, prob.ny)  # the colouring depends on the grid size only
    layout = _CSC_LAYOUTS.get(key)
    if layout is None:
        if len(_CSC_LAYOUTS) >= 8:
            _CSC_LAYOUTS.pop(next(iter(_CSC_LAYOUTS)))
        layout = _CSC_LAYOUTS[key] = coloured_layout(groups, prob.size, crow)
    offsets, colptr, src, rows = layout
    scale = prob._scales(x)
    buf = np.empty(int(offsets[-1]))
    g = 0
    for members, grows, _ in groups:
        if grows.size == 0:
            continue
        xp = x.copy()
        xp[members] += 1e-7 * scale[members]
        buf[offsets[g]:offsets[g + 1]] = (prob.residual(xp) - r0)[grows]
        g += 1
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


class HalfProblem:
    """The left half of a mirror-symmetric problem (symmetric channel, even ny): exact symmetry.

    The half state holds u, w, p, s of the left columns, v of the left faces (v = 0 on the
    centreline face by symmetry, so it is not an unknown) and y_l (y_r = -y_l). The full state
    is x = E x_half (even fields mirrored, v mirrored with a sign change); the residual is
    the full residual restricted to the left-half rows (the mirrored rows are the same
    equations, and the y-momentum row on the centreline face vanishes identically), and the
    Jacobian is P J E by the chain rule. Square: one row per unknown.
    """

    def __init__(self, full: FullProblem):
        if full.ny % 2 or not full.channel.symmetric:
            raise ValueError("the half problem needs a symmetric channel and an even ny")
        self.full = full
        n, ny = full.nsigma, full.ny
        h = ny // 2
        cols_e, rows_e, vals_e = [], [], []  # E: full index <- half index, with sign
        half_index = {}
        size = 0

        def add_half(name, k, j):
            nonlocal size
            half_index[(name, k, j)] = size
            size += 1

        for name, (nk, nj_half) in (("u", (n, h)), ("v", (n, h - 1)), ("w", (n - 1, h)),
                                    ("p", (n, h))):
            for k in range(nk):
                for j in range(nj_half):
                    add_half(name, k, j)
        for j in range(h):
            add_half("s", 0, j)
        add_half("yl", 0, 0)
        self.size = size
        off = full.offsets

        def link(name, k, j, nj, src, sign):
            a, _ = off[name]
            rows_e.append(a + k * nj + j)
            cols_e.append(half_index[src])
            vals_e.append(sign)

        for name, nk, nj in (("u", n, ny), ("p", n, ny), ("w", n - 1, ny)):
            for k in range(nk):
                for j in range(nj):
                    jm = j if j < h else ny - 1 - j
                    link(name, k, j, nj, (name, k, jm), 1.0)
        for k in range(n):
            for j in range(ny - 1):  # face j + 1/2; the centreline face is j = h - 1
                if j < h - 1:
                    link("v", k, j, ny - 1, ("v", k, j), 1.0)
                elif j > h - 1:
                    link("v", k, j, ny - 1, ("v", k, ny - 2 - j), -1.0)
        for j in range(ny):
            link("s", 0, j, ny, ("s", 0, j if j < h else ny - 1 - j), 1.0)
        rows_e += [off["yl"][0], off["yr"][0]]
        cols_e += [half_index[("yl", 0, 0)]] * 2
        vals_e += [1.0, -1.0]
        self.E = sp.csr_matrix((vals_e, (rows_e, cols_e)), shape=(full.size, size))
        rs = full.row_slices()
        keep = []
        for block, nj, jmax in (("x", ny, h), ("y", ny - 1, h - 1), ("z", ny, h), ("c", ny, h)):
            start = rs[block].start
            nk = n
            for k in range(nk):
                keep.extend(start + k * nj + j for j in range(jmax))
        keep.append(rs["edges"].start)  # the left contact line
        self.rows = np.array(keep)
        if self.rows.size != size:
            raise AssertionError("half problem is not square")
        self.channel = full.channel

    # the interface pseudo_time uses ----------------------------------------------------
    def expand(self, xh: np.ndarray) -> np.ndarray:
        return self.E @ xh

    def restrict(self, x: np.ndarray) -> np.ndarray:
        """The half state of a (symmetric) full state: the entries E picks with sign +1."""
        e = self.E.tocoo()
        xh = np.empty(self.size)
        plus = e.data > 0
        xh[e.col[plus]] = x[e.row[plus]]
        return xh

    def residual(self, xh: np.ndarray) -> np.ndarray:
        return self.full.residual(self.expand(xh))[self.rows]

    def jacobian(self, xh: np.ndarray, r0: np.ndarray | None = None) -> sp.csc_matrix:
        jac = self.full.jacobian(self.expand(xh))
        return (jac.tocsr()[self.rows] @ self.E).tocsc()

    def mass(self) -> np.ndarray:
        return self.full.mass()[self.rows]

    def unpack(self, xh: np.ndarray) -> dict:
        return self.full.unpack(self.expand(xh))

    def centres(self, yl, yr):
        return self.full.centres(yl, yr)

    def residual_norms(self, xh: np.ndarray) -> dict:
        return self.full.residual_norms(self.expand(xh))


# ---- initial guess -----------------------------------------------------------------------
def initial_state(prob: FullProblem, asym: Asymptotic) -> np.ndarray:
    """The asymptotic solution at the same eps, sampled where each unknown lives."""
    n, ny = prob.nsigma, prob.ny
    eps = prob.epsilon
    yl, yr = asym.y_left, asym.y_right
    L = yr - yl
    xi_c = (np.arange(ny) + 0.5) / ny
    xi_f = np.arange(1, ny) / ny
    sg_c = (np.arange(n) + 0.5) / n
    sg_f = np.arange(1, n) / n

    def at(xi, sg):
        y = np.broadcast_to(yl + L * xi[None, :], (sg.size, xi.size))
        b = asym.channel.b(y)
        s = asym.s(y)
        return y, b + sg[:, None] * (s - b)

    y, z = at(xi_c, sg_c)
    u = asym.u0(y, z)
    p = asym.p0(y, z)
    y, z = at(xi_f, sg_c)
    v = eps * asym.v1(y, z)
    y, z = at(xi_c, sg_f)
    w = eps**2 * asym.w2(y, z)
    s = asym.s(yl + L * xi_c)
    return prob.pack(u, v, w, p, s, yl, yr)


# ---- pseudo-time stepping ----------------------------------------------------------------
@dataclass
class StepReport:
    iteration: int
    dtau: float
    norms: dict
    wall_s: float


@dataclass
class FullSolution:
    problem: FullProblem
    x: np.ndarray
    iterations: int
    residual: float
    norms: dict
    history: list
    wall_time_s: float
    asymptotic: Asymptotic | None = None
    counts: dict = field(default_factory=dict)
    #: what the state is when it is not the steady state of ``problem`` (a failed run)
    note: str = ""

    @property
    def state(self) -> dict:
        return self.problem.unpack(self.x)

    def fields(self):
        return self.problem.fields(self.x)

    @property
    def y_left(self) -> float:
        return float(self.state["yl"])

    @property
    def y_right(self) -> float:
        return float(self.state["yr"])


#: the sparse direct back-end of the implicit steps (fvsolver.linear: "auto", "superlu",
#: "pardiso")
LINEAR_BACKEND = "auto"


class _Linear:
    """Linear solves for the implicit steps: a fresh Jacobian and its sparse LU (direct), or
    GMRES on the exact (finite-difference) Jacobian action, preconditioned by the last LU
    (Jacobian-free Newton-Krylov, Knoll & Keyes 2004). The LU is rebuilt only when GMRES
    ends above the relative residual ``accept`` after ``max_krylov`` iterations, or a step
    is rejected."""

    def __init__(self, prob: FullProblem, mass: np.ndarray, max_krylov: int = 30,
                 rtol: float = 1e-4, accept: float = 0.1):
        self.prob, self.mass = prob, mass
        self.max_krylov, self.rtol, self.accept = max_krylov, rtol, accept
        self.jac = self.lu = None
        self.dtau = None
        self.fresh = False
        self.factorisations = self.jacobians = self.krylov_iterations = 0

    def refresh(self, x, r, dtau):
        self.jac = self.prob.jacobian(x, r)
        self.jacobians += 1
        self.fresh = True
        self._factor(dtau)

    def _factor(self, dtau):
        a = (sp.diags(self.mass / dtau) - self.jac).tocsc()
        try:
            self.lu = linear.factorize(a, LINEAR_BACKEND)
        except linear.SingularMatrix:  # exactly singular at this dtau: the step is rejected
            self.lu = None
        self.dtau = dtau
        self.factorisations += 1

    def solve(self, x, r, dtau):
        """The step dx of (M/dtau - dR/dx) dx = R; None when GMRES does not converge."""
        if self.fresh:
            if dtau != self.dtau:
                self._factor(dtau)
            return None if self.lu is None else self.lu.solve(r)
        if self.lu is None:
            return None
        prob, mass = self.prob, self.mass
        xnorm = float(np.linalg.norm(x))

        def matvec(v):
            nv = float(np.linalg.norm(v))
            if nv == 0.0:
                return np.zeros_like(v)
            h = 1e-7 * (1.0 + xnorm) / nv
            return mass * v / dtau - (prob.residual(x + h * v) - r) / h

        count = [0]

        def counter(_):
            count[0] += 1

        op = spla.LinearOperator((prob.size, prob.size), matvec=matvec)
        pre = spla.LinearOperator((prob.size, prob.size), matvec=self.lu.solve)
        dx, info = spla.gmres(op, r, M=pre, rtol=self.rtol, atol=0.0,
                              restart=self.max_krylov, maxiter=1, callback=counter,
                              callback_type="pr_norm")
        self.krylov_iterations += count[0]
        if not np.all(np.isfinite(dx)):
            return None
        if info != 0:  # not converged: still a usable inexact Newton step if it got close
            res = np.linalg.norm(op.matvec(dx) - r) / max(np.linalg.norm(r), 1e-300)
            if not res <= self.accept:
                return None
        return dx


#: a solve stalls when STALL_TRIES tries (accepted or rejected steps) pass without the RMS
#: residual falling below STALL_FACTOR times its value at the start of the window (slow
#: pseudo-transient phases of hard continuation points still fall by ~50 % in 50 tries)
STALL_TRIES = 100
STALL_FACTOR = 0.9


class Monitor:
    """What a solve reports, and when it must stop; this base does nothing.

    ``stage`` is called when a solve (one grid of the sequence, one continuation point)
    starts, ``step`` after each accepted step, ``rejected`` after each rejected try, ``done``
    when the solve converged and ``failed`` when it did not; ``expired`` returns a reason to
    stop the whole run now (the wall-time limit), or None. ``prob`` may be a HalfProblem:
    ``prob.expand(x)`` is then the whole state.
    """

    def stage(self, label, prob, x):
        pass

    def step(self, label, prob, x, report):
        pass

    def rejected(self, label, it, dtau, why):
        pass

    def done(self, label, sol):
        pass

    def failed(self, label, exc):
        pass

    def expired(self):
        return None


class SolverStopped(SolverError):
    """The run must end now (wall-time limit): no continuation may retry."""


#: the damping factors tried along a rejected step of a fresh Jacobian, before dtau is cut
LINE_SEARCH = (0.5, 0.25, 0.125)


def pseudo_time(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 100,
                dtau0: float = 1.0, dtau_max: float = 1e12, callback=None,
                on_good_state=None, krylov: bool = True, monitor: Monitor | None = None,
                stage: str = "") -> FullSolution:
    """Implicit pseudo-time steps with SER growth of dtau until max|R| <= tol.

    ``callback(StepReport)`` is called after every step; ``on_good_state(x, it)`` with every
    accepted state (for checkpoints). ``krylov = False`` makes every step a direct solve with
    a fresh Jacobian. At most ``max_iter`` tries (accepted and rejected steps together), so
    the work is bounded; ``STALL_TRIES`` tries without a decrease of the RMS residual by
    ``1 - STALL_FACTOR`` end the solve as stalled. Raises SolverError naming the worst
    residual block, the step and ``stage``.
    """
    t0 = time.perf_counter()
    mon = monitor if monitor is not None else Monitor()
    where = f" ({stage})" if stage else ""
    x = x0.copy()
    mass = prob.mass()
    if not _admissible(prob, x):
        raise SolverError(f"the initial state{where} is not admissible (non-finite values, "
                          "contact lines out of order, or a column of zero or negative depth)")
    r = prob.residual(x)
    if not np.all(np.isfinite(r)):
        raise SolverError(f"the initial state{where} gives a non-finite residual")
    mon.stage(stage, prob, x)
    norm = float(np.max(np.abs(r)))
    dtau = dtau0
    history = []
    it = tries = rejections = damped = 0
    merit = float(np.sqrt(np.mean(r**2)))
    mark, mark_try = merit, 0  # stall window: the RMS residual must fall within it
    first_dtau = None
    lin = _Linear(prob, mass)

    def fail(msg, cls=SolverError):
        worst = _worst(prob, x)
        sol = FullSolution(prob, x, it, norm, prob.residual_norms(x), history,
                           time.perf_counter() - t0,
                           counts={"tries": tries, "rejected": rejections})
        exc = cls(f"{msg}{where}: worst residual {worst[0]} = {worst[1]:.3e} at pseudo-time "
                  f"step {it}", solution=sol)
        mon.failed(stage, exc)
        return exc

    while norm > tol and tries < max_iter:
        it += 1
        if lin.lu is None or not krylov:
            lin.refresh(x, r, dtau)
        # an implicit step; rejected unless the RMS residual decreases: first with a fresh
        # Jacobian, then with dtau cut
        rejected = False
        accepted = False
        for _ in range(20):
            reason = mon.expired()
            if reason:
                raise fail(f"stopped: {reason}", SolverStopped)
            dx = lin.solve(x, r, dtau)  # None: singular, or GMRES did not converge
            if dx is None and not lin.fresh:  # GMRES did not converge: a fresh Jacobian
                lin.refresh(x, r, dtau)
                continue
            tries += 1
            xn = x + dx if dx is not None else None
            why = "singular"
            if xn is not None:
                why = "inadmissible state"
                if _admissible(prob, xn):
                    rn = prob.residual(xn)
                    why = "non-finite residual"
                    if np.all(np.isfinite(rn)):
                        mn = float(np.sqrt(np.mean(rn**2)))
                        if mn < merit:
                            accepted = True
                            break
                        why = f"RMS residual {mn:.3e} >= {merit:.3e}"
            if dx is not None and lin.fresh:
                # a fresh Jacobian's step that overshoots: backtrack along it before cutting
                # dtau (a damped step keeps the fixed point; a run whose steps are all
                # accepted is unchanged)
                for alpha in LINE_SEARCH:
                    xa = x + alpha * dx
                    if not _admissible(prob, xa):
                        continue
                    ra = prob.residual(xa)
                    if not np.all(np.isfinite(ra)):
                        continue
                    ma = float(np.sqrt(np.mean(ra**2)))
                    if ma < merit:
                        xn, rn, mn, accepted, rejected = xa, ra, ma, True, True
                        damped += 1
                        break
                if accepted:
                    break
            rejections += 1
            mon.rejected(stage, it, dtau, why)
            if tries >= max_iter:
                break
            if not lin.fresh:
                lin.refresh(x, r, dtau)
                continue
            dtau = min(dtau, 1e3) / 4.0
            rejected = True
        if not accepted:
            if tries >= max_iter:
                it -= 1
                break
            raise fail(f"pseudo-time step {it}: no step reduces the residual (dtau down to "
                       f"{dtau:.3g}, {rejections} rejected tries)")
        lin.fresh = False
        if first_dtau is None:
            first_dtau = dtau
        nn = float(np.max(np.abs(rn)))
        # switched evolution relaxation, growing at least twofold after a clean step
        if not rejected:
            dtau = min(dtau * max(merit / mn, 2.0), dtau_max)
        merit = mn
        x, r, norm = xn, rn, nn
        history.append((it, dtau, norm))
        if on_good_state is not None:
            on_good_state(x, it)
        report = StepReport(it, dtau, prob.residual_norms(x), time.perf_counter() - t0)
        mon.step(stage, prob, x, report)
        if callback is not None:
            callback(report)
        if merit <= STALL_FACTOR * mark:
            mark, mark_try = merit, tries
        elif tries - mark_try >= STALL_TRIES and norm > tol:
            raise fail(f"stalled: the RMS residual fell by less than "
                       f"{100 * (1 - STALL_FACTOR):.0f} % in {tries - mark_try} tries (steps "
                       f"and rejected steps; {merit:.3e} against {mark:.3e})")
    norms = prob.residual_norms(x)
    sol = FullSolution(prob, x, it, norm, norms, history, time.perf_counter() - t0)
    sol.counts = {"jacobians": lin.jacobians, "factorisations": lin.factorisations,
                  "krylov_iterations": lin.krylov_iterations, "tries": tries,
                  "rejected": rejections, "damped": damped, "first_dtau": first_dtau,
                  "last_dtau": dtau}
    if norm > tol:
        worst = _worst(prob, x)
        exc = SolverError(f"no steady state after {it} pseudo-time steps{where} ({tries} tries "
                          f"of at most {max_iter}, {rejections} rejected): {worst[0]} residual "
                          f"{worst[1]:.3e} > tolerance {tol:g}", solution=sol)
        mon.failed(stage, exc)
        raise exc
    mon.done(stage, sol)
    return sol


def _admissible(prob: FullProblem, x: np.ndarray) -> bool:
    """Contact lines ordered and inside the channel, depth positive at every centre."""
    f = prob.unpack(x)
    if not (np.all(np.isfinite(x)) and f["yr"] > f["yl"]):
        return False
    b = np.asarray(prob.channel.b(prob.centres(f["yl"], f["yr"])), dtype=float)
    return bool(np.all(f["s"] - b > 0))


def _worst(prob: FullProblem, x: np.ndarray) -> tuple[str, float]:
    norms = prob.residual_norms(x)
    name = max(norms, key=norms.get)
    return name, norms[name]


def prolong(coarse: FullProblem, xc: np.ndarray, fine: FullProblem) -> np.ndarray:
    """A coarse-grid state interpolated (bilinear in xi, sigma) onto a finer grid's unknowns.

    Known boundary values (no slip at the base, zero velocity at the contact lines, zero
    pressure at the surface) are added as points before interpolating; beyond them the
    interpolation extrapolates linearly.
    """
    from scipy.interpolate import RegularGridInterpolator

    f = coarse.unpack(xc)
    nc, nyc = coarse.nsigma, coarse.ny
    n, ny = fine.nsigma, fine.ny
    sc = (np.arange(nc) + 0.5) / nc
    xc_ = (np.arange(nyc) + 0.5) / nyc
    sf = np.arange(1, nc) / nc
    xf = np.arange(1, nyc) / nyc

    def interp(values, sig, xi, targets, base=None, top=None, edges=None):
        if base is not None:
            sig = np.concatenate([[0.0], sig])
            values = np.vstack([np.full(values.shape[1], base), values])
        if top is not None:
            sig = np.concatenate([sig, [1.0]])
            values = np.vstack([values, np.full(values.shape[1], top)])
        if edges is not None:
            xi = np.concatenate([[0.0], xi, [1.0]])
            values = np.hstack([np.full((values.shape[0], 1), edges), values,
                                np.full((values.shape[0], 1), edges)])
        it = RegularGridInterpolator((sig, xi), values, bounds_error=False, fill_value=None)
        ts, tx = targets
        pts = np.stack(np.meshgrid(ts, tx, indexing="ij"), axis=-1)
        return it(pts)

    tsc = (np.arange(n) + 0.5) / n
    txc = (np.arange(ny) + 0.5) / ny
    tsf = np.arange(1, n) / n
    txf = np.arange(1, ny) / ny
    u = interp(f["u"], sc, xc_, (tsc, txc), base=0.0, edges=0.0)
    p = interp(f["p"], sc, xc_, (tsc, txc), top=0.0)
    v = interp(f["v"], sc, xf, (tsc, txf), base=0.0, edges=0.0)
    w = interp(f["w"], sf, xc_, (tsf, txc), base=0.0, edges=0.0)
    s = np.interp(txc, xc_, f["s"])
    # linear extrapolation of s beyond the outermost coarse centres
    lo, hi = txc < xc_[0], txc > xc_[-1]
    s[lo] = f["s"][0] + (txc[lo] - xc_[0]) * (f["s"][1] - f["s"][0]) / (xc_[1] - xc_[0])
    s[hi] = f["s"][-1] + (txc[hi] - xc_[-1]) * (f["s"][-1] - f["s"][-2]) / (xc_[-1] - xc_[-2])
    return fine.pack(u, v, w, p, s, f["yl"], f["yr"])


def _next_dtau(sol: FullSolution, dtau0: float) -> float:
    """The first pseudo-time step on the next (twice finer) grid of the sequence."""
    return max(dtau0, 1e3)


def grid_sequence(ny: int, nsigma: int, min_ny: int = 16, min_nsigma: int = 4) -> list:
    """Grids (ny, nsigma) from coarse to the requested one, halving while both stay above
    the minimum sizes (and stay integers)."""
    levels = [(ny, nsigma)]
    while (levels[-1][0] % 2 == 0 and levels[-1][1] % 2 == 0
           and levels[-1][0] // 2 >= min_ny and levels[-1][1] // 2 >= min_nsigma):
        levels.append((levels[-1][0] // 2, levels[-1][1] // 2))
    return levels[::-1]


@dataclass(frozen=True)
class Stage:
    """One solve of a run: a grid of the sequence (level of levels) at (eps, Fr, area);
    ``continuation`` when those are an intermediate point of a continuation path rather
    than the target."""

    nsigma: int
    ny: int
    level: int
    levels: int
    epsilon: float
    froude: float
    area: float | None = None
    continuation: bool = False
    #: a rung of the regularisation ladder above the case's delta (None: the case's delta)
    regularisation: float | None = None

    @property
    def final_grid(self) -> bool:
        return self.level == self.levels

    @property
    def kind(self) -> str:
        """'coarse', 'continuation' (a point on the final grid) or 'final'."""
        if not self.final_grid:
            return "coarse"
        return ("continuation" if (self.continuation or self.regularisation is not None)
                else "final")

    @property
    def point(self) -> str:
        a = "" if self.area is None else f", area {self.area:.4g}"
        d = "" if self.regularisation is None else f", regularisation {self.regularisation:.0e}"
        return f"(eps, Fr) = ({self.epsilon:.4g}, {self.froude:.4g}){a}{d}"

    def __str__(self) -> str:
        g = (f"{'final' if self.final_grid else 'coarse'} grid {self.nsigma} x {self.ny} "
             f"(nsigma x ny, {self.level} of {self.levels})")
        if self.continuation:
            return g + f", continuation point {self.point}"
        if self.regularisation is not None:
            return g + f", regularisation ladder at delta = {self.regularisation:.0e}"
        return g


def _solve_level(prob: FullProblem, x0: np.ndarray, half: bool, on_good_state=None,
                 **kw) -> FullSolution:
    """pseudo_time on ``prob``, or on its left half (exact mirror symmetry) when ``half``;
    the solution (and every state passed on) is always the full one."""
    if not half:
        return pseudo_time(prob, x0, on_good_state=on_good_state, **kw)
    hp = HalfProblem(prob)
    good = None
    if on_good_state is not None:
        def good(xh, it):
            on_good_state(hp.expand(xh), it)
    try:
        sol = pseudo_time(hp, hp.restrict(x0), on_good_state=good, **kw)
    except SolverError as exc:
        if exc.solution is not None:
            s = exc.solution
            exc.solution = FullSolution(prob, hp.expand(s.x), s.iterations, s.residual,
                                        s.norms, s.history, s.wall_time_s, counts=s.counts)
        raise
    out = FullSolution(prob, hp.expand(sol.x), sol.iterations, sol.residual,
                       prob.residual_norms(hp.expand(sol.x)), sol.history, sol.wall_time_s,
                       counts=dict(sol.counts, half_domain=True))
    return out


#: the easy end of a continuation path: eps at most this, Fr = 0
CONTINUATION_EPS = 0.02


#: a path end where the smallest singular value fell by more than this is a turning point
TURNING_RATIO = 0.1


def smallest_singular_value(prob: FullProblem, x: np.ndarray, iterations: int = 40) -> float:
    """Estimate of the smallest singular value of the scaled whole-domain Jacobian at ``x``.

    J is scaled to D_r J D_c (D_c: the unknowns' scales of the Jacobian's differences, D_r:
    1/max|row|), factorised once, and (J^T J)^-1 is applied by inverse iteration (two sparse
    solves a step) from a fixed start; 0 when the factorisation finds J singular. Used to tell
    a turning point (the value falls towards 0 along a path) from a solver failure.
    """
    jac = prob.jacobian(x).tocsc()
    dc = sp.diags(prob._scales(x))
    rmax = np.asarray(abs(jac).max(axis=1).todense()).ravel()
    dr = sp.diags(1.0 / np.where(rmax > 0, rmax, 1.0))
    js = (dr @ jac @ dc).tocsc()
    try:
        lu = spla.splu(js)
    except RuntimeError:  # exactly singular
        return 0.0
    v = np.random.default_rng(0).standard_normal(js.shape[0])
    v /= np.linalg.norm(v)
    lam = 0.0
    for _ in range(iterations):
        w = lu.solve(lu.solve(v, trans="T"))
        nw = float(np.linalg.norm(w))
        if not np.isfinite(nw) or nw == 0.0:
            return 0.0
        lam, v = nw, w / nw
    return 1.0 / math.sqrt(lam)


def _path_diagnosis(p0: FullProblem, x0: np.ndarray, p1: FullProblem, x1: np.ndarray):
    """(ratio, text): the smallest singular value at the path's end against its start."""
    if p1.size > 300_000:
        return None, ""
    try:
        s0, s1 = smallest_singular_value(p0, x0), smallest_singular_value(p1, x1)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError):
        return None, ""
    ratio = s1 / s0 if s0 > 0 else float("nan")
    if ratio < TURNING_RATIO:
        return ratio, (f"; the Jacobian's smallest singular value fell by a factor "
                       f"{1 / ratio:.3g} along the path ({s0:.3g} to {s1:.3g}): the steady "
                       "branch turns or bifurcates there (a turning point: no steady state "
                       "nearby on this branch)")
    return ratio, (f"; the Jacobian stayed regular along the path (smallest singular value "
                   f"{s0:.3g} to {s1:.3g}): the path stalled, not the branch")


def _rim_diagnosis(prob: FullProblem, x: np.ndarray) -> str:
    """A path that ends with its contact lines near the rim of a channel of finite extent
    (a cosine's crests): the flow is about to overflow."""
    lo, hi = prob.channel.domain
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    st, yb = prob.unpack(x), prob.channel.y_bottom
    frac = max((st["yr"] - yb) / (hi - yb), (yb - st["yl"]) / (yb - lo))
    if frac < 0.95:
        return ""
    return (f"; the contact lines are {100 * frac:.3g} % of the way from the bottom to the "
            f"channel's rim at y = {lo:.4g}, {hi:.4g}: the full solution fills higher than "
            "the asymptotic one and overflows the channel beyond this point")


def _solve_continued(make, target: tuple, x0, half, easy_start, record, stage=None,
                     start=None, continuation: bool = True, **kw) -> FullSolution:
    """Solve make(eps, Fr, area) at ``target`` from x0 (area None: flux control); if that
    fails, by natural continuation from (min(eps, CONTINUATION_EPS), 0, flux control),
    started from the asymptotic solution there, along a straight path to the target (the
    area, if controlled, from the area of that first solution), the step halved on failure
    and doubled on success. ``record`` receives the (eps, Fr) points passed; ``stage`` (a
    Stage at the target) labels each solve. A path that stalls raises SolverError saying
    where; its solution is the last state reached, with its parameters in ``note``.
    ``start = (x, (eps, Fr, area))``, a state near the steady state at another point (from
    a coarser grid), makes the path start there first, and from the easy end only if that
    fails. SolverStopped (the wall-time limit) is never retried."""
    final = {k: v for k, v in kw.items() if k in ("on_good_state", "callback")}
    base = {k: v for k, v in kw.items() if k not in final}
    eps, fr, area = target

    def label(e, f, a, cont=True):
        if stage is None:
            return ""
        return Stage(stage.nsigma, stage.ny, stage.level, stage.levels, e, f, a, cont,
                     stage.regularisation)

    try:
        return _solve_level(make(eps, fr, area), x0, half, stage=label(eps, fr, area, False),
                            **base, **final)
    except SolverStopped:
        raise
    except SolverError as first:
        if not continuation:  # a close start that failed: no path from the easy end
            raise
        eps0, fr0 = min(eps, CONTINUATION_EPS), 0.0
        sol = None
        if start is not None:
            xs, (e_s, f_s, a_s) = start
            try:
                sol = _solve_level(make(e_s, f_s, a_s), xs, half, stage=label(e_s, f_s, a_s),
                                   **base)
                eps0, fr0 = e_s, f_s
            except SolverStopped:
                raise
            except SolverError:
                sol = None
        if sol is None:
            if eps0 == eps and fr == 0.0 and area is None:
                raise
            try:
                sol = _solve_level(make(eps0, 0.0, None), easy_start(eps0), half,
                                   stage=label(eps0, 0.0, None), **base)
            except SolverStopped:
                raise
            except SolverError:
                raise first from None
        a0 = sol.problem.area_of(sol.x) if area is not None else None

        def at(lam):
            a = None if area is None else a0 + lam * (area - a0)
            return eps0 + lam * (eps - eps0), fr0 + lam * (fr - fr0), a

        lam, dl, x = 0.0, 0.25, sol.x
        start_state = (sol.problem, sol.x)
        record.append((eps0, fr0))
        while lam < 1.0:
            step = min(dl, 1.0 - lam)
            l2 = lam + step
            try:
                sol = _solve_level(make(*at(l2)), x, half, stage=label(*at(l2), l2 < 1.0),
                                   **base, **(final if l2 == 1.0 else {}))
            except SolverStopped as exc:
                if exc.solution is not None:
                    exc.solution.note = (f"not a steady state: stopped during the solve at "
                                         f"{label(*at(l2), True).point} from the steady state "
                                         f"of the continuation at {label(*at(lam)).point}")
                raise
            except SolverError:
                dl = step / 2
                if dl < 1.0 / 256:
                    e1, f1, a1 = at(lam)
                    p1 = make(e1, f1, a1)
                    where = f"(eps, Fr) = ({e1:.4g}, {f1:.4g})" + (
                        "" if a1 is None else f", area {a1:.4g}")
                    last = FullSolution(p1, x, 0, float(np.max(np.abs(p1.residual(x)))),
                                        p1.residual_norms(x), [], 0.0,
                                        note=f"steady state of the continuation at {where}")
                    last.counts["point"] = (e1, f1, a1)
                    p0 = start_state[0]
                    p0 = p0.full if isinstance(p0, HalfProblem) else p0
                    ratio, diag = _path_diagnosis(p0, start_state[1], p1, x)
                    diag += _rim_diagnosis(p1, x)
                    last.counts["sigma_min_ratio"] = ratio
                    raise SolverError(
                        f"{first}; continuation from (eps, Fr) = ({eps0:.4g}, {fr0:.4g}) reached "
                        f"{where} but no further"
                        f"{diag or ': the steady branch may turn back there'}",
                        solution=last) from None
                continue
            lam, x = l2, sol.x
            record.append(at(l2)[:2])
            dl = 2 * step
        return sol


#: the regularisation ladder starts here (decades down to the case's delta)
LADDER_START = 1e-3
#: after a failure, the ladder is tried for yield laws at most this far above the threshold
LADDER_RETRY_MARGIN = 0.25


def regularisation_ladder(delta: float) -> list[float]:
    """LADDER_START, then decades down to (and ending at) ``delta``."""
    out, d = [], LADDER_START
    while d > delta * (1 + 1e-9) and d > 1e-9:  # delta = 0 ends the decades at 1e-9
        out.append(d)
        d /= 10.0
    return out + [delta]


def solve_full(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
               froude: float = 0.0, ny: int = 32, nsigma: int = 16, I_char: float | None = None,
               delta: float = 1e-6, tol: float = 1e-8, max_iter: int = 100,
               control: str = "flux", area: float | None = None, x0: np.ndarray | None = None,
               dtau0: float = 1.0, callback=None, on_good_state=None, sequence: bool = True,
               krylov: bool = True, symmetry: bool | None = None,
               monitor: Monitor | None = None, ladder: bool | None = None) -> FullSolution:
    """Steady full solution; :func:`_solve_full_at` at ``delta``, or by the regularisation
    ladder.

    A law with a yield stress ratio (mu1(0) > 0: Jop, constant, linear) on a slope just above
    its flow threshold has static zones (at the base of a deep centre), where |D| -> 0 and the
    regularised stress mu1 p D/sqrt(|D|^2 + delta^2) is a viscous fluid of viscosity
    mu1 p/delta: at delta = 1e-6 no step from the asymptotic start converges. The ladder
    solves at delta = 1e-3 first (with the grid sequence), then at each decade down to
    ``delta`` from the previous state (measured: theta = 20 deg on the reference laws, 64x16,
    converges at every rung; the width 1.7615, 1.7736, 1.7741, 1.7741 at delta = 1e-3 ... 1e-6).
    ``ladder``: True always, False never, None (default) when static zones are expected
    (:func:`static_zones_expected`), and as a second try after a failure for a law with a
    yield stress ratio at most LADDER_RETRY_MARGIN above its threshold. A rung that fails
    raises SolverError whose solution is the steady state of the last rung reached. A given
    ``x0`` that leads nowhere is followed by a fresh start (``counts["fresh_start_after"]``
    says why).
    """
    args = dict(froude=froude, ny=ny, nsigma=nsigma, I_char=I_char, tol=tol,
                max_iter=max_iter, control=control, area=area, dtau0=dtau0, callback=callback,
                on_good_state=on_good_state, sequence=sequence, krylov=krylov,
                symmetry=symmetry, monitor=monitor)
    rungs = regularisation_ladder(delta)
    use = ladder if ladder is not None else static_zones_expected(rheology, theta)
    if x0 is not None and not use:
        # a given start (a checkpoint, perhaps of a very different scene): if it leads
        # nowhere, start afresh from the asymptotic solution (with the grid sequence)
        try:
            return _solve_full_at(channel, rheology, theta, epsilon, delta=delta, x0=x0,
                                  **args)
        except SolverStopped:
            raise
        except SolverError as exc:
            try:
                sol = solve_full(channel, rheology, theta, epsilon, delta=delta, x0=None,
                                 ladder=ladder, **args)
            except SolverError:
                raise exc from None
            sol.counts["fresh_start_after"] = str(exc)
            return sol
    if len(rungs) == 1 or ladder is False:
        return _solve_full_at(channel, rheology, theta, epsilon, delta=delta, x0=x0, **args)
    if not use:
        try:
            return _solve_full_at(channel, rheology, theta, epsilon, delta=delta, x0=x0, **args)
        except SolverStopped:
            raise
        except SolverError as exc:
            m = threshold_margin(rheology, theta)
            if m is None or m > LADDER_RETRY_MARGIN:  # far above the threshold: not the yield
                raise
            first = exc
    else:
        first = None
    t0 = time.perf_counter()
    sol, x = None, x0
    for k, d in enumerate(rungs):
        rung = None if d == delta else d
        try:
            sol = _solve_full_at(channel, rheology, theta, epsilon, delta=d, x0=x,
                                 rung=rung, **{**args, "sequence": sequence and x is None,
                                               "callback": callback if rung is None else None,
                                               "on_good_state": (on_good_state if rung is None
                                                                 else None),
                                               "continuation": x is None})
        except SolverStopped:
            raise
        except SolverError as exc:
            m = threshold_margin(rheology, theta)
            why = (f"the slope is {100 * m:.3g} % above the flow threshold mu1(0)/C(0) = "
                   f"{float(rheology.mu1(0.0) / rheology.C(0.0)):.4g} of these laws, so "
                   "static zones are expected where lateral shear lowers the basal stress "
                   "ratio below it; there the regularised stress is a fluid of viscosity "
                   "mu1 p/delta" if m is not None else
                   "the regularisation ladder")
            if sol is None:  # not even the first rung: the first error says most
                raise (exc if first is None else first) from None
            raise SolverError(
                f"{exc} (regularisation ladder: {why}; converged at delta = "
                f"{rungs[k - 1]:.0e}, not at {d:.0e}: the state at {rungs[k - 1]:.0e} is kept; "
                "use a larger [solver] regularisation, or mu1 = barker-gray, regularised at "
                "low I)", solution=FullSolution(sol.problem, sol.x, sol.iterations,
                                                sol.residual, sol.norms, sol.history,
                                                sol.wall_time_s, counts=dict(sol.counts),
                                                note=f"not a steady state of the case: the "
                                                     f"steady state at regularisation "
                                                     f"{rungs[k - 1]:.0e}")) from exc
        x = sol.x
    sol.counts["regularisation_ladder"] = rungs
    sol.wall_time_s = time.perf_counter() - t0
    return sol


def _solve_full_at(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
                   froude: float = 0.0, ny: int = 32, nsigma: int = 16,
                   I_char: float | None = None, delta: float = 1e-6, tol: float = 1e-8,
                   max_iter: int = 100, control: str = "flux", area: float | None = None,
                   x0: np.ndarray | None = None, dtau0: float = 1.0, callback=None,
                   on_good_state=None, sequence: bool = True, krylov: bool = True,
                   symmetry: bool | None = None, monitor: Monitor | None = None,
                   rung: float | None = None, continuation: bool = True) -> FullSolution:
    """Steady full solution, started from the asymptotic one (or from ``x0``).

    With ``sequence`` (and no ``x0``), coarser grids (halving ny and nsigma, down to 16 x 4)
    are solved first and each solution, interpolated, starts the next grid. ``symmetry``
    (default: whenever the channel is symmetric and ny is even) solves the left half with
    exact mirror conditions. ``monitor`` (a Monitor) hears every stage and step, and may stop
    the run (SolverStopped). A coarse grid without a steady state does not end the run: the
    best state it reached starts the next grid.
    """
    t0 = time.perf_counter()
    if not channel.bounded:
        raise InputError("the two-dimensional full solver needs a bounded channel (contact "
                         "lines); the flat bed is solved by the column solver",
                         key="channel.shape")
    if I_char is None:
        I_char = rheology.characteristic_inertial_number(theta)
    asym = solve_asymptotic(channel, rheology, theta, epsilon, I_char)
    if symmetry is None:
        symmetry = bool(channel.symmetric)

    def problem(nyy, nn, eps=epsilon, fr=froude, a="target"):
        if a == "target":
            ctrl, a = control, area
        else:
            ctrl = "flux" if a is None else "area"
        return FullProblem(channel, rheology, theta, eps, fr, I_char, nn, nyy, delta, ctrl, a)

    def half(nyy):
        return symmetry and nyy % 2 == 0

    def easy_start(nyy, nn, eps):
        a = asym if eps == epsilon else solve_asymptotic(channel, rheology, theta, eps, I_char)
        return initial_state(problem(nyy, nn, eps, 0.0), a)

    prob = problem(ny, nsigma)
    levels = grid_sequence(ny, nsigma) if (sequence and x0 is None) else [(ny, nsigma)]
    coarse_steps = []
    coarse_failed = []
    kw = dict(tol=tol, max_iter=max_iter, krylov=krylov, monitor=monitor)
    continued = []
    target = (epsilon, froude, area if control == "area" else None)

    def stage(i, nyy, nn):
        return Stage(nn, nyy, i + 1, len(levels), *target, regularisation=rung)

    best_point = None  # where a failed coarse grid's continuation got to

    if x0 is None:
        x0 = initial_state(problem(*levels[0]), asym)
        for i, (nyy, nn) in enumerate(levels[:-1]):
            pc = problem(nyy, nn)
            nxt = problem(*levels[i + 1])
            try:
                if coarse_failed:  # one direct try from the best state so far, no path
                    sc = _solve_level(pc, x0, half(nyy), stage=stage(i, nyy, nn),
                                      dtau0=dtau0, **kw)
                else:
                    sc = _solve_continued(lambda e, f, ar, a=nyy, b=nn: problem(a, b, e, f, ar),
                                          target, x0, half(nyy),
                                          lambda e, a=nyy, b=nn: easy_start(a, b, e), continued,
                                          stage=stage(i, nyy, nn), dtau0=dtau0, **kw)
            except SolverStopped as exc:  # keep the last good state, on the requested grid
                last = None
                if exc.solution is not None:
                    last = FullSolution(prob, prolong(pc, exc.solution.x, prob),
                                        exc.solution.iterations, exc.solution.residual,
                                        exc.solution.norms, [], time.perf_counter() - t0,
                                        note=exc.solution.note or (
                                            f"not a steady state: the state of the coarse grid "
                                            f"{nn} x {nyy} (nsigma x ny) when the run stopped, "
                                            "interpolated"))
                raise SolverStopped(f"on the coarse grid {nn} x {nyy} (nsigma x ny) of the "
                                    f"grid sequence: {exc}", solution=last) from exc
            except SolverError as exc:
                # a coarse grid may have no steady state where the finer ones have one (a
                # turning point moves with the grid): go on with the best state reached (the
                # last continuation point, else the start of this grid); the next coarse
                # grids try the target once from it, the final grid with continuation
                best = exc.solution.x if exc.solution is not None else x0
                point = exc.solution.counts.get("point") if exc.solution is not None else None
                if not (np.all(np.isfinite(best)) and _admissible(pc, best)):
                    best, point = x0, None
                coarse_failed.append((nyy, nn, str(exc)))
                x0 = prolong(pc, best, nxt)
                if point is not None:
                    best_point = point
                continue
            coarse_steps.append((nyy, nn, sc.iterations))
            x0 = prolong(pc, sc.x, nxt)
            # a close start: (nearly) Newton steps from the outset, but no larger than the
            # finer grid can take (its stiffness grows like 1/h^2): the previous grid's first
            # accepted step, scaled by the ratio of the grid spacings squared
            dtau0 = _next_dtau(sc, dtau0)
    try:
        sol = _solve_continued(lambda e, f, ar: problem(ny, nsigma, e, f, ar), target, x0,
                               half(ny), lambda e: easy_start(ny, nsigma, e), continued,
                               stage=stage(len(levels) - 1, ny, nsigma),
                               on_good_state=on_good_state, dtau0=dtau0, callback=callback,
                               start=None if best_point is None else (x0, best_point),
                               continuation=continuation, **kw)
    except SolverError as exc:
        if coarse_failed and not isinstance(exc, SolverStopped):
            nyy, nn, _ = coarse_failed[0]
            raise type(exc)(f"{exc} (the coarse grid {nn} x {nyy} (nsigma x ny) had no "
                            "steady state either)", solution=exc.solution) from exc
        raise
    if continued:
        sol.counts["continuation"] = continued
    sol.asymptotic = asym
    sol.counts["coarse_grids"] = coarse_steps
    if coarse_failed:
        sol.counts["coarse_grids_failed"] = [(a, b) for a, b, _ in coarse_failed]
    sol.wall_time_s = time.perf_counter() - t0
    return sol
