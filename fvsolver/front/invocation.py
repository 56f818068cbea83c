"""What makes the outputs of a block: the command line or the API call written as their
``history`` (a context variable, so a sweep's parallel members keep their own)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

_INVOCATION: ContextVar[str | None] = ContextVar("fvsolver_invocation", default=None)


@contextmanager
def invoked_as(text: str | None) -> Iterator[None]:
    """Record ``text`` (``fvsolver run CASE --out X``, ``fvsolver.solve(...)``) as what makes
    the outputs written in the block: their ``history``. None: the command derived from the
    case (:func:`fvsolver.front.attributes.command_line`), as for a sweep's member."""
    token = _INVOCATION.set(text)
    try:
        yield
    finally:
        _INVOCATION.reset(token)


def current() -> str | None:
    """The text recorded by the innermost :func:`invoked_as`, or None."""
    return _INVOCATION.get()
