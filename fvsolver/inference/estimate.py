"""Point estimates of one measured profile: noise, wetted region, r by regression and by the
parabola fits (6.3)-(6.4), the integral S, then N2, C, mu1 and I (:func:`estimate`), and the
pointwise ratio s_y / b_y of figure 9 (:func:`pointwise_gradients`).

How each step is estimated is written out in :func:`estimate` and in ``docs/numerics.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid
from scipy.optimize import least_squares

from fvsolver.errors import InputError
from fvsolver.inference.algebra import inertial_number, n2_from_ratio
from fvsolver.inference.profiles import MIN_WETTED

# ---- estimation settings ------------------------------------------------------------------
#: Wetted threshold, in noise standard deviations of s - b (see :func:`estimate`).
WET_SIGMAS = 3.0
#: A surface below the base by more than this many noise sigmas is an input error.
BELOW_SIGMAS = 5.0
#: Relative floors (fractions of the maximum depth) for noise-free data.
WET_FLOOR = 1e-3
FIRST_PASS_FRACTION = 0.1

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
