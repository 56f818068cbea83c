"""Issue 21: progress that tells the truth. The whole run's ETA from the stage sizes and the
measured cost (fvsolver/front/eta.py, docs/guide.md) and the heartbeat of a silent
terminal, driven by a fake clock (no wall-clock threshold anywhere)."""

from __future__ import annotations

import logging
import threading
from types import SimpleNamespace

import pytest

from fvsolver.front import eta
from fvsolver.front.eta import Heartbeat, RunEstimate, grids_to_come
from fvsolver.front.logs import log_file
from fvsolver.front.progress import Progress
from fvsolver.solvers.full.continuation import Stage


def unknowns(ny, nsigma):
    """4 nsigma ny - nsigma + 2: u, v, w, p on the cells, s, the two contact lines."""
    return nsigma * ny + nsigma * (ny - 1) + (nsigma - 1) * ny + nsigma * ny + ny + 2


def cost(ny, nsigma):  # the documented model: k N
    return unknowns(ny, nsigma)


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_the_grids_to_come_are_those_of_the_halving_sequence():
    assert unknowns(128, 32) == 4 * 32 * 128 - 32 + 2
    assert grids_to_come(Stage(8, 32, 1, 3, 0.09, 0.0)) == [(64, 16), (128, 32)]
    assert grids_to_come(Stage(16, 64, 2, 3, 0.09, 0.0)) == [(128, 32)]
    assert grids_to_come(Stage(32, 128, 3, 3, 0.09, 0.0)) == []
    # a continuation point on the final grid: the case's own point is still to solve
    assert grids_to_come(Stage(32, 128, 3, 3, 0.05, 0.0, continuation=True)) == [(128, 32)]
    assert grids_to_come("a label that is not a stage") == []


def test_the_run_eta_is_the_measured_cost_per_unknown_times_the_stages_to_come():
    run = RunEstimate()
    run.start(Stage(4, 16, 1, 4, 0.09, 0.0), 0.0)
    run.finish(1.5)  # the run's first solve: one-off costs, not measured
    run.start(Stage(8, 32, 2, 4, 0.09, 0.0), 1.5)
    assert run.k is None and run.remaining_s(1.7) is None
    run.finish(3.5)  # the second grid: 2 s
    k = 2.0 / cost(32, 8)
    assert run.k == pytest.approx(k, rel=1e-12)
    assert run.remaining_s(3.5, 0.0) == pytest.approx(k * (cost(64, 16) + cost(128, 32)))
    run.start(Stage(16, 64, 3, 4, 0.09, 0.0), 3.5)
    # the current stage: its modelled cost less its elapsed time, or its own ETA
    expect = k * cost(64, 16) - 1.0 + k * cost(128, 32)
    assert run.remaining_s(4.5) == pytest.approx(expect, rel=1e-12)
    assert run.remaining_s(4.5, 0.25) == pytest.approx(0.25 + k * cost(128, 32), rel=1e-12)
    assert run.remaining_s(1e6) == pytest.approx(k * cost(128, 32), rel=1e-12)  # never < 0
    run.finish(13.5)  # 10 s: k is the last finished stage's
    k2 = 10.0 / cost(64, 16)
    run.start(Stage(32, 128, 4, 4, 0.09, 0.0), 13.5)
    assert run.remaining_s(13.5) == pytest.approx(k2 * cost(128, 32), rel=1e-12)


class FakeProblem:
    def __init__(self, worst):
        self.worst = worst

    def residual_norms(self, x):
        return {"x-momentum": self.worst, "flux": self.worst / 10}


def _step(it, worst, wall):
    return SimpleNamespace(iteration=it, norms={"x-momentum": worst, "flux": worst / 10},
                           dtau=10.0**it, wall_s=wall)


def _solution(it, wall):
    return SimpleNamespace(counts={"rejected": 0}, iterations=it, residual=1e-9,
                           wall_time_s=wall)


def test_progress_lines_give_the_whole_runs_eta(caplog, monkeypatch):
    from fvsolver.kernels import cache

    monkeypatch.setattr(cache, "needs_compiling", lambda: False)
    clock = Clock()
    progress = Progress(1e-8, clock=clock)
    caplog.set_level(logging.DEBUG, logger="fvsolver")
    first, coarse = Stage(4, 16, 1, 3, 0.09, 0.0), Stage(8, 32, 2, 3, 0.09, 0.0)
    final = Stage(16, 64, 3, 3, 0.09, 0.0)
    progress.stage(first, FakeProblem(1.0), None)
    clock.t = 1.5
    progress.done(first, _solution(10, 1.5))
    progress.stage(coarse, FakeProblem(1.0), None)
    assert caplog.records[-1].levelno == logging.DEBUG  # no run ETA yet: log.txt only
    clock.t = 2.0
    progress.step(coarse, None, None, _step(1, 1e-2, 0.5))
    clock.t = 2.5
    progress.step(coarse, None, None, _step(2, 1e-4, 1.0))
    # nothing measured yet: the stage's own ETA, said to be the stage's (a grid follows)
    # 4 decades to go at 4 decades per second: 1.0 s
    assert "(1.0 s, stage ETA 1.0 s)" in caplog.records[-1].getMessage()
    clock.t = 4.0
    progress.done(coarse, _solution(3, 2.5))
    k = 2.5 / cost(32, 8)
    progress.stage(final, FakeProblem(1.0), None)  # its first line gives the run's ETA
    start = caplog.records[-1]
    assert start.levelno == logging.INFO
    assert start.getMessage().endswith(f"; run ETA {eta.duration(k * cost(64, 16))}")
    clock.t = 5.0
    progress.step(final, None, None, _step(1, 1e-2, 1.0))
    clock.t = 6.0
    progress.step(final, None, None, _step(2, 1e-4, 2.0))
    # the final grid: its rest is the run's (4 decades at 2 decades per second)
    assert "(2.0 s, ETA 2.0 s)" in caplog.records[-1].getMessage()
    assert all(len(r.getMessage()) < 120 for r in caplog.records)


def test_a_silent_terminal_hears_a_heartbeat_every_2_s_and_log_txt_every_30_s():
    clock, said = Clock(), []
    beat = Heartbeat(lambda: "final grid 256 x 64 (ny x nsigma, 3 of 3), after step 1",
                     lambda msg, to_file: said.append((clock.t, msg, to_file)), clock=clock)
    for t in (0.5, 1.0, 1.5, 1.9):
        clock.t = t
        assert beat.beat() is None
    clock.t = 2.0
    line = beat.beat()
    assert line == "  ... final grid 256 x 64 (ny x nsigma, 3 of 3), after step 1: working (2.0 s)"
    clock.t = 3.0
    assert beat.beat() is None  # 1 s after the heartbeat
    clock.t = 4.0
    assert beat.beat().endswith("working (4.0 s)")  # since the last line, not heartbeat
    clock.t = 3.5
    beat.heard()  # a progress line
    clock.t = 5.4
    assert beat.beat() is None
    clock.t = 5.5
    assert beat.beat() is not None
    assert [(t, f) for t, _, f in said] == [(2.0, False), (4.0, False), (5.5, False)]
    clock.t = 33.5  # 30 s since the last line that reached log.txt (3.5)
    assert beat.beat() is not None and said[-1][2] is True
    assert all(len(m) < 120 for _, m, _ in said)


def test_no_terminal_no_terminal_heartbeat_but_log_txt_still_hears_one():
    clock, said = Clock(), []
    beat = Heartbeat(lambda: "x" * 200, lambda msg, to_file: said.append((msg, to_file)),
                     clock=clock, tty=False)
    clock.t = 29.0
    assert beat.beat() is None
    clock.t = 30.0
    assert beat.beat() is not None
    assert said[0][1] is True and len(said[0][0]) == 119  # a long description is cut


def test_terminal_only_lines_stay_out_of_log_txt_and_the_timer_stops(tmp_path):
    log = logging.getLogger("fvsolver.test")
    with log_file(tmp_path / "log.txt"):
        log.info("to both")
        log.info("heartbeat", extra=eta.TERMINAL_ONLY)
        with eta.heartbeat(lambda: "nothing") as beat:
            assert isinstance(beat, Heartbeat)
    text = (tmp_path / "log.txt").read_text()
    assert "to both" in text and "heartbeat" not in text
    assert "fvsolver-heartbeat" not in {t.name for t in threading.enumerate()}
    assert not any(isinstance(h, eta.Listener) for h in logging.getLogger("fvsolver").handlers)


def test_the_listener_counts_lines_the_terminal_shows():
    clock = Clock()
    beat = Heartbeat(lambda: "w", lambda m, f: None, clock=clock)
    listener = eta.Listener(beat)
    clock.t = 5.0
    listener.emit(logging.LogRecord("fvsolver", logging.DEBUG, "", 0, "debug", (), None))
    assert beat.t_terminal == 0.0 and beat.t_file == 5.0  # DEBUG: log.txt only
    listener.emit(logging.LogRecord("fvsolver", logging.INFO, "", 0, "info", (), None))
    assert beat.t_terminal == 5.0
