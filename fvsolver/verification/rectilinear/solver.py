"""The exact rectilinear state (N2 = 0) on the terrain-following grid.

When N2 = 0 the full steady problem has, for any channel, mu1(I), N1(I) and Fr, the exact
solution v = w = 0, a flat surface s = b_c (the fill level; contact lines where b = b_c),
sigma_yy = sigma_zz = -(s - z), sigma_yz = 0, and u(y, z) solving the 2-D x-momentum balance

    eps d/dy(sigma_xy) + d/dz(sigma_xz) + tan(theta) = 0,  u = 0 on z = b,  sigma_xz = 0 at z = s,

with sigma from :func:`fvsolver.kernels.stress.stress` at the gradient (u_y, u_z) (v = w = 0).
The flux int int u dz dy = 1 fixes b_c. This is the first 2-D building block of the full
solver; the equations as discretised are in docs/numerics.md ("The rectilinear state").

Finite volumes on :class:`fvsolver.verification.rectilinear.grid.TerrainGrid` (xi across the
wetted width, sigma through the depth, J = L h), in flux form

    d_xi(h eps sigma_xy) + d_sigma(L (sigma_xz - eps z_y sigma_xy)) + L h tan(theta) = 0.

Newton with a sparse finite-difference Jacobian (nine-colour colouring of the 9-point
stencil) and spsolve, with backtracking; an outer secant loop on b_c for flux = 1.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from fvsolver.asymptotic.solution import Asymptotic, solve_asymptotic
from fvsolver.errors import InputError, PhysicsError, SolverError
from fvsolver.model.channel import Channel
from fvsolver.model.rheology import Rheology
from fvsolver.verification.rectilinear.grid import TerrainGrid
from fvsolver.verification.rectilinear.kernels import face_stresses


@dataclass
class Problem:
    """Everything the discrete residual needs besides u."""

    grid: TerrainGrid
    rheology: Rheology
    theta: float
    epsilon: float
    i_char: float
    delta: float = 0.0
    source: np.ndarray | None = None  # body force (nsigma, ny); None: tan(theta) everywhere
    law_args: tuple = field(init=False, repr=False)

    def __post_init__(self):
        self.law_args = self.rheology.kernel_args()
        self.tan_theta = math.tan(self.theta)
        g = self.grid
        self._zy_xi = g.zy_xi_faces()[:, 1:-1]
        self._zy_sig = g.zy_sigma_faces()[:-1, :]  # base face and interior faces
        self._m_xi = g.depth_below_surface_xi_faces()[:, 1:-1]
        self._m_sig = g.depth_below_surface_sigma_faces()[:-1, :]
        self._hf = g.h_faces[1:-1]


def centre_gradients(u: np.ndarray, dxi: float, dsigma: float) -> tuple[np.ndarray, np.ndarray]:
    """u_xi and u_sigma at cell centres: central inside, one-sided at the walls.

    Next to the base (sigma = 0) and the contact lines (xi = 0, 1) u = 0 on the wall, half a
    cell away: the quadratic through the wall value and the two nearest centres gives
    u' = u_0/d + u_1/(3 d). At the surface the ghost u_n = u_{n-1} (u_sigma = 0 there, exact
    for a quadratic with zero surface slope).
    """
    us = np.empty_like(u)
    us[1:-1] = (u[2:] - u[:-2]) / (2 * dsigma)
    us[0] = (u[0] + u[1] / 3) / dsigma
    us[-1] = (u[-1] - u[-2]) / (2 * dsigma)
    ux = np.empty_like(u)
    ux[:, 1:-1] = (u[:, 2:] - u[:, :-2]) / (2 * dxi)
    ux[:, 0] = (u[:, 0] + u[:, 1] / 3) / dxi
    ux[:, -1] = -(u[:, -1] + u[:, -2] / 3) / dxi
    return ux, us


def face_fields(prob: Problem, u: np.ndarray):
    """Physical gradients, pressure and stresses on the interior xi-faces and sigma-faces.

    Returns dicts ``xi`` (shape (nsigma, ny - 1)) and ``sigma`` (shape (nsigma, ny): the base
    face and the nsigma - 1 interior faces) with keys uy, uz, p, sxy, sxz.
    """
    g = prob.grid
    ux_c, us_c = centre_gradients(u, g.dxi, g.dsigma)
    # xi-faces: u_xi direct, u_sigma from the four neighbours (mean of the centre values)
    ux_f = np.diff(u, axis=1) / g.dxi
    us_f = 0.5 * (us_c[:, :-1] + us_c[:, 1:])
    hf = prob._hf[None, :]
    uz_xi = us_f / hf
    uy_xi = ux_f / g.L - prob._zy_xi * uz_xi
    # sigma-faces: base (u = 0: u_sigma = u_0/(dsigma/2), u_xi = 0) and interior
    us_s = np.empty_like(u)
    us_s[0] = u[0] / (0.5 * g.dsigma)
    us_s[1:] = np.diff(u, axis=0) / g.dsigma
    ux_s = np.empty_like(u)
    ux_s[0] = 0.0
    ux_s[1:] = 0.5 * (ux_c[:-1] + ux_c[1:])
    uz_sg = us_s / g.h[None, :]
    uy_sg = ux_s / g.L - prob._zy_sig * uz_sg
    out = {}
    for name, uy, uz, m in (("xi", uy_xi, uz_xi, prob._m_xi), ("sigma", uy_sg, uz_sg,
                                                                 prob._m_sig)):
        uy = np.ascontiguousarray(uy).ravel()
        uz = np.ascontiguousarray(uz).ravel()
        mm = np.ascontiguousarray(m).ravel()
        sxy, sxz, pf = np.empty_like(uy), np.empty_like(uy), np.empty_like(uy)
        face_stresses(uy, uz, mm, prob.epsilon, *prob.law_args, prob.i_char, prob.delta,
                      sxy, sxz, pf)
        shape = np.shape(m)
        out[name] = {"uy": uy.reshape(shape), "uz": uz.reshape(shape), "p": pf.reshape(shape),
                     "sxy": sxy.reshape(shape), "sxz": sxz.reshape(shape)}
    return out


def residual(prob: Problem, u: np.ndarray) -> np.ndarray:
    """Discrete x-momentum residual divided by J = L h (units of the PDE), shape (nsigma, ny).

    R = [F^xi_{j+1/2} - F^xi_{j-1/2}]/dxi + [F^sigma_{k+1/2} - F^sigma_{k-1/2}]/dsigma
        + L h f,   F^xi = h eps sigma_xy,   F^sigma = L (sigma_xz - eps z_y sigma_xy),
    f = tan(theta) (or ``prob.source``, for manufactured solutions);
    F^xi = 0 on the contact-line faces (h = 0), F^sigma = 0 on the surface.
    """
    g = prob.grid
    f = face_fields(prob, u)
    n, m = u.shape
    fxi = np.zeros((n, m + 1))
    fxi[:, 1:-1] = prob._hf[None, :] * prob.epsilon * f["xi"]["sxy"]
    fsg = np.zeros((n + 1, m))
    fsg[:-1] = g.L * (f["sigma"]["sxz"] - prob.epsilon * prob._zy_sig * f["sigma"]["sxy"])
    r = (np.diff(fxi, axis=1) / g.dxi + np.diff(fsg, axis=0) / g.dsigma) / g.jacobian[None, :]
    return r + (prob.tan_theta if prob.source is None else prob.source)


def jacobian_fd(prob: Problem, u: np.ndarray, r0: np.ndarray | None = None) -> sp.csc_matrix:
    """Sparse dR/du by forward differences, nine residual calls (9-point stencil colouring).

    Cell (k, j) is unknown k * ny + j. For colour (ck, cj) every row sees exactly one
    perturbed cell in its 3 x 3 neighbourhood, at (k + dk, j + dj) with
    dk = ((ck - k + 1) mod 3) - 1.
    """
    n, m = u.shape
    if r0 is None:
        r0 = residual(prob, u)
    scale = 1e-3 * max(float(np.max(np.abs(u))), 1e-300)
    step = 1e-7 * (np.abs(u) + scale)
    kk0 = np.arange(n)[:, None] * np.ones((1, m), dtype=int)
    jj0 = np.ones((n, 1), dtype=int) * np.arange(m)[None, :]
    rows, cols, vals = [], [], []
    for ck in range(3):
        for cj in range(3):
            mask = (kk0 % 3 == ck) & (jj0 % 3 == cj)
            du = np.where(mask, step, 0.0)
            dr = (residual(prob, u + du) - r0)
            kk = kk0 + ((ck - kk0 + 1) % 3) - 1
            jj = jj0 + ((cj - jj0 + 1) % 3) - 1
            ok = (kk >= 0) & (kk < n) & (jj >= 0) & (jj < m)
            kc, jc = kk[ok], jj[ok]
            rows.append((kk0 * m + jj0)[ok])
            cols.append(kc * m + jc)
            vals.append(dr[ok] / step[kc, jc])
    return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n * m, n * m))


def newton(prob: Problem, u: np.ndarray, tol: float = 1e-10, max_iter: int = 50,
           merit: str = "l2") -> tuple[np.ndarray, int, float, list[float]]:
    """Newton with backtracking; returns (u, iterations, max|R|, history of max|R|).

    Converged when max|R| <= tol. A step is accepted when the merit function decreases:
    ``"l2"``, sum of R^2 (the default), or ``"max"``, max|R|.
    """
    def norms(res):
        return float(np.max(np.abs(res))), float(np.sum(res * res)) if merit == "l2" else None

    u = np.array(u, dtype=float)
    r = residual(prob, u)
    rnorm, phi = norms(r)
    phi = rnorm if phi is None else phi
    history = [rnorm]
    it = 0
    while rnorm > tol and it < max_iter:
        jac = jacobian_fd(prob, u, r)
        du = spsolve(jac, -r.ravel()).reshape(u.shape)
        if not np.all(np.isfinite(du)):
            raise SolverError("rectilinear Newton: the linear solve gave non-finite values")
        lam, accepted = 1.0, False
        for _ in range(30):
            trial = u + lam * du
            with np.errstate(all="ignore"):
                rt = residual(prob, trial)
            new, phi_new = norms(rt)
            phi_new = new if phi_new is None else phi_new
            if np.isfinite(phi_new) and (phi_new < phi or new <= tol):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            break
        u, r, rnorm, phi = trial, rt, new, phi_new
        history.append(rnorm)
        it += 1
    return u, it, rnorm, history


def inertial_numbers(prob: Problem, u: np.ndarray) -> dict[str, np.ndarray]:
    """Local I on the interior xi-faces and the sigma-faces (base and interior)."""
    out = {}
    for key, d in face_fields(prob, u).items():
        g = np.sqrt(prob.epsilon**2 * d["uy"] ** 2 + d["uz"] ** 2 + 4 * prob.delta**2)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[key] = np.where(d["p"] > 0, prob.i_char * g / np.sqrt(d["p"]), np.inf)
    return out


def max_inertial_number(prob: Problem, u: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        vals = [np.nanmax(v) for v in inertial_numbers(prob, u).values()]
    return float(max(vals))


def _peak_of_mu_over_c(rheology: Rheology) -> float | None:
    """The I where mu1/C (N2 = 0) is largest, or None if it rises over the whole range."""
    i = np.logspace(-6, 4, 4001)
    ratio = rheology.mu1(i) / rheology.C(i)
    k = int(np.argmax(ratio))
    return None if k == i.size - 1 else float(i[k])


@dataclass
class RectilinearSolution:
    """Converged rectilinear state; 2-D arrays are (nsigma, ny) = (sigma, y)."""

    grid: TerrainGrid
    u: np.ndarray
    fill_level: float
    y_left: float
    y_right: float
    flux: float
    newton_iterations: int
    outer_iterations: int
    residual: float
    levels: list = field(default_factory=list)  # (b_c, flux) of every outer iterate
    wall_time: float = 0.0

    @property
    def y(self) -> np.ndarray:
        return self.grid.y

    @property
    def sigma(self) -> np.ndarray:
        return self.grid.sigma

    @property
    def b(self) -> np.ndarray:
        return self.grid.b

    @property
    def s(self) -> np.ndarray:
        return self.grid.s

    @property
    def z(self) -> np.ndarray:
        return self.grid.z


def _initial_guess(asym: Asymptotic, grid: TerrainGrid) -> np.ndarray:
    """Bagnold columns (4.16) under the flat surface at the grid's level."""
    c = asym.C
    h = grid.h[None, :]
    m = (1 - grid.sigma)[:, None] * h
    return 2 * asym.I0_scaled / (3 * math.sqrt(c)) * (h**1.5 - m**1.5)


def solve_rectilinear(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
                      ny: int = 48, nsigma: int = 24, I_char: float | None = None,
                      delta: float = 0.0, tol: float = 1e-10, flux_tol: float = 1e-10,
                      max_outer: int = 30, fill_level: float | None = None
                      ) -> RectilinearSolution:
    """Rectilinear (N2 = 0) state with flux 1, or at the given ``fill_level`` if one is set."""
    t0 = time.perf_counter()
    if not channel.bounded:
        raise InputError("the rectilinear solver needs a bounded channel (contact lines)",
                         key="channel.shape")
    if not rheology.N2.is_zero:
        raise PhysicsError("the rectilinear state is exact only for N2 = 0; this case has "
                           f"N2 = {rheology.N2.to_dict()}", key="rheology.N2")
    if rheology.N1.name not in ("constant", "linear"):  # face_pressure solves these exactly
        raise InputError(f"the rectilinear solver takes N1 constant or linear; this case has "
                         f"N1 = {rheology.N1.to_dict()}", key="rheology.N1")
    if I_char is None:
        I_char = rheology.characteristic_inertial_number(theta)
    asym = solve_asymptotic(channel, rheology, theta, epsilon, I_char)

    u_prev = None
    h_prev = None

    def solve_at(level):
        nonlocal u_prev, h_prev
        g = TerrainGrid(channel, level, ny, nsigma)
        prob = Problem(g, rheology, theta, epsilon, I_char, delta)
        bagnold = _initial_guess(asym, g)
        if u_prev is None:
            u, its, rn, _ = newton(prob, bagnold, tol=tol)
        else:  # previous level, rescaled like Bagnold columns (u ~ h^(3/2))
            u, its, rn, _ = newton(prob, u_prev * (g.h.max() / h_prev) ** 1.5, tol=tol)
            if not (rn <= tol and np.all(np.isfinite(u))):  # retry from the Bagnold columns
                u, its2, rn, _ = newton(prob, bagnold, tol=tol)
                its += its2
        if not (rn <= tol and np.all(np.isfinite(u))):
            i_max = max_inertial_number(prob, u)
            i_peak = _peak_of_mu_over_c(rheology)
            hint = ""
            if i_peak is not None and i_max > i_peak:
                hint = (f"; the local I reaches {i_max:.3g}, beyond I = {i_peak:.3g} where "
                        "mu1/C peaks: I grows without bound towards the free surface wherever "
                        "u_y != 0 (p -> 0 there), most near the contact lines, and the law "
                        "then loses monotonicity (a steady rectilinear state may not exist)")
            raise SolverError(f"rectilinear Newton at fill level {level:.12g}: max|R| = {rn:.3e}"
                              f" after {its} iterations (tolerance {tol:g}){hint}")
        u_prev, h_prev = u, g.h.max()
        return g, u, its, rn, g.integrate(u)

    levels = []
    total_its = 0
    if fill_level is not None:
        g, u, its, rn, q = solve_at(fill_level)
        levels.append((fill_level, q))
        return RectilinearSolution(g, u, fill_level, g.y_left, g.y_right, q, its, 1, rn, levels,
                                   time.perf_counter() - t0)
    # secant on log(flux) against log(b_c - b_bottom) (flux ~ depth^alpha: nearly linear), the
    # first step with the exponent alpha of the asymptotic closure (4.34)
    b0 = channel.b_bottom
    c0 = asym.fill_level
    g, u, its, rn, q0 = solve_at(c0)
    total_its += its
    levels.append((c0, q0))
    x0 = math.log(c0 - b0)
    dx = 1e-6
    alpha = (math.log(asym.flux_of_level(b0 + math.exp(x0 + dx)))
             - math.log(asym.flux_of_level(b0 + math.exp(x0 - dx)))) / (2 * dx)
    x_old, f_old = x0, math.log(q0)
    x_new = x0 - f_old / alpha
    outer = 1
    q = q0
    while abs(q - 1.0) > flux_tol and outer < max_outer:
        g, u, its, rn, q = solve_at(b0 + math.exp(x_new))
        total_its += its
        levels.append((b0 + math.exp(x_new), q))
        outer += 1
        f_new = math.log(q)
        if abs(q - 1.0) <= flux_tol or f_new == f_old:
            break
        x_next = x_new - f_new * (x_new - x_old) / (f_new - f_old)
        x_old, f_old, x_new = x_new, f_new, x_next
    level = levels[-1][0]
    if abs(q - 1.0) > flux_tol:
        raise SolverError(f"rectilinear flux closure: flux {q:.12g} after {outer} fill levels")
    return RectilinearSolution(g, u, level, g.y_left, g.y_right, q, total_its, outer, rn, levels,
                               time.perf_counter() - t0)
