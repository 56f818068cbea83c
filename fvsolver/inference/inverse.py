"""``fvsolver infer``: I, mu1 and N2 from measured surface and base profiles (paper section 6).

Input: one CSV per run with columns ``y,s,b`` (surface s(y) of the steady flow and base b(y)
of the empty channel, same y), in metres or millimetres. The leading-order theory of
section 4 gives, over the wetted region,

- the surface relation (4.33): ``s_y = r b_y``, ``r = 5 N2 / (5 N2 + 4 C)``, so
  ``s = r b + c``; its inverse is ``N2 = 4 C r / (5 (1 - r))`` (the printed (6.5) has the
  opposite sign and drops C);
- ``C = 1 + (N1 - N2)/3`` (4.8): ``C = 1`` as in the paper, or, with ``--N1``, solved together
  with N2: ``k = 4 r / (5 (1 - r))``, ``N2 = k (1 + N1/3) / (1 + k/3)``;
- the friction balance (4.13): ``mu1 = C tan(theta)``;
- the flux of Bagnold profiles with ``p = rho g cos(theta) (s - z) / C`` (4.15)-(4.16), which
  generalises (6.1)-(6.2) to ``C != 1``:
  ``I = (5/2) sqrt(C) d Q / (phi rho_p sqrt(phi g cos theta) S)``, ``S = int (s - b)^(5/2) dy``.

How each step is estimated (noise, wetted region, the two estimates of r, the integral S and
the uncertainties) is written out in :func:`estimate` and in ``docs/numerics.md``.

The forward model used for synthetic data and tests, :func:`forward_profile`, is the
asymptotic solution of a dimensional parabolic-channel case built from the package's own
rheology, scales and asymptotics.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import trapezoid
from scipy.optimize import least_squares

from fvsolver import __version__
from fvsolver.errors import EXIT_INPUT, EXIT_SOLVER, InputError, SolverError
from fvsolver.inference.checks import check_estimate, check_profile
from fvsolver.inference.output import figure_profile, figure_summary, write_json, write_table
from fvsolver.inference.profiles import (
    FILE_KEYS,
    MIN_WETTED,
    UNITS,
    Profile,
    collect_files,
    read_profile,
)
from fvsolver.io.atomic import atomic_write

# ---- estimation settings ------------------------------------------------------------------
#: Wetted threshold, in noise standard deviations of s - b (see :func:`estimate`).
WET_SIGMAS = 3.0
#: A surface below the base by more than this many noise sigmas is an input error.
BELOW_SIGMAS = 5.0
#: Relative floors (fractions of the maximum depth) for noise-free data.
WET_FLOOR = 1e-3
FIRST_PASS_FRACTION = 0.1

C_PAPER = "C = 1 (paper)"
HEADLINE = "regression"  # which estimate of r is the headline surface_ratio
HEADLINE_TEXT = ("linear regression of s on b over the wetted region (shape-free, eq. 4.33: "
                 "s = r b + c)")


# ---- algebra ------------------------------------------------------------------------------
def surface_ratio(n2, c):
    """Forward (4.33): r = 5 N2 / (5 N2 + 4 C)."""
    return 5 * n2 / (5 * n2 + 4 * c)


def n2_from_ratio(r: float, n1: float | None = None) -> tuple[float, float]:
    """Inverse of (4.33): ``(N2, C)``.

    ``n1 = None``: C = 1 (paper), N2 = 4 r / (5 (1 - r)). Otherwise C = 1 + (N1 - N2)/3 solved
    with N2: k = 4 r / (5 (1 - r)), N2 = k (1 + N1/3) / (1 + k/3). Needs r < 1.
    """
    if not r < 1:
        raise ValueError(f"r = {r}: the surface relation needs r < 1")
    k = 4 * r / (5 * (1 - r))
    if n1 is None:
        return k, 1.0
    n2 = k * (1 + n1 / 3) / (1 + k / 3)
    return n2, 1 + (n1 - n2) / 3


def dn2_dr(r: float, n1: float | None = None) -> tuple[float, float]:
    """Derivatives (dN2/dr, dC/dr) of :func:`n2_from_ratio`."""
    k = 4 * r / (5 * (1 - r))
    dk = 4 / (5 * (1 - r) ** 2)
    if n1 is None:
        return dk, 0.0
    d = (1 + n1 / 3) / (1 + k / 3) ** 2 * dk
    return d, -d / 3


def inertial_number(s_integral: float, c: float, p: dict) -> float:
    """(6.1) generalised to C != 1: I = (5/2) sqrt(C) d Q / (phi rho_p sqrt(phi g cos th) S)."""
    theta = math.radians(p["theta_deg"])
    phi = p["volume_fraction"]
    return (2.5 * math.sqrt(c) * p["grain_diameter_m"] * p["flux_kg_s"]
            / (phi * p["particle_density_kg_m3"]
               * math.sqrt(phi * p["gravity_m_s2"] * math.cos(theta)) * s_integral))


# ---- estimation ---------------------------------------------------------------------------
def noise_sigma(y: np.ndarray, x: np.ndarray) -> float:
    """Robust, shape-free noise estimate of a profile sampled finely.

    Each point minus the linear interpolation of its two neighbours, scaled to unit variance
    for white noise (divided by sqrt(1 + w1^2 + w2^2)); the standard deviation is 1.4826 times
    the median absolute deviation of these. A smooth profile contributes only its curvature
    times the spacing squared, removed with the median.
    """
    h1, h2 = y[1:-1] - y[:-2], y[2:] - y[1:-1]
    w1, w2 = h2 / (h1 + h2), h1 / (h1 + h2)
    e = (x[1:-1] - (w1 * x[:-2] + w2 * x[2:])) / np.sqrt(1 + w1**2 + w2**2)
    return float(1.4826 * np.median(np.abs(e - np.median(e))))


def _run_around(mask: np.ndarray, k: int) -> tuple[int, int]:
    """The contiguous run of True in ``mask`` containing index ``k``: [i0, i1)."""
    if not mask[k]:
        return k, k
    i0 = k
    while i0 > 0 and mask[i0 - 1]:
        i0 -= 1
    i1 = k + 1
    while i1 < mask.size and mask[i1]:
        i1 += 1
    return i0, i1


def _check_base_spread(bw: np.ndarray, sig_b: float, tiny: float, name: str) -> None:
    b_spread = float(np.ptp(bw))
    if not b_spread > 10 * sig_b + tiny:
        raise InputError(
            f"the base varies by only {b_spread:.3g} m over the wetted region (noise "
            f"{sig_b:.3g} m), so r = s_y / b_y cannot be measured; allowed: a curved channel "
            "whose base rises across the flow by much more than its noise",
            file=name, key="column b")


def _ols(x: np.ndarray, v: np.ndarray) -> tuple[float, float, np.ndarray, float]:
    """v = slope x + intercept: (slope, intercept, covariance [[ss, si], [si, ii]], rms)."""
    n = x.size
    xm, vm = x.mean(), v.mean()
    dx = x - xm
    sxx = float(dx @ dx)
    slope = float(dx @ (v - vm)) / sxx
    icpt = float(vm - slope * xm)
    res = v - icpt - slope * x
    s2 = float(res @ res) / (n - 2)
    cov = s2 * np.array([[1 / sxx, -xm / sxx], [-xm / sxx, 1 / n + xm**2 / sxx]])
    return slope, icpt, cov, math.sqrt(s2)


def _parabola_fit(y, s, b, sig_s, sig_b):
    """(6.3)-(6.4) with a shared y0: s = S/2 (y-y0)^2 + s0, b = B/2 (y-y0)^2 + b0.

    Weighted nonlinear least squares (scipy.optimize.least_squares, analytic Jacobian);
    returns the parameters [S, B, y0, s0, b0], their covariance (scaled by the reduced
    chi-square) and the rms residuals of s and b.
    """
    a2, a1, a0 = np.polyfit(y, b, 2)
    y0 = -a1 / (2 * a2)
    q = 0.5 * (y - y0) ** 2
    sa, sb_ = np.polyfit(q, s, 1)
    p0 = np.array([2 * sa, 2 * a2, y0, sb_, a0 - a2 * y0**2])

    def fun(p):
        d = y - p[2]
        return np.concatenate([(0.5 * p[0] * d**2 + p[3] - s) / sig_s,
                               (0.5 * p[1] * d**2 + p[4] - b) / sig_b])

    def jac(p):
        d = y - p[2]
        n = y.size
        j = np.zeros((2 * n, 5))
        j[:n, 0] = 0.5 * d**2 / sig_s
        j[:n, 2] = -p[0] * d / sig_s
        j[:n, 3] = 1 / sig_s
        j[n:, 1] = 0.5 * d**2 / sig_b
        j[n:, 2] = -p[1] * d / sig_b
        j[n:, 4] = 1 / sig_b
        return j

    res = least_squares(fun, p0, jac=jac, method="lm", x_scale="jac", xtol=1e-14,
                        ftol=1e-14, gtol=1e-14)
    jj = res.jac
    dof = max(jj.shape[0] - 5, 1)
    chi2 = float(res.fun @ res.fun) / dof
    cov = np.linalg.pinv(jj.T @ jj) * chi2
    p = res.x
    d = y - p[2]
    rms_s = float(np.sqrt(np.mean((0.5 * p[0] * d**2 + p[3] - s) ** 2)))
    rms_b = float(np.sqrt(np.mean((0.5 * p[1] * d**2 + p[4] - b) ** 2)))
    return p, cov, rms_s, rms_b


@dataclass
class Estimate:
    """The point estimates of one profile (no uncertainties), see :func:`estimate`."""

    sigma_s: float
    sigma_b: float
    threshold: float
    i0: int
    i1: int
    r_reg: float
    c_reg: float
    cov_reg: np.ndarray
    rms_reg: float
    par: np.ndarray
    cov_par: np.ndarray
    rms_par: tuple[float, float]
    s_integral: float
    dS_dr: float
    dS_dc: float
    var_S_base: float
    r: float
    N2: float
    C: float
    I: float
    mu1: float
    N2_parabola: float
    max_depth: float
    y_left: float
    y_right: float

    @property
    def n_wetted(self) -> int:
        return self.i1 - self.i0

    @property
    def r_par(self) -> float:
        return float(self.par[0] / self.par[1])

    def scalars(self) -> dict[str, float]:
        """The quantities whose spread the bootstrap measures."""
        S, B, y0, s0, b0 = (float(v) for v in self.par)
        return {"inertial_number": self.I, "mu1": self.mu1, "N2": self.N2, "C": self.C,
                "surface_ratio": self.r, "r_regression": self.r_reg, "c_regression": self.c_reg,
                "r_parabola": self.r_par, "N2_parabola": self.N2_parabola, "S": S, "B": B,
                "y0": y0, "s0": s0, "b0": b0, "S_integral": self.s_integral}


def estimate(y, s, b, params: dict, n1: float | None = None,
             name: str = "profile") -> Estimate:
    """All point estimates of one profile (arrays in metres, y increasing).

    1. Noise: sigma_s, sigma_b by :func:`noise_sigma`; sigma_h = sqrt(sigma_s^2 + sigma_b^2)
       is the noise of the measured depth s - b.
    2. Checks: s - b < -(5 sigma_h + 1e-9 max|b|) anywhere is an input error (the surface
       below the base by far more than the noise); small negative depths are noise.
    3. First pass: the contiguous run around the maximum of the measured depth smoothed over
       7 points where both it and the measured depth exceed max(3 sigma_h, 0.1 max depth);
       regression of s on b there.
    4. Wetted region: the contiguous run around the deepest point where the depth predicted
       by the previous regression, c - (1 - r) b, exceeds the threshold t = max(3 sigma_h,
       1e-3 max depth); regression again, repeated until the region no longer changes (at
       most 4 times). Selecting on the predicted depth (which depends on the data only
       through two global numbers and on the low-noise b) rather than on each point's own
       measured s - b avoids keeping points because their noise is positive, which would
       bias the fits. Fewer than 10 points is an input error.
    5. r by linear regression of s on b over the wetted region (headline, shape-free), and by
       the parabola fits (6.3)-(6.4) with a shared y0 (r = S/B, the paper's way).
    6. S = int max(c - (1 - r) b, 0)^(5/2) dy over the whole profile (trapezoid rule), with
       the headline r and c: the depth of (4.33)-(4.35), which goes to zero at the contact
       lines (so nothing is lost below the threshold) and is not biased by the noise of s.
       The profile must be dry at both ends.
    7. N2 and C by :func:`n2_from_ratio`, mu1 = C tan(theta), I by :func:`inertial_number`.
    """
    y, s, b = (np.asarray(a, dtype=float) for a in (y, s, b))
    n = y.size
    sig_s, sig_b = noise_sigma(y, s), noise_sigma(y, b)
    sig_h = math.hypot(sig_s, sig_b)
    h = s - b
    tiny = 1e-9 * max(float(np.max(np.abs(b))), float(np.max(np.abs(s))), 1e-300)
    below = BELOW_SIGMAS * sig_h + tiny
    if np.min(h) < -below:
        k = int(np.argmin(h))
        raise InputError(
            f"the surface lies below the base: s - b = {h[k]:.4g} m at y = {y[k]:.6g} m "
            f"(s = {s[k]:.6g} m, b = {b[k]:.6g} m), far more than the measurement noise "
            f"(sigma of s - b = {sig_h:.3g} m); allowed: s - b >= -{BELOW_SIGMAS:g} sigma "
            f"= {-below:.3g} m (are the columns s and b swapped, or the two profiles offset?)",
            file=name, key="column s")
    width = min(7, n)
    h_smooth = np.convolve(h, np.ones(width) / width, mode="same")
    k_max = int(np.argmax(h_smooth))
    depth_max = float(h_smooth[k_max])
    if not depth_max > WET_SIGMAS * sig_h:
        raise InputError(
            f"no wetted region: the surface is nowhere above the base by more than the noise "
            f"(max of s - b, smoothed over {width} points, is {depth_max:.3g} m; 3 sigma = "
            f"{WET_SIGMAS * sig_h:.3g} m); allowed: a profile across a flowing layer",
            file=name, key="column s")
    t1 = max(WET_SIGMAS * sig_h, FIRST_PASS_FRACTION * depth_max)
    i0, i1 = _run_around((h_smooth > t1) & (h > t1), k_max)
    if i1 - i0 < 3:
        raise _too_few(name, i1 - i0, t1)
    region = (i0, i1)
    _check_base_spread(b[i0:i1], sig_b, tiny, name)
    for _ in range(4):  # re-select on the predicted depth until the region is stable
        r1, c1, _, _ = _ols(b[i0:i1], s[i0:i1])
        h_model = c1 - (1 - r1) * b
        k_max = int(np.argmax(h_model))
        threshold = max(WET_SIGMAS * sig_h, WET_FLOOR * float(h_model[k_max]))
        i0, i1 = _run_around(h_model > threshold, k_max)
        if i1 - i0 < 3 or (i0, i1) == region:
            break
        region = (i0, i1)
    if i1 - i0 < MIN_WETTED:
        raise _too_few(name, i1 - i0, threshold)
    yw, sw, bw = y[i0:i1], s[i0:i1], b[i0:i1]
    _check_base_spread(bw, sig_b, tiny, name)
    r_reg, c_reg, cov_reg, rms_reg = _ols(bw, sw)
    if not r_reg < 1:
        raise InputError(
            f"the surface rises towards the edges at least as fast as the base (r = s_y/b_y "
            f"= {r_reg:.4g} from a regression of s on b over {i1 - i0} wetted points); "
            "allowed: r < 1, a flow whose depth decreases to zero at its edges",
            file=name, key="column s")
    floor = tiny + 1e-30  # noise-free data: equal weights
    par, cov_par, rms_s, rms_b = _parabola_fit(yw, sw, bw, max(sig_s, floor), max(sig_b, floor))
    depth = np.clip(c_reg - (1 - r_reg) * b, 0.0, None)
    if depth[0] > 0 or depth[-1] > 0:
        end = "first" if depth[0] > 0 else "last"
        yy = y[0] if depth[0] > 0 else y[-1]
        raise InputError(
            f"the flow reaches the {end} point of the profile (y = {yy:.6g} m, fitted depth "
            f"{max(depth[0], depth[-1]):.3g} m): the wetted width, and so S = int (s-b)^(5/2) "
            "dy, is incomplete; allowed: a profile that includes dry channel (s = b) on both "
            "sides of the flow", file=name, key="column y")
    s_integral = float(trapezoid(depth**2.5, y))
    w = np.empty(n)  # trapezoid weights
    w[1:-1] = 0.5 * (y[2:] - y[:-2])
    w[0], w[-1] = 0.5 * (y[1] - y[0]), 0.5 * (y[-1] - y[-2])
    d15 = depth**1.5
    ds_dc = float(2.5 * trapezoid(d15, y))
    ds_dr = float(2.5 * trapezoid(d15 * b, y))
    var_s_base = float(sig_b**2 * np.sum((2.5 * (1 - r_reg) * w * d15) ** 2))
    n2, c = n2_from_ratio(r_reg, n1)
    r_par = float(par[0] / par[1])
    n2_par = n2_from_ratio(r_par, n1)[0] if r_par < 1 else float("nan")
    inert = inertial_number(s_integral, c, params)
    mu1 = c * math.tan(math.radians(params["theta_deg"]))
    wet = np.nonzero(depth > 0)[0]
    h_fit = c_reg - (1 - r_reg) * b  # unclipped, to interpolate the contact lines
    yl, yr = _contact(y, h_fit, wet[0], -1), _contact(y, h_fit, wet[-1], +1)
    # deepest point from the smoothed base (the maximum over noisy points is biased high)
    max_depth = float(c_reg - (1 - r_reg) * np.min(smooth_base(b)))
    return Estimate(sig_s, sig_b, threshold, i0, i1, r_reg, c_reg, cov_reg, rms_reg, par,
                    cov_par, (rms_s, rms_b), s_integral, ds_dr, ds_dc, var_s_base, r_reg, n2,
                    c, inert, mu1, n2_par, max_depth, yl, yr)


def smooth_base(b: np.ndarray) -> np.ndarray:
    """b smoothed by a cubic Savitzky-Golay filter over ~31 points (for the bootstrap model
    and the reported maximum depth; the estimates use the data)."""
    from scipy.signal import savgol_filter  # local: keeps `fvsolver` start-up light

    win = min(31, b.size if b.size % 2 else b.size - 1)
    return savgol_filter(b, win, 3) if win > 3 else b.copy()


def _contact(y, depth, k, direction):
    """Contact line between the last wet point k and its dry neighbour (linear in depth)."""
    j = k + direction
    if j < 0 or j >= y.size:
        return float(y[k])
    return float(y[k] + (y[j] - y[k]) * depth[k] / (depth[k] - depth[j]))


def _too_few(name: str, count: int, threshold: float) -> InputError:
    return InputError(
        f"too few wetted points: {count} where the flow depth exceeds the threshold "
        f"{threshold:.3g} m (3 noise sigmas of s - b); allowed: at least {MIN_WETTED} "
        "(sample the profile more finely across the flow)", file=name, key="column s")


# ---- uncertainties ------------------------------------------------------------------------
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


# ---- pointwise ratio (figure 9) -----------------------------------------------------------
def pointwise_gradients(y, s, b, est: Estimate) -> dict[str, np.ndarray]:
    """s_y, b_y by local quadratic regression (Savitzky-Golay) over the wetted region and the
    ratio r(y) = s_y / b_y where |b_y| > 5 times its noise (nan elsewhere)."""
    from scipy.signal import savgol_coeffs, savgol_filter
    yw, sw, bw = y[est.i0:est.i1], s[est.i0:est.i1], b[est.i0:est.i1]
    n = yw.size
    win = max(5, (n // 8) | 1)
    win = min(win, n if n % 2 else n - 1)
    dy = float(np.mean(np.diff(yw)))
    sy = savgol_filter(sw, win, 2, deriv=1, delta=dy)
    by = savgol_filter(bw, win, 2, deriv=1, delta=dy)
    gain = float(np.sqrt(np.sum(savgol_coeffs(win, 2, deriv=1, delta=dy) ** 2)))
    noise_by = gain * est.sigma_b
    noise_sy = gain * est.sigma_s
    ok = np.abs(by) > 5 * noise_by + 1e-12 * float(np.max(np.abs(by)))
    # and where the ratio's own noise is below max(|r|, 0.05) (near y0 it is dominated by
    # the noise of s_y divided by a small b_y)
    ok &= np.hypot(noise_sy, est.r * noise_by) < max(abs(est.r), 0.05) * np.abs(by)
    ratio = np.full(n, np.nan)
    ratio[ok] = sy[ok] / by[ok]
    return {"y": yw, "s_y": sy, "b_y": by, "ratio": ratio, "window": win,
            "noise_s_y": noise_sy, "noise_b_y": noise_by}


# ---- forward model ------------------------------------------------------------------------
def parabola_scene(theta_deg: float, flux_kg_s: float, radius_m: float, rheology: dict,
                   grain_diameter_m: float, particle_density_kg_m3: float,
                   volume_fraction: float, gravity_m_s2: float):
    """(rheology, theta, I_char, channel, scales, dimensionless channel) of a dimensional
    parabolic channel b = y^2 / (2 R): the set-up of the synthetic forward models."""
    from fvsolver.model.channel import Parabola
    from fvsolver.model.rheology import make_rheology
    from fvsolver.model.scales import dimensional_scales, nondimensionalise

    rheo = make_rheology(rheology)
    theta = math.radians(theta_deg)
    i_char = rheo.characteristic_inertial_number(theta)
    channel = Parabola(radius_m)
    sc = dimensional_scales(channel, theta, i_char, flux_kg_s, grain_diameter_m,
                            particle_density_kg_m3, volume_fraction, gravity_m_s2)
    return rheo, theta, i_char, channel, sc, nondimensionalise(channel, sc)


def forward_profile(theta_deg: float, flux_kg_s: float, radius_m: float, rheology: dict, *,
                    grain_diameter_m: float = 150e-6, particle_density_kg_m3: float = 2500.0,
                    volume_fraction: float = 0.6, gravity_m_s2: float = 9.81,
                    y: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                          dict]:
    """Noise-free ``(y, s, b, truth)`` in metres from the asymptotic solution of a dimensional
    parabolic channel b = y^2 / (2 R): the package's rheology, scales (3.15)-(3.18) and
    section-4 solution; s = b + H h~(y / W) with h~ the dimensionless depth (dry: s = b).

    ``rheology`` is a ``[rheology]`` table, e.g. ``{"mu1": {...}, "N1": 0.1, "N2": {...}}``;
    ``y`` defaults to -40 mm ... 40 mm every 0.1 mm. ``truth`` holds I0, N1, N2, C, mu1, r, the
    scales, the contact lines and S.
    """
    from fvsolver.asymptotic.solution import solve_asymptotic

    rheo, theta, i_char, channel, sc, nd = parabola_scene(
        theta_deg, flux_kg_s, radius_m, rheology, grain_diameter_m, particle_density_kg_m3,
        volume_fraction, gravity_m_s2)
    asy = solve_asymptotic(nd, rheo, theta, sc.epsilon, i_char)
    if y is None:
        y = np.linspace(-0.04, 0.04, 801)
    y = np.asarray(y, dtype=float)
    b = channel.b(y)
    s = b + sc.H * asy.depth(y / sc.W)
    yl, yr = asy.y_left * sc.W, asy.y_right * sc.W
    if yl <= y[0] or yr >= y[-1]:
        raise ValueError(f"the flow ({yl:.4g} m ... {yr:.4g} m) does not fit in the profile "
                         f"({y[0]:.4g} m ... {y[-1]:.4g} m)")
    truth = {"I": asy.I0, "N1": asy.N1, "N2": asy.N2, "C": asy.C, "mu1": asy.mu,
             "surface_ratio": asy.r, "I_char": i_char, "H_m": sc.H, "W_m": sc.W,
             "epsilon": sc.epsilon, "y_left_m": yl, "y_right_m": yr,
             "max_depth_m": float(sc.H * asy.depth(nd.y_bottom)),
             "S_integral": float(sc.H**2.5 * sc.W * 5 * math.sqrt(asy.C)
                                 / (2 * asy.I0_scaled))}
    return y, s, b, truth


# ---- one file -----------------------------------------------------------------------------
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


# ---- command line -------------------------------------------------------------------------
def add_arguments(p) -> None:
    p.description = (
        "Infer the inertial number I, the friction mu1 = C tan(theta) and the second normal "
        "stress difference N2 from measured profiles (paper section 6). Each PROFILE is a CSV "
        "with columns y,s,b (flow surface and empty-channel base at the same y); lines "
        "starting with # are comments. A comment line '# key = value' with key one of "
        f"{', '.join(FILE_KEYS)} sets that value for its file: command-line values are the "
        "defaults, file values override them.")
    p.add_argument("profiles", nargs="+", metavar="PROFILE",
                   help="CSV files or folders of *.csv files")
    g = p.add_argument_group("run parameters (defaults for every file; a '# key = value' "
                             "line in a file overrides them)")
    g.add_argument("--theta-deg", dest="theta_deg", type=float, metavar="X",
                   help="slope angle in degrees (required, here or per file)")
    g.add_argument("--flux-kg-s", dest="flux_kg_s", type=float, metavar="Q",
                   help="mass flux in kg/s (required, here or per file)")
    g.add_argument("--grain-diameter-m", dest="grain_diameter_m", type=float, metavar="D",
                   help="grain diameter in m (required, here or per file)")
    g.add_argument("--particle-density-kg-m3", dest="particle_density_kg_m3", type=float,
                   metavar="RHO", help="particle density in kg/m^3 (required, here or per file)")
    g.add_argument("--volume-fraction", dest="volume_fraction", type=float, metavar="PHI",
                   help="solid volume fraction in (0, 1] (required, here or per file)")
    g.add_argument("--gravity-m-s2", dest="gravity_m_s2", type=float, metavar="G",
                   help="gravity in m/s^2 (default 9.81)")
    g.add_argument("--units", choices=tuple(UNITS), default=None,
                   help="units of y, s, b in the files (default m)")
    p.add_argument("--N1", dest="N1", type=float, metavar="VALUE",
                   help="first normal stress difference: C = 1 + (N1 - N2)/3 is then solved "
                        "with N2; without it C = 1 as in the paper")
    p.add_argument("--bootstrap", type=int, default=200, metavar="N",
                   help="parametric bootstrap samples for the uncertainties (default 200; "
                        "0: linearised fit covariances)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="random seed of the bootstrap (default 0)")
    p.add_argument("--full-model", dest="full_model", metavar="RHEOLOGY.toml",
                   help="also fit N2 through the full solver at the measured eps and Fr: a "
                        "TOML file (a case file, or one holding [rheology]) giving mu1 and N1")
    p.add_argument("--fit-area", dest="fit_area", action="store_true",
                   help="with --full-model: fit the cross-section area too (area control) "
                        "instead of imposing the measured flux")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: the first profile's folder + /inference)")


#: the table of the files a batch could not use (file, exit code, error)
FAILED_TABLE = "inference_failed.csv"


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())


def _report(exc: Exception) -> None:
    kind = "solver error" if isinstance(exc, SolverError) else "error"
    print(f"fvsolver: {kind}: {_one_line(exc)}", file=sys.stderr, flush=True)


def write_failures(path: Path, failures: list[tuple[str, Exception]]) -> Path:
    import csv

    def writer(fh):
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["file", "exit_code", "error"])
        for f, exc in failures:
            w.writerow([f, getattr(exc, "exit_code", EXIT_INPUT), _one_line(exc)])

    return atomic_write(path, writer)


def _infer_one(path: Path, cli: dict, args, n1, rheology, k: int, out: Path,
               stem: str) -> dict:
    """Read, infer, write ``stem.json`` and ``stem.png`` for one file; print its line."""
    prof = read_profile(path, cli)
    rec, est = infer_profile(prof, n1, args.bootstrap, args.seed + k)
    if rheology is not None:
        from fvsolver.inference.full_fit import full_model_fit

        try:
            rec["full_model"] = full_model_fit(prof.y, prof.s, prof.b, prof.params,
                                               rheology, est, n1, fit_area=args.fit_area)
        except InputError as exc:  # e.g. mu1 of the rheology file never reaches tan(theta)
            raise InputError(f"{prof.path}: the full-model fit with this rheology: "
                             f"{exc.message}", file=args.full_model,
                             key="rheology.mu1") from exc
        rec["N2_full_model"] = rec["full_model"]["N2"]
        rec["N2_full_model_std"] = rec["full_model"]["N2_std"]
    rec["outputs"] = {"json": f"{stem}.json", "figure": f"{stem}.png"}
    write_json(out / f"{stem}.json", rec)
    figure_profile(out / f"{stem}.png", prof, est, rec)
    for w in rec["warnings"]:
        print(f"fvsolver: warning: {prof.path}: {w}", file=sys.stderr)
    sd = rec["N2_std"] or 0.0
    si = rec["inertial_number_std"] or 0.0
    print(f"{Path(prof.path).name}: I = {rec['inertial_number']:.4g} ± {si:.2g}, "
          f"mu1 = {rec['mu1']:.4g}, N2 = {rec['N2']:.4g} ± {sd:.2g}, "
          f"r = {rec['surface_ratio']:.4g}, {est.n_wetted} wetted points "
          f"-> {out / (stem + '.json')}", file=sys.stdout)
    if rheology is not None:
        fm = rec["full_model"]
        print(f"  full model (eps = {fm['epsilon']:.3g}, Fr = {fm['froude']:.3g}): "
              f"N2 = {fm['N2']:.4g} ± {fm['N2_std']:.2g} (shallow {fm['N2_shallow']:.4g}, "
              f"difference {fm['N2_difference']:+.3g}), rms misfit "
              f"{fm['rms_residual_m']:.2g} m, {fm['full_solves']} full solves")
        if not fm["converged"]:
            print("  warning: the full-model fit stopped before its step criterion (the "
                  "line search found no lower misfit; usually the noise floor): "
                  "\"converged\": false in the JSON")
    return rec


def main_infer(args) -> int:
    if args.seed < 0:
        raise InputError(f"--seed {args.seed} is not allowed; allowed: an integer >= 0",
                         key="--seed")
    if args.bootstrap < 0:
        raise InputError(f"--bootstrap {args.bootstrap} is not allowed; allowed: an integer "
                         ">= 0 (0: linearised uncertainties)", key="--bootstrap")
    if args.bootstrap == 1:
        raise InputError("--bootstrap 1 is not allowed (a standard deviation needs at least 2 "
                         "samples); allowed: 0 or >= 2", key="--bootstrap")
    n1 = args.N1
    if n1 is not None and not math.isfinite(n1):
        raise InputError(f"--N1 {n1!r} is not allowed; allowed: a finite number", key="--N1")
    rheology = None
    if getattr(args, "full_model", None):
        from fvsolver.inference.full_fit import read_rheology

        rheology = read_rheology(args.full_model)
        try:
            from fvsolver.model.rheology import make_rheology

            make_rheology({**rheology, "N2": 0.0})
        except InputError as exc:
            exc.file = exc.file or args.full_model
            raise
    elif getattr(args, "fit_area", False):
        raise InputError("--fit-area needs --full-model", key="--fit-area")
    failures: list[tuple[str, Exception]] = []
    if len(args.profiles) == 1:
        files = collect_files(args.profiles)
    else:  # several arguments: a missing one is reported with the others' results
        files = []
        for arg in args.profiles:
            try:
                files += collect_files([arg])
            except InputError as exc:
                _report(exc)
                failures.append((arg, exc))
    n_missing = len(failures)
    cli = {k: getattr(args, k, None) for k in FILE_KEYS}
    first = Path(args.profiles[0])
    out = Path(args.out) if args.out else (first if first.is_dir() else first.parent) / "inference"
    single = len(files) == 1 and not failures
    records = []
    names: set[str] = set()
    for k, path in enumerate(files):
        if single:  # one file: its error is the command's (exit 2 or 3)
            records.append(_infer_one(path, cli, args, n1, rheology, k, out, "inference"))
            continue
        stem = path.stem
        while stem in names:
            stem += "_"
        try:
            rec = _infer_one(path, cli, args, n1, rheology, k, out, stem)
        except (InputError, SolverError) as exc:  # reported; the other files go on
            _report(exc)
            failures.append((str(path), exc))
            for suffix in (".json", ".png"):  # no stale result of an earlier run
                (out / f"{stem}{suffix}").unlink(missing_ok=True)
            continue
        names.add(stem)
        records.append(rec)
    if single:
        return 0
    if records:
        write_table(out / "inference_table.csv", records)
        figure_summary(out / "inference_summary.png", records)
        print(f"{len(records)} profiles -> {out / 'inference_table.csv'}, "
              f"{out / 'inference_summary.png'}")
    failed_table = out / FAILED_TABLE
    if not failures:
        failed_table.unlink(missing_ok=True)  # from an earlier run of the same folder
        return 0
    write_failures(failed_table, failures)
    listed = "; ".join(f"{Path(f).name}: {_one_line(e)}" for f, e in failures)
    total = len(files) + n_missing
    print(f"fvsolver: error: {len(failures)} of {total} profiles failed (listed in "
          f"{failed_table}; the {len(records)} others are written): {listed}", file=sys.stderr)
    return EXIT_INPUT if any(isinstance(e, InputError) for _, e in failures) else EXIT_SOLVER
