"""The full solver: steady flow, free surface and contact lines from (3.23)-(3.33).

The discrete steady equations of docs/numerics.md section 12 (staggered finite volumes on the
terrain-following (xi, sigma) grid, the full second-order stress) are evaluated by the numba
kernel :func:`fvsolver.kernels.full.residual`. They are driven to steady state by implicit
pseudo-time stepping (pseudo-transient continuation, Kelley & Keyes 1998): each step solves

    (M / dtau - dR/dx) dx = R(x),

M = 1 on the momentum rows (u, v, w) and 0 on continuity, the top pressure rows, the contact
lines and the flux constraint, so continuity and the kinematic condition hold exactly at
every pseudo-time step (the coupled solve is the projection). dtau grows by switched
evolution relaxation (dtau <- dtau |R_old| / |R_new|) until the step is a Newton step. The
Jacobian dR/dx is assembled by coloured finite differences of the kernel (one residual per
colour) and factorised by scipy's sparse LU. The fixed point does not depend on dtau.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .asymptotic import Asymptotic, Grid, solve_asymptotic
from .channel import Channel
from .errors import InputError, SolverError
from .kernels import full as kfull
from .rheology import Rheology

#: names of the residual blocks, in the order of the residual vector
BLOCKS = ("x-momentum", "y-momentum", "z-momentum", "continuity", "surface", "contact lines")
#: reach (in cells, each way) of every unknown into the residual: fixes the colouring
REACH = 3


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
    sizes: dict = field(init=False)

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
        self.sizes = {k: b - a for k, (a, b) in self.offsets.items()}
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
        constraint = kfull.residual(
            f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"], b_f, by_f,
            self.epsilon, self.tan_theta, self.fr2, *self.laws, self.I_char, self.delta,
            self.has_n1, control, area, rx, ry, rz, rc, edges)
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
        """Colour groups and, for each, (rows, columns) of the entries it determines."""
        if self._pattern is not None:
            return self._pattern
        m = 2 * REACH + 1
        cols, rk, rj = self._positions()
        nrow = self.size
        groups = []
        for name in ("u", "v", "w", "p"):
            a, _ = self.offsets[name]
            ck, cj = cols[name]
            index = {(int(k), int(j)): a + i for i, (k, j) in enumerate(zip(ck, cj))}
            for c0 in range(m):
                for c1 in range(m):
                    members = a + np.nonzero((ck % m == c0) & (cj % m == c1))[0]
                    if members.size == 0:
                        continue
                    # owner of each row: the member within REACH of it
                    k0 = rk + (c0 - rk + REACH) % m - REACH
                    j0 = rj + (c1 - rj + REACH) % m - REACH
                    rows, owners = [], []
                    for r in range(nrow):
                        col = index.get((int(k0[r]), int(j0[r])))
                        if col is not None:
                            rows.append(r)
                            owners.append(col)
                    groups.append((members, np.array(rows), np.array(owners)))
        a, _ = self.offsets["s"]
        for c1 in range(m):
            members = a + np.nonzero(np.arange(self.ny) % m == c1)[0]
            j0 = rj + (c1 - rj + REACH) % m - REACH
            ok = (j0 >= 0) & (j0 < self.ny)
            groups.append((members, np.nonzero(ok)[0], a + j0[ok]))
        self._pattern = groups
        return groups

    def jacobian(self, x: np.ndarray, r0: np.ndarray | None = None) -> sp.csc_matrix:
        """dR/dx by coloured forward differences; the constraint row analytically."""
        if r0 is None:
            r0 = self.residual(x)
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
        jac = sp.coo_matrix((vals, (rows, cols)), shape=(self.size, self.size))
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


def pseudo_time(prob: FullProblem, x0: np.ndarray, tol: float = 1e-8, max_iter: int = 100,
                dtau0: float = 1.0, dtau_max: float = 1e12, callback=None,
                on_good_state=None) -> FullSolution:
    """Implicit pseudo-time steps with SER growth of dtau until max|R| <= tol.

    ``callback(StepReport)`` is called after every step; ``on_good_state(x, it)`` with every
    accepted state (for checkpoints). Raises SolverError naming the worst residual block.
    """
    t0 = time.perf_counter()
    x = x0.copy()
    mass = prob.mass()
    r = prob.residual(x)
    if not np.all(np.isfinite(r)):
        raise SolverError("the initial state gives a non-finite residual")
    norm = float(np.max(np.abs(r)))
    dtau = dtau0
    history = []
    it = 0
    merit = float(np.sqrt(np.mean(r**2)))
    while norm > tol and it < max_iter:
        it += 1
        jac = prob.jacobian(x, r)
        # an implicit step; rejected (and dtau cut) unless the RMS residual decreases
        rejected = False
        for _ in range(16):
            try:
                dx = spla.splu((sp.diags(mass / dtau) - jac).tocsc()).solve(r)
            except RuntimeError:  # singular at this dtau: a shorter step is better posed
                dx = None
            xn = x + dx if dx is not None else None
            if xn is not None and _admissible(prob, xn):
                rn = prob.residual(xn)
                if np.all(np.isfinite(rn)):
                    mn = float(np.sqrt(np.mean(rn**2)))
                    if mn < merit:
                        break
            dtau = min(dtau, 1e3) / 4.0
            rejected = True
        else:
            worst = _worst(prob, x)
            raise SolverError(
                f"pseudo-time step {it}: no step reduces the residual (dtau down to "
                f"{dtau:.3g}); worst residual {worst[0]} = {worst[1]:.3e}",
                solution=FullSolution(prob, x, it, norm, prob.residual_norms(x), history,
                                      time.perf_counter() - t0))
        nn = float(np.max(np.abs(rn)))
        # switched evolution relaxation, growing at least twofold after a clean step
        if not rejected:
            dtau = min(dtau * max(merit / mn, 2.0), dtau_max)
        merit = mn
        x, r, norm = xn, rn, nn
        if on_good_state is not None:
            on_good_state(x, it)
        if callback is not None:
            callback(StepReport(it, dtau, prob.residual_norms(x), time.perf_counter() - t0))
    norms = prob.residual_norms(x)
    sol = FullSolution(prob, x, it, norm, norms, history, time.perf_counter() - t0)
    if norm > tol:
        worst = _worst(prob, x)
        raise SolverError(f"no steady state after {it} pseudo-time steps: {worst[0]} residual "
                          f"{worst[1]:.3e} > tolerance {tol:g}", solution=sol)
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


def solve_full(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
               froude: float = 0.0, ny: int = 32, nsigma: int = 16, I_char: float | None = None,
               delta: float = 1e-6, tol: float = 1e-8, max_iter: int = 100,
               control: str = "flux", area: float | None = None, x0: np.ndarray | None = None,
               dtau0: float = 1.0, callback=None, on_good_state=None) -> FullSolution:
    """Steady full solution, started from the asymptotic one (or from ``x0``)."""
    if not channel.bounded:
        raise InputError("the two-dimensional full solver needs a bounded channel (contact "
                         "lines); the flat bed is solved by the column solver",
                         key="channel.shape")
    if I_char is None:
        I_char = rheology.characteristic_inertial_number(theta)
    asym = solve_asymptotic(channel, rheology, theta, epsilon, I_char)
    prob = FullProblem(channel, rheology, theta, epsilon, froude, I_char, nsigma, ny, delta,
                       control, area)
    if x0 is None:
        x0 = initial_state(prob, asym)
    sol = pseudo_time(prob, x0, tol=tol, max_iter=max_iter, dtau0=dtau0, callback=callback,
                      on_good_state=on_good_state)
    sol.asymptotic = asym
    return sol
