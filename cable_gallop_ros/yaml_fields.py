"""The fields of a configuration YAML file, validated: typed access that names the file,
the dotted field and what was expected in every error (:class:`ConfigError`).

Every number is SI unless its key ends in ``_deg`` (degrees). The cable description
(:mod:`config`), the coefficient sets (:mod:`aero_file`) and the node's parameters files
are read through it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import UserError
from .files import FileInputError, load_yaml, read_text, shown


class ConfigError(UserError, ValueError):
    """A configuration file is missing, unreadable or violates its schema."""


def read_yaml_mapping(path: Path, what: str) -> dict:
    """Read a YAML file that must hold a mapping (bounded safe loader, regular files only).

    Raises:
        ConfigError: missing, unreadable, too large, not YAML, or not a mapping.
    """
    try:
        data = load_yaml(read_text(path, what), path)
    except FileInputError as exc:
        raise ConfigError(str(exc)) from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of fields at the top level")
    return data


class Fields:
    """Typed access to a nested mapping that names the failing field in errors."""

    def __init__(self, data: dict, path: Path | str, prefix: str = "") -> None:
        self.data = data
        self.path = path
        self.prefix = prefix

    def _name(self, key: str) -> str:
        name = f"{self.prefix}{key}"
        return name if len(name) <= 80 else f"{name[:60]}... ({len(name)} characters)"

    def fail(self, key: str, message: str) -> ConfigError:
        return ConfigError(f"{self.path}: field '{self._name(key)}' {message}")

    def section(self, key: str) -> Fields:
        value = self.data.get(key)
        if not isinstance(value, dict):
            raise self.fail(key, "is missing or not a mapping")
        return Fields(value, self.path, f"{self._name(key)}.")

    def allow_only(self, *keys: str) -> None:
        """Reject unknown keys, so a misspelt optional field is not silently ignored."""
        unknown = sorted(set(self.data) - set(keys), key=str)  # keys may be numbers too
        if unknown:
            raise self.fail(unknown[0], f"is not a known field (known: {', '.join(keys)})")

    def has(self, key: str) -> bool:
        return key in self.data

    def number(
        self,
        key: str,
        *,
        default: float | None = None,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
        unit: str = "",
    ) -> float:
        if key not in self.data:
            if default is None:
                raise self.fail(key, f"is required ({_range_text(low, high, low_open, unit)})")
            return float(default)
        value = _as_number(self.data[key])
        if value is None:
            raise self.fail(key, f"must be a number, got {shown(self.data[key])}")
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {shown(self.data[key])}")
        too_low = low is not None and (value <= low if low_open else value < low)
        too_high = high is not None and value > high
        if too_low or too_high:
            raise self.fail(
                key, f"= {value:g} is out of range ({_range_text(low, high, low_open, unit)})"
            )
        return value

    def integer(self, key: str, *, default: int, low: int, high: int) -> int:
        value = self.data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be a whole number, got {shown(value)}")
        if not low <= value <= high:
            raise self.fail(key, f"= {value} is out of range ({low} to {high})")
        return value

    def text(self, key: str, *, default: str | None = None) -> str:
        value = self.data.get(key, default)
        if not isinstance(value, str) or not value:
            raise self.fail(key, "must be a non-empty string")
        return value

    def number_list(self, key: str, *, min_length: int = 1) -> np.ndarray:
        value = self.data.get(key)
        if not isinstance(value, list) or len(value) < min_length:
            raise self.fail(key, f"must be a list of at least {min_length} numbers")
        numbers = [_as_number(item) for item in value]
        for item, number in zip(value, numbers):
            if number is None:
                raise self.fail(key, f"must hold numbers only, got {shown(item)}")
            if not math.isfinite(number):
                raise self.fail(key, f"must hold finite numbers only, got {shown(item)}")
        return np.array(numbers, dtype=float)

    def number_table(self, key: str, rows: int, columns: int | None) -> np.ndarray:
        """A list of ``rows`` numbers (``columns`` None) or of ``rows`` lists of
        ``columns`` numbers each."""
        if columns is None:
            values = self.number_list(key, min_length=1)
            if len(values) != rows:
                raise self.fail(key, f"must hold {rows} numbers (one per table point), "
                                f"got {len(values)}")
            return values
        raw = self.data.get(key)
        if not isinstance(raw, list) or len(raw) != rows:
            raise self.fail(key, f"must be a list of {rows} rows (one per beta_deg value), "
                            f"each a list of {columns} numbers (one per reynolds value)")
        table = []
        for k, row in enumerate(raw):
            name = f"{key}[{k}]"
            values = Fields({name: row}, self.path, self.prefix).number_list(name)
            if len(values) != columns:
                raise self.fail(f"{key}[{k}]", f"must hold {columns} numbers (one per "
                                f"reynolds value), got {len(values)}")
            table.append(values)
        return np.array(table)

    def flag(self, key: str, *, default: bool) -> bool:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {shown(value)}")
        return value

    def pair(self, key: str, unit: str) -> tuple[float, float]:
        """[low, high] with low < high."""
        values = self.number_list(key, min_length=2)
        if len(values) != 2 or not values[0] < values[1]:
            raise self.fail(key, f"must be [min, max] with min < max ({unit})")
        return float(values[0]), float(values[1])


def _as_number(value) -> float | None:
    """A YAML number as float, or None. Accepts exponent strings such as "2.1e11",
    which YAML 1.1 (PyYAML) reads as text unless written "2.1e+11"."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:  # an integer beyond float range: "must be finite"
            return math.inf if value > 0 else -math.inf
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def _range_text(low, high, low_open, unit) -> str:
    unit = f" {unit}" if unit else ""
    if low is not None and high is not None:
        return f"expected {low:g}{unit} {'<' if low_open else '<='} value <= {high:g}{unit}"
    if low is not None:
        return f"expected value {'>' if low_open else '>='} {low:g}{unit}"
    if high is not None:
        return f"expected value <= {high:g}{unit}"
    return "expected a number"


def check_schema(fields: Fields, expected: str) -> None:
    schema = fields.data.get("schema")
    if schema != expected:
        raise fields.fail("schema", f"must be {expected!r}, got {shown(schema)}")
