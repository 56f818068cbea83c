"""Terrain-following finite-volume grid over the wetted width (docs/numerics.md section 1).

The wetted interval [y_l, y_r] between the contact lines is mapped onto xi in [0, 1],
y = y_l + L xi (L = y_r - y_l), and the depth onto sigma = (z - b)/h in [0, 1], h = s - b.
Unknowns live at cell centres; arrays are indexed ``[k, j]`` = ``(sigma, xi)``, as the
output grid :class:`fvsolver.asymptotic.solution.Grid`.

Metric terms are exact, taken from the channel at centres and faces: b, b_y, h, h_y and the
slope of a sigma line, z_y = b_y + sigma h_y. The xi-faces at the contact lines (xi = 0, 1)
have h = 0 exactly (the dry-face rule: fluxes there vanish; nothing is ever divided by h at
an edge). Centre and interior-face depths are > 0.

The surface is flat here (s = level, h_y = -b_y): the rectilinear (N2 = 0) state. The full
solver's free surface will add s(y) on the same layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fvsolver.errors import InputError
from fvsolver.model.channel import Channel


@dataclass
class TerrainGrid:
    """Cell-centred (xi, sigma) grid under a flat surface at ``level``."""

    channel: Channel
    level: float
    ny: int
    nsigma: int

    def __post_init__(self):
        if self.ny < 2 or self.nsigma < 2:
            raise InputError(f"grid {self.nsigma} x {self.ny}: need at least 2 cells each way")
        ch = self.channel
        self.y_left, self.y_right = ch.contact_lines(self.level)
        self.L = self.y_right - self.y_left
        self.dxi = 1.0 / self.ny
        self.dsigma = 1.0 / self.nsigma
        self.xi = (np.arange(self.ny) + 0.5) * self.dxi
        self.xi_faces = np.arange(self.ny + 1) * self.dxi
        self.sigma = (np.arange(self.nsigma) + 0.5) * self.dsigma
        self.sigma_faces = np.arange(self.nsigma + 1) * self.dsigma
        # centres
        self.y = self.y_left + self.L * self.xi
        self.b = np.asarray(ch.b(self.y), dtype=float)
        self.b_y = np.asarray(ch.b_y(self.y), dtype=float)
        self.s = np.full(self.ny, float(self.level))
        self.h = self.s - self.b
        self.h_y = -self.b_y
        # xi-faces (ny + 1); the two end faces are the contact lines: h = 0 exactly
        self.y_faces = self.y_left + self.L * self.xi_faces
        self.b_faces = np.asarray(ch.b(self.y_faces), dtype=float)
        self.b_y_faces = np.asarray(ch.b_y(self.y_faces), dtype=float)
        self.h_faces = self.level - self.b_faces
        self.h_faces[0] = self.h_faces[-1] = 0.0
        self.h_y_faces = -self.b_y_faces
        if not (np.all(self.h > 0) and np.all(self.h_faces[1:-1] > 0)):
            raise InputError(
                f"the {ch.name} channel is not wet across [{self.y_left:.6g}, "
                f"{self.y_right:.6g}] at level {self.level:.6g}: b rises above it inside")

    # ---- geometry ----------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return (self.nsigma, self.ny)

    @property
    def z(self) -> np.ndarray:
        """Cell-centre heights z[k, j] = b_j + sigma_k h_j."""
        return self.b[None, :] + self.sigma[:, None] * self.h[None, :]

    @property
    def jacobian(self) -> np.ndarray:
        """J = L h at the cell centres, shape (ny,)."""
        return self.L * self.h

    def zy_xi_faces(self) -> np.ndarray:
        """Slope z_y = b_y + sigma h_y of the sigma lines on the xi-faces, (nsigma, ny + 1)."""
        return self.b_y_faces[None, :] + self.sigma[:, None] * self.h_y_faces[None, :]

    def zy_sigma_faces(self) -> np.ndarray:
        """z_y on the sigma-faces (centre columns), (nsigma + 1, ny)."""
        return self.b_y[None, :] + self.sigma_faces[:, None] * self.h_y[None, :]

    def depth_below_surface_xi_faces(self) -> np.ndarray:
        """s - z on the xi-faces, (nsigma, ny + 1); zero on the contact-line faces."""
        return (1.0 - self.sigma)[:, None] * self.h_faces[None, :]

    def depth_below_surface_sigma_faces(self) -> np.ndarray:
        """s - z on the sigma-faces, (nsigma + 1, ny); zero on the surface face."""
        return (1.0 - self.sigma_faces)[:, None] * self.h[None, :]

    # ---- quadrature ------------------------------------------------------------------
    def integrate(self, f: np.ndarray) -> float:
        """Midpoint rule for int int f dz dy over the wetted section (f at cell centres)."""
        return float(np.sum(f * self.h[None, :]) * self.dsigma * self.dxi * self.L)
