"""The sensor-kind interface: what a kind of stay sensor declares, in one place.

A stay may carry sensors of several kinds (an accelerometer, a load cell). Each kind is one
:class:`SensorKind`, declared in its own module of this package (:mod:`.accelerometer`,
:mod:`.load_cell`) and listed once in :data:`.kinds.KINDS`; the rest of the package reads
the declarations instead of naming a kind:

- :mod:`parameters`: the parameter prefix (``stays.<stay>.<prefix><key>``), the entries
  of one sensor (:attr:`SensorKind.schema`), how many of the kind a stay may have and
  the checks that tie one sensor's values together (:attr:`SensorKind.problems`);
- the node and the replay: the message type (:attr:`SensorKind.message_type`), its CDR
  decode (:attr:`SensorKind.decode`: payload to a sample tuple, :class:`bag.BagError`
  when malformed), the transport counter (:attr:`SensorKind.received`);
- :mod:`vibration.fleet`: how a sample feeds the stay's health monitor (each input's
  ``feed``), the validation counters (:attr:`SensorKind.counters`);
- :mod:`status` and :mod:`outputs`: the statuses' values of each input and the per-stay
  output topics the kind contributes (:attr:`SensorKind.outputs`).

Adding a kind (doc/architecture.md, "Where a change lands"): its module here, one line in
:data:`.kinds.KINDS`, its place in test_layers and the architecture page.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from ..parameter_schema import Parameter


@dataclass(frozen=True)
class SensorKind:
    """What one kind of stay sensor declares.

    Attributes:
        name: the kind's name and the first sensor's parameter prefix without its dot
            ("accelerometer": ``stays.<stay>.accelerometer.<key>``).
        title: the kind in sentences ("accelerometer", "load cell").
        max_count: most sensors of the kind on one stay: the first is ``<name>.*``, the
            further ones ``<name>_2.*`` ... ``<name>_<max_count>.*`` (fixed names: the node
            declares its parameters once, at start).
        schema: the entries of the first sensor, named ``<name>.<key>`` (section "stay").
        message_type: the ROS message type of its topic ("sensor_msgs/msg/Imu").
        decode: CDR payload -> the sample (a tuple whose first item is the header stamp
            [ns]); raises :class:`bag.BagError` on a malformed payload.
        received: the node's transport counter of its messages.
        counters: the validation counters of one sensor (the reasons a sample is rejected).
        outputs: the per-stay topic suffixes (under ``<stay>/``) it publishes;
            "{label}" stands for each mode of the stay's model.
        problems: (label ``stays.<stay>.<prefix>``, the sensor's values without prefix)
            -> the problems that tie its values together (each value is checked by its
            entry already).
        needs: the kind whose first sensor a stay must have for this one to be used
            ("" = none).
    """

    name: str
    title: str
    max_count: int
    schema: tuple[Parameter, ...]
    message_type: str
    decode: Callable[[bytes], tuple]
    received: str
    counters: tuple[str, ...]
    outputs: tuple[str, ...]
    problems: Callable[[str, dict], list[str]]
    needs: str = ""

    @property
    def prefix(self) -> str:
        """The first sensor's key prefix, ``<name>.``."""
        return f"{self.name}."

    @property
    def prefixes(self) -> tuple[str, ...]:
        """The key prefix of each sensor of the kind on a stay, in order."""
        return (self.prefix,) + tuple(f"{self.name}_{k}."
                                      for k in range(2, self.max_count + 1))

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys of one sensor (without its prefix), in schema order."""
        return tuple(p.name[len(self.prefix):] for p in self.schema)

    def entries(self, prefix: str) -> tuple[Parameter, ...]:
        """The schema entries of the sensor with key prefix ``prefix`` (one of
        :attr:`prefixes`): the first one's, renamed; a further sensor's topic says it
        needs the one before it."""
        if prefix == self.prefix:
            return self.schema
        before = self.prefixes[self.prefixes.index(prefix) - 1]
        out = []
        for spec in self.schema:
            description = spec.description
            if spec.name == f"{self.prefix}topic":
                description = (f"{self.message_type} topic of a further {self.title} of the "
                               f"stay ('' = none; needs {before}topic)")
            out.append(dataclasses.replace(spec, name=prefix + spec.name[len(self.prefix):],
                                           description=description))
        return tuple(out)

    def values(self, values: dict, prefix: str | None = None) -> dict:
        """The parameters of one sensor of a stay (``prefix``: one of :attr:`prefixes`,
        default the first), keys without the prefix."""
        prefix = prefix or self.prefix
        return {key[len(prefix):]: value for key, value in values.items()
                if key.startswith(prefix)}
