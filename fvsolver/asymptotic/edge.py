"""An a-priori estimate of where the steady branch in Fr ends (docs/edge.md, "Why a branch
ends").

The column balance. Integrated over the depth h of a column, x-momentum says that the basal
shear stress carries gravity and the momentum the secondary flow brings in:

    tau_b = h tan(theta) + Fr^2 h <-A> + (lateral stress terms),   A = eps v u_y + w u_z,

<.> the column mean. At Fr = 0 the base sits at mu1(I0)/C (uniform flow: mu1(I0) = C
tan(theta), C = 1 + (N1 - N2)/3). Inertia asks the base for Fr^2 <-A> more, which it can give
only by shearing faster, I > I0; but faster shear also speeds up u (u ~ I at a fixed depth)
and the secondary flow with it (v, w ~ u: the normal-stress drive ~ p, the resistance
mu1 p / |D|), so the advection grows like (I/I0)^2. The column is steady at some I when

    (mu1(I) - mu1(I0)) / C = Fr^2 <-A>_0 (I/I0)^2,

<-A>_0 the deceleration at Fr = 0; a solution exists while Fr^2 <= G / <-A>_0, with

    G = max over I >= I0 of (mu1(I) - mu1(I0)) (I0/I)^2 / C,

the "growth reserve" of the law (finite for every law: for a linear one mu1(I0) x / (4 C) at
I = 2 I0; for Jop at I ~ 1.5 I0). This model is crude (one column, a single scale for all
of the flow's growth), so the estimate is Fr_limit = K sqrt(G / <-A>_0), <-A>_0 from the
asymptotic solution (section 4: u = u0, v = eps v1, w = eps^2 w2) at its largest over the
section (the centre column, where the downwelling carries fast surface grains into the
slow base), and the constant K measured on 12 computed folds (docs/edge.md: the best-resolved
folds at eps = 0.09 lie at 0.75-1.4 times the estimate; it misses the eps dependence, 1.4 at
eps = 0.06 and 0.5 at 0.12). It is an estimate, not a bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the measured constant of the estimate (docs/edge.md: mean of Fr* / sqrt(G / <-A>_0) over
#: the 12 scenes on 32x8, range 1.03-1.70)
K_MEASURED = 1.45


@dataclass
class EdgeLimit:
    froude: float  # the estimated end of the steady branch in Fr (inf: none)
    reserve: float  # the growth reserve G of the law
    demand: float  # <-A>_0, the largest column-mean deceleration (per Fr^2)
    i_ratio: float  # I/I0 where the reserve peaks

    def text(self) -> str:
        if not self.demand > 0:
            return "inf (no column of the asymptotic solution decelerates its downstream flow)"
        return (f"{self.froude:.3g} (estimate: the law's growth reserve {self.reserve:.3g} at "
                f"I = {self.i_ratio:.2g} I0 against the asymptotic vortices' deceleration "
                f"{self.demand:.3g} Fr^2; computed folds lie at 0.75-1.4 times it at eps = 0.09, "
                "1.4 at eps = 0.06, 0.5 at 0.12: docs/edge.md)")


def mu1_sup(law) -> float:
    """sup over I >= 0 of the law mu1(I): inf for a law that grows without bound (its
    ``asymptote()`` c I^k with c > 0, k > 0), else the larger of its limit and its largest
    value sampled on I in [0, 1e6]."""
    c, k = law.asymptote()
    if k > 0 and c > 0:
        return math.inf
    sampled = max(float(law(i)) for i in np.concatenate([[0.0], np.logspace(-6, 6, 241)]))
    return max(float(c) if k == 0 else 0.0, sampled)


def growth_reserve(rheology, theta: float) -> tuple[float, float]:
    """(G, I/I0 at its maximum): max over I >= I0 of (mu1(I) - mu1(I0)) (I0/I)^2 / C."""
    i0 = float(rheology.steady_inertial_number(theta).I0)
    c = float(rheology.C(i0))
    m0 = float(rheology.mu1(i0))
    ratio = np.logspace(0.0, 4.0, 2001)
    g = np.array([(float(rheology.mu1(i0 * q)) - m0) / (c * q * q) for q in ratio])
    k = int(np.argmax(g))
    lo, hi = ratio[max(k - 1, 0)], ratio[min(k + 1, ratio.size - 1)]
    for _ in range(40):  # golden-section refinement of the sampled maximum
        a = hi - 0.618 * (hi - lo)
        b = lo + 0.618 * (hi - lo)
        ga = (float(rheology.mu1(i0 * a)) - m0) / (c * a * a)
        gb = (float(rheology.mu1(i0 * b)) - m0) / (c * b * b)
        lo, hi = (lo, b) if ga > gb else (a, hi)
    q = 0.5 * (lo + hi)
    return max((float(rheology.mu1(i0 * q)) - m0) / (c * q * q), 0.0), float(q)


def column_deceleration(asym, epsilon: float, columns: int = 200, levels: int = 32) -> float:
    """max over the section of the column mean of -A = -(eps v u_y + w u_z), from the
    asymptotic solution ``asym`` (midpoint rule in sigma; derivatives by differences)."""
    y = asym.y_left + asym.width * (np.arange(columns) + 0.5) / columns
    sig = (np.arange(levels) + 0.5) / levels
    b = np.asarray(asym.channel.b(y), dtype=float)
    s = np.asarray(asym.s(y), dtype=float)
    yy = np.broadcast_to(y, (levels, columns))
    zz = b + sig[:, None] * (s - b)
    dy = 1e-6 * asym.width
    dz = 1e-6 * float(np.max(s - b))

    def u(a, c):
        return np.asarray(asym.u0(a, c), dtype=float)

    u_y = (u(yy + dy, zz) - u(yy - dy, zz)) / (2 * dy)
    u_z = (u(yy, zz + dz) - u(yy, zz - dz)) / (2 * dz)
    v = epsilon * np.asarray(asym.v1(yy, zz), dtype=float)
    w = epsilon**2 * np.asarray(asym.w2(yy, zz), dtype=float)
    decel = -(epsilon * v * u_y + w * u_z)
    return float(np.max(np.mean(decel, axis=0)))


def predicted_froude_limit(case) -> EdgeLimit:
    """The estimate for ``case`` (an fvsolver.io.case.Case): K sqrt(G / <-A>_0)."""
    from fvsolver.asymptotic.solution import solve_asymptotic

    g, q = growth_reserve(case.rheology, case.theta)
    asym = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon)
    d = column_deceleration(asym, case.epsilon)
    fr = K_MEASURED * math.sqrt(g / d) if d > 0 else math.inf
    return EdgeLimit(fr, g, d, q)


def check_line(case) -> str:
    """The line ``fvsolver check`` prints."""
    label = f"{'Fr limit':>14} : "
    try:
        limit = predicted_froude_limit(case)
    except (ValueError, ArithmeticError, RuntimeError) as exc:  # no asymptotic solution
        return label + f"no estimate ({exc})"
    return label + limit.text()
