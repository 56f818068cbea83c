"""The rheology laws: one file per law, each a :class:`LawType` that registers itself.

Built in (their kernel codes in this order): ``constant``, ``linear``, ``jop``,
``barker-gray``, ``saturating``. A new law is one more file (docs/extending.md).
"""

# isort: off
# imported in the order of their kernel codes (registration order)
from fvsolver.laws import constant  # noqa: F401  code 0
from fvsolver.laws import linear  # noqa: F401  code 1
from fvsolver.laws import jop  # noqa: F401  code 2
from fvsolver.laws import barker_gray  # noqa: F401  code 3
from fvsolver.laws import saturating  # noqa: F401  code 4
# isort: on
from fvsolver.laws.base import (
    I_MAX,
    I_MIN,
    N_GRID,
    REGISTRY,
    LawType,
    bracket_roots,
    by_code,
    freeze,
    load_plugins,
    plugin_error,
)

__all__ = ["I_MAX", "I_MIN", "N_GRID", "REGISTRY", "LawType", "bracket_roots", "by_code",
           "freeze", "load_plugins", "plugin_error"]

try:
    load_plugins()  # laws and shapes defined outside the package (FVSOLVER_PLUGINS)
except Exception:  # noqa: BLE001 - kept: plugin_error(), raised where a case is loaded
    pass
