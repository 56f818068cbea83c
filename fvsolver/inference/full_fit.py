"""The full-model correction of ``fvsolver infer`` (issue: inference, step 4).

The shallow inference (:mod:`fvsolver.inference.estimate`) reads N2 off the leading-order relation
s_y = r b_y. At the measured eps and Fr the full solver's surface differs from that relation
(docs/numerics.md section 12), so here N2 is fitted through the full solver instead:

    minimise  sum_i (s_i - s_full(y_i; N2 [, A]))^2   over the wetted points i,

where s_full is the surface of the full steady solution for the measured channel (the base
profile, smoothed as a `table` channel), slope, flux, grains and rheology (mu1 and N1 from a
rheology file, N2 constant and fitted), with the dimensional scales of (3.15)-(3.18), so eps
and Fr are the measured ones. By default the flux is the measured one (flux control); with
``fit_area`` the cross-section area is a second parameter (area control), which frees the
fit from the flux-depth relation of the mu1 law, and the flux the full solver then carries
is reported beside the measured one.

The fit is Gauss-Newton on N2 (and A) with forward-difference sensitivities, each full solve
started from the previous one. The uncertainty is linearised:
std(N2) = sigma_s / sqrt(sum_i (d s_full/d N2)^2) with sigma_s the noise estimate of the
shallow inference (for one parameter; the inverse normal matrix for two).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from fvsolver.errors import InputError, SolverError
from fvsolver.io.schema import SCHEMA
from fvsolver.model import columns
from fvsolver.model.channel import Table
from fvsolver.model.rheology import make_rheology
from fvsolver.model.scales import dimensional_scales, nondimensionalise
from fvsolver.model.wellposed import analyse

GRID = (48, 12)  # ny, nsigma of the full solves
#: the columns' clustering of the full solves: a case's default ([grid] clustering)
CLUSTERING = SCHEMA["grid"]["clustering"].default


def read_rheology(path: str | Path) -> dict:
    """The ``[rheology]`` table of a TOML file (a case file or a file holding only it)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"cannot read a TOML rheology ({exc})", file=str(path),
                         key="--full-model") from exc
    table = data.get("rheology", data)
    if not isinstance(table, dict) or "mu1" not in table:
        raise InputError("needs a [rheology] table with mu1 (the law the full solver uses; N2 "
                         "is fitted)", file=str(path), key="rheology.mu1")
    return dict(table)


def surface_in_metres(sol, nd, sc, y: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The full solution's surface at the points y (metres): linear between the column
    centres and down to s = b at the contact lines; s = b where dry."""
    g, _ = sol.fields()
    st = sol.state
    yn = np.concatenate([[st["yl"]], g.y, [st["yr"]]]) * sc.W
    sn = np.concatenate([[nd.b(st["yl"])], g.s, [nd.b(st["yr"])]]) * sc.H + nd.b_ref
    s = np.array(b, dtype=float)
    inside = (y > yn[0]) & (y < yn[-1])
    s[inside] = np.maximum(np.interp(y[inside], yn, sn), s[inside])
    return s


class FullModel:
    """The measured scene in the full solver's units; ``surface(n2, area)`` in metres."""

    def __init__(self, y, b, params: dict, rheology: dict, n1: float | None, wet: slice,
                 grid=GRID, clustering: float = CLUSTERING):
        self.params = params
        self.rheology_table = {k: v for k, v in rheology.items() if k != "N2"}
        if n1 is not None:
            self.rheology_table["N1"] = n1
        # the base: the measured section around the flow, as a smoothed table
        self.channel = Table(y, b, source="the base profile")
        self.theta = math.radians(params["theta_deg"])
        self.y, self.wet = y, wet
        self.clustering = clustering
        self.grid = grid
        self.solves = 0
        self._x = None
        self.last = None

    def _setup(self, n2: float):
        rheo = make_rheology({**self.rheology_table, "N2": float(n2)})
        a = analyse(rheo, self.theta, rheo.steady_inertial_number(self.theta).I0,
                    suggest=False)
        if not a.well_posed:  # the full model would fit a grid artefact (numerics.md s. 13)
            raise InputError(f"the full model cannot use these laws (N2 = {n2:.4g}): "
                             f"{a.reason()}; give mu1/N1 laws whose mu1/C stays above "
                             "tan(theta) at large I (e.g. a saturating N1)",
                             key="--full-model")
        i_char = rheo.characteristic_inertial_number(self.theta)
        p = self.params
        sc = dimensional_scales(self.channel, self.theta, i_char, p["flux_kg_s"],
                                p["grain_diameter_m"], p["particle_density_kg_m3"],
                                p["volume_fraction"], p.get("gravity_m_s2", 9.81))
        return rheo, i_char, sc, nondimensionalise(self.channel, sc)

    def surface(self, n2: float, area_m2: float | None = None) -> np.ndarray:
        """The full solver's s(y) in metres at the profile's points (s = b where dry)."""
        from fvsolver.options import SolverSettings
        from fvsolver.solvers.full import solve_full

        rheo, i_char, sc, nd = self._setup(n2)
        ny, n = self.grid
        kw = {"settings": SolverSettings(clustering=self.clustering)}
        if area_m2 is not None:
            kw.update(control="area", area=area_m2 / (sc.H * sc.W))
        try:
            sol = solve_full(nd, rheo, self.theta, sc.epsilon, sc.froude, ny=ny, nsigma=n,
                             I_char=i_char, tol=1e-9, x0=self._x, **kw)
        except SolverError:
            if self._x is None:
                raise
            sol = solve_full(nd, rheo, self.theta, sc.epsilon, sc.froude, ny=ny, nsigma=n,
                             I_char=i_char, tol=1e-9, **kw)
        self.solves += 1
        self._x = sol.x
        s = surface_in_metres(sol, nd, sc, self.y, self.channel.b(self.y))
        self.last = {"scales": sc, "solution": sol, "i_char": i_char}
        return s


def full_model_fit(y, s, b, params: dict, rheology: dict, est, n1: float | None,
                   fit_area: bool = False, grid=GRID, max_iter: int = 12,
                   clustering: float = CLUSTERING) -> dict:
    """Fit N2 (and the area) so that the full solver's surface matches s; the JSON record."""
    wet = slice(est.i0, est.i1)
    model = FullModel(y, b, params, rheology, n1, wet, grid, clustering)
    sig = float(est.sigma_s)
    n2 = float(est.N2)
    area = float(np.trapezoid(np.maximum(s - b, 0.0), y)) if fit_area else None

    def resid(p):
        surf = model.surface(p[0], p[1] if fit_area else None)
        return (s - surf)[wet]

    x = np.array([n2, area]) if fit_area else np.array([n2])
    steps = np.array([1e-3, 1e-3 * area]) if fit_area else np.array([1e-3])
    r = resid(x)
    cost = float(r @ r)
    jac = None
    converged = False
    for _ in range(max_iter):
        jac = np.empty((r.size, x.size))
        for i in range(x.size):
            xp = x.copy()
            xp[i] += steps[i]
            jac[:, i] = (resid(xp) - r) / steps[i]
        # Gauss-Newton: r(x + dx) ~ r + J dx with J = dr/dx; minimise |r + J dx|
        dx = -np.linalg.lstsq(jac, r, rcond=None)[0]
        lam = 1.0
        while True:
            xn = x + lam * dx
            try:
                rn = resid(xn)
            except (SolverError, InputError):
                rn = None
            if rn is not None and float(rn @ rn) <= cost:
                break
            lam *= 0.5
            if lam < 1e-3:
                rn = None
                break
        if rn is None:
            break
        scale = np.array([max(abs(x[0]), 1e-2)] + ([area] if fit_area else []))
        done = bool(np.all(np.abs(lam * dx) <= 1e-4 * scale))
        x, r, cost = xn, rn, float(rn @ rn)
        if done:
            converged = True
            break
    resid(x)  # leave the model at the optimum (for the report)
    cov = sig**2 * np.linalg.inv(jac.T @ jac) if jac is not None else np.full((1, 1), np.nan)
    sol = model.last["solution"]
    sc = model.last["scales"]
    fitted, _ = sol.fields()
    rec = {
        "N2": float(x[0]), "N2_std": float(math.sqrt(cov[0, 0])),
        "N2_shallow": float(est.N2), "N2_difference": float(x[0] - est.N2),
        "method": ("least squares of the full solver's surface against the measured one over "
                   "the wetted points (Gauss-Newton, forward-difference sensitivities); std "
                   "linearised with the noise sigma_s"),
        "control": "area (fitted)" if fit_area else "flux (measured)",
        "converged": converged,
        "epsilon": sc.epsilon, "froude": sc.froude, "H_m": sc.H, "W_m": sc.W,
        "grid": {"ny": grid[0], "nsigma": grid[1], "clustering": clustering},
        "rms_residual_m": float(math.sqrt(cost / r.size)), "noise_sigma_s_m": sig,
        "not_included": ("the discretisation error of the full solves (about 1e-3 in N2 "
                         "between 32 x 8 and 48 x 12 grids at eps ~ 0.06), and the "
                         "uncertainties of the mu1 law, N1, theta, Q, d, phi, rho_p"),
        "full_solves": model.solves,
        "rheology": {k: v for k, v in model.rheology_table.items()},
        "contact_left_m": float(sol.y_left * sc.W), "contact_right_m": float(sol.y_right * sc.W),
        "surface_ratio_fit": columns.surface_ratio_fit(fitted.xi, fitted.b, fitted.s),
    }
    if fit_area:
        rec["area_m2"] = float(x[1])
        rec["area_m2_std"] = float(math.sqrt(cov[1, 1]))
        rec["flux_predicted_kg_s"] = float(sol.problem.flux(sol.x) * sc.flux)
        rec["flux_measured_kg_s"] = float(params["flux_kg_s"])
    return rec
