"""The registry of channel shapes: :data:`SHAPES` (filled by defining a subclass of
:class:`fvsolver.model.channel.Channel` with a ``name`` and ``parameters``) and the
``[channel]`` keys of the case-file schema over them (:func:`channel_specs`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from fvsolver.spec import Spec

if TYPE_CHECKING:
    from fvsolver.model.channel import Channel

#: every registered shape by name (``shape = "..."`` in case files), in registration order
SHAPES: dict[str, type[Channel]] = {}


class _ChannelSpecs(Mapping):
    """The ``[channel]`` keys of the case-file schema: ``shape`` (one of the registered shapes)
    and every parameter of every registered shape (the first shape to declare a name gives
    its Spec here; each shape's own Spec is checked again when its parameters are resolved).
    Live: a shape registered later is seen."""

    def _specs(self) -> dict[str, Spec]:
        out = {"shape": Spec("str", "parabola", choices=tuple(SHAPES))}
        for shape in SHAPES.values():
            for mode in shape.parameters:
                for k, spec in mode.items():
                    out.setdefault(k, spec)
        return out

    def __getitem__(self, key):
        return self._specs()[key]

    def __iter__(self):
        return iter(self._specs())

    def __len__(self):
        return len(self._specs())


def channel_specs() -> Mapping[str, Spec]:
    """The ``[channel]`` table's keys and their Specs, over the registered shapes."""
    return _ChannelSpecs()
