"""Uncertainties of the shallow inference: the delta method from the fit covariances
(:func:`linearised_std`) and a parametric residual bootstrap repeating the whole inference
(:func:`bootstrap_std`)."""

from __future__ import annotations

import math

import numpy as np

from fvsolver.errors import InputError
from fvsolver.inference.algebra import dn2_dr
from fvsolver.inference.estimate import Estimate, estimate, smooth_base


def linearised_std(est: Estimate, params: dict, n1: float | None) -> dict[str, float]:
    """+/- 1 sigma by the delta method from the fit covariances and the noise of b."""
    dn2, dc = dn2_dr(est.r, n1)
    var_r = float(est.cov_reg[0, 0])
    out = {"surface_ratio": math.sqrt(var_r), "r_regression": math.sqrt(var_r),
           "c_regression": math.sqrt(float(est.cov_reg[1, 1])),
           "N2": abs(dn2) * math.sqrt(var_r), "C": abs(dc) * math.sqrt(var_r)}
    out["mu1"] = out["C"] * math.tan(math.radians(params["theta_deg"]))
    g = np.array([0.5 * dc / est.C - est.dS_dr / est.s_integral, -est.dS_dc / est.s_integral])
    var_ln_i = float(g @ est.cov_reg @ g) + est.var_S_base / est.s_integral**2
    out["inertial_number"] = est.I * math.sqrt(max(var_ln_i, 0.0))
    gs = np.array([est.dS_dr, est.dS_dc])
    out["S_integral"] = math.sqrt(max(float(gs @ est.cov_reg @ gs) + est.var_S_base, 0.0))
    std_p = np.sqrt(np.clip(np.diag(est.cov_par), 0.0, None))
    for key, v in zip(("S", "B", "y0", "s0", "b0"), std_p):
        out[key] = float(v)
    S, B = est.par[0], est.par[1]
    grad = np.array([1 / B, -S / B**2])
    var_rp = float(grad @ est.cov_par[:2, :2] @ grad)
    out["r_parabola"] = math.sqrt(max(var_rp, 0.0))
    rp = est.r_par
    out["N2_parabola"] = abs(dn2_dr(rp, n1)[0]) * out["r_parabola"] if rp < 1 else float("nan")
    return out


def bootstrap_std(y, s, b, est: Estimate, params: dict, n1: float | None, samples: int,
                  seed: int, name: str = "profile") -> tuple[dict[str, float], int]:
    """+/- 1 sigma by a parametric (residual) bootstrap that repeats the whole inference.

    The model is b_model = b smoothed (Savitzky-Golay, cubic, ~31 points) and
    s_model = b_model + max(c - (1 - r) b_model, 0) ((4.33) with dry edges s = b); each
    sample adds Gaussian noise of the estimated sigma_s and sigma_b and is re-inferred from
    scratch (noise, wetted region, both fits, S, N2, C, I). Returns the sample standard
    deviations and the number of samples that failed (e.g. too few wetted points).
    """
    rng = np.random.default_rng(seed)
    b_model = smooth_base(b)
    s_model = b_model + np.clip(est.c_reg - (1 - est.r_reg) * b_model, 0.0, None)
    draws: dict[str, list[float]] = {}
    failed = 0
    for _ in range(samples):
        s_star = s_model + est.sigma_s * rng.standard_normal(y.size)
        b_star = b_model + est.sigma_b * rng.standard_normal(y.size)
        try:
            e = estimate(y, s_star, b_star, params, n1, name=name)
        except (InputError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            failed += 1
            continue
        for k, v in e.scalars().items():
            draws.setdefault(k, []).append(v)
    out = {}
    for k, v in draws.items():
        a = np.asarray(v)
        a = a[np.isfinite(a)]
        out[k] = float(np.std(a, ddof=1)) if a.size > 1 else float("nan")
    return out, failed
