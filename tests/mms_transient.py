"""A manufactured time-dependent solution for the transient (docs/numerics.md section 14),
derived in sympy from the paper's equations, independent of the package's residual.

The geometry and the laws are those of tests/mms_full.py (cubic base, contact lines where
b = C0, constant laws, delta = 0.2, eps = 0.3, Fr = 1.5); the stress and the steady parts of
the momentum residual are that file's transcription of (3.6) and (3.24)-(3.26), evaluated on
the jet of the time-dependent fields below. With h0 = (1 - R)(C0 - b) the steady depth,
xi = (y - y_l)/L and sigma = (z - b)/h:

    h   = h0 (1 + a(t) (xi - c_g)),        s = b + h,     c_g = int h0 xi dy / int h0 dy
    Psi = -(a'(t) / eps) int_{y_l}^{y} h0 (xi - c_g) dy'          (the surface stream value)
    psi = B(t) xi^2 (1 - xi)^2 sigma^2 (1 - sigma) h + Psi sigma^2 (3 - 2 sigma)
    v   = psi_z,  w = -eps psi_y,  u = U(t) 2 xi (1 - xi) sigma (2 - sigma),
    p   = (s - z)(1 + 0.3 P(t) xi sigma) / C

with q(t) = sin(OMEGA t / 2)^4: a(t) = A_S q, B(t) = A_PSI (1 + 0.3 q), U(t) = 1 + 0.3 q,
P(t) = 1 + 0.5 q. At t = 0 (q and its first three derivatives vanish; v and w hold a', so
their time derivatives hold a'') the fields are tests/mms_full.py's steady solution
and every time derivative vanishes, so the discrete steady solution of that problem is an
exactly consistent start (no initial layer that would depend on dt). Then

- continuity eps v_y + w_z = 0 holds exactly (a stream function);
- the kinematic condition holds exactly: psi = Psi on the surface, so w - eps v s_y =
  -eps dPsi/dy = a' h0 (xi - c_g) = s_t. The surface moves (ds/dt is carried by the
  velocities, not by a source: the package's kinematic and continuity rows take none);
- the area int h dy is constant (c_g), as it must be (Psi = 0 at both contact lines);
- u, v, w vanish on the base and at the contact lines (Psi = O(xi^2) there), p on the surface.

The **contact lines are fixed**. A moving contact line is material: its speed is the
depth-averaged v there, v_bar = -(1/eps) int h_t dy / h -> y_l'/eps != 0, while the scheme
sets v = 0 on the contact-line faces (docs/numerics.md section 12). A manufactured solution
with moving contact lines is therefore not a solution of the discrete model's boundary
conditions; the edge columns would carry an error that does not vanish (v_y ~ v_bar / dxi
in the edge column's strain rate).

Sources (what :meth:`TransientManufactured.sources` returns, added to the momentum rows):
S = Fr^2 f_t|_(y,z) - (the steady residual of (3.24)-(3.26)) at each equation's point at
time t, on the u, v and interior w rows (the package's DAE: Fr^2 f_t = R + S); the top half
cells (pressure rows, z-momentum at the top centres) carry no time derivative in the DAE, so
their source is the steady one, minus the residual. Fr^2 u_t, v_t, w_t are the Eulerian
derivatives at fixed (y, z), in sympy.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import sympy as sym

from . import mms_full as mf

A_S = 0.4  # amplitude of the surface's oscillation (h changes by up to ~25 %)
OMEGA = 3.0  # angular frequency (period 2.1 time units)
#: the sympy work, lambdified to NumPy source, for the fingerprint of this file
CACHE = Path(__file__).with_name("data") / "mms_transient_generated.json"


def _fields():
    """The sympy fields of (y, z, t), and the symbols."""
    _, y_left, y_right = mf._geometry()
    y, z, t = sym.symbols("y z t", real=True)
    b = sum(c * y**k for k, c in enumerate(mf.COEFFS))
    h0 = (1 - mf.R) * (mf.C0 - b)
    L = y_right - y_left
    xi = (y - y_left) / L
    cg = float(sym.integrate(h0 * xi, (y, y_left, y_right)) / sym.integrate(h0, (y, y_left,
                                                                              y_right)))
    q = sym.sin(OMEGA * t / 2) ** 4  # q = q' = q'' = q''' = 0 at t = 0: the steady solution
    a = A_S * q
    bt = mf.A_PSI * (1 + sym.Rational(3, 10) * q)
    ut = 1 + sym.Rational(3, 10) * q
    pt = 1 + sym.Rational(1, 2) * q
    h = h0 * (1 + a * (xi - cg))
    s = b + h
    sg = (z - b) / h
    yy = sym.Symbol("yy", real=True)
    core = sym.integrate((h0 * (xi - cg)).subs(y, yy), (yy, y_left, y))
    psi_s = -sym.diff(a, t) / mf.EPS * core
    psi = bt * xi**2 * (1 - xi) ** 2 * sg**2 * (1 - sg) * h + psi_s * sg**2 * (3 - 2 * sg)
    cc = 1 + (mf.LAWS["N1"] - mf.LAWS["N2"]) / 3
    fields = {"u": ut * 2 * xi * (1 - xi) * sg * (2 - sg),
              "v": sym.diff(psi, z),
              "w": -mf.EPS * sym.diff(psi, y),
              "p": (s - z) * (1 + sym.Rational(3, 10) * pt * xi * sg) / cc}
    return (y, z, t), fields, s, psi_s, core


def _generate() -> dict:
    """The sympy work (about a minute): {name: NumPy source of a lambdified function}."""
    import inspect

    (y, z, t), fields, s, psi_s, core = _fields()
    jet = mf._jet_symbols()
    exprs = {}
    for (f, a, b) in jet:
        if a + b == 0:
            exprs[(f, a, b)] = fields[f]
        elif a > 0:
            exprs[(f, a, b)] = sym.diff(exprs[(f, a - 1, b)], y)
        else:
            exprs[(f, a, b)] = sym.diff(exprs[(f, a, b - 1)], z)
    jet_f = sym.lambdify((y, z, t), [exprs[k] for k in jet], "numpy", cse=True)
    dt_f = sym.lambdify((y, z, t), [sym.diff(fields[f], t) for f in "uvw"], "numpy", cse=True)
    s_f = sym.lambdify((y, t), s, "numpy")
    st_f = sym.lambdify((y, t), sym.diff(s, t), "numpy")
    # the kinematic condition and the area, checked symbolically at the surface
    kin = (fields["w"] - mf.EPS * fields["v"] * sym.diff(s, y)).subs(z, s) - sym.diff(s, t)
    kin_f = sym.lambdify((y, t), kin, "numpy")
    funcs = {"jet": jet_f, "dt": dt_f, "s": s_f, "st": st_f, "kin": kin_f}
    return {name: inspect.getsource(f) for name, f in funcs.items()}


def fingerprint() -> str:
    """Hash of this file and of tests/mms_full.py: CACHE is valid for them only."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(Path(mf.__file__).read_bytes())
    return h.hexdigest()[:16]


def write_cache() -> Path:
    """Regenerate CACHE (``tests/data/make_mms_full.py`` calls this too)."""
    data = {"generated by": "tests/data/make_mms_full.py from tests/mms_transient.py",
            "fingerprint": fingerprint(), "sources": _generate()}
    CACHE.write_text(json.dumps(data, indent=1) + "\n")
    return CACHE


@functools.cache
def _build(fresh: bool = False):
    sources = None
    if not fresh and CACHE.exists():
        data = json.loads(CACHE.read_text())
        if data["fingerprint"] == fingerprint():
            sources = data["sources"]
    if sources is None:
        sources = _generate()
    out = []
    for name in ("jet", "dt", "s", "st", "kin"):
        ns: dict = {}
        exec("from numpy import *", ns)
        exec(sources[name], ns)
        out.append(ns["_lambdifygenerated"])
    return (list(mf._jet_symbols()), *out)


class TransientManufactured:
    """Exact state and sources of the time-dependent manufactured solution on a grid."""

    def __init__(self, fresh: bool = False):
        self.steady = mf.manufactured()
        self.channel, self.y_left, self.y_right = self.steady.channel, self.steady.y_left, \
            self.steady.y_right
        self.rheology = self.steady.rheology
        self.jet_keys, self._jet, self._dt, self._s, self._st, self._kin = _build(fresh)
        self.eps, self.froude, self.theta, self.delta = mf.EPS, mf.FROUDE, mf.THETA, mf.DELTA

    def s(self, y, t):
        return np.asarray(self._s(np.asarray(y, dtype=float), t), dtype=float)

    def kinematic_defect(self, y, t):
        """w - eps v s_y - s_t on the surface (zero by construction)."""
        return np.asarray(self._kin(np.asarray(y, dtype=float), t), dtype=float)

    def jet(self, y, z, t):
        y, z = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(z, dtype=float))
        return [np.broadcast_to(np.asarray(a, dtype=float), y.shape)
                for a in self._jet(y, z, t)]

    def val(self, name, y, z, t):
        return self.jet(y, z, t)[self.jet_keys.index((name, 0, 0))]

    def lattice_points(self, kk, jj, n, ny, t):
        kk, jj = np.meshgrid(np.asarray(kk), np.asarray(jj), indexing="ij")
        y = self.y_left + (self.y_right - self.y_left) * jj / (2 * ny)
        b = self.channel.b(y)
        return y, b + kk / (2 * n) * (self.s(y, t) - b)

    def momentum(self, y, z, t):
        """The steady residual of (3.24)-(3.26) of the fields at time t (..., 3)."""
        jet = self.jet(y, z, t)
        flat = self.steady._f["parts"](*jet)
        shape = jet[0].shape
        return np.stack([sum(np.broadcast_to(np.asarray(flat[3 * k + i], dtype=float), shape)
                             for k in range(len(mf.TERMS))) for i in range(3)], axis=-1)

    def time_derivative(self, name, y, z, t):
        y, z = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(z, dtype=float))
        return np.broadcast_to(np.asarray(self._dt(y, z, t)["uvw".index(name)], dtype=float),
                               y.shape)

    def sources(self, n, ny, t) -> dict:
        pts = self.steady.equation_points(n, ny)  # for the index layout only
        kc, jc = 2 * np.arange(n) + 1, 2 * np.arange(ny) + 1
        kf, jf = 2 * np.arange(n - 1) + 2, 2 * np.arange(ny - 1) + 2
        fr2 = self.froude**2
        px = self.lattice_points(kc, jc, n, ny, t)
        py = self.lattice_points(kc, jf, n, ny, t)
        pz = self.lattice_points(np.append(kf, 2 * n - 1), jc, n, ny, t)
        out = {"x": fr2 * self.time_derivative("u", *px, t) - self.momentum(*px, t)[..., 0],
               "y": fr2 * self.time_derivative("v", *py, t) - self.momentum(*py, t)[..., 1]}
        sz = -self.momentum(*pz, t)[..., 2]
        sz[: n - 1] += fr2 * self.time_derivative("w", pz[0][: n - 1], pz[1][: n - 1], t)
        out["z"] = sz
        assert all(out[k].shape == pts[k][0].shape for k in "xyz")
        return out

    def exact_state(self, n, ny, t) -> dict:
        kc, jc = 2 * np.arange(n) + 1, 2 * np.arange(ny) + 1
        kf, jf = 2 * np.arange(n - 1) + 2, 2 * np.arange(ny - 1) + 2
        yc, _ = self.lattice_points([0], jc, n, ny, t)
        return {"u": self.val("u", *self.lattice_points(kc, jc, n, ny, t), t),
                "p": self.val("p", *self.lattice_points(kc, jc, n, ny, t), t),
                "v": self.val("v", *self.lattice_points(kc, jf, n, ny, t), t),
                "w": self.val("w", *self.lattice_points(kf, jc, n, ny, t), t),
                "s": self.s(yc[0], t), "yl": self.y_left, "yr": self.y_right}

    def area(self, t) -> float:
        """int (s - b) dy by Gauss-Legendre (constant in t by construction)."""
        x, wts = np.polynomial.legendre.leggauss(40)
        L = self.y_right - self.y_left
        yq = self.y_left + 0.5 * L * (x + 1)
        return float(0.5 * L * np.sum(wts * (self.s(yq, t) - self.channel.b(yq))))


@functools.cache
def transient_manufactured() -> TransientManufactured:
    return TransientManufactured()


PERIOD = 2 * math.pi / OMEGA
