"""Issue 21: progress that fits a terminal and names the grid one way, the compile
announced, a sweep's time per run and ETA, and every figure of a run labelled."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fvsolver.figures import plots as figures
from fvsolver.front.cli import main

from .test_cli import GOOD, make_case
from .test_faults import FULL

ROOT = Path(__file__).resolve().parents[1]


def test_progress_lines_fit_120_columns_and_name_the_grid_ny_by_nsigma(tmp_path, capsys,
                                                                        monkeypatch):
    from fvsolver.kernels import cache

    monkeypatch.setattr(cache, "needs_compiling", lambda: True)  # its line too
    d = make_case(tmp_path, FULL)
    assert main(["run", str(d), "--set", 'title="a title long enough to make the first '
                 'lines of this run wrap if nothing wrapped them, to see it"']) == 0
    err = capsys.readouterr().err
    long = [ln for ln in err.splitlines() if len(ln) >= 120]
    assert long == []
    assert "final grid 32 x 8 (ny x nsigma, 2 of 2)" in err
    assert "  step   1  dtau=" in err and " mass=" in err and " cl=" in err
    assert "residual blocks in the step lines" in err
    log = (d / "output" / "log.txt").read_text()
    assert "nsigma x ny" not in log and "full: 32 x 8 (ny x nsigma)" in log
    # log.txt keeps each message on one line (grep-able)
    assert any(len(ln) > 120 for ln in log.splitlines())


def test_the_first_compile_is_announced(tmp_path, capsys, monkeypatch):
    from fvsolver.kernels import cache

    monkeypatch.setattr(cache, "needs_compiling", lambda: True)
    d = make_case(tmp_path, FULL)
    assert main(["run", str(d)]) == 0
    err = capsys.readouterr().err
    assert err.count("compiling the numba kernels") == 1  # once, before the first residual
    assert err.index("compiling the numba kernels") < err.index("solving from max residual")
    monkeypatch.undo()
    assert cache.needs_compiling() is False  # compiled in this process by now
    assert main(["run", str(d)]) == 0
    assert "compiling" not in capsys.readouterr().err


def test_needs_compiling_sees_an_empty_numba_cache(tmp_path):
    """In a fresh process with an empty NUMBA_CACHE_DIR (and the package's own cache
    folder not used), the kernels have no cache: a first run."""
    code = ("import numba.core.config as c; from fvsolver.kernels.cache import "
            "needs_compiling; from fvsolver.kernels import full; "
            "print(needs_compiling(), full.residual_into._cache._cache_file._index_path)")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    flag, where = done.stdout.split()
    if not where.startswith(str(tmp_path)):  # numba writes beside the module when it can
        pytest.skip(f"numba caches beside the package here ({where}), not in NUMBA_CACHE_DIR")
    assert flag == "True"


def test_a_sweep_writes_where_out_says_with_time_per_run_and_an_eta(tmp_path, capsys):
    d = make_case(tmp_path, GOOD)
    out = tmp_path / "my-sweep"
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=27.0,28.0,29.0",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert (out / "sweep.csv").is_file() and (out / "run-0002" / "asymptotic.nc").is_file()
    assert not (out / "sweep").exists()
    lines = [ln for ln in err.splitlines() if ln.startswith("sweep: ") and "/3 run-" in ln]
    assert len(lines) == 3
    assert " s); ETA " in lines[0] and "for 2 more" in lines[0]
    assert lines[-1].endswith(" s)")  # the last: no ETA left
    with (out / "sweep.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(float(r["run_time_s"]) > 0 for r in rows)


def _check_labels(fig, path):
    """Every colour bar labelled, every data axes' x and y labelled (or shared with one that
    is), a title of at most two lines."""
    sup = fig._suptitle.get_text() if fig._suptitle is not None else ""
    assert sup.count("\n") <= 1, (path.name, sup)
    bars = {id(m.colorbar.ax) for ax in fig.axes for m in ax.collections
            if getattr(m, "colorbar", None) is not None}
    meshes = [m for ax in fig.axes if id(ax) not in bars for m in ax.collections
              if type(m).__name__ == "QuadMesh"]  # (a colour bar draws one of its own)
    assert meshes, path.name
    for m in meshes:
        assert m.colorbar is not None, path.name
        assert m.colorbar.ax.get_ylabel().strip(), (path.name, "colour bar without a label")
    data = [ax for ax in fig.axes if id(ax) not in bars]
    for ax in data:
        for axis, get in (("x", "get_xlabel"), ("y", "get_ylabel")):
            shared = getattr(ax, f"get_shared_{axis}_axes")().get_siblings(ax)
            assert any(getattr(a, get)().strip() for a in shared), (path.name, axis, ax)


def test_every_figure_a_run_writes_is_labelled(tmp_path, monkeypatch):
    seen = {}
    real = figures.save

    def checked(fig, path):
        _check_labels(fig, Path(path))
        seen[Path(path).name] = True
        return real(fig, path)

    monkeypatch.setattr(figures, "save", checked)
    d = make_case(tmp_path, FULL.replace("figures = false", "figures = true"))
    assert main(["run", str(d), "--quiet"]) == 0
    written = {p.name for p in (d / "output" / "figures").glob("*.png")}
    assert written == set(seen) == {"asymptotic_u0.png", "asymptotic_secondary.png",
                                    "full_vs_asymptotic.png"}
