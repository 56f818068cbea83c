"""Figures that do not mislead: one streamline scale across panels, the sense of each cell
marked, v and w on their own colour scales in figure 6."""

import numpy as np
import pytest

from fvsolver.figures import plots as plotting


def _cells(ny=41, nz=21, strength=1.0):
    """Two counter-rotating cells: psi < 0 (clockwise) left, psi > 0 right."""
    y = np.linspace(-0.5, 0.5, ny)
    sig = np.linspace(0.0, 1.0, nz)
    z = np.broadcast_to(sig[:, None], (nz, ny)).copy()
    psi = strength * np.sin(2 * np.pi * y)[None, :] * np.sin(np.pi * sig)[:, None]
    return y, z, psi


def _levels(ax):
    return sorted(float(lv) for c in ax.collections if hasattr(c, "levels") for lv in c.levels)


def test_one_streamline_scale_draws_fewer_lines_for_a_weaker_cell():
    import matplotlib.pyplot as plt

    y, z, psi = _cells()
    fig, (a, b) = plt.subplots(2)
    assert plotting.stream_lines(a, y, z, psi) == pytest.approx(1.0, rel=1e-3)
    assert plotting.stream_lines(b, y, z, psi / 4.7, scale=1.0) == pytest.approx(1 / 4.7, rel=1e-3)
    strong, weak = _levels(a), _levels(b)
    assert len(strong) == 2 * plotting.STREAM_LEVELS
    assert 0 < len(weak) <= len(strong) / 4  # the same levels: 4.7x weaker, 4x fewer lines
    assert set(weak) <= set(strong)
    plt.close(fig)


def test_the_sense_of_each_cell_is_marked():
    import matplotlib.pyplot as plt

    y, z, psi = _cells()
    fig, ax = plt.subplots()
    plotting.stream_lines(ax, y, z, psi)
    texts = {t.get_text().split("\n")[0]: t.xy for t in ax.texts}
    assert set(texts) == {plotting.CLOCKWISE, plotting.ANTICLOCKWISE}
    assert texts[plotting.CLOCKWISE][0] < 0 < texts[plotting.ANTICLOCKWISE][0]
    ax.clear()
    plotting.stream_lines(ax, y, z, -np.abs(psi))  # one sense only
    assert [t.get_text().split("\n")[0] for t in ax.texts] == [plotting.CLOCKWISE]
    plt.close(fig)


def test_figure6_gives_v_and_w_their_own_colour_scales(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    y, z, psi = _cells()
    b, s = np.zeros_like(y), np.ones_like(y)

    def fields(scale, sign):
        v = sign * scale * np.cos(np.pi * z)
        return {"u": 1 + z, "p": 1 - z, "v": v, "w": 0.1 * v, "psi": sign * scale * psi}

    full = (y, z, b, s, fields(0.01, -1.0))
    asym = (y, z, b, s, fields(0.1, 1.0))
    figs = []
    monkeypatch.setattr(plotting, "save", lambda fig, path: figs.append(fig) or path)
    plotting.figure_full_vs_asymptotic(tmp_path / "f6.png", full, asym, 0.09)
    panels = [ax for ax in figs[0].axes if ax.get_title(loc="left")]
    assert len(panels) == 8
    clim = {p.get_title(loc="left")[:3]: p.collections[0].get_clim() for p in panels}
    assert clim["(e)"] == pytest.approx((-0.01, 0.01)) and clim["(f)"] == pytest.approx((-0.1, 0.1))
    assert clim["(a)"] == clim["(b)"]  # p: one scale per row
    titles = " ".join(p.get_title(loc="left") for p in panels)
    assert "max |$\\tilde v$| = 0.01" in titles and "max |$\\tilde v$| = 0.1" in titles
    # the reversed sense is marked on both columns, at the same psi levels
    e, f = (next(p for p in panels if p.get_title(loc="left").startswith(t))
            for t in ("(e)", "(f)"))
    assert {t.get_text().split("\n")[0] for t in e.texts} == {plotting.CLOCKWISE,
                                                                plotting.ANTICLOCKWISE}
    left = lambda ax: next(t for t in ax.texts if t.xy[0] < 0).get_text()  # noqa: E731
    assert left(e).startswith(plotting.ANTICLOCKWISE) and left(f).startswith(plotting.CLOCKWISE)
    assert len(_levels(e)) < len(_levels(f))
    plt.close(figs[0])
