"""The full solver's progress, stage by stage, as log messages (a solver ``Monitor``)."""

from __future__ import annotations

import logging
import math
import time

from fvsolver.front.eta import RunEstimate, duration, grids_to_come

log = logging.getLogger(__name__)

#: a stage that has run this long shows its steps on the terminal too (log.txt has them all)
LOUD_AFTER_S = 2.0
#: the residual blocks' names in a step line (a legend opens the run)
SHORT = {"x-momentum": "x", "y-momentum": "y", "z-momentum": "z", "continuity": "mass",
         "flux": "flux", "area": "area", "contact lines": "cl"}
LEGEND = ("residual blocks in the step lines: x, y, z momentum; mass (continuity); flux or "
          "area; cl (contact lines)")


def whole_state(prob, x):
    """(FullProblem, whole state) of a solve that may run on a HalfProblem."""
    return getattr(prob, "full", prob), prob.expand(x)


class Progress:
    """What the full solver is doing, stage by stage (fvsolver.solvers.full.Monitor): one
    line per stage (each grid of the sequence, each continuation point) at INFO; every
    pseudo-time step and rejected try at INFO for the final stage and for any stage that runs
    longer than LOUD_AFTER_S, at DEBUG otherwise (so log.txt has them all); an ETA only while
    the residual falls at a useful rate ("stalled" otherwise), for the whole run once a stage
    has been measured (:class:`fvsolver.front.eta.RunEstimate`). It enforces
    ``max_wall_time_s`` and keeps the current state (for a checkpoint on SIGINT or SIGTERM).
    ``on_done(stage, prob, x)`` hears every converged stage with the whole state."""

    def __init__(self, tol: float, max_wall_time_s: float | None = None, on_done=None,
                 clock=time.perf_counter):
        self.tol = tol
        self.max_wall_time_s = max_wall_time_s
        self.on_done = on_done
        self.clock = clock
        self.run = RunEstimate()
        self.t_run = clock()
        self.points = []
        self.current = None  # (stage, prob, x, step): the latest accepted state
        self.label = None
        self.loud = False
        self.t_stage = self.t_run
        self.started = False

    def _level(self) -> int:
        return logging.INFO if self.loud else logging.DEBUG

    # ---- the Monitor interface ---------------------------------------------------------
    def stage(self, label, prob, x) -> None:
        self.label, self.points = label, []
        self.t_stage = self.clock()
        self.loud = getattr(label, "kind", "final") == "final"
        self.current = (label, prob, x, 0)
        if not self.started:  # the first residual compiles the kernels on a first run
            self.started = True
            from fvsolver.kernels.cache import needs_compiling

            if needs_compiling():
                log.info("compiling the numba kernels (the first run after an install or an "
                         "upgrade: about 6 s, cached for later runs)")
            log.info(LEGEND)
        worst = max(prob.residual_norms(x).values())
        self.run.start(label, self.clock())
        ahead = self._run_eta("; run ETA ")  # (the terminal shows it: the run's ETA so far)
        log.log(logging.INFO if ahead else self._level(), "%s: solving from max residual "
                "%.2e%s", label, worst, ahead)

    def _say(self, msg: str) -> None:
        if not self.loud and self.clock() - self.t_stage > LOUD_AFTER_S:
            self.loud = True  # a slow stage: from now on its steps show on the terminal
            log.info("%s: still solving (%.1f s%s)", self.label, self.clock() - self.t_stage,
                     self._run_eta(", run ETA "))
        log.log(self._level(), msg)

    def step(self, label, prob, x, rep) -> None:
        self.current = (label, prob, x, rep.iteration)
        worst = max(rep.norms.values())
        self.points.append((rep.wall_s, math.log10(max(worst, 1e-300))))
        norms = " ".join(f"{SHORT.get(k, k)}={v:.1e}" for k, v in rep.norms.items())
        self._say(f"  step {rep.iteration:3d}  dtau={rep.dtau:.1e}  {norms}  "
                  f"({rep.wall_s:.1f} s{self._eta(worst)})")

    def rejected(self, label, it, dtau, why) -> None:
        self._say(f"  step {it:3d}  rejected at dtau={dtau:.2e} ({why}); retrying")

    def done(self, label, sol) -> None:
        c = sol.counts
        final = getattr(label, "kind", "final") == "final"
        self.run.finish(self.clock())
        log.log(logging.INFO if not final or self.loud else logging.DEBUG,
                "%s: converged in %d steps (%d rejected), max residual %.2e, %.2f s",
                label, sol.iterations, c.get("rejected", 0), sol.residual, sol.wall_time_s)
        if self.on_done is not None and label:
            self.on_done(label, *whole_state(sol.problem, sol.x))

    def failed(self, label, exc) -> None:
        log.info("%s: no steady state: %s", label, exc)

    def expired(self):
        if self.max_wall_time_s is None:
            return None
        elapsed = self.clock() - self.t_run
        if elapsed <= self.max_wall_time_s:
            return None
        return (f"solver.max_wall_time_s = {self.max_wall_time_s:g} s reached "
                f"({elapsed:.1f} s)")

    def describe(self) -> str:
        """What is running now (the heartbeat's line): the stage and its last step."""
        if self.current is None:
            return "full solver: starting"
        label, _, _, it = self.current
        return f"{label}, after step {it}" if it else f"{label}, first step"

    # ---- the ETA -----------------------------------------------------------------------
    def _run_eta(self, prefix: str, stage_left: float | None = None) -> str:
        left = self.run.remaining_s(self.clock(), stage_left)
        return "" if left is None else f"{prefix}{duration(left)}"

    def _eta(self, worst: float) -> str:
        """An ETA from the last few steps when the max residual falls by at least 0.05 decades
        a step there, 'stalled' when it does not fall, nothing when it falls slowly. The ETA
        is the whole run's (this stage's rest and the grids to come) once a stage has been
        measured, else the stage's ("stage ETA")."""
        if worst <= self.tol or len(self.points) < 2:
            return ""
        pts = self.points[-4:]
        drop = pts[0][1] - pts[-1][1]  # decades over the window
        steps = len(pts) - 1
        if drop <= 0.0:
            return ", stalled"
        if drop / steps < 0.05:
            return ", slow"
        rate = drop / max(pts[-1][0] - pts[0][0], 1e-9)  # decades per second
        left = max(pts[-1][1] - math.log10(self.tol), 0.0) / rate
        run = self.run.remaining_s(self.clock(), left)
        if run is None:  # nothing measured yet: the stage's own, named so if more follow
            return f", {'stage ETA' if grids_to_come(self.label) else 'ETA'} {duration(left)}"
        return f", ETA {duration(run)}"
