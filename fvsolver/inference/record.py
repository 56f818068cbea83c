"""One profile's inference as its JSON record (:func:`infer_profile`): the point estimates,
their uncertainties, the checks' warnings, the inputs and where they came from."""

from __future__ import annotations

import math

from fvsolver.inference.checks import check_estimate, check_profile
from fvsolver.inference.estimate import Estimate, estimate
from fvsolver.inference.profiles import Profile
from fvsolver.inference.uncertainty import bootstrap_std, linearised_std
from fvsolver.version import __version__

C_PAPER = "C = 1 (paper)"
HEADLINE_TEXT = ("linear regression of s on b over the wetted region (shape-free, eq. 4.33: "
                 "s = r b + c)")


def infer_profile(profile: Profile, n1: float | None = None, bootstrap: int = 200,
                  seed: int = 0) -> tuple[dict, Estimate]:
    """Point estimates and uncertainties of one profile, as the JSON record."""
    p = profile.params
    warnings = check_profile(profile)
    est = estimate(profile.y, profile.s, profile.b, p, n1, name=profile.path)
    warnings += check_estimate(profile, est)
    if bootstrap > 0:
        std, failed = bootstrap_std(profile.y, profile.s, profile.b, est, p, n1, bootstrap,
                                    seed, name=profile.path)
        method = {"method": "parametric residual bootstrap",
                  "description": "Gaussian noise of the estimated sigma_s, sigma_b added to the "
                                 "fitted model (4.33) and the smoothed base; the whole inference "
                                 "repeated on each sample; std = sample standard deviation",
                  "samples": bootstrap, "failed_samples": failed, "seed": seed}
        if failed > 0.1 * bootstrap:
            method["warning"] = f"{failed} of {bootstrap} samples failed"
    else:
        std = linearised_std(est, p, n1)
        method = {"method": "linearised (delta method)",
                  "description": "fit covariances (scaled by the reduced chi-square) "
                                 "propagated to N2, C, mu1 and I; includes the noise of b in S",
                  "samples": 0}
    method["not_included"] = ("uncertainties of theta, Q, d, phi, rho_p, g and N1 (taken as "
                              "exact), and model error (finite epsilon, contact-line region)")
    sc = est.scalars()

    def sd(k):
        v = std.get(k, float("nan"))
        return None if not math.isfinite(v) else v

    S, B, y0, s0, b0 = (float(v) for v in est.par)
    rec = {
        "file": profile.path,
        "fvsolver_version": __version__,
        "inertial_number": est.I, "inertial_number_std": sd("inertial_number"),
        "mu1": est.mu1, "mu1_std": sd("mu1"),
        "N2": est.N2, "N2_std": sd("N2"),
        "surface_ratio": est.r, "surface_ratio_std": sd("surface_ratio"),
        "surface_ratio_method": HEADLINE_TEXT,
        "C": est.C, "C_std": sd("C"),
        "C_choice": C_PAPER if n1 is None else f"self-consistent with N1 = {n1:g}",
        "N1": n1,
        "regression": {"r": est.r_reg, "r_std": sd("r_regression"),
                       "intercept_m": est.c_reg, "intercept_std_m": sd("c_regression"),
                       "rms_residual_m": est.rms_reg},
        "parabola_fit": {
            "model": "s = S/2 (y-y0)^2 + s0, b = B/2 (y-y0)^2 + b0 (6.3)-(6.4), shared y0, "
                     "weighted by 1/sigma_s, 1/sigma_b",
            "S_per_m": S, "S_std_per_m": sd("S"), "B_per_m": B, "B_std_per_m": sd("B"),
            "y0_m": y0, "y0_std_m": sd("y0"), "s0_m": s0, "s0_std_m": sd("s0"),
            "b0_m": b0, "b0_std_m": sd("b0"),
            "r": sc["r_parabola"], "r_std": sd("r_parabola"),
            "N2": sc["N2_parabola"], "N2_std": sd("N2_parabola"),
            "rms_residual_s_m": est.rms_par[0], "rms_residual_b_m": est.rms_par[1]},
        "S_integral_m7_2": est.s_integral, "S_integral_std_m7_2": sd("S_integral"),
        "n_points": int(profile.y.size),
        "n_points_used": est.n_wetted,
        "wetted_region": {
            "rule": "predicted depth c - (1 - r) b > threshold = max(3 sigma_h, 1e-3 max depth), "
                    "sigma_h = sqrt(sigma_s^2 + sigma_b^2)",
            "threshold_m": est.threshold, "y_first_m": float(profile.y[est.i0]),
            "y_last_m": float(profile.y[est.i1 - 1]), "contact_left_m": est.y_left,
            "contact_right_m": est.y_right, "width_m": est.y_right - est.y_left,
            "max_depth_m": est.max_depth},
        "noise": {"sigma_s_m": est.sigma_s, "sigma_b_m": est.sigma_b,
                  "method": "1.4826 MAD of each point minus the linear interpolation of its "
                            "neighbours (scaled to unit variance)"},
        "uncertainty": method,
        "inputs": dict(p),
        "input_sources": dict(profile.sources),
        "metadata": dict(profile.metadata),
    }
    if profile.reversed:
        rec["note"] = "y was decreasing in the file; reversed"
    rec["warnings"] = warnings
    return rec, est
