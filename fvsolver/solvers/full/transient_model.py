"""The full problem in physical time: the DAE  M(x) x' = R(x, Omega(x) x')  of
docs/numerics.md section 14.

The steady residual R (:class:`~fvsolver.solvers.full.problem.FullProblem`) gains two things:

- the surface rate omega_j = s_t (Eulerian) of each column, which the kernel adds to W at
  the surface (kinematic condition w = s_t + eps v s_y), so that the top continuity flux is
  L omega_j. omega = Omega(x) x' is linear in (s', y_l', y_r'); its discrete form (the
  column's area change minus the area its moving sides sweep) makes the sum of the
  kinematic fluxes the time derivative of the discrete area exactly;
- Fr^2 times the Eulerian time derivative of u, v and the interior w on their momentum rows:
  Fr^2 (f' - y_t f_y - z_t f_z) with the grid velocity of the terrain-following grid, which
  reduces to Fr^2 (f' - (y_t / L) f_xi - (sigma / h) (S' - S_y y_t) f_sigma),
  y_t = (1 - xi) y_l' + xi y_r' (the term ``momentum_mass``).

Time is in units of H/U (depth over the downstream velocity scale).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fvsolver.solvers.full.problem import FullProblem

#: colour spacing of the surface-rate columns (a column's rate reaches the residual rows of
#: at most 3 columns either side; tests/test_transient.py holds the coloured derivative to
#: a dense one)
OMEGA_REACH = 3


class TransientModel:
    """The DAE of one FullProblem: residual G(x, x') and the pieces of its Newton matrix."""

    def __init__(self, prob: FullProblem):
        self.prob = prob
        n, ny = prob.nsigma, prob.ny
        self.n, self.ny = n, ny
        self.xi_c = prob.xi_centres.copy()
        self.xi_f = prob.xi_lattice[0::2].copy()  # xi-faces, contact lines included
        self.sig_c = (np.arange(n) + 0.5) / n
        self.sig_f = np.arange(1, n) / n  # interior sigma-faces
        self._rows = prob.row_slices()
        self._omega_rows = None

    # ---- geometry ----------------------------------------------------------------------
    def _geometry(self, x):
        p = self.prob
        f = p.unpack(x)
        yl, yr, s = f["yl"], f["yr"], f["s"]
        L = yr - yl
        b_f, by_f = p.lattice_columns(yl, yr)
        S = np.empty(2 * self.ny + 1)
        S[0], S[-1] = b_f[0], b_f[-1]
        S[1::2] = s
        S[2:-1:2] = 0.5 * (s[:-1] + s[1:])
        H = S - b_f
        H[0] = H[-1] = 0.0
        return f, L, b_f, by_f, S, H

    # ---- the surface rate --------------------------------------------------------------
    def omega_map(self, x) -> sp.csr_matrix:
        """Omega (ny x size): omega = Omega x', omega_j = T_j / L with
        T_j = L' h_j + L (s_j' - b'_j y_t(xi_j)) - [(y_t h)_{j+1/2} - (y_t h)_{j-1/2}] / dxi."""
        p = self.prob
        f, L, b_f, by_f, S, H = self._geometry(x)
        ny, dxi = self.ny, np.diff(self.xi_f)  # the columns' widths in xi
        hc, bc = H[1::2], by_f[1::2]
        hf = H[0::2]  # faces, zero at the contact lines
        xc, xf = self.xi_c, self.xi_f
        a = (-hc - L * bc * (1 - xc) - ((1 - xf[1:]) * hf[1:] - (1 - xf[:-1]) * hf[:-1]) / dxi) / L
        c = (hc - L * bc * xc - (xf[1:] * hf[1:] - xf[:-1] * hf[:-1]) / dxi) / L
        s0 = p.offsets["s"][0]
        jl, jr = p.offsets["yl"][0], p.offsets["yr"][0]
        j = np.arange(ny)
        rows = np.concatenate([j, j, j])
        cols = np.concatenate([s0 + j, np.full(ny, jl), np.full(ny, jr)])
        vals = np.concatenate([np.ones(ny), a, c])
        return sp.csr_matrix((vals, (rows, cols)), shape=(ny, p.size))

    # ---- the momentum mass -------------------------------------------------------------
    def momentum_mass(self, x) -> sp.csr_matrix:
        """Fr^2 times the Eulerian time derivative on the momentum rows of u, v and the
        interior w, as a matrix acting on x' (size x size); zero at Fr = 0."""
        p = self.prob
        if p.fr2 == 0.0:
            return sp.csr_matrix((p.size, p.size))
        f, L, b_f, by_f, S, H = self._geometry(x)
        ny, dxi = self.ny, np.diff(self.xi_f)  # the columns' widths in xi
        SYc = (S[2::2] - S[:-2:2]) / (L * dxi)  # surface slope at the centres
        SYf = (f["s"][1:] - f["s"][:-1]) / (L * np.diff(self.xi_c))  # at the interior xi-faces
        s0 = p.offsets["s"][0]
        jl, jr = p.offsets["yl"][0], p.offsets["yr"][0]
        rows, cols, vals = [], [], []

        def add(block, field, xi, sig, col_s, weights_s, h, sy):
            """field (nk, nj) at (sig, xi): zero at the contact lines and at the base."""
            nk, nj = field.shape
            xi_p = np.concatenate([[0.0], xi, [1.0]])
            f_xi = np.gradient(np.pad(field, ((0, 0), (1, 1))), xi_p, axis=1)[:, 1:-1]
            sig_p = np.concatenate([[0.0], sig])
            f_sig = np.gradient(np.pad(field, ((1, 0), (0, 0))), sig_p, axis=0, edge_order=2)[1:]
            r0 = self._rows[block].start
            idx = r0 + np.arange(nk * nj).reshape(nk, nj)
            a0 = p.offsets[field_name[block]][0]
            rows.append(idx.ravel())
            cols.append(a0 + np.arange(nk * nj))
            vals.append(np.full(nk * nj, p.fr2))
            g = sig[:, None] / h[None, :] * f_sig  # (sigma / h) f_sigma
            for col, wgt in ((jl, 1 - xi), (jr, xi)):
                rows.append(idx.ravel())
                cols.append(np.full(nk * nj, col))
                vals.append((-p.fr2 * wgt[None, :] * (f_xi / L - g * sy[None, :])).ravel())
            for cs, ws in zip(col_s, weights_s):
                rows.append(idx.ravel())
                cols.append(np.broadcast_to(s0 + cs[None, :], (nk, nj)).ravel())
                vals.append((-p.fr2 * ws * g).ravel())

        field_name = {"x": "u", "y": "v", "z": "w"}
        jc = np.arange(ny)
        add("x", f["u"], self.xi_c, self.sig_c, [jc], [1.0], H[1::2], SYc)
        jf = np.arange(ny - 1)
        add("y", f["v"], self.xi_f[1:-1], self.sig_c, [jf, jf + 1], [0.5, 0.5], H[2:-1:2], SYf)
        add("z", f["w"], self.xi_c, self.sig_f, [jc], [1.0], H[1::2], SYc)
        # (the w rows, (n - 1) x ny, are the first rows of the z block: the same index; the
        # top half cells, pressure rows, carry no time derivative)
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(p.size, p.size))

    # ---- residual and Newton pieces ----------------------------------------------------
    def residual(self, x, xdot) -> np.ndarray:
        """G(x, x') = M(x) x' - R(x, Omega(x) x'); zero on a solution of the DAE."""
        p = self.prob
        p.surface_rate = self.omega_map(x) @ xdot
        try:
            r = p.residual(x)
        finally:
            p.surface_rate = None
        return self.momentum_mass(x) @ xdot - r

    def steady_residual(self, x) -> np.ndarray:
        return self.prob.residual(x)

    def omega_rows(self):
        """(colour groups of columns, owner of each residual row's column) for R_omega."""
        if self._omega_rows is None:
            _, rk, rj = self.prob._positions()
            m = 2 * OMEGA_REACH + 1
            self._omega_rows = (m, rj)
        return self._omega_rows

    def omega_jacobian(self, x, omega) -> sp.csc_matrix:
        """dR/domega (size x ny) at (x, omega), by coloured forward differences."""
        p = self.prob
        m, rj = self.omega_rows()
        ny = self.ny
        p.surface_rate = omega
        try:
            r0 = p.residual(x)
            rows, cols, vals = [], [], []
            step = 1e-6
            for c in range(m):
                members = np.arange(c, ny, m)
                if members.size == 0:
                    continue
                om = omega.copy()
                om[members] += step
                p.surface_rate = om
                dr = (p.residual(x) - r0) / step
                nz = np.nonzero(dr)[0]
                # the owner: the member column nearest the row's column
                own = members[np.argmin(np.abs(rj[nz, None] - members[None, :]), axis=1)]
                rows.append(nz)
                cols.append(own)
                vals.append(dr[nz])
        finally:
            p.surface_rate = None
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(p.size, ny))

    def jacobian(self, x, omega) -> sp.csc_matrix:
        """dR/dx at fixed omega."""
        p = self.prob
        p.surface_rate = omega
        try:
            return p.jacobian(x)
        finally:
            p.surface_rate = None

    def effective_mass(self, x, omega) -> sp.csc_matrix:
        """M_eff = M(x) - dR/domega Omega(x): the Newton matrix is alpha M_eff - dR/dx (the
        terms proportional to x' in d(M x')/dx and d(Omega x')/dx dropped: simplified
        Newton); at a steady state J v = mu M_eff v is the exact linearisation."""
        return (self.momentum_mass(x) - self.omega_jacobian(x, omega) @ self.omega_map(x)).tocsc()

    def differential(self) -> np.ndarray:
        """Mask of the differential unknowns: u, v, interior w (Fr > 0) and s."""
        p = self.prob
        m = np.zeros(p.size, dtype=bool)
        a, b = p.offsets["s"]
        m[a:b] = True
        if p.fr2 > 0:
            for name in ("u", "v", "w"):
                a, b = p.offsets[name]
                m[a:b] = True
        return m


def consistent_start(prob: FullProblem, x: np.ndarray) -> np.ndarray:
    """x with the algebraic rows of the surface satisfied: the contact lines where the
    extrapolated surface meets the base (the edge rows), and the constraint (area control:
    the surface shifted by a constant; flux control: u scaled). Velocities and pressure are
    left to the consistent-start steps."""
    x = np.array(x, dtype=float)
    ch = prob.channel
    s0, s1 = prob.offsets["s"]
    il, ir = prob.offsets["yl"][0], prob.offsets["yr"][0]

    def edge(y, target):
        for _ in range(50):
            d = (float(ch.b(y)) - target) / float(ch.b_y(y))
            y -= d
            if abs(d) < 1e-15 * (1 + abs(y)):
                break
        return y

    def place(c):
        xx = x.copy()
        s = xx[s0:s1] + c
        xx[s0:s1] = s
        xx[il] = edge(xx[il], 0.5 * (3 * s[0] - s[1]))
        xx[ir] = edge(xx[ir], 0.5 * (3 * s[-1] - s[-2]))
        return xx

    if prob.control == "area":
        c, xx = 0.0, place(0.0)
        for _ in range(50):  # secant on the constant shift of the surface
            g0 = prob.area_of(xx) - prob.area
            if abs(g0) < 1e-14 * prob.area:
                break
            dc = 1e-6
            g1 = prob.area_of(place(c + dc)) - prob.area
            c -= g0 * dc / (g1 - g0)
            xx = place(c)
        return xx
    xx = place(0.0)
    a, b = prob.offsets["u"]
    q = prob.flux(xx)
    xx[a:b] *= prob.flux_target / q
    return xx


def physical_mass(prob: FullProblem, x: np.ndarray) -> sp.csc_matrix:
    """The mass matrix of the physical dynamics at a steady state x (x' = 0): at a steady
    state the linearised transient is M_eff dx' = J dx exactly."""
    return TransientModel(prob).effective_mass(x, np.zeros(prob.ny))


class StepProblem:
    """One implicit step G(x, alpha x + beta) = 0 as a steady problem for the pseudo-time
    solver (:func:`fvsolver.solvers.full.pseudo_time`): residual -G, Jacobian
    J - alpha M_eff, the pseudo-time mass of the full problem. It globalises the first step
    from a start whose algebraic unknowns are far from consistent (Fr = 0: u, v, w are all
    algebraic, and plain Newton from the asymptotic state diverges as it does for the steady
    problem)."""

    def __init__(self, model: TransientModel, alpha: float, beta: np.ndarray):
        self.model, self.alpha, self.beta = model, alpha, beta
        p = model.prob
        self.full, self.size, self.channel = p, p.size, p.channel
        self.unpack, self.centres, self.expand = p.unpack, p.centres, p.expand

    def residual(self, x):
        return -self.model.residual(x, self.alpha * x + self.beta)

    def omega(self, x):
        return self.model.omega_map(x) @ (self.alpha * x + self.beta)

    def jacobian(self, x, r0=None):
        om = self.omega(x)
        return (self.model.jacobian(x, om) - self.alpha * self.model.effective_mass(x, om)).tocsc()

    def mass(self):
        return self.full.mass()

    def residual_norms(self, x):
        r = np.abs(self.residual(x))
        return {k: float(np.max(r[s])) for k, s in self.full.row_slices().items()}
