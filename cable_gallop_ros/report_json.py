"""The JSON pieces the model's reports share: JSON-safe values, an onset search's unstable
windows, the coefficient sets that decide (the fields of doc/json.md)."""

from __future__ import annotations

import math

import numpy as np

from .mechanics.directions import DirectionProblem
from .mechanics.stability import OnsetSearch


def json_number(value):
    """JSON has no inf/nan: inf becomes "inf", nan becomes null."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def json_ready(value):
    """``value`` with every float made JSON-safe (see :func:`json_number`), recursively."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return json_number(float(value))
    return value


def windows_json(search: OnsetSearch | None) -> list:
    """Unstable windows as JSON: [[V_from, V_to], ...] [m/s], V_to "inf" if still open."""
    if search is None:
        return []
    return [[low, "inf" if math.isinf(high) else high] for low, high in search.windows]


def onset_set_name(here: DirectionProblem, search: OnsetSearch | None) -> str:
    """Name of the coefficient set that decides at the onset V_cr ("" if none), else at
    the lowest assessed speed."""
    if search is not None and search.windows:
        segment = here.segment_at(search.windows[0][0])
    else:
        segment = here.segments[0] if here.segments else None
    return "" if segment is None else segment.coefficients.name


def segments_json(here: DirectionProblem) -> list[dict]:
    """Which coefficient set decides at which speeds: [{from, to, set, held_below}] [m/s]
    (to "inf": no upper limit; held_below: the set's coefficients are held below that
    speed, its calm range, 0 if not)."""
    return [{"from": x.low, "to": json_number(x.high), "set": x.coefficients.name,
             "held_below": x.held_below} for x in here.segments]
