"""Stability margin of a stay for one wind (speed, direction), from its model's tables.

This is the one evaluation path shared by the CLI, the monitor node and the
offline replay. The lookup arithmetic is written once, in :func:`_read` (where an
angle falls in the table), :func:`_margin_at` and :func:`_arc_between`, over an *array
namespace* (as the array API standard does): :data:`_SCALAR` runs it on Python floats
with the ``math`` module and lists, microseconds per call; :data:`_VECTOR` runs it on
numpy arrays. Both take the same steps, so a single sample and a batch agree bit for
bit on V_cr and damping (alpha and beta go through the platform's sin/asin/atan2 in
both). What the monitor needs of a stay for one wind, the margin at the mean direction
and the least V_cr over the spread, is one call (:meth:`MarginEvaluator.assess`,
:meth:`~MarginEvaluator.assess_batch`) that reads the table at the three angles in one
pass (at a thousand stays, numpy's cost per call is still about as large as its cost
per element).

The model's table covers the reduced angle theta_r in [0, 90] deg; :mod:`margin_tables`
unfolds it once onto the whole circle, two turns of it, so a lookup is a binary search
and an arc across north or across a symmetry line needs no special case.

What is read at a direction: V_cr, the lowest onset, and the *window top* V_top, the top
of the highest unstable window (inf: still unstable at the search limit); [V_cr, V_top]
is the hull of the unstable speeds (a stable gap between two windows, which the shipped
stay does not have, is read as unstable: conservative). For a speed V

    margin      = max(V_cr - V, V - V_top)        [m/s]  (< 0 inside, distance to the
                                                          nearest window edge outside)
    utilization = min(V / V_cr, V_top / V)        [-]    (>= 1 inside the window or on
                                                          its edge, < 1 outside)

so below the window they are the familiar V_cr - V and V / V_cr, and above a closed
window they measure the distance down to its top. The levels (:mod:`monitor`) use them.

Interpolation: V_cr(theta) and V_top(theta) are linear between neighbouring nodes when
both have an onset; if one has none below the search limit (inf) the other's values are
used (the conservative choice). An angle on a node (to within NODE_SNAP of the spacing)
reads that node alone; on a *double node* (a jump: the values just left and right of
it at one angle) it reads the conservative copy (assessed before not assessed, then
the lower V_cr). Between two nodes a wind is assessed only when both are and its
speed lies in both nodes' assessed speed range (where some coefficient set's
Reynolds-number box holds it); a segment never spans a yaw boundary of a set (those are
double nodes). The set reported for a speed is the one deciding there at the node read
(the sets' Reynolds boxes cut the speeds into segments, recorded per node). Damping is
bilinear in (theta, V) on the damping table; above its
highest speed, or outside the valid speeds, it is unknown (nan), never extrapolated.

The least V_cr over an arc of directions uses that V_cr is piecewise linear: its
minimum lies at a node inside the arc or at an end; likewise the highest and the lowest
window top. Sparse tables give O(1) range minima and maxima (and the valid speed range
over the arc); prefix counts give the unassessed nodes inside. Over an arc the
utilization is bounded by min(V / least V_cr, highest V_top / V) and the margin by
max(least V_cr - V, V - highest V_top): each is at least as alarming as at any
direction of the arc.
"""

from __future__ import annotations

import bisect
import copy
import math
import operator
from dataclasses import dataclass
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

from .margin_tables import build_tables
from .mechanics.angles import HALF_PI, TWO_PI, theta_from_direction, wrap_two_pi
from .mechanics.direction_table import DirectionTable
from .mechanics.directions import NO_SET
from .mechanics.postcritical import AmplitudeTable
from .model_file import PrecomputedModel

OUTSIDE_DATA = "not assessed: yaw angle outside every coefficient set's validity"
OUTSIDE_SPEEDS = ("not assessed: wind speed outside the Reynolds-number range of the "
                  "coefficient set")
#: Positions of a speed relative to the unstable window of its direction.
BELOW_WINDOW, INSIDE_WINDOW, ABOVE_WINDOW = "below", "inside", "above"
NODE_SNAP = 1e-9  # in units of the node spacing
_NEAR_ONE = 1.0 - NODE_SNAP
_INF = math.inf


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class Margin:
    """Stability margin of one stay for one wind.

    Attributes:
        theta: paper's wind angle [rad] in [0, 2 pi).
        alpha, beta: attack and yaw angles [rad].
        critical_speed: V_cr [m/s], the lowest onset (inf: no onset below the search
            limit; nan: not assessed).
        window_top: top of the unstable speeds V_top [m/s] (inf: unstable at the search
            limit, or no window; nan: not assessed).
        margin: max(V_cr - V, V - V_top) [m/s]: positive = stable, the distance to the
            nearest window edge.
        utilization: min(V / V_cr, V_top / V) [-]: >= 1 inside the window.
        damping_ratio: least total modal damping ratio at V [-] (nan above the table).
        assessed: False where no coefficient set is valid for this wind.
        reason: why not assessed ("" when assessed).
        coefficient_set: name of the set that decides at this speed ("" where none does).
        calm: True below the Reynolds numbers of the deciding set's data, where its
            coefficients are held (``hold_below_reynolds``).
        above_window: True if the speed lies above a closed unstable window (V > V_top).
    """

    theta: float
    alpha: float
    beta: float
    critical_speed: float
    window_top: float
    margin: float
    utilization: float
    damping_ratio: float
    assessed: bool
    reason: str
    coefficient_set: str
    calm: bool
    above_window: bool

    @property
    def position(self) -> str:
        """Where the speed lies relative to the unstable window: "below", "inside" or
        "above" (a closed window); "" where not assessed."""
        if not self.assessed:
            return ""
        return window_position(self.utilization, self.above_window)


def window_position(utilization: float, above_window: bool) -> str:
    """"inside" (utilization >= 1: in the window or on its edge), "above" (above a closed
    window) or "below"."""
    if utilization >= 1.0:
        return INSIDE_WINDOW
    return ABOVE_WINDOW if above_window else BELOW_WINDOW


class Spread(NamedTuple):
    """What a stay's model says over an arc of directions at one speed.

    Attributes:
        least_critical_speed: least V_cr over the assessed part [m/s] (nan: none).
        highest_top: highest window top over it [m/s] (-inf: no window anywhere).
        lowest_top: lowest window top over it [m/s] (inf: no closed window anywhere).
        assessed: the whole arc is assessed at that speed.
    """

    least_critical_speed: float
    highest_top: float
    lowest_top: float
    assessed: bool


def not_assessed_reason(set_name: str) -> str:
    """Why a wind is not assessed: no set covers its yaw angle (``set_name`` ""), or the
    set ``set_name`` that covers it does not cover its speed's Reynolds number."""
    return f"{OUTSIDE_SPEEDS} {set_name}" if set_name else OUTSIDE_DATA


def _scalar_where(condition, if_true, if_false):
    return if_true if condition else if_false


#: Python floats, math and lists: one sample in microseconds.
_SCALAR = SimpleNamespace(
    sin=math.sin,
    cos=math.cos,
    asin=math.asin,
    atan2=math.atan2,
    where=_scalar_where,
    minimum=min,
    maximum=max,
    logical_not=operator.not_,
    floor_index=int,
    insertion=bisect.bisect_right,
    rows=operator.getitem,
)
#: numpy arrays: the same arithmetic over a batch.
_VECTOR = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    asin=np.arcsin,
    atan2=np.arctan2,
    where=np.where,
    minimum=np.minimum,
    maximum=np.maximum,
    logical_not=np.logical_not,
    floor_index=lambda x: np.asarray(x).astype(np.int64),
    insertion=lambda nodes, x: np.searchsorted(nodes, x, "right"),
    rows=lambda table, index: _columns_first(table.take(index, axis=0)),
)


def _columns_first(rows: np.ndarray) -> np.ndarray:
    """The rows looked up, column axis first (unpacked, one array per column)."""
    return rows.transpose((rows.ndim - 1, *range(rows.ndim - 1)))


class MarginEvaluator:
    """Fast margin lookups for one precomputed model.

    Args:
        model: the precomputed model.
        chord_bearing: plan bearing of this stay's chord, lower to upper anchorage
            [rad]; default the model file's. One model can serve several stays of the
            same make that point different ways.
    """

    def __init__(self, model: PrecomputedModel, chord_bearing: float | None = None) -> None:
        self.model = model
        self._bearing = model.chord_bearing if chord_bearing is None else chord_bearing
        self._build(model.table, model.inclination)

    @classmethod
    def for_table(cls, table: DirectionTable, inclination: float,
                  chord_bearing: float = HALF_PI) -> MarginEvaluator:
        """An evaluator of a bare direction table (no model file; ``model`` is None), for
        stays being designed or tested. The default bearing makes theta = direction."""
        evaluator = cls.__new__(cls)
        evaluator.model = None
        evaluator._bearing = chord_bearing
        evaluator._build(table, inclination)
        return evaluator

    def _build(self, table: DirectionTable, inclination: float) -> None:
        self._set_names = list(table.set_names)
        self._arrays, self._lists = build_tables(table, inclination)

    @property
    def chord_bearing(self) -> float:
        """Plan bearing of the stay's chord, lower to upper anchorage [rad]."""
        return self._bearing

    @property
    def tables_id(self) -> int:
        """Identity of the lookup tables: equal for the evaluators of one model (see
        :meth:`oriented`), whose stays one batch call can evaluate together (the tables
        do not depend on the bearing, only theta does)."""
        return id(self._arrays)

    @property
    def amplitude_table(self) -> AmplitudeTable | None:
        """The model file's predicted limit-cycle amplitudes (``precompute --postcritical``),
        or None: the monitor then levels on the linear model alone."""
        return None if self.model is None else self.model.amplitude_table

    def oriented(self, chord_bearing: float) -> MarginEvaluator:
        """The same model's evaluator for a stay whose chord bearing is ``chord_bearing``
        [rad]; shares the (large) lookup tables instead of rebuilding them."""
        twin = copy.copy(self)
        twin._bearing = chord_bearing
        return twin

    def node_angles(self) -> np.ndarray:
        """The table's nodes unfolded onto the circle: theta [rad] in [0, 2 pi), sorted
        (a double node appears twice). V_cr is linear between consecutive ones."""
        return self._arrays.nodes[: (len(self._arrays.nodes) - 1) // 2].copy()

    def set_name(self, index: int) -> str:
        """Name of coefficient set ``index`` ("" for NO_SET)."""
        return "" if index == NO_SET else self._set_names[index]

    # -- angles -------------------------------------------------------------

    def theta_from_direction(self, direction_from: float) -> float:
        """Paper's theta [rad] in [0, 2 pi) for a meteorological direction [rad]."""
        return theta_from_direction(direction_from, self._bearing)

    def theta_from_direction_batch(self, direction_from: np.ndarray) -> np.ndarray:
        """Array form of :meth:`theta_from_direction`."""
        return theta_from_direction(np.asarray(direction_from, dtype=float), self._bearing)

    # -- one sample ---------------------------------------------------------

    def evaluate(self, theta: float, speed: float) -> Margin:
        """Margin at paper angle ``theta`` [rad, in [0, 2 pi)] and reference speed V [m/s].

        Raises:
            ValueError: if ``speed`` is negative or not finite, or theta is out of range.
        """
        _check_sample(theta, speed)
        t = self._lists
        return self._margin(theta, speed, _margin_at(_SCALAR, t, theta, speed,
                                                     _read(_SCALAR, t, theta)))

    def assess(self, theta: float, speed: float, half: float) -> tuple[Margin, Spread]:
        """:meth:`evaluate` at ``theta`` and :meth:`spread` over theta +- ``half`` [rad]
        at ``speed``, in one pass: what the monitor needs of a stay for one wind.

        Raises:
            ValueError: as :meth:`evaluate`.
        """
        _check_sample(theta, speed)
        margin, arc = _assess(_SCALAR, self._lists, theta, speed, theta - half, 2.0 * half,
                              speed)
        return self._margin(theta, speed, margin), Spread(*arc)

    def _margin(self, theta: float, speed: float, looked_up: tuple) -> Margin:
        alpha, beta, direction_ok, speed_ok, critical, damping, index, top, calm = looked_up
        nan = math.nan
        if not direction_ok:
            return Margin(theta, alpha, beta, nan, nan, nan, nan, nan, False,
                          not_assessed_reason(""), "", False, False)
        if not speed_ok:
            name = self.set_name(index)
            return Margin(theta, alpha, beta, nan, nan, nan, nan, nan, False,
                          not_assessed_reason(name), name, False, False)
        margin, utilization, above = _window_rule(_SCALAR, speed, critical, top)
        return Margin(theta, alpha, beta, critical, top, margin, utilization, damping, True,
                      "", self._set_names[index], calm, above)

    def critical_speed_at(self, theta: float) -> float:
        """Interpolated V_cr [m/s] at theta [rad, in [0, 2 pi)]; nan where not assessed
        (whatever the speed: V_cr is a property of the direction)."""
        _, _, _, _, assessed, critical, _, _, _ = _read(_SCALAR, self._lists, theta)
        return critical if assessed else math.nan

    def least_critical_speed(self, theta_low: float, width: float,
                             speed: float | None = None) -> tuple[float, bool]:
        """Least V_cr [m/s] over the arc [theta_low, theta_low + width] [rad].

        Returns (least V_cr over the assessed part, whether the whole arc is assessed);
        (nan, False) if no part is assessed. With ``speed`` [m/s], the arc counts as
        assessed only if that speed lies in the valid speed range everywhere on it.
        """
        return self.spread(theta_low, width, speed)[::3]

    def spread(self, theta_low: float, width: float, speed: float | None = None) -> Spread:
        """:class:`Spread` over the arc [theta_low, theta_low + width] [rad] (least V_cr
        and the window tops; assessed as in :meth:`least_critical_speed`)."""
        return Spread(*_spread_over_arcs(_SCALAR, self._lists, theta_low, width,
                                         math.nan if speed is None else speed))

    # -- arrays -------------------------------------------------------------

    def evaluate_batch(self, theta: np.ndarray, speed: np.ndarray) -> dict[str, np.ndarray]:
        """Array form of :meth:`evaluate`: a dict of arrays named like :class:`Margin`
        (``set_index`` instead of the set's name; ``reason`` is left out).

        Invalid samples (negative or non-finite speed, theta out of range) are not
        assessed rather than raising, so one bad sample cannot stop a batch;
        ``valid_input`` marks them.
        """
        theta, speed = np.broadcast_arrays(np.asarray(theta, dtype=float),
                                           np.asarray(speed, dtype=float))
        valid_input, safe_theta, safe_speed = _safe_samples(theta, speed)
        t = self._arrays
        with np.errstate(invalid="ignore", divide="ignore"):
            (at_theta,) = _VECTOR.read(t, safe_theta)
            return _margin_arrays(theta, speed, valid_input, _margin_at(
                _VECTOR, t, safe_theta, safe_speed, at_theta))

    def assess_batch(self, theta: np.ndarray, speed: np.ndarray, half: np.ndarray
                     ) -> dict[str, np.ndarray]:
        """Array form of :meth:`assess`: :meth:`evaluate_batch`'s arrays and the
        :class:`Spread` fields over theta +- ``half`` [rad] (``least_critical_speed``,
        ``highest_top``, ``lowest_top``, ``spread_assessed``), equal to the two calls bit
        for bit and cheaper (the monitor's call for each wind: one read of the three
        angles)."""
        theta = np.asarray(theta, dtype=float)
        speed = np.asarray(speed, dtype=float)
        half = np.asarray(half, dtype=float)
        shape = np.broadcast(theta, speed, half).shape
        if theta.shape != shape:  # the three angles are read as one array
            theta = np.broadcast_to(theta, shape)
        valid_input, safe_theta, safe_speed = _safe_samples(theta, speed)
        with np.errstate(invalid="ignore", divide="ignore"):
            margin, arc = _assess(_VECTOR, self._arrays, safe_theta, safe_speed,
                                  theta - half, 2.0 * half, speed)
            out = _margin_arrays(theta, speed, valid_input, margin)
        out.update(zip(SPREAD_KEYS, arc))
        return out

    def least_critical_speed_batch(self, theta_low: np.ndarray, width: np.ndarray,
                                   speed: np.ndarray | None = None
                                   ) -> tuple[np.ndarray, np.ndarray]:
        """Array form of :meth:`least_critical_speed`."""
        arc = self.spread_batch(theta_low, width, speed)
        return arc["least_critical_speed"], arc["spread_assessed"]

    def spread_batch(self, theta_low: np.ndarray, width: np.ndarray,
                     speed: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Array form of :meth:`spread`: arrays named :data:`SPREAD_KEYS`."""
        theta_low, width, speed = np.broadcast_arrays(
            np.asarray(theta_low, dtype=float), np.asarray(width, dtype=float),
            np.asarray(np.nan if speed is None else speed, dtype=float))
        with np.errstate(invalid="ignore"):
            return dict(zip(SPREAD_KEYS, _spread_over_arcs(_VECTOR, self._arrays, theta_low,
                                                           width, speed)))

    def valid_speeds_over_arc_batch(self, theta_low: np.ndarray, width: np.ndarray
                                    ) -> tuple[np.ndarray, np.ndarray]:
        """The speeds at which :meth:`least_critical_speed` counts each arc [theta_low,
        theta_low + width] [rad] as assessed: (lowest, highest) [m/s], the valid speed
        ranges of the arc's assessed part intersected (lowest > highest: no speed;
        (-inf, inf) where no part is assessed)."""
        theta_low, width = np.broadcast_arrays(np.asarray(theta_low, dtype=float),
                                               np.asarray(width, dtype=float))
        t = self._arrays
        with np.errstate(invalid="ignore"):
            (_, _, speed_low, speed_high, _, _), _ = _arc(_VECTOR, t, theta_low, width)
        return speed_low, speed_high


#: Keys of a :class:`Spread` in the batch results (``spread_assessed`` for ``assessed``).
SPREAD_KEYS = ("least_critical_speed", "highest_top", "lowest_top", "spread_assessed")


def spread_values(speed: float, spread: Spread) -> tuple[float, float, bool]:
    """(least margin [m/s], peak utilization [-], above a closed window somewhere) over
    an arc from its :class:`Spread` at V [m/s]: bounds at least as alarming as the margin
    and utilization at any direction of the arc (nan where no part is assessed)."""
    return _spread_rule(_SCALAR, speed, spread)


def spread_values_batch(speed: np.ndarray, arrays: dict[str, np.ndarray]
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Array form of :func:`spread_values` (``arrays``: the :data:`SPREAD_KEYS`)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return _spread_rule(_VECTOR, speed, [arrays[k] for k in SPREAD_KEYS])


def _spread_rule(xp, speed, spread):
    least, highest, lowest = spread[0], spread[1], spread[2]
    # No window anywhere (highest -inf): then V_cr is inf too and the top must not count.
    margin, utilization, _ = _window_rule(xp, speed, least, xp.maximum(highest, 0.0))
    return margin, utilization, speed > lowest


def _window_rule(xp, speed, critical, top):
    """(margin, utilization, above a closed window) of a speed V [m/s] against the
    unstable speeds [V_cr, V_top] (the module docstring): max(V_cr - V, V - V_top),
    min(V / V_cr, V_top / V), V > V_top."""
    margin = xp.maximum(critical - speed, speed - top)
    # V_top / V at V = 0 is inf (no zero division on floats): the min is then V / V_cr.
    utilization = xp.minimum(speed / critical, top / xp.maximum(speed, 1e-300))
    return margin, utilization, speed > top


def _check_sample(theta: float, speed: float) -> None:
    if not (0.0 <= speed < _INF and 0.0 <= theta < TWO_PI):
        raise ValueError(f"need a finite wind speed >= 0 m/s and theta in [0, 2 pi) rad, "
                         f"got {speed!r} m/s and {theta!r} rad")


def _safe_samples(theta: np.ndarray, speed: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid input, theta and speed with 0 in place of invalid samples): the tables are
    read at a safe place, and the result is not assessed there."""
    valid_input = (np.isfinite(speed) & (speed >= 0.0) & (theta >= 0.0) & (theta < TWO_PI))
    return valid_input, np.where(valid_input, theta, 0.0), np.where(valid_input, speed, 0.0)


def _margin_arrays(theta: np.ndarray, speed: np.ndarray, valid_input: np.ndarray,
                   looked_up: tuple) -> dict[str, np.ndarray]:
    """:meth:`MarginEvaluator.evaluate_batch`'s dict from :func:`_margin_at`'s arrays."""
    alpha, beta, direction_ok, speed_ok, critical, damping, index, top, calm = looked_up
    assessed = direction_ok & speed_ok & valid_input
    critical = np.where(assessed, critical, np.nan)
    top = np.where(assessed, top, np.nan)
    margin, utilization, above = _window_rule(_VECTOR, speed, critical, top)
    return {
        "theta": theta,
        "alpha": alpha,
        "beta": beta,
        "critical_speed": critical,
        "window_top": top,
        "margin": margin,
        "utilization": utilization,
        "damping_ratio": np.where(assessed, damping, np.nan),
        "assessed": assessed,
        "set_index": np.where(direction_ok & valid_input, index, NO_SET),
        "calm": assessed & calm,
        "above_window": assessed & above,
        "valid_input": valid_input,
    }


# ---------------------------------------------------------------------------
# The arithmetic, once, over a namespace ``xp`` (_SCALAR or _VECTOR) and the tables
# ``t`` in the matching form (lists or arrays).


def _read(xp, t, theta):
    """Where ``theta`` [rad, in [0, 4 pi)] reads the table: (nodes at or below theta,
    node k, node j, fraction f, assessed, V_cr, lowest and highest valid speed, V_top).

    theta is snapped to a node within NODE_SNAP of the spacing, so an angle on a node (up
    to rounding) reads that node alone (j = k, f = 0), its conservative copy on a double
    node. Selections are index arithmetic (a bool is 0 or 1 for floats and arrays
    alike) into the two halves of each reading table, and the tables are unpacked once
    (a tuple, not attribute lookups): the scalar path stays at a few calls.
    """
    nodes, geometry, pick_offset, reading, assessed = t[:5]
    above = xp.insertion(nodes, theta)
    i = above - 1
    node, inverse_width = xp.rows(geometry, i)
    f = (theta - node) * inverse_width
    up = f > _NEAR_ONE
    on_node = up | (f < NODE_SNAP)
    i = i + up
    k = i + on_node * pick_offset[i]
    f = f * (1 - on_node)
    r = k + on_node * t.count
    start, slope, low, high, top, top_slope = xp.rows(reading, r)
    return (above, k, k + 1 - on_node, f, assessed[r], start + slope * f, low, high,
            top + top_slope * f)


def _read_vector(t, *angles):
    """:func:`_read` of several arrays of angles (one shape) in one pass, stacked along a
    new first axis (a third of the numpy calls of three reads). The reads of each array,
    in order."""
    return tuple(zip(*_read(_VECTOR, t, np.array(angles))))


def _read_scalar(t, *angles):
    return tuple(_read(_SCALAR, t, a) for a in angles)


def _segment_scalar(t, k, speed):
    """The set deciding at ``speed`` at node ``k``: that of the last run starting at or
    below it; below the first, the node's first set valid in yaw (the one a "speed
    outside the Reynolds-number range" reason names)."""
    j = bisect.bisect_right(t.segment_start[k], speed) - 1
    return t.segment_set[k][j] if j >= 0 else t.set_index[k]


def _segment_vector(t, k, speed):
    starts = t.segment_start[k]
    j = (starts <= speed[..., None]).sum(-1) - 1
    sets = np.take_along_axis(t.segment_set[k], np.maximum(j, 0)[..., None], -1)[..., 0]
    return np.where(j >= 0, sets, t.set_index[k])


_VECTOR.read = _read_vector
_SCALAR.read = _read_scalar
_SCALAR.segment = _segment_scalar
_VECTOR.segment = _segment_vector


def _margin_at(xp, t, theta, speed, point):
    """(alpha, beta, direction assessed, speed in the valid range, V_cr, least damping
    ratio, set deciding at the speed, V_top, calm) at ``theta`` [rad] and V [m/s],
    ``point`` being the read of theta."""
    damping, columns, speed_step, speed_top, speed_count, cos_phi, sin_phi = t[6:13]
    sin_t = xp.sin(theta)
    beta = xp.asin(sin_t * cos_phi)
    alpha = xp.atan2(sin_t * sin_phi, xp.cos(theta))
    _, k, j, f, direction_ok, critical, low, high, top = point
    y = speed / speed_step
    m = xp.minimum(xp.floor_index(y), speed_count - 2)
    m = m + (speed > speed_top) * (speed_count - m)  # above the grid: the nan columns
    g = y - m
    row_k, row_j = k * columns + m, j * columns + m
    at_k = damping[row_k] + g * (damping[row_k + 1] - damping[row_k])
    at_j = damping[row_j] + g * (damping[row_j + 1] - damping[row_j])
    return (alpha, beta, direction_ok, (speed >= low) & (speed <= high), critical,
            at_k + f * (at_j - at_k), xp.segment(t, k, speed), top,
            speed < t.held_below[k])


def _arc_ends(xp, theta_low, width):
    """(low, high) [rad] of arcs from ``theta_low`` over ``width``: low in [0, 2 pi),
    high on the second turn when the arc crosses north, the whole circle at most."""
    low = wrap_two_pi(theta_low)
    return low, low + xp.minimum(width, TWO_PI * (1.0 - 1e-12))


def _end_tops(xp, read):
    """(highest-top, lowest-top) contribution of an arc's end: its V_top where it has a
    window, neutral (-inf, inf) where not (no window, or not assessed: V_cr reads inf)."""
    critical, top = read[5], read[8]
    window = critical < math.inf
    return xp.where(window, top, -math.inf), xp.where(window, top, math.inf)


def _arc_between(xp, t, high, at_low, at_high):
    """(least V_cr over the assessed part of each arc, highest and lowest window top
    there, both ends and every node inside assessed, lowest and highest valid speed
    [m/s] of the assessed part), from the reads of the arc's ends (``high`` its upper end
    [rad])."""
    first, _, _, _, ok_low, least_low, lo_low, hi_low, _ = at_low
    last, _, _, _, ok_high, least_high, lo_high, hi_high, _ = at_high
    # Nodes strictly inside (low, high): first above low, last below high.
    last = last - 1
    last = last - (t.nodes[last] == high)
    has_inside = first <= last
    safe_last = xp.where(has_inside, last, first)
    # Range queries: two rows of one level of the sparse tables.
    span = safe_last - first + 1
    row = t.span_row[span]
    least_a, low_a, high_a, up_a, down_a = xp.rows(t.bounds, row + first)
    least_b, low_b, high_b, up_b, down_b = xp.rows(
        t.bounds, row + safe_last - t.span_back[span])
    inside = xp.where(has_inside, xp.minimum(least_a, least_b), math.inf)
    inside_low = xp.where(has_inside, xp.maximum(low_a, low_b), -math.inf)
    inside_high = xp.where(has_inside, xp.minimum(high_a, high_b), math.inf)
    inside_up = xp.where(has_inside, xp.maximum(up_a, up_b), -math.inf)
    inside_down = xp.where(has_inside, xp.minimum(down_a, down_b), math.inf)
    unassessed = has_inside * (t.unassessed_before[safe_last + 1]
                               - t.unassessed_before[first])
    # An end not assessed reads V_cr = inf: it takes no part in the least.
    least = xp.minimum(inside, xp.minimum(least_low, least_high))
    up_low, down_low = _end_tops(xp, at_low)
    up_high, down_high = _end_tops(xp, at_high)
    highest = xp.maximum(inside_up, xp.maximum(up_low, up_high))
    lowest = xp.minimum(inside_down, xp.minimum(down_low, down_high))
    speed_low = xp.maximum(inside_low, xp.maximum(lo_low, lo_high))
    speed_high = xp.minimum(inside_high, xp.minimum(hi_low, hi_high))
    return (least, ok_low & ok_high & (unassessed == 0), speed_low, speed_high, highest,
            lowest)


def _spread_on_arc(xp, arc, speed):
    """(least V_cr, highest top, lowest top, whole arc assessed) of each arc from
    :func:`_arc_between` (a :class:`Spread`).

    A ``speed`` [m/s] outside the valid speed range of the arc's assessed nodes makes the
    arc not assessed at that speed; nan skips that check. Where nothing is assessed the
    least V_cr is nan.
    """
    least, assessed, speed_low, speed_high, highest, lowest = arc
    speed_inside = ((speed >= speed_low) & (speed <= speed_high)) | (speed != speed)
    whole = assessed & speed_inside
    none = ((least == math.inf) & xp.logical_not(whole)) | xp.logical_not(speed_inside)
    return (xp.where(none, math.nan, least), xp.where(none, math.nan, highest),
            xp.where(none, math.nan, lowest), whole)


def _arc(xp, t, theta_low, width, *also):
    """(:func:`_arc_between` of the arcs [theta_low, theta_low + width] [rad], the reads
    of the angles ``also``): the arcs' ends and those angles read in one pass."""
    low, high = _arc_ends(xp, theta_low, width)
    at_low, at_high, *reads = xp.read(t, low, high, *also)
    return _arc_between(xp, t, high, at_low, at_high), reads


def _spread_over_arcs(xp, t, theta_low, width, speed):
    """:func:`_spread_on_arc` of each arc [theta_low, theta_low + width] [rad] at
    ``speed``."""
    arc, _ = _arc(xp, t, theta_low, width)
    return _spread_on_arc(xp, arc, speed)


def _assess(xp, t, theta, speed, theta_low, width, arc_speed):
    """The margin at theta and V (:func:`_margin_at`) and the spread over the arc
    [theta_low, theta_low + width] at ``arc_speed`` (:func:`_spread_on_arc`), from one
    read of the three angles."""
    arc, (at_theta,) = _arc(xp, t, theta_low, width, theta)
    return _margin_at(xp, t, theta, speed, at_theta), _spread_on_arc(xp, arc, arc_speed)
