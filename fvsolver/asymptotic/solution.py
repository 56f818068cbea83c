"""The shallow asymptotic solution of the paper's section 4, for any smooth channel.

All quantities are dimensionless (tildes dropped). With I~0 = I0 / I_char, mu = mu1(I0),
N1, N2, B, C evaluated at I0 (root of (4.13)) and K = I~0 / (3 mu sqrt(C)):

- surface (4.33): s = r (b - b_c) + b_c, r = 5 N2 / (5 N2 + 4 C), so that both contact lines
  lie at the same base height b_c (the fill level); h = s - b = (1 - r)(b_c - b);
- p0 = (s - z) / C (4.15); u0 = 2 I~0 / (3 sqrt C) [h^(3/2) - (s - z)^(3/2)] (4.16);
- v1 = K (3 N2 sqrt(h) (z - b)(b_y - s_y) - 2 C s_y [h^(3/2) - (s - z)^(3/2)]) (4.25);
- streamfunction psi = int_b^z v1 dz', with v1 = psi_z and w2 = -psi_y (continuity 4.23):
  psi = K ((3/2) N2 sqrt(h) (b_y - s_y)(z - b)^2
           - 2 C s_y [h^(3/2) (z - b) - (2/5)(h^(5/2) - (s - z)^(5/2))]);
- w2 from (4.26)-(4.28) as printed (``w2``) and from -psi_y (``w2_from_psi``): two
  independent forms that the tests hold to each other and to continuity;
- closure (4.34): 2 I~0 / (5 sqrt C) int h^(5/2) dy = 1 fixes b_c.

Derivation and checks: ``docs/numerics.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import IntegrationWarning, quad
from scipy.optimize import brentq

from fvsolver.errors import PhysicsError
from fvsolver.model import columns
from fvsolver.model.channel import Channel
from fvsolver.model.rheology import Rheology, SteadyState


@dataclass
class Asymptotic:
    """Leading-order state and first-order secondary flow of section 4."""

    channel: Channel
    rheology: Rheology
    theta: float
    epsilon: float
    I_char: float
    steady: SteadyState
    fill_level: float = field(init=False)
    y_left: float = field(init=False)
    y_right: float = field(init=False)

    def __post_init__(self):
        i0 = self.steady.I0
        self.I0 = i0
        self.I0_scaled = i0 / self.I_char
        self.mu = float(self.rheology.mu1(i0))
        self.N1 = float(self.rheology.N1(i0))
        self.N2 = float(self.rheology.N2(i0))
        self.B = float(self.rheology.B(i0))
        self.C = float(self.rheology.C(i0))
        self.r = 5 * self.N2 / (5 * self.N2 + 4 * self.C)
        self.K = self.I0_scaled / (3 * self.mu * math.sqrt(self.C))
        if self.channel.bounded:
            self.fill_level = self._close_flux()
            self.y_left, self.y_right = self.channel.contact_lines(self.fill_level)
        else:  # flat bed: depth 1, one periodic cell of unit width
            self.fill_level = 1.0
            self.y_left, self.y_right = -0.5, 0.5

    # ---- closure -------------------------------------------------------------------------
    def flux_of_level(self, level: float) -> float:
        """Flux (4.34) for fill level ``level``: (2 I~0 / (5 sqrt C)) int h^(5/2) dy."""
        yl, yr = self.channel.contact_lines(level)
        with warnings.catch_warnings():  # quad warns when round-off stops it short of 1e-12
            warnings.simplefilter("ignore", IntegrationWarning)
            val, _ = quad(lambda y: max(float(level - self.channel.b(y)), 0.0) ** 2.5, yl, yr,
                          epsabs=1e-15, epsrel=1e-12, limit=200)
        return 2 * self.I0_scaled / (5 * math.sqrt(self.C)) * (1 - self.r) ** 2.5 * val

    def _close_flux(self) -> float:
        b0 = self.channel.b_bottom
        top = self.channel.max_level()
        hi = b0 + 1.0 if math.isinf(top) else top
        while math.isinf(top) and self.flux_of_level(hi) < 1.0:
            hi = b0 + 2 * (hi - b0)
            if hi - b0 > 1e6:
                break
        if self.flux_of_level(hi) < 1.0:
            raise PhysicsError(
                f"the {self.channel.name} channel overflows: even filled to its rim "
                f"(b = {hi:.6g}) it carries a dimensionless flux of {self.flux_of_level(hi):.6g} "
                "< 1; widen the table or change the case",
                key="channel.shape",
            )
        lo = b0 + 1e-12 * max(1.0, hi - b0)
        return brentq(lambda c: self.flux_of_level(c) - 1.0, lo, hi, xtol=1e-15, rtol=1e-15)

    @property
    def flux(self) -> float:
        return self.flux_of_level(self.fill_level) if self.channel.bounded else (
            2 * self.I0_scaled / (5 * math.sqrt(self.C)))

    @property
    def width(self) -> float:
        return self.y_right - self.y_left

    # ---- surface -------------------------------------------------------------------------
    def s(self, y):
        b = self.channel.b(y)
        if not self.channel.bounded:  # flat bed: depth 1 everywhere
            return np.full_like(np.asarray(b, dtype=float), self.fill_level)
        return self.r * (b - self.fill_level) + self.fill_level

    def s_y(self, y):
        return self.r * self.channel.b_y(y)

    def s_yy(self, y):
        return self.r * self.channel.b_yy(y)

    def depth(self, y):
        return np.maximum(self.s(y) - self.channel.b(y), 0.0)

    # ---- fields ----------------------------------------------------------------------------
    def _columns(self, y, z):
        y = np.asarray(y, dtype=float)
        z = np.asarray(z, dtype=float)
        b, s = self.channel.b(y), self.s(y)
        h = np.maximum(s - b, 0.0)
        m = np.clip(s - z, 0.0, None)  # s - z (clipped: the powers need s - z >= 0)
        zeta = z - b  # not clipped: the formulas continue analytically below the base
        return y, z, b, s, h, m, zeta

    def p0(self, y, z):
        _, _, _, _, _, m, _ = self._columns(y, z)
        return m / self.C

    def u0(self, y, z):
        _, _, _, _, h, m, _ = self._columns(y, z)
        return 2 * self.I0_scaled / (3 * math.sqrt(self.C)) * (h**1.5 - m**1.5)

    def v1(self, y, z):
        y, _, _, _, h, m, zeta = self._columns(y, z)
        by, sy = self.channel.b_y(y), self.s_y(y)
        return self.K * (3 * self.N2 * np.sqrt(h) * zeta * (by - sy)
                         - 2 * self.C * sy * (h**1.5 - m**1.5))

    def psi(self, y, z):
        y, _, _, _, h, m, zeta = self._columns(y, z)
        by, sy = self.channel.b_y(y), self.s_y(y)
        g = h**1.5 * zeta - 0.4 * (h**2.5 - m**2.5)
        return self.K * (1.5 * self.N2 * np.sqrt(h) * (by - sy) * zeta**2 - 2 * self.C * sy * g)

    def w2_from_psi(self, y, z):
        """w2 = -psi_y (z fixed), differentiated by hand; independent of (4.26)-(4.28)."""
        y, _, _, _, h, m, zeta = self._columns(y, z)
        by, byy = self.channel.b_y(y), self.channel.b_yy(y)
        sy, syy = self.s_y(y), self.s_yy(y)
        q = by - sy  # = -h_y
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_sqrt_h = np.where(h > 0, 1 / np.sqrt(np.where(h > 0, h, 1.0)), 0.0)
        d_t1 = 1.5 * self.N2 * (-0.5 * inv_sqrt_h * q**2 * zeta**2
                                + np.sqrt(h) * (byy - syy) * zeta**2
                                - 2 * np.sqrt(h) * q * zeta * by)
        g = h**1.5 * zeta - 0.4 * (h**2.5 - m**2.5)
        d_g = -1.5 * np.sqrt(h) * q * zeta - h**1.5 * by + h**1.5 * q + m**1.5 * sy
        d_t2 = -2 * self.C * (syy * g + sy * d_g)
        return -self.K * (d_t1 + d_t2)

    def w2(self, y, z):
        """w2 of (4.26)-(4.28), transcribed as printed (tildes and superscripts dropped)."""
        y, z, b, s, h, _, _ = self._columns(y, z)
        by, byy = self.channel.b_y(y), self.channel.b_yy(y)
        sy, syy = self.s_y(y), self.s_yy(y)
        n2, c = self.N2, self.C
        a_term = (b * (b * (by - sy) ** 2 + 2 * (b - s) * (b * (byy - syy) + 2 * by * (by - sy)))
                  + z * ((z - 2 * b) * (by - sy) ** 2
                         + 2 * (b - s) * (2 * by * (sy - by) + (z - 2 * b) * (byy - syy))))
        sz = np.clip(s - z, 0.0, None)
        b_term = (np.sqrt(h) * (4 * syy * sz**2.5 + 10 * sy**2 * sz**1.5
                                - 5 * z * np.sqrt(h) * (3 * by * sy + 2 * syy * (b - s)
                                                        - 3 * sy**2))
                  - h * (2 * h * (syy * (2 * s + 3 * b) + 5 * sy**2) + 15 * b * sy * (sy - by)))
        with np.errstate(divide="ignore", invalid="ignore"):
            pref = np.where(h > 0, self.I0_scaled / (self.mu * np.sqrt(c * np.where(h > 0, h, 1))),
                            0.0)
        return pref * (n2 / 4 * a_term + c / 15 * b_term)

    def cross_stream_flux(self, y):
        """int_b^s v1 dz (4.32), analytic: K h^(5/2) ((3/2) N2 (b_y - s_y) - (6/5) C s_y)."""
        y = np.asarray(y, dtype=float)
        h = self.depth(y)
        by, sy = self.channel.b_y(y), self.s_y(y)
        return self.K * h**2.5 * (1.5 * self.N2 * (by - sy) - 1.2 * self.C * sy)

    # ---- grid ------------------------------------------------------------------------------
    def grid(self, ny: int, nsigma: int, clustering: float = 0.0) -> Grid:
        """Cell centres across the wetted width and through the depth, the columns at the
        full solver's xi centres (:mod:`fvsolver.model.columns`)."""
        xi = columns.centres(ny, clustering)
        return self.grid_at(self.y_left + self.width * xi, (np.arange(nsigma) + 0.5) / nsigma,
                            xi=xi)

    def grid_at(self, y: np.ndarray, sigma: np.ndarray, xi: np.ndarray | None = None) -> Grid:
        return Grid(y=y, sigma=sigma, b=self.channel.b(y), s=self.s(y), xi=xi)

    def fields(self, ny: int, nsigma: int,
               clustering: float = 0.0) -> tuple[Grid, dict[str, np.ndarray]]:
        """All output fields on the (sigma, y) cell centres, with v = eps v1, w = eps^2 w2."""
        return self.fields_at(self.grid(ny, nsigma, clustering))

    def fields_at(self, g: Grid) -> tuple[Grid, dict[str, np.ndarray]]:
        """All output fields on any (sigma, y) grid ``g``."""
        yy = np.broadcast_to(g.y, g.z.shape)
        out = {
            "u0": self.u0(yy, g.z),
            "p0": self.p0(yy, g.z),
            "v1": self.v1(yy, g.z),
            "w2": self.w2(yy, g.z),
            "psi": self.psi(yy, g.z),
        }
        out["u"] = out["u0"]
        out["p"] = out["p0"]
        out["v"] = self.epsilon * out["v1"]
        out["w"] = self.epsilon**2 * out["w2"]
        out["inertial_number"] = np.full(g.z.shape, self.I0)
        return g, out

    def summary(self) -> dict[str, float]:
        """Scalar results, as written to the netCDF global attributes."""
        return {
            "I_char": self.I_char,
            "I0": self.I0,
            "I0_scaled": self.I0_scaled,
            "mu1_I0": self.mu,
            "N1_I0": self.N1,
            "N2_I0": self.N2,
            "B": self.B,
            "C": self.C,
            "surface_ratio": self.r,
            "fill_level": self.fill_level,
            "y_left": self.y_left,
            "y_right": self.y_right,
            "width": self.width,
            "flux": self.flux,
            "max_depth": float(self.depth(self.channel.y_bottom)) if self.channel.bounded else 1.0,
        }


@dataclass
class Grid:
    """Terrain-following grid of cell centres: z = b + sigma (s - b), arrays (sigma, y)."""

    y: np.ndarray
    sigma: np.ndarray
    b: np.ndarray
    s: np.ndarray
    #: the columns' wetted-width coordinate (y - y_left) / (y_right - y_left), exactly as the
    #: solver placed them (None: not a wetted-width grid)
    xi: np.ndarray | None = None

    @property
    def z(self) -> np.ndarray:
        return self.b[None, :] + self.sigma[:, None] * (self.s - self.b)[None, :]


def solve_asymptotic(channel: Channel, rheology: Rheology, theta: float, epsilon: float,
                     I_char: float | None = None) -> Asymptotic:
    """Section-4 solution; ``I_char`` defaults to mu1^-1(tan theta) (3.15)."""
    if I_char is None:
        I_char = rheology.characteristic_inertial_number(theta)
    steady = rheology.steady_inertial_number(theta)
    if not 0 < epsilon:
        raise PhysicsError(f"epsilon = {epsilon}: must be > 0", key="flow.epsilon")
    return Asymptotic(channel, rheology, theta, epsilon, I_char, steady)
