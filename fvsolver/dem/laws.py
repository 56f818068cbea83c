"""Laws from grains: mu1(I), N1(I), N2(I) fitted to the coarse-grained cells of dem.nc, in
the package's law forms, with uncertainties, written as a ``[rheology]`` table.

Each form allowed for a coefficient (fvsolver.model.rheology.ALLOWED_LAWS, Barker-Gray left
out) is fitted by least squares with equal weights: weights 1 / se^2 from a handful of
windows are themselves noisy, and on synthetic dumps they made the estimates 1.6 times
noisier and their errors hard to state (docs/dem.md); the standard errors se enter chi^2,
the goodness of fit. Neighbouring cells share grains through the kernel, so their
errors correlate: the N cells carry the information of N_eff = N^2 / sum_ij rho_ij
independent ones (:func:`fvsolver.dem.kernel.effective_cells`), so AIC = chi^2 / kappa +
2 k with kappa = N / N_eff. The parameters' standard errors are the jackknife's over the
time windows: the form fitted again to the fields of every window but one, var = (n - 1)/n
sum (p_j - p_mean)^2, which holds whatever the cells' correlation is, as long as the windows
are independent (docs/dem.md: verified against the scatter of disjoint groups of frames).
With fewer than three windows, the fit's covariance (scaled by the reduced chi^2 where that
exceeds 1) times kappa stands in. A form with a parameter whose standard error
exceeds its value is dropped (the cells do not determine it), and the form with the lowest
AIC among those left that build a valid law is written. The cells used: those whose kernel
lies wholly inside the flow, with p > 0 (the shallow edges are left out).
"""

from __future__ import annotations

import itertools
import math
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from fvsolver.dem.kernel import effective_cells
from fvsolver.errors import InputError
from fvsolver.io.atomic import atomic_path
from fvsolver.io.toml_writer import toml_value
from fvsolver.model.rheology import law_parameters, make_law, make_rheology
from fvsolver.model.wellposed import admissible

FORMS = {"mu1": ("constant", "linear", "jop", "saturating"),
         "N1": ("constant", "linear", "saturating"),
         "N2": ("constant", "linear", "saturating")}


def _model(name):
    return {
        "constant": lambda i, v: np.full_like(i, v),
        "linear": lambda i, a, b: a + b * i,
        "jop": lambda i, ms, m2, i0: ms + (m2 - ms) * i / (i0 + i),
        "saturating": lambda i, a, b, s: a + b * i / (1 + i / s),
    }[name]


def _start(name, i, y):
    if name == "constant":
        return [float(np.mean(y))]
    a, b = np.polyfit(i, y, 1)[::-1] if np.ptp(i) > 0 else (float(np.mean(y)), 0.0)
    if name == "linear":
        return [a, b]
    if name == "jop":
        return [max(float(np.min(y)) * 0.9, 1e-3), float(np.max(y)) * 1.5 + 1e-3,
                max(float(np.median(i)), 1e-3)]
    return [a, b, max(float(np.max(i)), 1e-3)]


def fit_one(coefficient: str, i, y, se=None, kappa: float = 1.0,
            replicates=None) -> list[dict]:
    """Every form's fit: dicts with law, params, errors, chi2, aic (sorted by aic);
    ``kappa`` = N / N_eff, the correlation of the cells' errors; ``replicates``: (I, y)
    pairs of the leave-one-window-out fields, whose fits give the errors (jackknife)."""
    fits = []
    sigma = se if se is not None and np.all(se > 0) else None  # for chi^2 only
    for name in FORMS[coefficient]:
        k = len(law_parameters(name))
        if i.size <= k:
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OptimizeWarning)
                p, cov = curve_fit(_model(name), i, y, p0=_start(name, i, y), maxfev=20000)
            params = dict(zip(law_parameters(name), map(float, p), strict=True))
            make_law({"law": name, **params}, coefficient)
        except (RuntimeError, ValueError, InputError):
            continue
        resid = (y - _model(name)(i, *p)) / (sigma if sigma is not None else 1.0)
        chi2 = float(np.sum(resid**2))
        cov = cov * kappa  # (curve_fit scaled it by the residual variance)
        err = np.sqrt(np.clip(np.diag(cov), 0, None)) if np.all(np.isfinite(cov)) else \
            np.full(k, math.inf)
        method = "covariance x kappa"
        if replicates:
            jack = _jackknife(name, p, replicates)
            if jack is not None:
                err, method = jack, f"jackknife over {len(replicates)} windows"
        if name != "constant" and not all(np.abs(err) < np.abs(p)):
            continue  # a parameter the cells do not determine: a simpler form says as much
        fits.append({"law": name, "params": params,
                     "errors": dict(zip(law_parameters(name), map(float, err), strict=True)),
                     "chi2": chi2, "aic": chi2 / kappa + 2 * k, "n": int(i.size),
                     "kappa": kappa, "error_method": method})
    if not fits:
        raise InputError(f"no law fits the DEM's {coefficient}(I) ({i.size} cells)",
                         key="--coarse-grain")
    return sorted(fits, key=lambda f: f["aic"])


def _jackknife(name: str, p, replicates):
    """Jackknife standard errors of the parameters, or None if a replicate fit fails."""
    values = []
    for ij, yj in replicates:
        ok = np.isfinite(ij) & np.isfinite(yj)  # a cell whose p <= 0 without one window
        if ok.sum() <= len(p):
            return None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OptimizeWarning)
                pj, _ = curve_fit(_model(name), ij[ok], yj[ok], p0=p, maxfev=20000)
        except (RuntimeError, ValueError):
            return None
        values.append(pj)
    values = np.asarray(values)
    n = values.shape[0]
    return np.sqrt((n - 1) / n * np.sum((values - values.mean(axis=0)) ** 2, axis=0))


def fit_laws(fields: dict, cells: np.ndarray, positions=None, width: float | None = None,
             replicates=None) -> dict[str, list[dict]]:
    """The fits of mu1, N1, N2 against I over ``cells`` (boolean (sigma, xi) array);
    ``positions`` (y, z arrays of the cells, m) and the kernel ``width`` give the cells'
    correlation (without them the cells count as independent); ``replicates``: the
    leave-one-window-out fields (coarse_grain's), for jackknife errors."""
    i = fields["inertial_number"][cells]
    if i.size < 2:
        raise InputError(f"{i.size} usable cells: too few to fit laws (a deeper flow, or a "
                         "narrower kernel)", key="--coarse-grain")
    kappa = 1.0
    if positions is not None and width is not None:
        kappa = i.size / effective_cells(positions[0][cells], positions[1][cells], width)
    out = {}
    for name in ("mu1", "N1", "N2"):
        se = fields.get(name + "_se")
        reps = None if not replicates else [(r["inertial_number"][cells], r[name][cells])
                                             for r in replicates]
        out[name] = fit_one(name, i, fields[name][cells],
                            None if se is None else se[cells], kappa, reps)
    return out


def _table(row: dict) -> dict:
    return {"law": row["law"], **row["params"]}


def choose(fits: dict, theta: float | None) -> dict:
    """The set of forms to write: the lowest total AIC among the combinations of each
    coefficient's forms that the full solver accepts (:func:`fvsolver.model.wellposed.
    admissible`: mu1/C reaches tan(theta) and stays above it up to the cap and beyond),
    with the unconstrained best and the price (total AIC and chi^2) of the constraint.
    ``theta`` None: no constraint. ``{"rows": {name: row}, "admissible": bool | None,
    "best": {name: row}, "delta_aic": float, "delta_chi2": float, "I0": float | None}``."""
    names = ("mu1", "N1", "N2")
    combos = sorted(itertools.product(*(fits[n] for n in names)),
                    key=lambda c: sum(r["aic"] for r in c))
    best = dict(zip(names, combos[0], strict=True))
    out = {"rows": best, "best": best, "admissible": None, "delta_aic": 0.0,
           "delta_chi2": 0.0, "I0": None}
    if theta is None:
        return out
    for combo in combos:
        rh = make_rheology({n: _table(r) for n, r in zip(names, combo, strict=True)})
        if admissible(rh, theta):
            rows = dict(zip(names, combo, strict=True))
            out.update(rows=rows, admissible=True,
                       delta_aic=sum(r["aic"] for r in combo) - sum(r["aic"] for r in combos[0]),
                       delta_chi2=sum(r["chi2"] for r in combo)
                       - sum(r["chi2"] for r in combos[0]),
                       I0=rh.steady_inertial_number(theta).I0)
            return out
    out["admissible"] = False
    return out


def write_rheology(path: Path, fits: dict, source: str, steady: bool = True,
                   theta: float | None = None, i_range: tuple[float, float] | None = None
                   ) -> tuple[Path, dict]:
    """The chosen fit of each coefficient (:func:`choose`) as a ``[rheology]`` table (TOML),
    every fit, the uncertainties and the admissibility in comments; returns the path and
    the choice."""
    choice = choose(fits, theta)
    lines = [f"# laws fitted to the coarse-grained DEM of {source} (fvsolver dem)",
             "# paste into a case.toml; one standard error of each parameter in the comments"]
    if not steady:
        lines.append("# NOT STEADY: the steadiness gate found a drift (fitted with "
                     "--unsteady-ok); do not use these as a flow's laws")
    if i_range is not None:
        lines.append(f"# fitted on I in [{i_range[0]:.3g}, {i_range[1]:.3g}]: the full solver "
                     "uses each law from I -> 0 to the free surface's I -> infinity, so "
                     "everything outside that range is extrapolation")
    if choice["admissible"] is True:
        best = ", ".join(f"{n} {r['law']}" for n, r in choice["best"].items())
        lines.append(f"# admissible for method = \"full\" at theta = {math.degrees(theta):.4g} "
                     f"deg (mu1/C >= tan(theta) from I0 = {choice['I0']:.4g} up): "
                     + ("the forms of lowest AIC" if choice["delta_aic"] == 0 else
                        f"the lowest AIC among admissible sets, {choice['delta_aic']:+.3g} "
                        f"AIC and {choice['delta_chi2']:+.3g} chi^2 against the unconstrained "
                        f"best ({best}), which the full solver refuses"))
    elif choice["admissible"] is False:
        lines.append("# NOT ADMISSIBLE for method = \"full\": no combination of the fitted "
                     "forms keeps mu1/C >= tan(theta) over every I (fvsolver check says "
                     "why); the asymptotic solution can still use them")
    lines.append("[rheology]")
    for name, rows in fits.items():
        chosen = choice["rows"][name]
        errs = ", ".join(f"{k} +- {v:.3g}" for k, v in chosen["errors"].items())
        lines.append(f"# {name}: {chosen['law']} over {chosen['n']} cells, "
                     f"{chosen['n'] / chosen['kappa']:.3g} independent ({errs}, "
                     f"{chosen['error_method']}; chi2 = {chosen['chi2']:.4g}, AIC = "
                     f"{chosen['aic']:.4g})")
        for other in rows:
            if other is chosen:
                continue
            lines.append(f"#   also {other['law']}: " + ", ".join(
                f"{k} = {v:.4g}" for k, v in other["params"].items())
                + f" (AIC = {other['aic']:.4g})")
        lines.append(f"{name} = {toml_value(_table(chosen))}")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path, choice
