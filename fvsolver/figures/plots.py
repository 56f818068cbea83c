"""Figures in the style of the paper: fields on z(sigma, y) with surface (red) and base
(brown) lines, velocity profiles, and streamlines of the secondary flow."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fvsolver.io.atomic import atomic_write


def pyplot():
    """matplotlib.pyplot with the Agg back-end, imported on first use: a run without figures
    never loads matplotlib (0.3 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


SURFACE = dict(color="tab:red", lw=1.5)
BASE = dict(color="saddlebrown", lw=1.5)


def save(fig, path: Path) -> Path:
    """Save a PNG atomically (temporary file, then rename) and close the figure."""
    plt = pyplot()
    try:
        return atomic_write(path, lambda fh: fig.savefig(fh, dpi=130, format="png"),
                            binary=True)
    finally:
        plt.close(fig)


def _lines(ax, y, b, s):
    ax.plot(y, s, **SURFACE)
    ax.plot(y, b, **BASE)


def _field(ax, y, z, f, cmap="viridis", symmetric=False, label=""):
    plt = pyplot()
    kw = {}
    if symmetric:
        lim = float(np.max(np.abs(f))) or 1.0
        kw = dict(vmin=-lim, vmax=lim)
    mesh = ax.pcolormesh(np.broadcast_to(y, z.shape), z, f, shading="gouraud", cmap=cmap,
                         rasterized=True, **kw)
    plt.colorbar(mesh, ax=ax, label=label, fraction=0.046, pad=0.02)
    return mesh


#: streamline levels per sign: psi = +-(k - 1/2) / STREAM_LEVELS * (the scale), k = 1..
STREAM_LEVELS = 8
CLOCKWISE, ANTICLOCKWISE = "\u21bb clockwise", "\u21ba anticlockwise"


def stream_lines(ax, y, z, psi, scale: float | None = None, sense: bool = True) -> float:
    """Streamlines as contours of psi: solid clockwise (psi < 0), dashed anticlockwise.

    The levels are +-(k - 1/2) scale / STREAM_LEVELS: with one ``scale`` for several panels
    (default: this panel's max |psi|), a weaker circulation draws fewer streamlines. With
    ``sense``, the centre of each circulation (the extremes of psi) is labelled clockwise or
    anticlockwise. Returns this panel's max |psi|.
    """
    psi = np.asarray(psi)
    peak = float(np.max(np.abs(psi)))
    scale = peak if scale is None else float(scale)
    if peak == 0 or scale == 0:
        return peak
    step = scale / STREAM_LEVELS
    levels = step * (np.arange(1, STREAM_LEVELS + 1) - 0.5)
    yy = np.broadcast_to(y, z.shape)
    neg, pos = -levels[::-1][levels[::-1] < -psi.min()], levels[levels < psi.max()]
    if neg.size:
        ax.contour(yy, z, psi, levels=neg, colors="k", linewidths=0.7, linestyles="solid")
    if pos.size:
        ax.contour(yy, z, psi, levels=pos, colors="k", linewidths=0.7, linestyles="dashed")
    if sense:
        for idx, text in ((np.argmin(psi), CLOCKWISE), (np.argmax(psi), ANTICLOCKWISE)):
            value = psi.flat[idx]
            if abs(value) < 1e-2 * peak or (value < 0) != (text == CLOCKWISE):
                continue  # no circulation of this sense
            k, j = np.unravel_index(idx, psi.shape)
            ax.annotate(f"{text}\n|psi| = {abs(value):.2g}", (yy[k, j], z[k, j]),
                        ha="center", va="center", fontsize=7,
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.5", alpha=0.85))
    return peak


def figure_base_flow(path: Path, y, z, b, s, u, title: str = "") -> Path:
    """Paper figure 3: u0 on the section, surface velocity on top, profiles on the left."""
    plt = pyplot()
    fig = plt.figure(figsize=(9, 5.5), layout="constrained")
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 4], height_ratios=[1, 2.5])
    ax = fig.add_subplot(gs[1, 1])
    _field(ax, y, z, u, cmap="viridis", label=r"$\tilde u^{(0)}$")
    _lines(ax, y, b, s)
    ax.set_xlabel(r"$\tilde y$")
    ax.set_ylabel(r"$\tilde z$")
    top = fig.add_subplot(gs[0, 1], sharex=ax)
    top.plot(y, u[-1], color="tab:red", label="surface")
    j_c = int(np.argmax(s - b))
    top.axvline(y[j_c], color="k", ls="--", lw=0.8)
    top.set_ylabel(r"$\tilde u^{(0)}$ at surface")
    top.tick_params(labelbottom=False)
    left = fig.add_subplot(gs[1, 0], sharey=ax)
    for frac, ls in ((0.0, "-"), (0.5, "--")):
        j = int(round(j_c + frac * (len(y) - 1 - j_c)))
        left.plot(u[:, j], z[:, j], ls=ls, color="k", label=rf"$\tilde y$ = {y[j]:.2f}")
        ax.axvline(y[j], color="w", ls=ls, lw=0.8)
    left.set_xlabel(r"$\tilde u^{(0)}$ (axis reversed)")
    left.set_ylabel(r"$\tilde z$")
    left.legend(fontsize=7)
    left.invert_xaxis()
    if title:
        fig.suptitle(title)
    return save(fig, path)


def figure_secondary_flow(path: Path, y, z, b, s, v, w, psi, labels=("v", "w"),
                          title: str = "") -> Path:
    """Paper figure 4: cross-stream and normal velocities with streamlines of psi."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.8), sharex=True, layout="constrained")
    for ax, f, lab, tag in zip(axes, (v, w), labels, "ab"):
        _field(ax, y, z, f, cmap="RdBu_r", symmetric=True, label=lab)
        peak = stream_lines(ax, y, z, psi)
        _lines(ax, y, b, s)
        ax.set_ylabel(r"$\tilde z$")
        ax.set_title(f"({tag}) {lab}, max |{lab}| = {float(np.max(np.abs(f))):.3g}; "
                     f"streamlines of psi (max |psi| = {peak:.3g})", loc="left", fontsize=9)
    axes[-1].set_xlabel(r"$\tilde y$")
    fig.suptitle((title + "\n" if title else "") + "colour: red > 0 (towards +y, upwards); "
                 "streamlines: solid clockwise (psi < 0), dashed anticlockwise (psi > 0)",
                 fontsize=9)
    return save(fig, path)


def asymptotic_figures(directory: Path, y, z, b, s, fields: dict, title: str = "") -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    return [
        figure_base_flow(directory / "asymptotic_u0.png", y, z, b, s, fields["u0"], title),
        figure_secondary_flow(directory / "asymptotic_secondary.png", y, z, b, s,
                              fields["v1"], fields["w2"], fields["psi"],
                              labels=(r"$\tilde v^{(1)}$", r"$\tilde w^{(2)}$"), title=title),
    ]


def streamfunction(z, v):
    """psi = int_b^z v dz' per column (midpoint rule on the cell centres), shape of v."""
    dz = np.diff(z, axis=0, prepend=2 * z[:1] - z[1:2])  # cell heights (uniform in sigma)
    return np.cumsum(v * dz, axis=0) - 0.5 * v * dz


def figure_full_vs_asymptotic(path: Path, full: tuple, asym: tuple, eps: float,
                              title: str = "") -> Path:
    """Paper figure 6 layout: p, u, v, w of the full solution (left) beside the asymptotic
    solution (right), each with its own surface and base.

    p and u: one colour scale per row. v and w: each panel its own symmetric colour scale
    (its max |v| or |w| in the panel title), so the structure of the weaker field shows.
    Streamlines: psi contours at the same levels in both columns (a weaker circulation draws
    fewer lines), max |psi| in the titles, and each cell's sense marked at its centre.

    ``full`` and ``asym`` are (y, z, b, s, fields) with fields u, v, w, p (v = eps v1 and
    w = eps^2 w2 for the asymptotic solution, so the two columns compare directly) and
    optionally psi = int_b^z v dz' of that v (eps times the asymptotic file's psi).
    """
    plt = pyplot()
    rows = (("p", r"$\tilde p$", "viridis", False), ("u", r"$\tilde u$", "viridis", False),
            ("v", r"$\tilde v$", "RdBu_r", True), ("w", r"$\tilde w$", "RdBu_r", True))
    psis = [f[4]["psi"] if "psi" in f[4] else streamfunction(f[1], f[4]["v"])
            for f in (full, asym)]
    psi_scale = max(float(np.max(np.abs(p))) for p in psis)
    fig, axes = plt.subplots(4, 2, figsize=(12, 11), sharex=True, sharey=True,
                             layout="constrained")
    for i, (name, label, cmap, sym) in enumerate(rows):
        lim_lo = min(float(np.min(full[4][name])), float(np.min(asym[4][name])))
        lim_hi = max(float(np.max(full[4][name])), float(np.max(asym[4][name])))
        for j, (y, z, b, s, f) in enumerate((full, asym)):
            ax = axes[i, j]
            which = "full solver" if j == 0 else "asymptotic (section 4)"
            head = f"({'abcdefgh'[2 * i + j]}) {label}, {which}"
            if sym:  # this panel's own scale
                lim_hi = float(np.max(np.abs(f[name]))) or 1.0
                lim_lo = -lim_hi
                head += f"\nmax |{label}| = {lim_hi:.2g} (own colour scale)"
            mesh = ax.pcolormesh(np.broadcast_to(y, z.shape), z, f[name], shading="gouraud",
                                 cmap=cmap, vmin=lim_lo, vmax=lim_hi, rasterized=True)
            if name in ("v", "w"):
                peak = stream_lines(ax, y, z, psis[j], scale=psi_scale, sense=name == "v")
                head += rf"; streamlines: max |$\int v\,dz$| = {peak:.2g}"
            _lines(ax, y, b, s)
            ax.set_title(head, loc="left", fontsize=8)
            plt.colorbar(mesh, ax=ax, fraction=0.046, pad=0.02, label=label)
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$\tilde z$")
    for ax in axes[-1]:
        ax.set_xlabel(r"$\tilde y$")
    ratio = max(float(np.max(np.abs(psis[1]))), 1e-300) / max(float(np.max(np.abs(psis[0]))),
                                                                 1e-300)
    # two lines at most: the case, then what the colours and lines mean
    fig.suptitle((title + "\n" if title else "") + rf"$\epsilon$ = {eps:g}; colour scales: p, "
                 "u one per row, v, w one per panel; streamlines of psi = int v dz at the same "
                 f"levels (asymptotic / full max |psi| = {ratio:.2g})", fontsize=9)
    return save(fig, path)
