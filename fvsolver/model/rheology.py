"""Rheology laws mu1(I), N1(I), N2(I) and the steady inertial number of (4.13).

Every law is evaluated here with NumPy (the reference implementation) and in
:mod:`fvsolver.kernels.laws` with numba, from the same packed parameters.

The stress coefficients of the leading-order stress (4.5)-(4.8) are

    A = 1 - (2 N1 + N2)/3,   B = 1 + (N1 + 2 N2)/3,   C = 1 + (N1 - N2)/3,

so that sigma_xx - sigma_zz = N1 p and sigma_zz - sigma_yy = N2 p (4.9)-(4.10).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from fvsolver.errors import InputError, PhysicsError
from fvsolver.kernels import laws as _k

#: Parameters of each law, in the order they are packed for the kernels.
LAW_PARAMETERS: dict[str, tuple[str, ...]] = {
    "constant": ("value",),
    "linear": ("a", "b"),
    "jop": ("mu_s", "mu_2", "I_0"),
    "barker-gray": ("mu_s", "mu_2", "I_0", "mu_inf", "alpha"),
    "saturating": ("a", "b", "I_s"),
}
LAW_CODES = {
    "constant": _k.CONSTANT,
    "linear": _k.LINEAR,
    "jop": _k.JOP,
    "barker-gray": _k.BARKER_GRAY,
    "saturating": _k.SATURATING,
}
#: Which laws each coefficient accepts (interface.md).
ALLOWED_LAWS = {
    "mu1": ("constant", "linear", "jop", "barker-gray", "saturating"),
    "N1": ("constant", "linear", "saturating"),
    "N2": ("constant", "linear", "saturating"),
}

# Search range for inertial numbers: roots are bracketed on a log grid over it.
I_MIN, I_MAX, N_GRID = 1e-9, 1e4, 4001


def _close(word: str, options) -> str:
    match = difflib.get_close_matches(word, list(options), n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""


@dataclass(frozen=True)
class Law:
    """One rheology law: ``name``, its parameters, and the packed array for the kernels."""

    name: str
    params: dict[str, float]
    packed: np.ndarray = field(repr=False, compare=False)

    @property
    def code(self) -> int:
        return LAW_CODES[self.name]

    @property
    def is_constant(self) -> bool:
        return self.name == "constant" or (
            self.name in ("linear", "saturating") and self.params["b"] == 0.0)

    @property
    def is_zero(self) -> bool:
        return self.is_constant and float(self(1.0)) == 0.0

    def __call__(self, inertial):
        """Value at ``inertial`` (scalar or array), NumPy reference implementation."""
        i = np.asarray(inertial, dtype=float)
        q = self.params
        if self.name == "constant":
            out = np.full_like(i, q["value"])
        elif self.name == "linear":
            out = q["a"] + q["b"] * i
        elif self.name == "jop":
            out = q["mu_s"] + (q["mu_2"] - q["mu_s"]) * i / (q["I_0"] + i)
        elif self.name == "saturating":
            out = q["a"] + q["b"] * i / (1 + i / q["I_s"])
        else:
            i_n, big_a = self.packed[5], self.packed[6]
            upper = _bg_upper(q, i)
            with np.errstate(divide="ignore", invalid="ignore"):
                lower = np.sqrt(q["alpha"] / np.log(big_a / np.maximum(i, 1e-300)))
            out = np.where(i >= i_n, upper, np.where(i > 0, lower, 0.0))
        return out if out.ndim else float(out)

    def derivative(self, inertial):
        """d(value)/dI at ``inertial``, analytic (NumPy)."""
        i = np.asarray(inertial, dtype=float)
        q = self.params
        if self.name == "constant":
            out = np.zeros_like(i)
        elif self.name == "linear":
            out = np.full_like(i, q["b"])
        elif self.name == "jop":
            out = (q["mu_2"] - q["mu_s"]) * q["I_0"] / (q["I_0"] + i) ** 2
        elif self.name == "saturating":
            out = q["b"] / (1 + i / q["I_s"]) ** 2
        else:
            i_n, big_a = self.packed[5], self.packed[6]
            upper = _bg_upper_derivative(q, i)
            with np.errstate(divide="ignore", invalid="ignore"):
                ell = np.log(big_a / np.maximum(i, 1e-300))
                lower = 0.5 * np.sqrt(q["alpha"] / ell) / (i * ell)
            out = np.where(i >= i_n, upper, np.where(i > 0, lower, 0.0))
        return out if out.ndim else float(out)

    def inverse(self, value: float) -> float | None:
        """The inertial number I > 0 with law(I) = value, or None if there is none.

        Analytic for ``linear`` and ``jop``; bracketed on a log grid otherwise (the law is
        increasing for every admissible parameter set, which the bracketing does not assume).
        """
        q = self.params
        if self.name == "constant":
            return None
        if self.name == "linear":
            if q["b"] == 0.0:
                return None
            i = (value - q["a"]) / q["b"]
            return i if i > 0 else None
        if self.name == "jop":
            if not q["mu_s"] < value < q["mu_2"]:
                return None
            return q["I_0"] * (value - q["mu_s"]) / (q["mu_2"] - value)
        roots = bracket_roots(lambda i: self(i) - value)
        return roots[0] if roots else None

    def to_dict(self) -> dict:
        return {"law": self.name, **self.params}


def _bg_upper(q, i):
    return (q["mu_s"] * q["I_0"] + q["mu_2"] * i + q["mu_inf"] * i**2) / (q["I_0"] + i)


def _bg_upper_derivative(q, i):
    num = q["mu_s"] * q["I_0"] + q["mu_2"] * i + q["mu_inf"] * i**2
    den = q["I_0"] + i
    return ((q["mu_2"] + 2 * q["mu_inf"] * i) * den - num) / den**2


def barker_gray_well_posedness(q: dict, inertial):
    """Barker & Gray (2017) eq. (3.9): F = 4x^2 - 4x + mu^2 (1 - x/2)^2, x = I mu'/mu.

    Evaluated with the unregularised law (the I >= I_N branch). The law is well-posed where
    F < 0; I_N is the lowest root, where F changes sign from + to -.
    """
    i = np.asarray(inertial, dtype=float)
    mu = _bg_upper(q, i)
    x = i * _bg_upper_derivative(q, i) / mu
    return 4 * x**2 - 4 * x + mu**2 * (1 - x / 2) ** 2


def barker_gray_constants(q: dict) -> tuple[float, float]:
    """I_N (lowest root of the well-posedness function) and A of the regularised branch."""
    roots = bracket_roots(lambda i: barker_gray_well_posedness(q, i), I_MIN, 10.0)
    falling = [r for r in roots if barker_gray_well_posedness(q, r * 1.001) < 0]
    if not falling:
        raise InputError(
            f"barker-gray parameters {q} give no well-posed range of I "
            "(4x^2 - 4x + mu^2 (1 - x/2)^2 never becomes negative for 1e-9 < I < 10)",
            key="rheology.mu1",
        )
    i_n = falling[0]
    mu_n = float(_bg_upper(q, i_n))
    big_a = i_n * math.exp(q["alpha"] * (q["I_0"] + i_n) ** 2 / (mu_n * (q["I_0"] + i_n)) ** 2)
    return i_n, big_a


def bracket_roots(fun, lo: float = I_MIN, hi: float = I_MAX, n: int = N_GRID) -> list[float]:
    """All sign changes of ``fun`` on a log grid over [lo, hi], each refined with brentq.

    Never assumes monotonicity (design fact 7).
    """
    grid = np.logspace(math.log10(lo), math.log10(hi), n)
    vals = np.asarray(fun(grid), dtype=float)
    roots = []
    for k in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) <= 0)[0]:
        a, b = grid[k], grid[k + 1]
        fa, fb = vals[k], vals[k + 1]
        if fa == 0.0:
            r = a
        elif fb == 0.0:
            continue  # counted as the left end of the next interval
        else:
            r = brentq(lambda x: float(fun(x)), a, b, xtol=1e-15, rtol=1e-15, maxiter=200)
        if not roots or abs(r - roots[-1]) > 1e-12 * r:
            roots.append(float(r))
    return roots


def make_law(spec, coefficient: str) -> Law:
    """Build a law from its case-file table ``{law = "jop", mu_s = ..., ...}``.

    ``coefficient`` is ``mu1``, ``N1`` or ``N2``; errors name ``rheology.<coefficient>``.
    """
    key = f"rheology.{coefficient}"
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        spec = {"law": "constant", "value": float(spec)}
    if not isinstance(spec, dict):
        raise InputError(
            f"{spec!r} is not a law table; expected e.g. {{ law = \"constant\", value = 0.1 }}",
            key=key
        )
    allowed = ALLOWED_LAWS[coefficient]
    name = spec.get("law")
    if name is None:
        raise InputError(f"missing 'law'; allowed: {', '.join(allowed)}", key=key)
    if name not in allowed:
        raise InputError(
            f"law = {name!r} is not allowed for {coefficient}{_close(str(name), allowed)}; "
            f"allowed: {', '.join(allowed)}",
            key=key,
        )
    names = LAW_PARAMETERS[name]
    params: dict[str, float] = {}
    for k, v in spec.items():
        if k == "law":
            continue
        if k not in names:
            raise InputError(
                f"unknown parameter {k!r} for law {name!r}{_close(k, names)}; "
                f"expected: {', '.join(names)}",
                key=key,
            )
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{k} = {v!r}: must be a finite number", key=key)
        params[k] = float(v)
    missing = [k for k in names if k not in params]
    if missing:
        raise InputError(f"law {name!r} needs {', '.join(missing)}", key=key)
    _check_law(name, params, key)
    packed = np.array([params[k] for k in names], dtype=np.float64)
    if name == "barker-gray":
        i_n, big_a = barker_gray_constants(params)
        packed = np.append(packed, [i_n, big_a])
    return Law(name, params, packed)


def _check_law(name: str, q: dict, key: str) -> None:
    def bad(msg):
        raise InputError(msg, key=key)

    if name in ("jop", "barker-gray"):
        if not q["mu_s"] > 0:
            bad(f"mu_s = {q['mu_s']}: must be > 0")
        if not q["mu_2"] > q["mu_s"]:
            bad(f"mu_2 = {q['mu_2']}: must be > mu_s = {q['mu_s']}")
        if not q["I_0"] > 0:
            bad(f"I_0 = {q['I_0']}: must be > 0")
    if name == "saturating" and not q["I_s"] > 0:
        bad(f"I_s = {q['I_s']}: must be > 0 (the law a + b I/(1 + I/I_s) saturates at "
            "a + b I_s for I >> I_s)")
    if name == "barker-gray":
        if not q["mu_inf"] >= 0:
            bad(f"mu_inf = {q['mu_inf']}: must be >= 0")
        if not q["alpha"] > 0:
            bad(f"alpha = {q['alpha']}: must be > 0")


@dataclass(frozen=True)
class Rheology:
    """mu1(I), N1(I), N2(I) with the derived coefficients A, B, C of (4.6)-(4.8)."""

    mu1: Law
    N1: Law
    N2: Law

    @property
    def has_normal_stresses(self) -> bool:
        """False when N1 = N2 = 0 identically (the second-order terms can be skipped)."""
        return not (self.N1.is_zero and self.N2.is_zero)

    def kernel_args(self) -> tuple:
        """(code, packed) of mu1, N1 and N2 in turn: the law arguments of every kernel."""
        return (self.mu1.code, self.mu1.packed, self.N1.code, self.N1.packed,
                self.N2.code, self.N2.packed)

    def A(self, i):
        return 1 - (2 * self.N1(i) + self.N2(i)) / 3

    def B(self, i):
        return 1 + (self.N1(i) + 2 * self.N2(i)) / 3

    def C(self, i):
        return 1 + (self.N1(i) - self.N2(i)) / 3

    def surface_ratio(self, i) -> float:
        """r = s_y / b_y = 5 N2 / (5 N2 + 4 C) of (4.33)."""
        n2 = self.N2(i)
        return 5 * n2 / (5 * n2 + 4 * self.C(i))

    def characteristic_inertial_number(self, theta: float) -> float:
        """I_char = mu1^{-1}(tan theta), eq. (3.15)."""
        value = self.mu1.inverse(math.tan(theta))
        if value is None:
            raise PhysicsError(
                f"mu1 law {self.mu1.to_dict()} never equals tan(theta) = {math.tan(theta):.6g} "
                f"(theta = {math.degrees(theta):.6g} deg), so the scale I_char = "
                "mu1^-1(tan theta) of (3.15) does not exist; choose a slope inside the range "
                "of mu1 or a law that reaches it",
                key="flow.theta_deg",
            )
        return value

    def steady_inertial_number(self, theta: float) -> SteadyState:
        """Solve (4.13) mu1(I)/C(I) = tan(theta) by bracketing on a log grid.

        Roots are sign changes of g(I) = mu1(I) - C(I) tan(theta) (C > 0 there). The physical
        root is one where mu1/C crosses tan(theta) from below (g' > 0); any other root is
        reported as the unstable branch (design fact 7).
        """
        t = math.tan(theta)

        def g(i):
            return self.mu1(i) - self.C(i) * t

        roots = bracket_roots(g)
        roots = [r for r in roots if self.C(r) > 0]
        rising = []
        for r in roots:
            d = self.mu1.derivative(r) - t * (self.N1.derivative(r) - self.N2.derivative(r)) / 3
            if d > 0:
                rising.append(r)
        if not rising:
            raise PhysicsError(
                f"no steady uniform flow: mu1(I)/C(I) = tan(theta) = {t:.6g} has no root on the "
                f"physical branch for {I_MIN:g} < I < {I_MAX:g} (roots found: "
                f"{[float(f'{r:.6g}') for r in roots] or 'none'}); change the slope or the laws",
                key="flow.theta_deg",
            )
        i0 = rising[0]
        c = float(self.C(i0))
        n2 = float(self.N2(i0))
        if not 5 * n2 + 4 * c > 0:
            raise PhysicsError(
                f"5 N2 + 4 C = {5 * n2 + 4 * c:.6g} <= 0 at I0 = {i0:.6g} (N2 = {n2:.6g}, "
                f"C = {c:.6g}): the surface relation (4.33) has no bounded solution; "
                "|N2| must be smaller",
                key="rheology.N2",
            )
        others = [r for r in roots if r != i0]
        return SteadyState(i0, tuple(roots), tuple(others))


@dataclass(frozen=True)
class SteadyState:
    """Result of :meth:`Rheology.steady_inertial_number`."""

    I0: float
    roots: tuple[float, ...]
    other_roots: tuple[float, ...]

    @property
    def note(self) -> str:
        if not self.other_roots:
            return "unique root"
        return (
            f"{len(self.roots)} roots of mu1/C = tan(theta): "
            f"{', '.join(f'{r:.6g}' for r in self.roots)};"
            f" using I0 = {self.I0:.6g} (mu1/C rising through tan(theta))"
        )


def make_rheology(table: dict) -> Rheology:
    """Build from the ``[rheology]`` table; N1 and N2 default to zero."""
    zero = {"law": "constant", "value": 0.0}
    return Rheology(
        mu1=make_law(table["mu1"], "mu1"),
        N1=make_law(table.get("N1", zero), "N1"),
        N2=make_law(table.get("N2", zero), "N2"),
    )
