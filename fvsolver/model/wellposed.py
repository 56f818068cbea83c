"""Are the laws admissible for the full problem? Decided from the laws alone, before solving.

Two questions, both answered on a dense log grid of the inertial number I:

1. **Can mu1/C carry the stress up to the free surface?** At the free surface p -> 0 while
   |D| stays finite wherever u_y != 0, so the local inertial number grows without bound
   there (up to the kernel's cap ``I_CAP``). A steady state needs a stress ratio of about
   tan(theta) at every depth: every I between I0 (the bulk) and the cap is reached somewhere
   near the surface, so mu1(I)/C(I) must stay >= tan(theta) over the whole range
   [I0, I_CAP], not only at I0 (design brief, fact 8). A law whose mu1/C falls back below
   tan(theta) (a Jop mu1 bounded by mu_2 with N1 or N2 linear in I, so that C grows without
   bound) has no steady state in the continuum problem; its discrete problem converges only
   on grids too coarse to resolve the surface layer. :func:`analyse` finds where mu1/C peaks,
   where it falls below tan(theta) and what would fix it.

   The scan covers [I0, I_CAP] (I_CAP = 1e4, the cap the stress kernel puts on I where
   p -> 0), but the continuum problem has no cap: beyond it the verdict comes from each law's
   behaviour as I -> infinity (``LawType.asymptote``: law ~ c I^k), so that it does not
   depend on where the cap sits. With C ~ c_C I^k_C and mu1 ~ c_mu I^k_mu, mu1/C tends to
   +infinity (k_mu > k_C), to 0 (k_mu < k_C: refused) or to c_mu/c_C (refused below
   tan(theta)); c_C < 0 means C reaches zero beyond the cap (refused). So a Jop mu1 (bounded)
   with N2 = a + b I, b < 0, is refused for every b, however small: mu1/C -> 0.

   The reserve mu1/C / tan(theta) - 1 at the cap matters too: in the surface layer the shear
   direction must satisfy cos(angle from the vertical) = tan(theta) C / mu1, so a small
   reserve forces a nearly vertical shear (a steep, thin surface layer). A reserve below
   ``FRAGILE_RESERVE`` is reported as fragile, not refused.

2. **Barker & Gray's criterion for the first-order law mu1(I)** (Barker et al. 2015, Barker &
   Gray 2017, their eq. 3.9): the incompressible mu(I) rheology is well-posed where
   F(I) = 4 x^2 - 4 x + mu^2 (1 - x/2)^2 < 0, x = I mu'(I)/mu(I). It is evaluated with the law
   as used (the regularised low-I branch of ``barker-gray`` included) and written per cell to
   ``solution.nc`` (``ill_posed``), so a user sees where a solution is fragile. It is the
   criterion of the first-order model, used here as a diagnostic: the second-order terms
   change it, and the full solver's steady equations do not become singular where it fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fvsolver.kernels.stress import I_CAP
from fvsolver.model.rheology import Law, Rheology, make_law

#: A reserve mu1/C / tan(theta) - 1 below this at the cap is reported as fragile.
FRAGILE_RESERVE = 0.02
#: The reserve the suggested fixes aim for at large I.
TARGET_RESERVE = 0.05
_N_GRID = 6001


#: static zones are expected where mu1(0)/C(0) is within this fraction below tan(theta)
STATIC_MARGIN = 0.10


def threshold_margin(rheology: Rheology, theta: float) -> float | None:
    """1 - mu1(0)/(C(0) tan theta): how far the slope is above the flow threshold of a law
    with a yield stress ratio mu1(0) > 0 (None for a law without one, e.g. Barker-Gray)."""
    mu0, c0 = float(rheology.mu1(0.0)), float(rheology.C(0.0))
    if not (mu0 > 0 and c0 > 0):
        return None
    return 1.0 - mu0 / (c0 * math.tan(theta))


def static_zones_expected(rheology: Rheology, theta: float) -> bool:
    """A yield stress ratio mu1(0)/C(0) within STATIC_MARGIN below tan(theta): where lateral
    shear lowers the basal stress ratio below it (the base of a deep centre) grains stop."""
    m = threshold_margin(rheology, theta)
    return m is not None and m < STATIC_MARGIN


def first_order_criterion(law: Law, inertial) -> np.ndarray:
    """Barker & Gray's F(I) = 4x^2 - 4x + mu^2 (1 - x/2)^2, x = I mu'/mu: < 0 is well-posed."""
    i = np.asarray(inertial, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = np.asarray(law(i), dtype=float)
        x = i * np.asarray(law.derivative(i), dtype=float) / mu
        f = 4 * x**2 - 4 * x + mu**2 * (1 - x / 2) ** 2
    return np.where(np.isfinite(f), f, np.inf)


def ill_posed_flag(law: Law, inertial) -> np.ndarray:
    """1 where the first-order criterion fails (F > 0) at the local I, else 0 (int8)."""
    i = np.minimum(np.asarray(inertial, dtype=float), I_CAP)
    return (first_order_criterion(law, i) > 0).astype(np.int8)


def first_order_window(law: Law, lo: float = 1e-6, hi: float = I_CAP) -> list[tuple]:
    """The intervals of I in [lo, hi] where the first-order criterion holds (F <= 0)."""
    grid = np.logspace(math.log10(lo), math.log10(hi), _N_GRID)
    good = first_order_criterion(law, grid) <= 0
    out, start = [], None
    for k, g in enumerate(good):
        if g and start is None:
            start = grid[k]
        if not g and start is not None:
            out.append((float(start), float(grid[k - 1])))
            start = None
    if start is not None:
        out.append((float(start), float(grid[-1])))
    return out


@dataclass(frozen=True)
class Analysis:
    """mu1/C against tan(theta) over [I0, I_CAP]; ratios are mu1/(C tan theta)."""

    theta: float
    I0: float
    I_peak: float
    ratio_peak: float
    I_fall: float | None  # first I > I0 where mu1/C falls below tan(theta)
    I_C_zero: float | None  # first I where C <= 0
    ratio_cap: float  # mu1/(C tan theta) at the cap
    ratio_min_tail: float  # the smallest ratio beyond the peak (the surface reserve)
    fixes: tuple[str, ...]
    window: tuple[tuple[float, float], ...]  # first-order well-posed intervals of mu1
    #: lim mu1/(C tan theta) as I -> infinity, from the laws' asymptotes (inf: rises)
    ratio_limit: float = math.inf
    #: True when the fall (or C = 0) lies beyond the cap, found from the asymptotes
    beyond_cap: bool = False

    @property
    def well_posed(self) -> bool:
        return self.I_fall is None and self.I_C_zero is None

    @property
    def fragile(self) -> bool:
        return self.well_posed and min(self.ratio_min_tail, self.ratio_limit) - 1 < \
            FRAGILE_RESERVE

    def i0_in_window(self) -> bool:
        return any(a <= self.I0 <= b for a, b in self.window)

    def summary(self) -> str:
        """One paragraph for ``check``."""
        t = math.tan(self.theta)
        head = (f"mu1/C over I0 = {self.I0:.4g} .. {I_CAP:g} (the kernel's cap): peaks at "
                f"I = {self.I_peak:.4g} ({self.ratio_peak * t:.4g} = {self.ratio_peak:.4f} "
                f"tan(theta)), {self.ratio_cap * t:.4g} at the cap, "
                + ("rising without bound" if math.isinf(self.ratio_limit) else
                   f"{self.ratio_limit * t:.4g}") + " as I -> infinity (the laws' asymptotes)")
        if not self.well_posed:
            verdict = "NOT admissible for the full solver: " + self.reason()
        elif self.fragile:
            verdict = (f"admissible but fragile: the reserve at large I is only "
                       f"{100 * (self.ratio_min_tail - 1):.2g} % (< "
                       f"{100 * FRAGILE_RESERVE:g} %)")
        else:
            verdict = (f"admissible for the full solver (reserve at large I "
                       f"{100 * (self.ratio_min_tail - 1):.3g} %)")
        win = ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in self.window) or "none"
        bg = (f"Barker-Gray first-order criterion for mu1: well-posed for I in {win}; I0 is "
              f"{'inside' if self.i0_in_window() else 'outside'} (diagnostic, written per "
              "cell as ill_posed in solution.nc)")
        m = self.margin
        stat = "" if m is None else (
            f"\nflow threshold mu1(0)/C(0) = {math.tan(self.theta) * (1 - m):.4g}: the slope is "
            f"{100 * m:.3g} % above it" + (
                "; static zones expected (the grains stop where lateral shear lowers the basal "
                "stress ratio below it): the full solver continues in the regularisation from "
                "1e-3 down to the case's value" if m < STATIC_MARGIN else ""))
        return f"{head}; {verdict}.\n{bg}{stat}"

    def reason(self) -> str:
        t = math.tan(self.theta)
        beyond = (f" (beyond the kernel's cap I = {I_CAP:g}: decided from the laws' behaviour "
                  "as I -> infinity, " + ("C ~ c I^k with c < 0" if self.ratio_limit < 0 else
                                          f"mu1/C -> {self.ratio_limit * t:.4g}")
                  + ")") if self.beyond_cap else ""
        if self.I_C_zero is not None and (self.I_fall is None or self.I_C_zero <= self.I_fall):
            return (f"C(I) = 1 + (N1 - N2)/3 reaches 0 at I = {self.I_C_zero:.4g}{beyond}, so "
                    "the normal stresses change sign near the free surface (where I grows "
                    "without bound)")
        return (f"mu1/C falls below tan(theta) = {t:.4g} at I = {self.I_fall:.4g}{beyond} "
                f"(it peaks "
                f"at I = {self.I_peak:.4g} with {self.ratio_peak * t:.4g}); I grows without "
                f"bound towards the free surface wherever u_y != 0 (up to the cap "
                f"{I_CAP:g}), so the surface layer cannot carry the stress and no steady "
                "state exists")

    def refusal(self) -> str:
        """The full message for an inadmissible law (exit 2)."""
        fixes = "; ".join(self.fixes) if self.fixes else (
            "use laws whose mu1/C stays above tan(theta) as I grows (a mu1 rising at large I, "
            "or N1, N2 that saturate)")
        return (f"the laws {self._laws_text} are not admissible for the full solver: "
                f"{self.reason()}. What would fix it: {fixes}. The asymptotic method uses only "
                "I0 and may still run them (method = \"asymptotic\", or the `asymptotic` "
                "command)")

    _laws_text: str = ""
    margin: float | None = None  # threshold_margin of the laws at theta


def _ratio(rheology: Rheology, theta: float, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(rheology.C(i), dtype=float) * np.ones_like(i)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.asarray(rheology.mu1(i), dtype=float) / (c * math.tan(theta))
    return r, c


def _scan(rheology: Rheology, theta: float, i0: float):
    grid = np.logspace(math.log10(i0), math.log10(I_CAP), _N_GRID)
    r, c = _ratio(rheology, theta, grid)
    k_peak = int(np.nanargmax(np.where(c > 0, r, -np.inf)))
    i_c_zero = None
    neg = np.nonzero(c[1:] <= 0)[0]
    if neg.size:
        k = neg[0] + 1
        i_c_zero = float(brentq(lambda x: float(rheology.C(x)), grid[k - 1], grid[k]))
    i_fall = None
    below = np.nonzero((r[1:] < 1.0) & (c[1:] > 0))[0]
    if below.size:
        k = below[0] + 1
        g = lambda x: float(_ratio(rheology, theta, np.array([x]))[0][0]) - 1.0  # noqa: E731
        i_fall = float(brentq(g, grid[k - 1], grid[k])) if g(grid[k - 1]) > 0 else float(
            grid[k])
    tail = r[k_peak:]
    tail = tail[c[k_peak:] > 0]
    return (float(grid[k_peak]), float(r[k_peak]), i_fall, i_c_zero, float(r[-1]),
            float(np.min(tail)) if tail.size else float("nan"))


def _leading(terms) -> tuple[float, float]:
    """(c, k) of the leading term of a sum of terms c I^k as I -> infinity."""
    powers: dict[float, float] = {}
    for c, k in terms:
        powers[k] = powers.get(k, 0.0) + c
    nonzero = [(k, c) for k, c in powers.items() if c != 0.0]
    if not nonzero:
        return 0.0, 0.0
    k, c = max(nonzero)
    return c, k


def ratio_limit(rheology: Rheology, theta: float) -> float:
    """lim mu1/(C tan theta) as I -> infinity from the laws' asymptotes: inf when it rises
    without bound, -1 when C ends negative (C = 0 somewhere beyond)."""
    c_mu, k_mu = rheology.mu1.asymptote()
    (c1, k1), (c2, k2) = rheology.N1.asymptote(), rheology.N2.asymptote()
    c_c, k_c = _leading([(1.0, 0.0), (c1 / 3, k1), (-c2 / 3, k2)])
    if c_c <= 0:
        return -1.0
    if k_mu > k_c:
        return math.inf if c_mu > 0 else 0.0
    if k_mu < k_c:
        return 0.0
    return c_mu / (c_c * math.tan(theta))


def _beyond_cap(rheology: Rheology, theta: float) -> tuple[float | None, float | None]:
    """(I_fall, I_C_zero) beyond the cap, for laws whose limit refuses them: the first
    crossing on a log grid up to 1e100, refined; inf where the grid does not reach it."""
    grid = np.logspace(math.log10(I_CAP), 100.0, 4001)
    with np.errstate(over="ignore", invalid="ignore"):
        r, c = _ratio(rheology, theta, grid)
    neg = np.nonzero(c <= 0)[0]
    if neg.size:
        k = neg[0]
        i_c = float(brentq(lambda x: float(rheology.C(x)), grid[k - 1], grid[k])) if k else \
            float(grid[0])
        return None, i_c
    below = np.nonzero(r < 1.0)[0]
    if not below.size:
        return math.inf, None
    k = below[0]
    g = lambda x: float(_ratio(rheology, theta, np.array([x]))[0][0]) - 1.0  # noqa: E731
    return (float(brentq(g, grid[k - 1], grid[k])) if k else float(grid[0])), None


def admissible(rh: Rheology, theta: float) -> bool:
    try:
        i0 = rh.steady_inertial_number(theta).I0
    except ValueError:
        return False
    *_, i_fall, i_c_zero, _, tail = _scan(rh, theta, i0)
    return (i_fall is None and i_c_zero is None and tail - 1 >= TARGET_RESERVE
            and ratio_limit(rh, theta) - 1 >= TARGET_RESERVE)


def _suggest(rheology: Rheology, theta: float) -> tuple[str, ...]:
    fixes = []
    lin = {k: getattr(rheology, k) for k in ("N1", "N2")
           if getattr(rheology, k).name == "linear" and getattr(rheology, k).params["b"] != 0}
    if lin:
        def with_is(i_s):
            laws = {k: getattr(rheology, k) for k in ("mu1", "N1", "N2")}
            for k, law in lin.items():
                laws[k] = make_law({"law": "saturating", "a": law.params["a"],
                                    "b": law.params["b"], "I_s": i_s}, k)
            return Rheology(**laws)

        candidates = np.logspace(-2, 3, 101)
        ok = [i_s for i_s in candidates if admissible(with_is(i_s), theta)]
        if ok:
            i_s = float(f"{ok[-1]:.2g}")
            while i_s > candidates[0] and not admissible(with_is(i_s), theta):
                i_s = float(f"{i_s * 0.9:.2g}")
            laws = ", ".join(f"{k} = {{ law = \"saturating\", a = {v.params['a']:g}, "
                             f"b = {v.params['b']:g}, I_s = {i_s:g} }}" for k, v in lin.items())
            fixes.append(f"let the normal stresses saturate: {laws} (the same law for "
                         f"I << I_s; I_s <= {i_s:g} keeps mu1/C at least "
                         f"{100 * TARGET_RESERVE:g} % above tan(theta) at large I)")
    mu1 = rheology.mu1
    if mu1.name == "jop":
        c_slope = float(rheology.C(I_CAP) - rheology.C(I_CAP / 2)) / (I_CAP / 2)
        if c_slope > 0:
            mu_inf = (1 + TARGET_RESERVE) * math.tan(theta) * c_slope
            q = mu1.params
            laws = (f"mu1 = {{ law = \"barker-gray\", mu_s = {q['mu_s']:g}, "
                    f"mu_2 = {q['mu_2']:g}, I_0 = {q['I_0']:g}, mu_inf = "
                    f"{float(f'{mu_inf * 1.0001:.2g}'):g}, alpha = 1.9 }}")
            fixes.append(f"or a friction that rises at large I as the paper's lab data do: "
                         f"{laws} (mu_inf >= {mu_inf:.3g})")
    return tuple(fixes)


def analyse(rheology: Rheology, theta: float, i0: float, suggest: bool = True) -> Analysis:
    """The admissibility of the laws for the full problem at slope ``theta`` (radians)."""
    i_peak, r_peak, i_fall, i_c_zero, r_cap, r_tail = _scan(rheology, theta, i0)
    r_inf = ratio_limit(rheology, theta)
    beyond = i_fall is None and i_c_zero is None and r_inf < 1.0
    if beyond:
        i_fall, i_c_zero = _beyond_cap(rheology, theta)
    ill = i_fall is not None or i_c_zero is not None
    fixes = _suggest(rheology, theta) if (ill and suggest) else ()
    laws = ", ".join(f"{k} = {getattr(rheology, k).to_dict()}" for k in ("mu1", "N1", "N2"))
    return Analysis(theta=theta, I0=i0, I_peak=i_peak, ratio_peak=r_peak, I_fall=i_fall,
                    I_C_zero=i_c_zero, ratio_cap=r_cap, ratio_min_tail=r_tail, fixes=fixes,
                    window=tuple(first_order_window(rheology.mu1)), _laws_text=laws,
                    margin=threshold_margin(rheology, theta), ratio_limit=r_inf,
                    beyond_cap=beyond)
