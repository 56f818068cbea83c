"""One parameter's kind, default and allowed range (:class:`Spec`): the case-file schema
(:mod:`fvsolver.io.schema`), the laws (:mod:`fvsolver.laws`) and the channel shapes
(:mod:`fvsolver.model.channel`) declare their parameters with it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: the default of a key that must be given
REQUIRED = object()


@dataclass(frozen=True)
class Spec:
    """One scalar key: its kind, default and allowed range."""

    kind: str  # "float" | "int" | "str" | "bool" | "list"
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = True
    hi_open: bool = True
    choices: tuple[str, ...] | None = None
    doc: str = ""

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.lo is not None and self.hi is not None:
            return (f"a number in {'(' if self.lo_open else '['}{self.lo:g}, "
                    f"{self.hi:g}{')' if self.hi_open else ']'}")
        if self.lo is not None:
            return f"a number {'>' if self.lo_open else '>='} {self.lo:g}"
        return {"str": "a string", "bool": "true or false", "list": "a list of numbers"}.get(
            self.kind, "a number")
