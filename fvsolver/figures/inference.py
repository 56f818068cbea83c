"""Figures of ``fvsolver infer``: the paper's figure 9 (one profile: the fits, the
gradients, r(y)) and figure 10 (mu1 and N2 against I over the profiles). They draw what the
inference computed; nothing here computes an estimate."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fvsolver.figures.plots import BASE, SURFACE, pyplot, save

if TYPE_CHECKING:
    from fvsolver.inference.estimate import Estimate
    from fvsolver.inference.profiles import Profile


def figure_profile(path: Path, profile: Profile, est: Estimate, rec: dict, g: dict) -> Path:
    """Paper figure 9: (a) profiles with the fits, (b) gradients, (c) r(y) with S/B; ``g``
    the pointwise gradients (:func:`fvsolver.inference.estimate.pointwise_gradients`)."""
    plt = pyplot()

    y, s, b = profile.y, profile.s, profile.b
    S, B, y0, s0, b0 = est.par
    mm = 1e3
    fig, axes = plt.subplots(3, 1, figsize=(7, 9), sharex=True, layout="constrained")
    ax = axes[0]
    ax.plot(y * mm, s * mm, ".", ms=1.5, color=SURFACE["color"], label="surface s")
    ax.plot(y * mm, b * mm, ".", ms=1.5, color=BASE["color"], label="base b")
    yw = y[est.i0:est.i1]
    if np.all(np.isfinite(est.par)):
        ax.plot(yw * mm, (0.5 * S * (yw - y0) ** 2 + s0) * mm, "k--", lw=1,
                label="fits (6.3)-(6.4)")
        ax.plot(yw * mm, (0.5 * B * (yw - y0) ** 2 + b0) * mm, "k--", lw=1)
    for v in (yw[0], yw[-1]):
        ax.axvline(v * mm, color="0.6", lw=0.7, ls=":")
    ax.set_ylabel("height (mm)")
    ax.legend(fontsize=8, loc="upper center")
    ax.set_title("(a)", loc="left")
    ax = axes[1]
    ax.plot(g["y"] * mm, g["s_y"], ".", ms=2, color=SURFACE["color"], label=r"$s_y$")
    ax.plot(g["y"] * mm, g["b_y"], ".", ms=2, color=BASE["color"], label=r"$b_y$")
    if np.all(np.isfinite(est.par)):
        ax.plot(yw * mm, S * (yw - y0), "k--", lw=1)
        ax.plot(yw * mm, B * (yw - y0), "k--", lw=1)
    ax.axhline(0, color="0.6", lw=0.5)
    ax.set_ylabel("cross-stream gradient")
    ax.legend(fontsize=8)
    ax.set_title(f"(b)  local quadratic fits over {g['window']} points", loc="left",
                 fontsize=9)
    ax = axes[2]
    ok = np.isfinite(g["ratio"])
    ax.plot(g["y"][ok] * mm, g["ratio"][ok], ".", ms=2, color="tab:blue",
            label=r"$r = s_y / b_y$")
    r_std = rec["surface_ratio_std"] or 0.0
    ax.axhspan(est.r - r_std, est.r + r_std, color="0.8", alpha=0.6, lw=0)
    ax.axhline(est.r, color="0.3", lw=1,
               label=f"regression of s on b: r = {est.r:.4f} ± {r_std:.4f}")
    if np.all(np.isfinite(est.par)):
        ax.axhline(est.r_par, color="k", ls="--", lw=1, label=f"S/B = {est.r_par:.4f}")
    if ok.any():
        lo, hi = np.percentile(g["ratio"][ok], [5, 95])
        pad = max(hi - lo, 4 * r_std, 0.02)
        ax.set_ylim(min(lo, est.r) - pad, max(hi, est.r) + pad)
    ax.set_ylabel("r")
    ax.set_xlabel("y (mm)")
    ax.legend(fontsize=8)
    ax.set_title(r"(c)  shown where $|b_y|$ > 5 noise and the noise of $s_y/b_y$ < "
                 r"max(|r|, 0.05)", loc="left", fontsize=9)
    p = profile.params
    fig.suptitle(f"{Path(profile.path).name}: θ = {p['theta_deg']:g}°, "
                 f"Q = {p['flux_kg_s'] * 1e3:.4g} g/s; I = {est.I:.3f}, N2 = {est.N2:.4f} "
                 f"({rec['C_choice']})", fontsize=9)
    return save(fig, path)


def figure_summary(path: Path, records: list[dict]) -> Path:
    """Paper figure 10: mu1 and N2 against I with +/- 1 sigma error bars."""
    plt = pyplot()

    def col(key):
        return np.array([np.nan if r.get(key) is None else r[key] for r in records], float)

    i, di = col("inertial_number"), col("inertial_number_std")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
    truth = all(isinstance(r["metadata"].get("true_I"), float) for r in records)
    for ax, key, lab, tag in zip(axes, ("mu1", "N2"), (r"$\mu_1$", r"$N_2$"), "ab"):
        ax.errorbar(i, col(key), xerr=di, yerr=col(key + "_std"), fmt="o", ms=4, capsize=2,
                    color="tab:red", label="inferred (±1σ)")
        tk = "true_" + key
        if truth and all(isinstance(r["metadata"].get(tk), float) for r in records):
            ax.plot([r["metadata"]["true_I"] for r in records],
                    [r["metadata"][tk] for r in records], "kx", ms=6,
                    label="true (file headers)")
        ax.set_xlabel("I")
        ax.set_ylabel(lab)
        ax.set_title(f"({tag})", loc="left")
        ax.legend(fontsize=8)
    fig.suptitle(f"{len(records)} profiles; {records[0]['C_choice']}", fontsize=9)
    return save(fig, path)
