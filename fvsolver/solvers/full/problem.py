"""The discrete steady problem of the full solver: state layout, residual, Jacobian.

The unknowns (u, v, w, p on the staggered (xi, sigma) grid, the surface s and the contact
lines y_l, y_r) are packed in one vector; the residual is the numba kernel
:func:`fvsolver.kernels.full.residual` (docs/numerics.md section 12); the Jacobian is
assembled by coloured finite differences of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fvsolver.asymptotic.solution import Grid
from fvsolver.errors import InputError
from fvsolver.kernels import full as kfull
from fvsolver.model import columns
from fvsolver.model.channel import Channel
from fvsolver.model.rheology import Rheology
from fvsolver.solvers.full.jacobian import assemble_numba, assemble_numpy

#: offsets (k_row - k_col, j_row - j_col) through which each unknown reaches the residual
#: rows (min, max in k; min, max in j), measured from a dense finite-difference Jacobian
#: on a 10 x 14 grid with every term on (N1, N2, Fr != 0, asymmetric base); they fix the
#: colouring, and tests/test_full.py holds the coloured Jacobian to the dense one
REACH = {"u": (-2, 2, -2, 2), "v": (-2, 2, -2, 3), "w": (-2, 2, -2, 2), "p": (-1, 1, -1, 1),
         "s": (0, 0, -3, 3)}
#: the floor of a column's u scale (FullProblem.scales), as a fraction of the largest |u|
U_FLOOR = 1e-3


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
    #: strength a of the columns' clustering toward the contact lines (0: uniform;
    #: :mod:`fvsolver.model.columns`)
    clustering: float = 0.0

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
        self.clustering = columns.check_strength(self.clustering)
        #: xi at the lattice columns J = 0 ... 2 ny, and the columns' widths in xi
        self.xi_lattice = columns.lattice(ny, self.clustering)
        self.xi_centres = self.xi_lattice[1::2].copy()
        self.xi_widths = np.diff(self.xi_lattice[::2])
        self.xi_faces = self.xi_lattice[2:-1:2].copy()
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
        #: the surface rate s_t of each column (ny), or None (steady): the transient solver's
        #: kinematic condition W = s_t + eps s_y V at the surface (docs/numerics.md section 14)
        self.surface_rate = None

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
        """b and b_y at the lattice columns y_J = y_l + L xi_J."""
        y = yl + (yr - yl) * self.xi_lattice
        return (np.asarray(self.channel.b(y), dtype=float),
                np.asarray(self.channel.b_y(y), dtype=float))

    def centres(self, yl: float, yr: float) -> np.ndarray:
        return yl + (yr - yl) * self.xi_centres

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
        args = (f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"], b_f, by_f,
                self.xi_lattice, self.epsilon, self.tan_theta, self.fr2, *self.laws,
                self.I_char, self.delta, self.has_n1, control, area, rx, ry, rz, rc, edges, *work)
        if self.surface_rate is None:
            constraint = kfull.residual_into(*args)
        else:
            constraint = kfull.residual_into(*args, np.asarray(self.surface_rate, dtype=float))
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
            return assemble_numba(self, x, r0)
        return assemble_numpy(self, x, r0)

    def coloured_entries(self, x, r0, scale, members, rows, owners) -> np.ndarray:
        """dR[rows]/dx[owners] by one forward difference of the colour ``members`` (step
        1e-7 times their ``scale``; r0 = R(x))."""
        dx = 1e-7 * scale[members]
        xp = x.copy()
        xp[members] += dx
        step = np.zeros(self.size)
        step[members] = dx
        return (self.residual(xp) - r0)[rows] / step[owners]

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
        wdt = self.xi_widths
        if self.control == "flux":
            g[a:e] = np.broadcast_to(L * wdt * h / n, (n, ny)).ravel()
            g[s0:s1] = L * wdt * f["u"].sum(axis=0) / n
        else:
            g[s0:s1] = L * wdt
        return g

    def scales(self, x: np.ndarray) -> np.ndarray:
        """The unknowns' scales: the Jacobian's differences step 1e-7 times them. u's is its
        column's largest |u| (floored at U_FLOOR of the largest overall), not the global one:
        in the thin, shallow columns next to the contact lines (clustered columns) a step
        of 1e-7 in u changes u_z in the surface cell by as much as |D| there, and the
        forward difference is then wrong by O(1) (docs/robustness.md)."""
        f = self.unpack(x)
        umax = max(1.0, float(np.max(np.abs(f["u"]))))
        ucol = np.maximum(np.max(np.abs(f["u"]), axis=0), U_FLOOR * umax)
        typ = {"u": np.broadcast_to(ucol, f["u"].shape).ravel(), "v": self.epsilon,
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
                             by_f, self.xi_lattice, self.epsilon, *self.laws, self.I_char,
                             self.delta, self.has_n1, *arrs, S, H, SY, G, D, SIG, INERT)
        U, V, W, P = arrs
        c = (slice(1, nk, 2), slice(1, nj, 2))
        y = self.centres(f["yl"], f["yr"])
        b = np.asarray(self.channel.b(y), dtype=float)
        grid = Grid(y=y, sigma=(np.arange(n) + 0.5) / n, b=b, s=f["s"].copy(),
                    xi=self.xi_centres.copy())
        out = {"u": U[c].copy(), "v": V[c].copy(), "w": W[c].copy(), "p": P[c].copy(),
               "inertial_number": INERT[c].copy()}
        return grid, out

    def flux(self, x: np.ndarray) -> float:
        f = self.unpack(x)
        y = self.centres(f["yl"], f["yr"])
        h = f["s"] - np.asarray(self.channel.b(y), dtype=float)
        return float((f["yr"] - f["yl"]) * np.sum((self.xi_widths * h)[None, :] * f["u"])
                     / self.nsigma)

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
        return float((f["yr"] - f["yl"]) * np.sum(self.xi_widths * h))

