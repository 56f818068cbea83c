"""Channel cross-sections b(y) with first and second derivatives.

Dimensionless shapes follow (3.19): y in units of W, b in units of H, normalised so that a
symmetric shape has b(0) = 0 and b(+-1/2) = 1 (H = b(W/2), eq. 3.17). Dimensional shapes are
in metres; :func:`fvsolver.model.scales.nondimensionalise` turns them into dimensionless ones.

Every channel offers ``b``, ``b_y``, ``b_yy`` on arrays, the lowest point ``y_bottom`` and the
contact lines of a fill level, ``contact_lines(level)``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import ClassVar

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from fvsolver.errors import InputError
from fvsolver.model.shapes import SHAPES
from fvsolver.spec import Spec


class Channel:
    """Base class: subclasses define ``b``, ``b_y``, ``b_yy`` and ``y_bottom``.

    A subclass that sets ``name`` and ``parameters`` is a shape of case files: defining it
    registers it (``__init_subclass__``) for case files, ``check``, the solvers and the docs.
    ``parameters`` is a pair (dimensionless, dimensional) of ``{key: Spec}``; :meth:`build`
    makes the channel from the resolved keys and :meth:`validate` checks them together.
    """

    name = "channel"
    #: (dimensionless, dimensional) parameters, ``{key: Spec}`` each
    parameters: ClassVar[tuple[dict[str, Spec], dict[str, Spec]]]
    symmetric = False
    bounded = True  # False for the laterally periodic flat bed
    domain = (-math.inf, math.inf)
    y_bottom = 0.0

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__ and "parameters" in cls.__dict__:
            SHAPES[cls.name] = cls

    @classmethod
    def build(cls, params: dict, dimensional: bool, case_dir: Path) -> Channel:
        """The channel of the resolved parameters (``shape`` left out)."""
        return cls(**params)

    @classmethod
    def validate(cls, params: dict) -> tuple[str, str] | None:
        """(key, why) when the parameters are not allowed together, else None."""
        return None

    def b(self, y):
        raise NotImplementedError

    def b_y(self, y):
        raise NotImplementedError

    def b_yy(self, y):
        raise NotImplementedError

    @property
    def b_bottom(self) -> float:
        return float(self.b(self.y_bottom))

    def max_level(self) -> float:
        """Highest fill level that stays inside the described part of the channel."""
        lo, hi = self.domain
        if math.isinf(lo) and math.isinf(hi):
            return math.inf
        return float(min(self.b(lo), self.b(hi)))

    def contact_lines(self, level: float) -> tuple[float, float]:
        """The two points where b(y) = ``level`` bounding the wet interval around the bottom.

        Searched outward from the lowest point, so a wetted region is always one interval.
        """
        if not level > self.b_bottom:
            raise InputError(f"fill level {level:g} is not above the channel bottom "
                             f"{self.b_bottom:g}")
        return self._crossing(level, -1), self._crossing(level, +1)

    def _crossing(self, level: float, direction: int) -> float:
        y0 = self.y_bottom
        limit = self.domain[1] if direction > 0 else self.domain[0]
        span = 1e3 if math.isinf(limit) else abs(limit - y0)
        # march outward on a geometric-then-uniform grid until b exceeds the level
        steps = np.concatenate([np.geomspace(1e-6, 1.0, 60), np.linspace(1.0, 1e3, 4000)[1:]])
        steps = steps[steps < span]
        steps = np.append(steps, span)
        ys = y0 + direction * steps
        vals = np.asarray(self.b(ys)) - level
        above = np.nonzero(vals >= 0)[0]
        if above.size == 0:
            side = "right" if direction > 0 else "left"
            raise InputError(
                f"the {self.name} channel never reaches the fill level b = {level:.6g} on the "
                f"{side} side (within y = {ys[-1]:.6g}): the flow would overflow it",
                key="channel.shape",
            )
        k = above[0]
        a = y0 if k == 0 else ys[k - 1]
        return float(brentq(lambda y: float(self.b(y)) - level, a, ys[k], xtol=1e-15, rtol=1e-15))


_COEFFICIENTS = Spec("list", doc="polynomial: b = sum c_k y^k")
_EXPONENT = Spec("float", 2.0, lo=2.0, lo_open=False, doc="power: b = |2y|^n")
_TABLE = {"file": Spec("str", doc="table: CSV with columns y,b"),
          "smoothing": Spec("float", None, lo=0.0, lo_open=False,
                            doc="table: spline penalty (default: by cross-validation)")}


class Parabola(Channel):
    """b = y^2 / (2 R) (dimensional, R = ``radius``) or b = 4 y^2 (R = 1/8, dimensionless)."""

    name = "parabola"
    symmetric = True
    parameters = ({}, {"radius_m": Spec("float", lo=0.0,
                                        doc="parabola, dimensional: b = y^2/(2R)")})

    @classmethod
    def build(cls, params, dimensional, case_dir):
        return cls(params["radius_m"]) if dimensional else cls()


    def __init__(self, radius: float = 0.125):
        self.radius = radius

    def b(self, y):
        return np.asarray(y) ** 2 / (2 * self.radius)

    def b_y(self, y):
        return np.asarray(y) / self.radius

    def b_yy(self, y):
        return np.full_like(np.asarray(y, dtype=float), 1 / self.radius)


class Polynomial(Channel):
    """b = sum_k c_k y^k; asymmetric shapes allowed."""

    name = "polynomial"
    parameters = ({"coefficients": _COEFFICIENTS}, {"coefficients": _COEFFICIENTS})

    @classmethod
    def validate(cls, params):
        if len(params["coefficients"]) < 3:
            return "coefficients", (f"{params['coefficients']!r} is not allowed; allowed: at "
                                    "least 3 coefficients [c0, c1, c2, ...] (degree >= 2)")
        return None


    def __init__(self, coefficients):
        c = np.asarray(coefficients, dtype=float)
        self.p = np.polynomial.Polynomial(c)
        self.dp = self.p.deriv(1)
        self.ddp = self.p.deriv(2)
        self.symmetric = bool(np.all(c[1::2] == 0))
        minima = self._minima()
        if not minima:
            raise InputError(
                f"coefficients = {list(map(float, c))}: b(y) has no local minimum, so it holds "
                "no flow; give a polynomial with a well (for example [0, 0.5, 4])",
                key="channel.coefficients",
            )
        self.y_bottom = float(min(minima, key=lambda y: self.p(y)))

    def _minima(self) -> list[float]:
        """Local minima of b: critical points where b rises on both sides.

        A multiple root of b' (16 y^4 has b' = 64 y^3) comes out of ``roots`` as a cluster
        with imaginary parts of order (machine eps)^(1/m), so the roots are taken as real
        within 1e-2, and each candidate is tested by the values beside it rather than by
        b'' > 0 (which is 0 at a flat-bottomed well), then refined by a bounded search.
        """
        if self.dp.degree() < 1:
            return []
        crit = self.dp.roots()
        crit = np.sort(crit[np.abs(crit.imag) < 1e-2 * (1 + np.abs(crit))].real)
        out = []
        for y in crit:  # every candidate is validated by the values beside it
            h = 1e-3 * (1 + abs(y))
            if self.p(y - h) > self.p(y) and self.p(y + h) > self.p(y):
                if self.ddp(y) > 1e-6 * max(1.0, float(np.max(np.abs(self.p.coef)))):
                    out.append(float(y))  # a simple root of b': exact
                    continue
                res = minimize_scalar(lambda t: float(self.p(t)), bounds=(y - h, y + h),
                                      method="bounded", options={"xatol": 1e-12})
                if not any(abs(res.x - o) < 2 * h for o in out):
                    out.append(float(res.x))
        return out

    def b(self, y):
        return self.p(np.asarray(y, dtype=float))

    def b_y(self, y):
        return self.dp(np.asarray(y, dtype=float))

    def b_yy(self, y):
        return self.ddp(np.asarray(y, dtype=float))


class Cosine(Channel):
    """b = a (1 - cos(2 pi y / lambda)); dimensionless: a = 1 / (1 - cos(pi / lambda)).

    The contact lines must lie inside |y| < lambda / 2 (the crests).
    """

    name = "cosine"
    symmetric = True
    parameters = ({"wavelength": Spec("float", 2.0, lo=1.0, doc="cosine, dimensionless")},
                  {"amplitude_m": Spec("float", lo=0.0, doc="cosine, dimensional"),
                   "wavelength_m": Spec("float", lo=0.0, doc="cosine, dimensional")})

    @classmethod
    def build(cls, params, dimensional, case_dir):
        if dimensional:
            return cls(params["wavelength_m"], params["amplitude_m"])
        return cls(params["wavelength"])


    def __init__(self, wavelength: float, amplitude: float | None = None):
        self.k = 2 * math.pi / wavelength
        self.a = amplitude if amplitude is not None else 1 / (1 - math.cos(math.pi / wavelength))
        self.domain = (-wavelength / 2, wavelength / 2)

    def b(self, y):
        return self.a * (1 - np.cos(self.k * np.asarray(y)))

    def b_y(self, y):
        return self.a * self.k * np.sin(self.k * np.asarray(y))

    def b_yy(self, y):
        return self.a * self.k**2 * np.cos(self.k * np.asarray(y))


class Power(Channel):
    """b = D |y / L|^n; dimensionless: D = 1, L = 1/2, so b = |2 y|^n. Needs n >= 2."""

    name = "power"
    symmetric = True
    parameters = ({"exponent": _EXPONENT},
                  {"exponent": _EXPONENT,
                   "depth_m": Spec("float", lo=0.0, doc="power, dimensional"),
                   "half_width_m": Spec("float", lo=0.0, doc="power, dimensional")})

    @classmethod
    def build(cls, params, dimensional, case_dir):
        if dimensional:
            return cls(params["exponent"], params["depth_m"], params["half_width_m"])
        return cls(params["exponent"])


    def __init__(self, exponent: float, depth: float = 1.0, half_width: float = 0.5):
        self.n, self.depth, self.half = exponent, depth, half_width

    def b(self, y):
        return self.depth * np.abs(np.asarray(y) / self.half) ** self.n

    def b_y(self, y):
        y = np.asarray(y, dtype=float)
        return self.depth * self.n / self.half * np.abs(y / self.half) ** (self.n - 1) * np.sign(y)

    def b_yy(self, y):
        y = np.asarray(y, dtype=float)
        n = self.n
        return self.depth * n * (n - 1) / self.half**2 * np.abs(y / self.half) ** (n - 2)


class Flat(Channel):
    """Unbounded flat bed b = 0 of depth 1 (laterally periodic, no contact lines)."""

    name = "flat"
    symmetric = True
    bounded = False
    parameters = ({}, {})


    def b(self, y):
        return np.zeros_like(np.asarray(y, dtype=float))

    b_y = b
    b_yy = b


class Table(Channel):
    """A measured section: columns ``y,b``, smoothed by a cubic smoothing spline.

    The spline is fitted in normalised units (y mapped to [-1, 1], b to [0, 1]);
    ``smoothing`` is its penalty lambda in those units (None: chosen by generalised
    cross-validation). The spline gives robust first and second derivatives.
    """

    name = "table"
    parameters = (_TABLE, _TABLE)

    @classmethod
    def build(cls, params, dimensional, case_dir):
        path = case_dir / params["file"]
        y, b = read_table(path)
        return cls(y, b, params.get("smoothing"), source=path.name)


    def __init__(self, y, b, smoothing: float | None = None, source: str = "table"):
        y = np.asarray(y, dtype=float)
        b = np.asarray(b, dtype=float)
        self.source = source
        # fit in normalised units (y in [-1, 1], b in [0, 1]) so that the smoothing, and the
        # cross-validation that chooses it, do not depend on the units of the table
        self._y0 = 0.5 * (y[0] + y[-1])
        self._ly = 0.5 * (y[-1] - y[0])
        self._b0 = float(np.min(b))
        self._lb = float(np.ptp(b)) or 1.0
        from scipy.interpolate import make_smoothing_spline  # measured sections only

        spline = make_smoothing_spline((y - self._y0) / self._ly, (b - self._b0) / self._lb,
                                       lam=smoothing)
        self._s0, self._s1, self._s2 = spline, spline.derivative(1), spline.derivative(2)
        self.domain = (float(y[0]), float(y[-1]))
        k = int(np.argmin(self.b(y)))
        lo, hi = y[max(k - 1, 0)], y[min(k + 1, y.size - 1)]
        res = minimize_scalar(lambda t: float(self.b(t)), bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12 * max(1.0, abs(y[-1] - y[0]))})
        self.y_bottom = float(res.x)
        if self.y_bottom <= y[0] or self.y_bottom >= y[-1] or k in (0, y.size - 1):
            raise InputError(
                f"{source}: the lowest point of the section lies at its end (y = {y[k]:g}); the "
                "table must span the whole wetted section, rising on both sides",
                key="channel.file",
            )

    def _t(self, y):
        return (np.asarray(y, dtype=float) - self._y0) / self._ly

    def b(self, y):
        return self._b0 + self._lb * self._s0(self._t(y))

    def b_y(self, y):
        return self._lb / self._ly * self._s1(self._t(y))

    def b_yy(self, y):
        return self._lb / self._ly**2 * self._s2(self._t(y))


def read_table(path: Path, key: str = "channel.file") -> tuple[np.ndarray, np.ndarray]:
    """Read a ``y,b`` CSV, checking columns, numbers and monotonic y."""
    if not path.is_file():
        raise InputError(f"file = '{path.name}': no such file (looked in {path.parent.name}/)",
                         key=key)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError as exc:
        raise InputError(f"{path.name} is not UTF-8 text ({exc.reason} at byte {exc.start})",
                         key=key) from None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise InputError(f"{path.name} is empty", key=key)
    header = [h.strip() for h in rows[0]]
    for col in ("y", "b"):
        if col not in header:
            raise InputError(f"{path.name} has columns {header}; it needs 'y' and 'b'", key=key)
    iy, ib = header.index("y"), header.index("b")
    try:
        data = np.array([[float(r[iy]), float(r[ib])] for r in rows[1:]])
    except (ValueError, IndexError) as exc:
        raise InputError(f"{path.name}: a row is not two numbers ({exc})", key=key) from None
    if data.shape[0] < 7:
        raise InputError(f"{path.name} has {data.shape[0]} rows; at least 7 are needed", key=key)
    if not np.all(np.isfinite(data)):
        raise InputError(f"{path.name} contains NaN or infinite values", key=key)
    if not np.all(np.diff(data[:, 0]) > 0):
        raise InputError(f"{path.name}: column y must be strictly increasing", key=key)
    return data[:, 0], data[:, 1]


def make_channel(table: dict, dimensional: bool, case_dir: Path) -> Channel:
    """Build a channel from a validated ``[channel]`` table (its registered shape's build)."""
    params = {k: v for k, v in table.items() if k != "shape"}
    return SHAPES[table["shape"]].build(params, dimensional, case_dir)
