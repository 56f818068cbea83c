"""The one registry of solution methods: what ``fvsolver run`` and :func:`fvsolver.solve` do
for a case's ``[solver] method``, so both write the same files.

Each :class:`Method` names the file that holds its result and whether the full problem's
refusals apply (the preflight ``check`` does). ``full`` covers every linear method of the
coupled solver (``[solver] method`` = "full", "auto", "projection", "multigrid": they differ
in how each Newton step is solved, not in what is written); ``transient`` integrates in time
(``transient.nc``, and ``solution.nc`` of its end state when it is steady). Every method
writes ``asymptotic.nc`` as well: ``run`` always has.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Method:
    name: str
    output: str  # the file of the result
    full: bool  # the full problem's refusals apply (and asymptotic.nc is written first)
    runner: Callable  # runner(case, out, resume, figures)


def _asymptotic(case, out: Path, resume: bool, figures):
    if resume:
        log.info("--resume: nothing to resume with method = 'asymptotic'")


def _full(case, out: Path, resume: bool, figures):
    from fvsolver.front.run import run_full

    run_full(case, out, resume=resume, figures=figures)


def _transient(case, out: Path, resume: bool, figures):
    from fvsolver.front.transient_run import run_transient

    run_transient(case, out, resume=resume)


REGISTRY: dict[str, Method] = {
    "asymptotic": Method("asymptotic", "asymptotic.nc", False, _asymptotic),
    "full": Method("full", "solution.nc", True, _full),
    "transient": Method("transient", "transient.nc", True, _transient),
}


def of(case) -> Method:
    """The method of ``case`` (its ``[solver] method``, the linear variants as "full")."""
    return REGISTRY[case.method]


def run(case, out: Path, method: Method, resume: bool = False, figures=None) -> Path:
    """The asymptotic solution, then ``method``'s solve, into ``out``; the result's path."""
    from fvsolver.front.run import run_asymptotic

    run_asymptotic(case, out, figures)
    method.runner(case, out, resume, figures)
    return out / method.output


__all__ = ["Method", "REGISTRY", "of", "run"]
