"""The output vocabulary, in one place: every name and value the monitor gives out.

The node publishes these topics, the recorder writes them, the offline replay writes
them as MCAP and as a CSV, and the report and the demo read them; each of those takes
its names from here (no ROS, no encoding: the CDR is :mod:`bag.encoding`'s, the fleet
message's :class:`recording.FleetMessages`):

- per stay, under ``<stay>/``: :data:`OUTPUT_TOPICS` (std_msgs/Float64, the values of
  :func:`published_values`) and, for a stay with an accelerometer,
  :data:`HEALTH_TOPICS` (plus ``<sensor>/`` :data:`AMPLITUDE` with several), each sensor
  kind's (:data:`SENSOR_TOPICS`: ``measured_force`` with a load cell);
- the fleet message :data:`FLEET_TOPIC` (std_msgs/Float64MultiArray): the sample time
  (:data:`FLEET_TIME`, at the layout's data_offset) and every stay's :data:`FLEET_FIELDS`
  in :func:`fleet_layout`, the data of :func:`fleet_values`;
- the alerts :data:`ALERTS_TOPIC` (std_msgs/String, JSON) and :data:`DIAGNOSTICS_TOPIC`;
- the replay's CSV: :data:`CSV_COLUMNS` (headers :data:`CSV_FIELDS`).

Topic names other than /diagnostics are relative: under the node's namespace
(:func:`output_topic`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

from .sensors.accelerometer import ACCELEROMETER
from .sensors.kinds import KINDS

if TYPE_CHECKING:
    import numpy as np

    from .monitor import StayResult, Update

#: Per-stay output topics (under ``<stay>/``), in publishing order.
OUTPUT_TOPICS = ("margin", "utilization", "critical_speed", "damping_ratio", "least_margin",
                 "alpha", "beta", "predicted_amplitude")
#: The fleet message (one per published update, every stay): its topic, and its columns,
#: the per-stay topics' values (nan where a topic is not published), the level code and
#: the stay's damping reserve (:data:`FLEET_RESERVE`).
FLEET_TOPIC = "fleet"
#: The fleet column of a stay with ``accelerometer.design_speed``: the least over its modes
#: of the measured structural damping minus the demand [-] of its latest window, from one
#: step after the window was cut (nan before, and for other stays; see doc/damping.md).
FLEET_RESERVE = "damping_reserve"
FLEET_FIELDS = (*OUTPUT_TOPICS, "level", FLEET_RESERVE)
#: The fleet message's data starts with the update's sample time, [seconds, nanoseconds]
#: (both whole numbers, exact in float64), and MultiArrayLayout.data_offset says so: the
#: stays' table starts at data[FLEET_DATA_OFFSET]. A Float64MultiArray has no header; the
#: layout's own padding convention keeps the time with the values without a column
#: repeated on every stay's row (see doc/outputs.md).
FLEET_TIME = ("time_sec", "time_nanosec")
FLEET_DATA_OFFSET = len(FLEET_TIME)
#: The alerts (level changes and the current levels, JSON; reliable, transient local).
ALERTS_TOPIC = "alerts"
#: The diagnostic arrays (absolute, as ROS tools expect them).
DIAGNOSTICS_TOPIC = "/diagnostics"
#: Per-stay health topics (under ``<stay>/``) of a stay with an accelerometer, "{label}"
#: each mode of the model (v1, w1, ...): the accelerometer kind's outputs, units there
#: (:data:`sensors.accelerometer.OUTPUTS`).
HEALTH_TOPICS = ACCELEROMETER.outputs
#: Every sensor kind's per-stay topics (a stay with a load cell adds ``measured_force``
#: [N], its force averaged over each analysis window).
SENSOR_TOPICS = tuple(topic for kind in KINDS for topic in kind.outputs)
#: Suffix of a further topic of a stay with several accelerometers:
#: ``<stay>/<sensor>/amplitude_ratio``, each sensor's largest modal amplitude / b [-].
AMPLITUDE = "amplitude_ratio"


def output_topic(namespace: str, name: str) -> str:
    """Full name of a node output ``name`` (e.g. "seed_2c/margin") under ``namespace``."""
    namespace = namespace.rstrip("/")
    return f"{namespace}/{name}" if namespace else f"/{name}"


def published_values(result: StayResult) -> list[tuple[str, float]]:
    """(topic suffix, value) the node publishes for one stay result, in OUTPUT_TOPICS order.

    Each topic carries the result's field of the same name: margin, utilization,
    critical_speed and damping_ratio only while the mean direction is assessed;
    least_margin while any of the spread is; alpha, beta always; predicted_amplitude
    (largest stable cycle / b) where the model file's amplitude table gives one. The node
    and the offline replay both publish exactly this.
    """
    spread = not math.isnan(result.least_margin)
    shown = {"margin": result.assessed, "utilization": result.assessed,
             "critical_speed": result.assessed, "damping_ratio": result.assessed,
             "least_margin": spread, "alpha": True, "beta": True,
             "predicted_amplitude": not math.isnan(result.predicted_amplitude)}
    return [(topic, getattr(result, topic)) for topic in OUTPUT_TOPICS if shown[topic]]


def fleet_layout(names: tuple[str, ...]) -> tuple[tuple[str, int, int], ...]:
    """(label, size, stride) of the fleet message's dimensions, as in
    std_msgs/MultiArrayDimension: the stays (rows, labelled ``"stay: a,b,..."`` in
    monitoring order) and the fields (columns, ``"field: margin,..."``). ROS names hold
    no comma, so the labels name every row and column unambiguously."""
    width = len(FLEET_FIELDS)
    return ((f"stay: {','.join(names)}", len(names), len(names) * width),
            (f"field: {','.join(FLEET_FIELDS)}", width, width))


def fleet_values(update: Update) -> np.ndarray:
    """The fleet message's data for ``update``: its sample time (:data:`FLEET_TIME`), then
    row-major one row per stay, the columns of :data:`FLEET_FIELDS` (level as its code,
    :class:`monitor.Level`; the last from ``update.fleet_health``)."""
    import numpy as np

    sec, nanosec = divmod(update.wind.time_ns, 1_000_000_000)
    health = update.fleet_health
    if health is None:
        health = np.full(len(update.stays), np.nan)
    table = np.column_stack((update.stays.columns(FLEET_FIELDS[:-1]), health))
    return np.concatenate(([float(sec), float(nanosec)], table.ravel()))


def fleet_time_ns(data) -> int:
    """The sample time [ns] a fleet message's data (with its :data:`FLEET_TIME` first) holds."""
    return int(data[0]) * 1_000_000_000 + int(data[1])


class CsvColumn(NamedTuple):
    """One column of the replay CSV (a row per stay and accepted wind pair).

    Attributes:
        name: its header.
        kind: what it holds: "time" (the pair's time, seconds with 9 decimals), "stay"
            (the stay's name), "level" (the level's name), "wind" (a number of the
            averaged wind, :class:`monitor.WindAverage`), "result" (a number of the
            stay's :class:`monitor.StayResult`), "assessed" (true or false), "set" (the
            coefficient set deciding at the speed, "" where none does).
        field: the attribute of the wind or the stay result ("wind", "result").
        degrees: an angle [rad] written in degrees.
    """

    name: str
    kind: str
    field: str = ""
    degrees: bool = False


#: The replay CSV's columns, in order; numbers are written with repr (full precision).
CSV_COLUMNS = (
    CsvColumn("time_s", "time"),
    CsvColumn("stay", "stay"),
    CsvColumn("level", "level"),
    CsvColumn("reference_speed", "wind", "reference_speed"),
    CsvColumn("direction_deg", "wind", "direction_from", degrees=True),
    CsvColumn("direction_sigma_deg", "wind", "direction_sigma", degrees=True),
    CsvColumn("theta_deg", "result", "theta", degrees=True),
    CsvColumn("alpha_deg", "result", "alpha", degrees=True),
    CsvColumn("beta_deg", "result", "beta", degrees=True),
    CsvColumn("critical_speed", "result", "critical_speed"),
    CsvColumn("window_top", "result", "window_top"),
    CsvColumn("margin", "result", "margin"),
    CsvColumn("utilization", "result", "utilization"),
    CsvColumn("least_margin", "result", "least_margin"),
    CsvColumn("peak_utilization", "result", "peak_utilization"),
    CsvColumn("damping_ratio", "result", "damping_ratio"),
    CsvColumn("assessed", "assessed"),
    CsvColumn("coefficient_set", "set"),
)
#: The CSV's header.
CSV_FIELDS = tuple(column.name for column in CSV_COLUMNS)
#: Its text columns (read back as text, the others as floats).
CSV_TEXT = tuple(c.name for c in CSV_COLUMNS if c.kind in ("stay", "level", "assessed",
                                                             "set"))
