"""The secondary flow of a coarse-grained DEM, in numbers that resolve its sense: per time
window and over the run, with standard errors from the windows (docs/dem.md, "The
vortices' sense").

- ``centre_w``: w averaged over the central fifth of the width (|xi - 1/2| < 0.1) and the
  middle half of the depth (0.25 < sigma < 0.75); negative is downwelling on the axis (the
  paper's figure 6).
- ``v_odd_bed`` and ``v_odd_surface``: the odd part of v, (v(xi) - v(1 - xi)) / 2 on the
  right half (xi > 0.55, short of the contact line, xi < 0.95), averaged over the lower
  third (sigma < 1/3) and the upper third (sigma > 2/3) of the depth. Two counter-rotating
  cells that go down on the axis move grains outwards near the bed (v_odd_bed > 0) and
  inwards near the surface (v_odd_surface < 0). A band average resolves sooner than the
  centre's w: it averages many cells, and a cell pair need not fill the depth.

All in units of U (dem.nc's).
"""

from __future__ import annotations

import numpy as np

NAMES = {"centre_w": "w on the axis (central fifth, middle half of the depth) / U",
         "v_odd_bed": "odd part of v near the bed (lower third, 0.55 < xi < 0.95) / U",
         "v_odd_surface": "odd part of v near the surface (upper third, 0.55 < xi < 0.95) / U"}


def bands(v: np.ndarray, w: np.ndarray, xi: np.ndarray, sigma: np.ndarray) -> dict:
    """The three numbers of one (sigma, xi) pair of fields; ``xi`` must be symmetric about
    1/2 (dem.nc's grid is)."""
    centre = np.abs(xi - 0.5) < 0.1
    middle = (sigma > 0.25) & (sigma < 0.75)
    odd = 0.5 * (v - v[:, ::-1])
    right = (xi > 0.55) & (xi < 0.95)
    low, high = sigma < 1 / 3, sigma > 2 / 3
    return {"centre_w": float(np.mean(w[np.ix_(middle, centre)])),
            "v_odd_bed": float(np.mean(odd[np.ix_(low, right)])),
            "v_odd_surface": float(np.mean(odd[np.ix_(high, right)]))}


def per_window(fields: dict, xi: np.ndarray, sigma: np.ndarray) -> dict[str, np.ndarray]:
    """Each number for every window of dem.nc's fields (``v_window``, ``w_window``)."""
    rows = [bands(v, w, xi, sigma) for v, w in zip(fields["v_window"], fields["w_window"],
                                                    strict=True)]
    return {k: np.array([r[k] for r in rows]) for k in NAMES}


def summary(series: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    """(mean, standard error over the windows) of each number."""
    out = {}
    for k, vals in series.items():
        n = vals.size
        se = float(np.std(vals, ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
        out[k] = (float(np.mean(vals)), se)
    return out


def sense(stats: dict[str, tuple[float, float]], sigmas: float = 2.0) -> str:
    """'downwelling' or 'upwelling' on the axis where the centre's w or both bands say so
    beyond ``sigmas`` standard errors (and do not contradict each other), else
    'unresolved'."""
    votes = []
    w, w_se = stats["centre_w"]
    if abs(w) > sigmas * w_se:
        votes.append(w < 0)
    bed, bed_se = stats["v_odd_bed"]
    top, top_se = stats["v_odd_surface"]
    if abs(bed) > sigmas * bed_se and abs(top) > sigmas * top_se and (bed > 0) != (top > 0):
        votes.append(bed > 0)
    if votes and all(votes):
        return "downwelling"
    if votes and not any(votes):
        return "upwelling"
    return "unresolved"


__all__ = ["NAMES", "bands", "per_window", "summary", "sense"]
