"""The accelerometer: a stay's sensor_msgs/msg/Imu, through the health monitor of
:mod:`vibration` (frequencies, damping, tension by the vibration method, amplitudes).

Its declaration (:data:`ACCELEROMETER`): the keys ``stays.<stay>.accelerometer.*`` (up to
four per stay: ``accelerometer_2.*`` ...), the Imu's CDR (:func:`bag.encoding.decode_imu_sample`:
header stamp and linear_acceleration), its validation counters (those of
:class:`vibration.accumulator.SensorStatistics`) and its outputs
(:data:`outputs.HEALTH_TOPICS`).
"""

from __future__ import annotations

from ..bag.encoding import IMU_TYPE, decode_imu_sample
from ..files import shown
from ..parameter_schema import Parameter, entry
from . import SensorKind

NAME = "accelerometer"
#: The stay directions an axis map names: a1 along the cable (upwards), a2 in plane,
#: a3 out of plane.
AXES = ("a1", "a2", "a3")


def _entry(key: str, kind: type, default, description: str, unit: str = "", low=None,
           high=None) -> Parameter:
    return entry(f"{NAME}.{key}", kind, default, description, unit, low, high,
                 read_only=True, section="stay")


#: Why a sample is rejected (:class:`vibration.accumulator.SensorStatistics` counts them;
#: the node counts "malformed" payloads and samples before /clock, "no_clock", besides)
#: and why a window is withheld.
REJECT_REASONS = ("not_finite", "above_limit", "out_of_order", "duplicate", "rate_high")
WINDOW_REJECT_REASONS = ("too_many_missing", "gaps", "wrong_rate")

SCHEMA: tuple[Parameter, ...] = (
    # The stay's accelerometer (cable health from vibration; doc/vibration.md "In the
    # node"). The defaults are those of vibration.accumulator.AccumulatorSettings
    # and vibration.response.AcceptanceLimits (test_packaging checks they agree).
    _entry("topic", str, "", "sensor_msgs/msg/Imu topic of the stay's "
           "accelerometer (header stamp = sample time); '' = no accelerometer"),
    _entry("position", float, 0.2, "sensor abscissa s/l from the lower "
           "anchorage", "", 0.001, 0.999),
    _entry("axis_map", str, "+a1,+a2,+a3", "the stay direction of the sensor's "
           "x,y,z axes: a1 along the cable (upwards), a2 in plane, a3 out of plane, each signed "
           "and used once"),
    _entry("rate", float, 100.0, "nominal sample rate", "Hz", 1.0, 10000.0),
    _entry("output_rate", float, 2.0, "rate of the analysed samples (boxcar "
           "bins; at most rate)", "Hz", 0.01, 1000.0),
    _entry("window", float, 10800.0, "analysis window (3 h: see "
           "doc/vibration.md on window lengths; at least 64 analysed samples)", "s", 8.0,
           604800.0),
    _entry("step", float, 600.0, "time between analysis windows", "s", 1.0,
           604800.0),
    _entry("max_abs", float, 50.0, "larger |acceleration| on an axis is "
           "rejected (above_limit)", "m/s^2", 0.1, 1000.0),
    _entry("max_gap", float, 5.0, "a longer silence is a gap, skipped by the "
           "analysis (over a tenth of the window it restarts the window)",
           "s", 0.01, 3600.0),
    _entry("max_missing", float, 0.01, "largest fraction of interpolated "
           "(short-dropout) bins in a window (more: withheld)", "", 0.0, 0.5),
    _entry("rate_tolerance", float, 0.05, "largest relative deviation of the "
           "measured rate from rate (more: window withheld)", "", 0.001, 0.5),
    _entry("amplitude_limit_ratio", float, 0.5, "ERROR at this zero-to-peak "
           "modal amplitude / diameter b, WARN at 80 % of it (0.5 b: a serviceability default "
           "usually attributed to PTI DC45.1 and FHWA-HRT-05-083; no such clause was found in "
           "what could be read of either)", "", 0.01, 10.0),
    _entry("design_speed", float, 0.0, "V_design: the reference wind speed V the stay "
           "must withstand; each window then gives the damping demand at its mean wind "
           "direction and the reserve of the measured structural damping against it (WARN "
           "when a mode's reserve is below zero by more than 1.96 sigma; doc/damping.md); 0 = "
           "no demand", "m/s", 0.0, 200.0),
    _entry("tension_tolerance", float, 0.05, "WARN when the measured tension "
           "differs from the design by more than this fraction (beyond 2 sigma)", "", 0.001,
           0.5),
)


def axis_map_problem(text: str, label: str) -> str | None:
    """Why ``text`` is not an axis map like "+a1,-a3,+a2", or None if it is."""
    entries = [item.strip() for item in text.split(",")]
    axes = [item.lstrip("+-") for item in entries]
    if (len(entries) != 3 or sorted(axes) != list(AXES)
            or any(len(item) - len(axis) > 1 for item, axis in zip(entries, axes))):
        return (f"{label} = {shown(text)} must name the stay direction of the sensor's x, y "
                "and z axes, each of a1, a2, a3 once with an optional sign, e.g. +a1,+a2,+a3")
    return None


#: The fewest analysed samples (window x output_rate) of a window: the shortest stretch
#: the analysis band-passes (its zero-phase filter pads 27 samples at each end; a window
#: of 16, once accepted, failed every analysis).
MIN_WINDOW_SAMPLES = 64


def window_problem(window: float, output_rate: float) -> str | None:
    """Why a window of ``window`` s analysed at ``output_rate`` Hz is too short, or None."""
    if window * output_rate < MIN_WINDOW_SAMPLES:
        return (f"holds fewer than {MIN_WINDOW_SAMPLES} samples at output_rate "
                f"{output_rate!r} Hz (the shortest record the analysis band-passes)")
    return None


def problems(label: str, a: dict) -> list[str]:
    """The problems of one accelerometer's values (``label``: ``stays.<stay>.<prefix>``):
    its axis map, its output rate against its rate, a window of fewer than
    MIN_WINDOW_SAMPLES analysed samples."""
    found = []
    text = axis_map_problem(str(a.get("axis_map", "")), f"{label}axis_map")
    if text:
        found.append(text)
    if a["output_rate"] > a["rate"]:
        found.append(f"{label}output_rate = {a['output_rate']!r} must not exceed "
                     f"{label}rate = {a['rate']!r}")
    if short := window_problem(a["window"], a["output_rate"]):
        found.append(f"{label}window = {a['window']!r} s {short}")
    return found


#: The per-stay health topics (under ``<stay>/``); "{label}" is each mode of the model (v1,
#: w1, ...). Units: frequency [Hz], measured_damping [-] (total damping ratio), tension [N]
#: (mean static tension), tension_change [-] (tension / design - 1), amplitude_ratio [-]
#: (largest zero-to-peak modal antinode amplitude / b), observed_onset [m/s] (the damping
#: trend of the mode extrapolated to zero, beside the model's critical_speed),
#: damping_demand [-] (the structural damping ratio the mode needs for V_design at the
#: window's wind direction) and damping_reserve [-] (the measured structural damping
#: ratio minus that demand), both only with a ``design_speed``.
OUTPUTS = ("frequency/{label}", "measured_damping/{label}", "tension", "tension_change",
           "amplitude_ratio", "observed_onset/{label}", "damping_demand/{label}",
           "damping_reserve/{label}")
#: The outputs only a stay with a ``design_speed`` has.
DEMAND_OUTPUTS = ("damping_demand/{label}", "damping_reserve/{label}")

ACCELEROMETER = SensorKind(
    name=NAME, title="accelerometer", max_count=4, schema=SCHEMA, message_type=IMU_TYPE,
    decode=decode_imu_sample, received="received accelerometer messages",
    counters=REJECT_REASONS + ("malformed", "no_clock"),
    outputs=OUTPUTS, problems=problems)
