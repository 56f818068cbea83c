"""Figures in the style of the paper: fields on z(sigma, y) with surface (red) and base
(brown) lines, velocity profiles, and streamlines of the secondary flow."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .atomic import atomic_write  # noqa: E402

SURFACE = dict(color="tab:red", lw=1.5)
BASE = dict(color="saddlebrown", lw=1.5)


def save(fig, path: Path) -> Path:
    """Save a PNG atomically (temporary file, then rename) and close the figure."""
    try:
        return atomic_write(path, lambda fh: fig.savefig(fh, dpi=130, format="png"),
                            binary=True)
    finally:
        plt.close(fig)


def _lines(ax, y, b, s):
    ax.plot(y, s, **SURFACE)
    ax.plot(y, b, **BASE)


def _field(ax, y, z, f, cmap="viridis", symmetric=False, label=""):
    kw = {}
    if symmetric:
        lim = float(np.max(np.abs(f))) or 1.0
        kw = dict(vmin=-lim, vmax=lim)
    mesh = ax.pcolormesh(np.broadcast_to(y, z.shape), z, f, shading="gouraud", cmap=cmap,
                         rasterized=True, **kw)
    plt.colorbar(mesh, ax=ax, label=label, fraction=0.046, pad=0.02)
    return mesh


def _stream(ax, y, z, psi):
    """Streamlines as contours of psi: solid clockwise (psi < 0), dashed anticlockwise."""
    lim = float(np.max(np.abs(psi)))
    if lim == 0:
        return
    levels = np.linspace(-lim, lim, 14)[1:-1]
    levels = levels[np.abs(levels) > 1e-3 * lim]
    yy = np.broadcast_to(y, z.shape)
    neg, pos = levels[levels < 0], levels[levels > 0]
    if neg.size:
        ax.contour(yy, z, psi, levels=neg, colors="k", linewidths=0.7, linestyles="solid")
    if pos.size:
        ax.contour(yy, z, psi, levels=pos, colors="k", linewidths=0.7, linestyles="dashed")


def figure_base_flow(path: Path, y, z, b, s, u, title: str = "") -> Path:
    """Paper figure 3: u0 on the section, surface velocity on top, profiles on the left."""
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
    top.set_ylabel(r"$\tilde u$ at surface")
    top.tick_params(labelbottom=False)
    left = fig.add_subplot(gs[1, 0], sharey=ax)
    for frac, ls in ((0.0, "-"), (0.5, "--")):
        j = int(round(j_c + frac * (len(y) - 1 - j_c)))
        left.plot(u[:, j], z[:, j], ls=ls, color="k", label=rf"$\tilde y$ = {y[j]:.2f}")
        ax.axvline(y[j], color="w", ls=ls, lw=0.8)
    left.set_xlabel(r"$\tilde u$")
    left.legend(fontsize=7)
    left.invert_xaxis()
    if title:
        fig.suptitle(title)
    return save(fig, path)


def figure_secondary_flow(path: Path, y, z, b, s, v, w, psi, labels=("v", "w"),
                          title: str = "") -> Path:
    """Paper figure 4: cross-stream and normal velocities with streamlines of psi."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, layout="constrained")
    for ax, f, lab, tag in zip(axes, (v, w), labels, "ab"):
        _field(ax, y, z, f, cmap="RdBu_r", symmetric=True, label=lab)
        _stream(ax, y, z, psi)
        _lines(ax, y, b, s)
        ax.set_ylabel(r"$\tilde z$")
        ax.set_title(f"({tag})", loc="left")
    axes[-1].set_xlabel(r"$\tilde y$")
    if title:
        fig.suptitle(title)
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
    solution (right), each with its own surface and base; one colour scale per row.

    ``full`` and ``asym`` are (y, z, b, s, fields) with fields u, v, w, p (v = eps v1 and
    w = eps^2 w2 for the asymptotic solution, so the two columns compare directly).
    """
    rows = (("p", r"$\tilde p$", "viridis", False), ("u", r"$\tilde u$", "viridis", False),
            ("v", r"$\tilde v$", "RdBu_r", True), ("w", r"$\tilde w$", "RdBu_r", True))
    fig, axes = plt.subplots(4, 2, figsize=(11, 10), sharex=True, sharey=True,
                             layout="constrained")
    for i, (name, label, cmap, sym) in enumerate(rows):
        lim_lo = min(float(np.min(full[4][name])), float(np.min(asym[4][name])))
        lim_hi = max(float(np.max(full[4][name])), float(np.max(asym[4][name])))
        if sym:
            lim_hi = max(abs(lim_lo), abs(lim_hi)) or 1.0
            lim_lo = -lim_hi
        for j, (y, z, b, s, f) in enumerate((full, asym)):
            ax = axes[i, j]
            mesh = ax.pcolormesh(np.broadcast_to(y, z.shape), z, f[name], shading="gouraud",
                                 cmap=cmap, vmin=lim_lo, vmax=lim_hi, rasterized=True)
            if name in ("v", "w"):
                _stream(ax, y, z, f["psi"] if "psi" in f else streamfunction(z, f["v"]))
            _lines(ax, y, b, s)
            ax.set_title(f"({'abcdefgh'[2 * i + j]}) {label}, "
                         f"{'full solver' if j == 0 else 'asymptotic (section 4)'}",
                         loc="left", fontsize=9)
        plt.colorbar(mesh, ax=axes[i, :], fraction=0.03, pad=0.01)
    for ax in axes[:, 0]:
        ax.set_ylabel(r"$\tilde z$")
    for ax in axes[-1]:
        ax.set_xlabel(r"$\tilde y$")
    fig.suptitle((title + "\n" if title else "") + rf"$\epsilon$ = {eps:g}", fontsize=10)
    return save(fig, path)
