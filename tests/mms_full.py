"""Manufactured solution for the full steady residual (docs/numerics.md section 12).

Fields are written in the coordinates of the manufactured domain, xi = (y - y_l)/L and
sigma = (z - b)/h, with the surface s = c0 + r (b - c0) on a polynomial base whose contact
lines are where b = c0:

    u   = 2 xi (1 - xi) sigma (2 - sigma)
    psi = a xi^2 (1 - xi)^2 sigma^2 (1 - sigma) h,   v = psi_z,  w = -eps psi_y
    p   = (s - z) (1 + 0.3 xi sigma) / C

so continuity holds exactly, v = w = 0 and u = 0 on the base and at the contact lines, the
kinematic condition holds (psi = 0 on the surface) and p = 0 on the surface (the traction
conditions (3.29)-(3.31) hold because every stress is proportional to p). sympy supplies the
first and second derivatives; the stress (3.6) is evaluated pointwise by the NumPy reference,
and its divergence by fourth-order differences with a step of 1e-4. The sources are the
continuous residuals at the points where the discrete equations live, on the exact geometry.

The laws are constant and delta = 0.2 so that the stress is a smooth function of the fields
(the I-dependence of a law makes the stress non-smooth where p -> 0, which is physics, not a
property of the discretisation under test).
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sym
from scipy.optimize import brentq

from fvsolver.channel import Polynomial
from fvsolver.rheology import make_rheology
from fvsolver.stress import stress_reference, velocity_gradient

COEFFS = [0.0, 0.3, 4.0, 1.0]
C0 = 0.5  # level of the contact lines
R = -0.2  # surface ratio of the manufactured surface
A_PSI = 0.4
EPS = 0.3
FROUDE = 0.8
THETA = math.radians(29.0)
DELTA = 0.2
LAWS = {"mu1": 0.5, "N1": 0.15, "N2": -0.12}


class Manufactured:
    def __init__(self):
        self.channel = Polynomial(COEFFS)
        self.rheology = make_rheology(LAWS)
        b = lambda y: sum(c * y**k for k, c in enumerate(COEFFS))  # noqa: E731
        self.y_left = brentq(lambda y: b(y) - C0, -1.0, -0.05)
        self.y_right = brentq(lambda y: b(y) - C0, 0.0, 1.0)
        y, z = sym.symbols("y z", real=True)
        by = sum(c * y**k for k, c in enumerate(COEFFS))
        s = C0 + R * (by - C0)
        h = s - by
        L = self.y_right - self.y_left
        xi = (y - self.y_left) / L
        sg = (z - by) / h
        cc = 1 + (LAWS["N1"] - LAWS["N2"]) / 3
        u = 2 * xi * (1 - xi) * sg * (2 - sg)
        psi = A_PSI * xi**2 * (1 - xi) ** 2 * sg**2 * (1 - sg) * h
        v = sym.diff(psi, z)
        w = -EPS * sym.diff(psi, y)
        p = (s - z) * (1 + sym.Rational(3, 10) * xi * sg) / cc
        self._s = sym.lambdify(y, s, "numpy")
        exprs = {"u": u, "v": v, "w": w, "p": p}
        self.f = {}
        for name, e in exprs.items():
            self.f[name] = sym.lambdify((y, z), e, "numpy")
            for d1 in (y, z):
                e1 = sym.diff(e, d1)
                self.f[f"{name}_{d1}"] = sym.lambdify((y, z), e1, "numpy")
                for d2 in (y, z):
                    self.f[f"{name}_{d1}{d2}"] = sym.lambdify((y, z), sym.diff(e1, d2), "numpy")

    def s(self, y):
        return np.asarray(self._s(y), dtype=float) + 0 * np.asarray(y, dtype=float)

    def val(self, name, y, z):
        return np.asarray(self.f[name](y, z), dtype=float) + 0 * np.asarray(y, dtype=float)

    # ---- the continuous stress and residual at arrays of points ----------------------------
    def stress(self, y, z) -> np.ndarray:
        """sigma (..., 3, 3) at the points (y, z)."""
        y, z = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(z, dtype=float))
        names = ("u_y", "u_z", "v_y", "v_z", "w_y", "w_z")
        g = {k: self.val(k, y, z) for k in names}
        gy = {k: self.val(k + "y", y, z) for k in names}
        gz = {k: self.val(k + "z", y, z) for k in names}
        vv, ww, pp = self.val("v", y, z), self.val("w", y, z), self.val("p", y, z)
        out = np.empty((*y.shape, 3, 3))
        for idx in np.ndindex(y.shape):
            grad = velocity_gradient(*(g[k][idx] for k in names), EPS)
            dgy = velocity_gradient(*(gy[k][idx] for k in names), EPS)
            dgz = velocity_gradient(*(gz[k][idx] for k in names), EPS)
            adv = EPS * vv[idx] * 0.5 * (dgy + dgy.T) + ww[idx] * 0.5 * (dgz + dgz.T)
            out[idx], _ = stress_reference(grad, adv, float(pp[idx]), self.rheology, 1.0,
                                           DELTA)
        return out

    def momentum(self, y, z, step=1e-4) -> np.ndarray:
        """Continuous residuals (..., 3) of x, y, z momentum of the fields at (y, z)."""
        y, z = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(z, dtype=float))
        w5 = ((-2, 1.0), (-1, -8.0), (1, 8.0), (2, -1.0))
        dy = sum(c * self.stress(y + o * step, z) for o, c in w5) / (12 * step)
        dz = sum(c * self.stress(y, z + o * step) for o, c in w5) / (12 * step)
        div = EPS * dy[..., :, 1] + dz[..., :, 2]  # row i: eps d(s_iy)/dy + d(s_iz)/dz
        vv, ww = self.val("v", y, z), self.val("w", y, z)
        adv = np.stack([EPS * vv * self.val(f"{c}_y", y, z) + ww * self.val(f"{c}_z", y, z)
                        for c in ("u", "v", "w")], axis=-1)
        body = np.array([math.tan(THETA), 0.0, -1.0])
        return div + body - FROUDE**2 * adv

    # ---- sources and exact values on a discrete grid ----------------------------------------
    def lattice_points(self, kk, jj, n, ny):
        """(y, z) of lattice points (kk, jj) of the exact geometry (arrays broadcast)."""
        kk, jj = np.meshgrid(np.asarray(kk), np.asarray(jj), indexing="ij")
        y = self.y_left + (self.y_right - self.y_left) * jj / (2 * ny)
        b = self.channel.b(y)
        return y, b + kk / (2 * n) * (self.s(y) - b)

    def sources(self, n, ny) -> dict:
        """Minus the continuous residual at each discrete equation's point."""
        kc, jc = 2 * np.arange(n) + 1, 2 * np.arange(ny) + 1
        kf, jf = 2 * np.arange(n - 1) + 2, 2 * np.arange(ny - 1) + 2
        fx = -self.momentum(*self.lattice_points(kc, jc, n, ny))[..., 0]
        fy = -self.momentum(*self.lattice_points(kc, jf, n, ny))[..., 1]
        kz = np.append(kf, 2 * n - 1)  # the top half cell at the top centre
        fz = -self.momentum(*self.lattice_points(kz, jc, n, ny))[..., 2]
        return {"x": fx, "y": fy, "z": fz}

    def exact_state(self, n, ny) -> dict:
        """Exact u, v, w, p, s, y_l, y_r where the unknowns live."""
        kc, jc = 2 * np.arange(n) + 1, 2 * np.arange(ny) + 1
        kf, jf = 2 * np.arange(n - 1) + 2, 2 * np.arange(ny - 1) + 2
        yc = self.y_left + (self.y_right - self.y_left) * (np.arange(ny) + 0.5) / ny
        return {"u": self.val("u", *self.lattice_points(kc, jc, n, ny)),
                "p": self.val("p", *self.lattice_points(kc, jc, n, ny)),
                "v": self.val("v", *self.lattice_points(kc, jf, n, ny)),
                "w": self.val("w", *self.lattice_points(kf, jc, n, ny)),
                "s": self.s(yc), "yl": self.y_left, "yr": self.y_right}

    def flux(self) -> float:
        """int int u dz dy = L int_0^1 h(xi) dxi * int_0^1 u dsigma, by Gauss-Legendre."""
        x, wts = np.polynomial.legendre.leggauss(40)
        t = 0.5 * (x + 1)
        L = self.y_right - self.y_left
        yq = self.y_left + L * t
        h = self.s(yq) - self.channel.b(yq)
        # u = 2 xi (1 - xi) sigma (2 - sigma): int_0^1 sigma (2 - sigma) dsigma = 2/3
        return float(0.5 * np.sum(wts * h * 2 * t * (1 - t)) * L * 2.0 / 3.0)
