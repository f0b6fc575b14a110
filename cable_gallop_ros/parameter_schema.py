"""One parameter's schema entry (:class:`Parameter`): type, default, range, unit,
description, and the check of a value against it.

:mod:`parameters` holds the node's schema made of these entries; the sensor kinds of
:mod:`sensors` declare the entries of one sensor with them (below :mod:`parameters`,
which gathers every kind's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import UserError
from .files import shown


class ParameterError(UserError, ValueError):
    """A parameter value, a params file or a ``--set`` is invalid (message names it)."""


@dataclass(frozen=True)
class Parameter:
    """One node parameter.

    Attributes:
        name: parameter name (for stay parameters the key under ``stays.<stay>.``).
        kind: float, int, str, bool or list (a list of strings).
        default: value when not given.
        description: one line for descriptors and the parameter table (doc/node.md).
        unit: unit of a number ("" when dimensionless or not a number).
        low, high: inclusive range of a number (None: unbounded on that side).
        choices: allowed strings (empty: any non-empty string).
        read_only: fixed after start.
        section: "monitor" (a monitor setting), "conversion" (the speed conversion),
            "node" (topics, recording, diagnostics) or "stay" (per stay).
    """

    name: str
    kind: type
    default: object
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    section: str = "monitor"

    def problem(self, value, label: str | None = None) -> str | None:
        """Why ``value`` is not a valid value of this parameter, or None if it is."""
        label = label or self.name
        if self.kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"{label} must be a number, got {shown(value)}"
            try:
                number = float(value)
            except OverflowError:
                return f"{label} = {shown(value)} is too large"
            if not math.isfinite(number):
                return f"{label} must be a finite number, got {shown(value)}"
            return self._range_problem(number, label)
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                return f"{label} must be a whole number, got {shown(value)}"
            return self._range_problem(value, label)
        if self.kind is bool:
            return None if isinstance(value, bool) else f"{label} must be true or false"
        if self.kind is list:
            if value is None:  # rcl reads an empty list `[]` as "not set"
                return f"{label} is empty or not set: give a list of strings"
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                return f"{label} must be a list of strings, got {shown(value)}"
            if any("\x00" in v for v in value):
                return f"{label} holds a NUL character, got {shown(value)}"
            return None
        if not isinstance(value, str):
            return f"{label} must be a string, got {shown(value)}"
        if "\x00" in value:  # no ROS string, file name or topic holds one
            return f"{label} holds a NUL character, got {shown(value)}"
        if self.choices and value not in self.choices:
            return f"{label} = {shown(value)} is not one of {', '.join(self.choices)}"
        return None

    def _range_problem(self, number: float, label: str) -> str | None:
        if (self.low is not None and number < self.low) or (
                self.high is not None and number > self.high):
            return f"{label} = {shown(number)} is out of range ({self.range_text()})"
        return None

    def range_text(self) -> str:
        """The allowed values as text, e.g. "0.01 to 0.99" or "deg / rad"."""
        if self.choices:
            return " / ".join(self.choices)
        if self.low is None and self.high is None:
            return ""
        low = "" if self.low is None else f"{self.low:g}"
        high = "" if self.high is None else f"{self.high:g}"
        return f"{low} to {high}".strip()

    def coerce(self, value):
        """``value`` (valid) in the parameter's own type: whole numbers become floats."""
        return float(value) if self.kind is float else value


def entry(name, kind, default, description, unit="", low=None, high=None, choices=(),
         read_only=False, section="monitor") -> Parameter:
    """A :class:`Parameter` from positional arguments (the schemas read as tables)."""
    return Parameter(name, kind, default, description, unit, low, high, tuple(choices),
                     read_only, section)
