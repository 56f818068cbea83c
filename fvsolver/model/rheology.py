"""Rheology laws mu1(I), N1(I), N2(I) and the steady inertial number of (4.13).

Each law is a registered :class:`fvsolver.laws.LawType` (one file per law in
:mod:`fvsolver.laws`), which gives its NumPy value (the reference implementation), derivative,
inverse and its numba kernels over the same packed parameters. :class:`Law` is one law with
its parameters; :func:`make_law` builds it from a case-file table.

The stress coefficients of the leading-order stress (4.5)-(4.8) are

    A = 1 - (2 N1 + N2)/3,   B = 1 + (N1 + 2 N2)/3,   C = 1 + (N1 - N2)/3,

so that sigma_xx - sigma_zz = N1 p and sigma_zz - sigma_yy = N2 p (4.9)-(4.10).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

import numpy as np

from fvsolver.errors import InputError, PhysicsError
from fvsolver.laws import I_MAX, I_MIN, N_GRID, REGISTRY, LawType, bracket_roots
from fvsolver.laws.barker_gray import constants as barker_gray_constants
from fvsolver.laws.barker_gray import well_posedness as barker_gray_well_posedness
from fvsolver.spec import REQUIRED

__all__ = ["I_MAX", "I_MIN", "N_GRID", "Law", "Rheology", "SteadyState", "allowed_laws",
           "barker_gray_constants", "barker_gray_well_posedness", "bracket_roots",
           "law_parameters", "make_law", "make_rheology"]

COEFFICIENTS = ("mu1", "N1", "N2")


def law_parameters(name: str) -> tuple[str, ...]:
    """The parameters of law ``name``, in the order they are packed for the kernels."""
    return tuple(REGISTRY[name].parameters)


def allowed_laws(coefficient: str) -> tuple[str, ...]:
    """The registered laws that ``coefficient`` (mu1, N1 or N2) accepts."""
    return tuple(n for n, t in REGISTRY.items() if coefficient in t.coefficients)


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
    def kind(self) -> type[LawType]:
        """The law's type (its file in :mod:`fvsolver.laws`)."""
        return REGISTRY[self.name]

    @property
    def code(self) -> int:
        return self.kind.code

    @property
    def is_constant(self) -> bool:
        return self.kind.is_constant(self.params)

    @property
    def is_zero(self) -> bool:
        return self.is_constant and float(self(1.0)) == 0.0

    def __call__(self, inertial):
        """Value at ``inertial`` (scalar or array), NumPy reference implementation."""
        out = self.kind.value(self, np.asarray(inertial, dtype=float))
        return out if out.ndim else float(out)

    def derivative(self, inertial):
        """d(value)/dI at ``inertial``, analytic (NumPy)."""
        out = self.kind.derivative(self, np.asarray(inertial, dtype=float))
        return out if out.ndim else float(out)

    def inverse(self, value: float) -> float | None:
        """The inertial number I > 0 with law(I) = value, or None if there is none.

        Analytic where the law gives it (``linear``, ``jop``); bracketed on a log grid
        otherwise (no monotonicity assumed).
        """
        return self.kind.inverse(self, value)

    def asymptote(self) -> tuple[float, float]:
        """(c, k): the law ~ c I^k as I -> infinity."""
        return self.kind.asymptote(self.params)

    def scaled(self, s: float) -> Law:
        """The law s N(I) (for laws linear in their ``scaled_parameters``)."""
        if not self.kind.scaled_parameters:
            raise ValueError(f"law {self.name!r} cannot be scaled")
        params = dict(self.params)
        for k in self.kind.scaled_parameters:
            params[k] = s * params[k]
        return Law(self.name, params, self.kind.pack(params))

    def to_dict(self) -> dict:
        return {"law": self.name, **self.params}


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
    allowed = allowed_laws(coefficient)
    name = spec.get("law")
    if name is None:
        raise InputError(f"missing 'law'; allowed: {', '.join(allowed)}", key=key)
    if name not in allowed:
        raise InputError(
            f"law = {name!r} is not allowed for {coefficient}{_close(str(name), allowed)}; "
            f"allowed: {', '.join(allowed)}",
            key=key,
        )
    kind = REGISTRY[name]
    names = tuple(kind.parameters)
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
    for k, p in kind.parameters.items():
        if k not in params and p.default is not REQUIRED:
            params[k] = float(p.default)
    missing = [k for k in names if k not in params]
    if missing:
        raise InputError(f"law {name!r} needs {', '.join(missing)}", key=key)
    for k, p in kind.parameters.items():
        if (p.lo is not None and (params[k] <= p.lo if p.lo_open else params[k] < p.lo)) or (
                p.hi is not None and (params[k] >= p.hi if p.hi_open else params[k] > p.hi)):
            raise InputError(f"{k} = {params[k]}: must be {p.allowed()}", key=key)
    why = kind.check(params)
    if why:
        raise InputError(why, key=key)
    return Law(name, params, kind.pack(params))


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
