"""The lateral column map: xi = X(zeta), columns clustered toward the contact lines.

The full solver's columns are uniform in a computational coordinate zeta in [0, 1]; the
wetted-width coordinate is

    xi = X(zeta) = zeta - a sin(2 pi zeta) / (2 pi),    X'(zeta) = 1 - a cos(2 pi zeta),

with the clustering strength a in [0, 1) (``[grid] clustering``). X is smooth, odd about
zeta = 1/2 (a symmetric channel keeps its mirror symmetry), X(0) = 0, X(1) = 1, and the
columns next to the contact lines are (1 - a) / (1 + a) times as wide as the central ones.
a = 0 is the uniform grid, exactly. The scheme is the uniform one in zeta with every
lateral difference divided by the local xi spacing (docs/numerics.md, "Clustered columns"),
second order for any fixed a.
"""

from __future__ import annotations

import math

import numpy as np

#: the largest clustering strength a case may ask for (edge/centre width ratio 1/39)
MAX_CLUSTERING = 0.95


def xi_of_zeta(zeta, a: float):
    """X(zeta); exactly zeta when a = 0."""
    zeta = np.asarray(zeta, dtype=float)
    if a == 0.0:
        return zeta.copy()
    return zeta - a * np.sin(2.0 * math.pi * zeta) / (2.0 * math.pi)


def lattice(ny: int, a: float = 0.0) -> np.ndarray:
    """xi at the 2 ny + 1 lattice columns J = 0 ... 2 ny (edges, centres at odd J, interior
    faces at even J): X(J / (2 ny)), with the two contact lines exactly 0 and 1."""
    xi = xi_of_zeta(np.arange(2 * ny + 1) / (2.0 * ny), a)
    xi[0], xi[-1] = 0.0, 1.0
    return xi


def centres(ny: int, a: float = 0.0) -> np.ndarray:
    """xi of the ny column centres."""
    return lattice(ny, a)[1::2].copy()


def faces(ny: int, a: float = 0.0) -> np.ndarray:
    """xi of the ny - 1 interior column faces."""
    return lattice(ny, a)[2:-1:2].copy()


def widths(ny: int, a: float = 0.0) -> np.ndarray:
    """Width in xi of each of the ny columns (they add up to 1)."""
    return np.diff(lattice(ny, a)[::2])


def check_strength(a: float) -> float:
    a = float(a)
    if not 0.0 <= a <= MAX_CLUSTERING:
        raise ValueError(f"column clustering {a!r}: allowed 0 <= a <= {MAX_CLUSTERING}")
    return a


def surface_ratio_fit(xi, b, s, band: float | None = None) -> float:
    """The least-squares slope of s against b over the columns, each weighted by its width
    (so the measure does not depend on how the columns are spaced); ``band``: only the
    columns with |xi - 1/2| <= band (0.3: the central 60 % of the wetted width, away from the
    contact-line columns that dominate an all-column fit)."""
    xi, b, s = (np.asarray(a, dtype=float) for a in (xi, b, s))
    edges = np.concatenate([[0.0], 0.5 * (xi[1:] + xi[:-1]), [1.0]])
    wdt = np.diff(edges)
    keep = np.ones(xi.size, dtype=bool) if band is None else np.abs(xi - 0.5) <= band
    if np.count_nonzero(keep) < 2:
        return float("nan")
    return float(np.polyfit(b[keep], s[keep], 1, w=np.sqrt(wdt[keep]))[0])


#: the central band of the central surface measure, |xi - 1/2| <= CENTRAL_BAND
CENTRAL_BAND = 0.3
