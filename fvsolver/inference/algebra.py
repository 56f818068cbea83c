"""The algebra of the shallow inference (paper section 6, generalised to C != 1).

The leading-order theory of section 4 gives, over the wetted region,

- the surface relation (4.33): ``s_y = r b_y``, ``r = 5 N2 / (5 N2 + 4 C)``, so
  ``s = r b + c``; its inverse is ``N2 = 4 C r / (5 (1 - r))`` (the printed (6.5) has the
  opposite sign and drops C);
- ``C = 1 + (N1 - N2)/3`` (4.8): ``C = 1`` as in the paper, or, with ``--N1``, solved together
  with N2: ``k = 4 r / (5 (1 - r))``, ``N2 = k (1 + N1/3) / (1 + k/3)``;
- the friction balance (4.13): ``mu1 = C tan(theta)``;
- the flux of Bagnold profiles with ``p = rho g cos(theta) (s - z) / C`` (4.15)-(4.16), which
  generalises (6.1)-(6.2) to ``C != 1``:
  ``I = (5/2) sqrt(C) d Q / (phi rho_p sqrt(phi g cos theta) S)``, ``S = int (s - b)^(5/2) dy``.
"""

from __future__ import annotations

import math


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
