"""Every sensor kind a stay may carry, in the order of the parameters and statuses.

Adding a kind is one line here (and its own module beside this one): :mod:`parameters`,
the node, the replay, :mod:`vibration.fleet`, :mod:`status` and :mod:`outputs` read this
tuple.
"""

from __future__ import annotations

from . import SensorKind
from .accelerometer import ACCELEROMETER
from .load_cell import LOAD_CELL

KINDS: tuple[SensorKind, ...] = (ACCELEROMETER, LOAD_CELL)
#: The kinds by name.


def kind_of_key(key: str) -> SensorKind | None:
    """The kind whose sensor a stay key (``accelerometer_2.rate``) belongs to, or None."""
    head = key.partition(".")[0]
    for kind in KINDS:
        if head == kind.name or (head.startswith(f"{kind.name}_")
                                 and f"{head}." in kind.prefixes):
            return kind
    return None
