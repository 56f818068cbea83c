"""Time windows, their errors and the steadiness gate of a coarse-grained DEM run
(docs/dem.md, "Honest errors" and "The steadiness gate").

- Windows: consecutive snapshots grouped into windows of a fixed length; the fields are the
  mean over windows and their standard errors the scatter of the window means over
  sqrt(n_windows) (block averaging). Blocks are independent only when they are longer than
  the correlation time, so the integrated autocorrelation time of the whole-scene series
  (kinetic energy, flux) is measured and reported, with a warning when a window is shorter
  than two of them.
- Gate: for each whole-scene quantity (kinetic energy, flux, basal stress ratio, centre
  depth, wetted width) a straight line through the window means; its drift over the run
  (slope * span) against that drift's standard error. A drift beyond GATE_SIGMA standard
  errors in any quantity is an unsteady run: laws are not fitted from it unless asked.
  Three standard errors: a steady run fails the five tests together about 1 % of the time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: drift (in its standard errors) beyond which a run is not steady
GATE_SIGMA = 3.0
#: fewest windows the gate can judge (a line through them needs a scatter)
MIN_WINDOWS = 3


def autocorrelation_time(series, dt: float) -> float:
    """Integrated autocorrelation time dt (1/2 + sum_k rho_k), summed up to the first
    negative rho_k (dt / 2 for uncorrelated values; NaN for fewer than 4 values)."""
    x = np.asarray(series, float)
    x = x[np.isfinite(x)]
    if x.size < 4 or np.ptp(x) == 0:
        return math.nan
    x = x - x.mean()
    var = float(np.dot(x, x)) / x.size
    tau = 0.5
    for k in range(1, x.size // 2):
        rho = float(np.dot(x[:-k], x[k:])) / (x.size * var)
        if rho <= 0:
            break
        tau += rho
    return tau * dt


def window_index(times: np.ndarray, length: float | None) -> tuple[np.ndarray, int]:
    """The window of each snapshot (windows of ``length`` seconds from half a snapshot
    interval before the first, so that a window of k intervals holds k snapshots whatever
    the rounding of the times; None: one window) and the number of windows. A last window
    with fewer than half the snapshots of a full one gets index -1 (left out)."""
    times = np.asarray(times, float)
    if length is None or times.size < 2:
        return np.zeros(times.size, int), 1
    half = 0.5 * float(np.median(np.diff(times)))
    idx = np.floor((times - times[0] + half) / length).astype(int)
    idx = np.unique(idx, return_inverse=True)[1].ravel()  # no empty window (a gap in time)
    n = int(idx.max()) + 1
    counts = np.bincount(idx, minlength=n)
    if n > 1 and counts[-1] < 0.5 * np.median(counts[:-1]):
        idx[idx == n - 1] = -1
        n -= 1
    return idx, n


@dataclass
class Drift:
    name: str
    mean: float
    drift: float  # slope * span of the window centres
    error: float  # its standard error

    @property
    def sigmas(self) -> float:
        if self.error > 0:
            return abs(self.drift) / self.error
        return 0.0 if self.drift == 0 else math.inf


def drifts(centres: np.ndarray, table: dict[str, np.ndarray]) -> list[Drift]:
    """The straight-line drift of each quantity over the windows (at least MIN_WINDOWS)."""
    t = np.asarray(centres, float)
    out = []
    for name, values in table.items():
        y = np.asarray(values, float)
        ok = np.isfinite(y)
        if ok.sum() < MIN_WINDOWS:
            continue
        tt, yy = t[ok], y[ok]
        tc = tt - tt.mean()
        sxx = float(np.dot(tc, tc))
        slope = float(np.dot(tc, yy - yy.mean())) / sxx
        resid = yy - yy.mean() - slope * tc
        dof = max(yy.size - 2, 1)
        se = math.sqrt(float(np.dot(resid, resid)) / dof / sxx)
        span = float(tt.max() - tt.min())
        out.append(Drift(name, float(yy.mean()), slope * span, se * span))
    return out


@dataclass
class Gate:
    steady: bool
    rows: list[Drift]
    reason: str

    def summary(self) -> str:
        return "; ".join(f"{r.name} drift {r.drift:+.3g} +- {r.error:.2g} ({r.sigmas:.1f} "
                         "se)" for r in self.rows)


def gate(centres, table: dict[str, np.ndarray]) -> Gate:
    """The steadiness verdict on the windows' whole-scene quantities."""
    n = len(centres)
    if n < MIN_WINDOWS:
        return Gate(False, [], f"{n} window(s): the steadiness gate needs at least "
                               f"{MIN_WINDOWS} (a longer run, or a shorter --window)")
    rows = drifts(np.asarray(centres), table)
    bad = [r for r in rows if r.sigmas > GATE_SIGMA]
    if bad:
        worst = max(bad, key=lambda r: r.sigmas)
        return Gate(False, rows, f"{worst.name} drifts by {worst.drift:+.3g} over the "
                                 f"windows, {worst.sigmas:.1f} standard errors "
                                 f"({worst.error:.2g}; the gate allows {GATE_SIGMA:g})")
    return Gate(True, rows, f"steady: every drift within {GATE_SIGMA:g} standard errors")


__all__ = ["GATE_SIGMA", "MIN_WINDOWS", "autocorrelation_time", "window_index", "drifts",
           "gate", "Gate", "Drift"]
