"""Where the asymptotic theory holds: laws of a prescribed slope x = I mu1'/mu1 at I0, one
full-against-asymptotic measurement, and the fits of the validity map (issue #10).

The map is made by ``scripts/validity_map.py`` and reported in ``docs/results.md``.

**Why x.** At fixed stress ratio the friction law fixes the local inertial number; lateral
shear at finite eps changes the stress ratio the x-momentum needs (by the divergence of the
lateral shear stress) and splits the shear stress between the y and z directions, both by a
relative amount of order eps^2. With mu1(I) = mu0 sqrt(1 + q^2), q = eps u_y/u_z (the split),
I changes by I0 q^2 / (2 x) and u_z = I sqrt(p)/sqrt(1 + q^2) by (q^2 / 2)(1/x - 1) relative:
a correction of order eps^2 (1/x - 1), large where the curve is flat (x -> 0) and absent for
mu1 proportional to I (x = 1). Hence the fitted forms eps^p x^q and eps^2 (a + b/x).

**Why eps^2.** In the scaled variables (u, v/eps, w/eps^2, p, s) every component of D and W
with one y index is odd in eps and every other one even, so (the stress being an isotropic
function of D and W) sigma_xy and sigma_yz are odd and the other components even; the x and
z momentum equations, continuity, the kinematic condition and the x and z components of the
stress-free condition are then even in eps, the y equation and the y component odd with eps
as a common factor. The scaled problem depends on eps^2 only, and every scaled quantity Q
(the surface ratio, the width, u, v/eps, w/eps^2) is Q0 + eps^2 Q2 + ...: the asymptotic
solution's error falls like eps^2 (the surface layer where q ~ 1 has thickness eps^2 and
contributes only at higher order). The discrete equations keep this parity, so a quantity of
the full solver on one grid obeys Q_h(eps) = Q_h(0) + eps^2 a_h + ..., and the ratio of
successive differences over eps, 2 eps, 4 eps tends to 4 (``tests/test_validity.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from fvsolver.io.case import load_case
from fvsolver.model.rheology import make_rheology

#: the scene every map point is a variant of (b = 4 y^2, theta = 29 deg)
BASE_CASE = Path(__file__).resolve().parents[1] / "cases" / "parabola-29deg"
#: N1 of every map point (the reference scene's)
N1 = 0.1
#: the Jop and Barker-Gray parameters kept fixed (glass beads); mu_2 or mu_inf is tuned
GLASS = {"mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}
BG_ALPHA = 1.9
#: the inertial number at which the tuned linear law mu1 = a + b I reaches C tan(theta)
LINEAR_I0 = 1.0


def slope_x(law, inertial: float) -> float:
    """x = I mu1'(I) / mu1(I), the logarithmic slope of the friction law."""
    return float(inertial * law.derivative(inertial) / law(inertial))


def toml_table(law: dict) -> str:
    """A law as a TOML inline table (for ``--set rheology.mu1=...``), full precision."""
    items = [f'law = "{law["law"]}"'] + [f"{k} = {float(v)!r}" for k, v in law.items()
                                          if k != "law"]
    return "{ " + ", ".join(items) + " }"


def _steady(mu1: dict, n2: float, theta: float) -> tuple[float, object]:
    rh = make_rheology({"mu1": mu1, "N1": N1, "N2": n2})
    return rh.steady_inertial_number(theta).I0, rh


def law_for(family: str, x: float, n2: float, theta_deg: float = 29.0) -> dict:
    """A mu1 law of ``family`` whose slope at the steady I0 of (4.13) is ``x``.

    - ``linear``: mu1 = a + b I with mu1(1) = C tan(theta): a = C tan(theta)(1 - x),
      b = C tan(theta) x (so I0 = 1); the scaled problem depends on x, C, N2 only.
    - ``jop``: glass beads' mu_s and I_0, mu_2 tuned (x < (m - mu_s)/m, m = C tan theta).
    - ``barker-gray``: glass beads with alpha = 1.9 and mu_inf tuned (x > Jop's slope).
    """
    theta = math.radians(theta_deg)
    c = 1 + (N1 - n2) / 3  # N1, N2 constant
    m = c * math.tan(theta)
    if family == "linear":
        return {"law": "linear", "a": m * (1 - x), "b": m * x / LINEAR_I0}
    if family == "jop":
        def g(mu2):
            law = {"law": "jop", "mu_s": GLASS["mu_s"], "mu_2": mu2, "I_0": GLASS["I_0"]}
            i0, rh = _steady(law, n2, theta)
            return slope_x(rh.mu1, i0) - x
        mu2 = brentq(g, m * (1 + 1e-3), 50.0, xtol=1e-14)
        return {"law": "jop", "mu_s": GLASS["mu_s"], "mu_2": mu2, "I_0": GLASS["I_0"]}
    if family == "barker-gray":
        def bg(mu_inf):
            return {"law": "barker-gray", **GLASS, "mu_inf": mu_inf, "alpha": BG_ALPHA}

        def g(mu_inf):
            i0, rh = _steady(bg(mu_inf), n2, theta)
            return slope_x(rh.mu1, i0) - x
        return bg(brentq(g, 1e-6, 20.0, xtol=1e-14))
    raise ValueError(f"unknown family {family!r}")


def overrides_for(mu1: dict, n2: float, eps: float, ny: int, nsigma: int,
                  theta_deg: float = 29.0, tol: float = 1e-10) -> list[str]:
    """The ``--set`` overrides of BASE_CASE for one map point."""
    return [f"rheology.mu1={toml_table(mu1)}", f"rheology.N1={{ law = \"constant\", "
            f"value = {N1!r} }}", f"rheology.N2={{ law = \"constant\", value = {n2!r} }}",
            f"flow.epsilon={eps!r}", f"flow.theta_deg={theta_deg!r}", f"grid.ny={ny}",
            f"grid.nsigma={nsigma}", "output.figures=false", f"solver.tolerance={tol!r}"]


@dataclass
class Measured:
    """One full solution against the asymptotic one (the sweep's comparison columns)."""

    row: dict
    solution: object


def measure(overrides: list[str], case_dir: Path | str = BASE_CASE) -> Measured:
    """Solve BASE_CASE with ``overrides`` by the full solver (laws refused by
    :mod:`fvsolver.model.wellposed` raise PhysicsError) and compare with section 4 by
    :func:`fvsolver.front.sweep.comparison` (the measures of ``scripts/eps_sweep.py``)."""
    from fvsolver.front.sweep import comparison
    from fvsolver.solvers.full import solve_full

    case = load_case(case_dir, overrides)
    case.require_admissible()
    a = case.admissibility()
    solver = case.resolved["solver"]
    t0 = time.perf_counter()
    sol = solve_full(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                     ny=case.ny, nsigma=case.nsigma, I_char=case.I_char,
                     delta=solver["regularisation"], tol=solver["tolerance"],
                     max_iter=solver["max_iterations"], clustering=case.clustering)
    wall = time.perf_counter() - t0
    asym = sol.asymptotic
    row = comparison(sol, asym)
    i0 = case.steady.I0
    row.update(epsilon=case.epsilon, theta_deg=math.degrees(case.theta), I0=i0,
               x=slope_x(case.rheology.mu1, i0), C=float(case.rheology.C(i0)),
               N2=float(case.rheology.N2(i0)), surface_ratio=asym.r, width=asym.width,
               reserve=a.ratio_min_tail - 1, iterations=sol.iterations,
               residual=sol.residual, wall_s=wall)
    return Measured(row, sol)


# ---- errors of one row ---------------------------------------------------------------------
def strength(row: dict) -> float:
    """The dominant psi/eps of the full solution in the right half, signed: positive in the
    asymptotic sense (downwelling at the centre), negative when the reversed cell is the
    stronger."""
    hi, lo = float(row["full_psi_over_eps_max_right"]), float(row["full_psi_over_eps_min_right"])
    return hi if abs(hi) >= abs(lo) else lo


def errors(row: dict) -> dict:
    """Relative errors of the asymptotic solution against the full one."""
    s_a = float(row["asymptotic_psi1_max_right"])
    return {
        "surface_ratio": abs(float(row["full_surface_ratio_fit"]) / float(row["surface_ratio"])
                             - 1),
        # the same fit over the central 60 % of the width (|xi - 1/2| <= 0.3), away from the
        # contact-line columns that dominate the all-column fit
        "surface_ratio_central": abs(float(row["full_surface_ratio_fit_central"])
                                     / float(row["surface_ratio"]) - 1),
        "width": abs(float(row["full_width"]) / float(row["width"]) - 1),
        "vortex": abs(strength(row) / s_a - 1),
        "u": float(row["full_rms_relative_difference_u"]),
        "v": float(row["full_rms_relative_difference_v"]),
        "w": float(row["full_rms_relative_difference_w"]),
    }


# ---- fits ------------------------------------------------------------------------------------
@dataclass
class PowerFit:
    """log e = log c + p log eps + q log x by least squares; standard errors from the
    residual variance, and bootstrap (resampling points) 16-84 % ranges."""

    c: float
    p: float
    q: float
    se_logc: float
    se_p: float
    se_q: float
    boot_p: tuple[float, float]
    boot_q: tuple[float, float]
    n: int
    rms_log_residual: float

    def predict(self, eps, x):
        return self.c * np.asarray(eps) ** self.p * np.asarray(x) ** self.q


def fit_power(eps, x, e, n_boot: int = 2000, seed: int = 0) -> PowerFit:
    eps, x, e = (np.asarray(v, dtype=float) for v in (eps, x, e))
    a = np.column_stack([np.ones_like(eps), np.log(eps), np.log(x)])
    y = np.log(e)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    res = y - a @ coef
    dof = max(len(y) - 3, 1)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(a.T @ a)
    se = np.sqrt(np.diag(cov))
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(n_boot):
        k = rng.integers(0, len(y), len(y))
        if np.linalg.matrix_rank(a[k]) < 3:
            continue
        boots.append(np.linalg.lstsq(a[k], y[k], rcond=None)[0])
    boots = np.array(boots)
    lo, hi = np.percentile(boots, [16, 84], axis=0)
    return PowerFit(float(np.exp(coef[0])), float(coef[1]), float(coef[2]), float(se[0]),
                    float(se[1]), float(se[2]), (float(lo[1]), float(hi[1])),
                    (float(lo[2]), float(hi[2])), len(y), float(np.sqrt(np.mean(res**2))))


@dataclass
class InverseXFit:
    """e / eps^2 = a + b / x by least squares in log space (relative residuals), with
    standard errors from the residual variance of that fit."""

    a: float
    b: float
    se_a: float
    se_b: float
    n: int
    rms_log_residual: float

    def predict(self, eps, x):
        return np.asarray(eps) ** 2 * (self.a + self.b / np.asarray(x))


def fit_inverse_x(eps, x, e) -> InverseXFit:
    from scipy.optimize import least_squares

    eps, x, e = (np.asarray(v, dtype=float) for v in (eps, x, e))
    k = e / eps**2

    def res(c):
        return np.log(np.maximum(c[0] + c[1] / x, 1e-300)) - np.log(k)

    c0 = np.linalg.lstsq(np.column_stack([np.ones_like(x), 1 / x]), k, rcond=None)[0]
    c0 = np.maximum(c0, 1e-6)
    sol = least_squares(res, c0, bounds=([-np.inf, 0.0], [np.inf, np.inf]))
    r = sol.fun
    dof = max(len(r) - 2, 1)
    s2 = float(r @ r) / dof
    j = sol.jac
    cov = s2 * np.linalg.pinv(j.T @ j)
    se = np.sqrt(np.diag(cov))
    return InverseXFit(float(sol.x[0]), float(sol.x[1]), float(se[0]), float(se[1]),
                       len(r), float(np.sqrt(np.mean(r**2))))


def crossing(eps, values, level: float, log_values: bool = True) -> float | None:
    """The first eps (log-linear interpolation between bracketing points, in increasing eps)
    where ``values`` crosses ``level``; None if it never does."""
    eps = np.asarray(eps, dtype=float)
    v = np.asarray(values, dtype=float)
    order = np.argsort(eps)
    eps, v = eps[order], v[order]
    f = (np.log(np.maximum(v, 1e-300)) - math.log(level)) if log_values else v - level
    for k in range(len(eps) - 1):
        if f[k] == 0:
            return float(eps[k])
        if f[k] * f[k + 1] < 0:
            t = f[k] / (f[k] - f[k + 1])
            return float(math.exp(math.log(eps[k]) + t * (math.log(eps[k + 1])
                                                          - math.log(eps[k]))))
    return None


def law_text(mu1: dict) -> str:
    """A short description of a tuned mu1 law for tables."""
    q = {k: v for k, v in mu1.items() if k != "law"}
    return f"{mu1['law']}(" + ", ".join(f"{k}={v:.4g}" for k, v in q.items()) + ")"

