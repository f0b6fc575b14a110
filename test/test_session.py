"""The session's decision of what is published when (no ROS): stay values on the output
grid of sample time and at once with a level change; alerts and /diagnostics at once on
a change whatever the output rate; the fleet message's layout and values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.monitor import NS_PER_S, MonitorSettings, StaySpec, WindMonitor
from cable_gallop_ros.outputs import (
    FLEET_DATA_OFFSET,
    FLEET_FIELDS,
    OUTPUT_TOPICS,
    fleet_layout,
    fleet_time_ns,
    fleet_values,
    published_values,
)
from cable_gallop_ros.session import MonitorSession, OutputSchedule
from cable_gallop_ros.status import StatusArray

MS = 1_000_000  # ns


@pytest.mark.parametrize("rate", [0.5, 2.0, 4.0])
def test_schedule_publishes_once_per_period_of_jittery_samples(rate):
    """20 Hz samples with jitter: exactly one publication per period on average, the
    first sample at or after each grid time."""
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(40, 60, 2000) * MS).astype(np.int64)
    schedule = OutputSchedule(rate)
    published = [int(t) for t in times if schedule.due(int(t), False)]
    period = NS_PER_S / rate
    assert abs(len(published) - (times[-1] - times[0]) / period) <= 1
    grid = times[0] + np.arange(len(published)) * period
    assert np.all(published >= grid - 1)  # never before its grid time
    previous = np.concatenate([[times[0] - 1], times[:-1]])
    # ... and the first sample at or after it (the one before was still early).
    for t in published[1:]:
        k = int(np.searchsorted(times, t))
        assert previous[k] < grid[published.index(t)] <= t


def test_schedule_rate_zero_publishes_every_sample_and_changes_go_at_once():
    every = OutputSchedule(0.0)
    assert all(every.due(t, False) for t in (0, 1, 1, 50 * MS))
    slow = OutputSchedule(1.0)
    assert slow.due(0, False)
    assert not slow.due(100 * MS, False)
    assert slow.due(200 * MS, True)  # a level change: at once, the grid unmoved
    assert not slow.due(900 * MS, False)
    assert slow.due(1000 * MS, False)
    # After a silence longer than a period the grid restarts at the next sample.
    assert slow.due(5300 * MS, False)
    assert not slow.due(6200 * MS, False)
    assert slow.due(6300 * MS, False)


class _Recorded:
    """The session's Outputs, recording what was published when."""

    def __init__(self) -> None:
        self.updates: list[int] = []
        self.alerts: list[tuple[int, list]] = []
        self.diagnostics: list[int] = []

    def publish_update(self, update) -> None:
        self.updates.append(update.wind.time_ns)

    def publish_alert(self, text, changes, t_ns) -> None:
        self.alerts.append((t_ns, changes))

    def publish_diagnostics(self, array, t_ns) -> None:
        self.diagnostics.append(t_ns)


def test_level_changes_are_published_at_once_whatever_the_output_rate(seed_model):
    """A wind ramp through V_cr at 20 Hz with an output rate of 0.5 Hz: every update
    with a level change publishes its stay values, its alert and a /diagnostics array
    at its own sample time; the other updates only on the 2 s grid."""
    evaluator = MarginEvaluator(seed_model)
    monitor = WindMonitor([StaySpec("a", evaluator), StaySpec("b", evaluator.oriented(1.0))],
                          MonitorSettings(window=0.0))
    outputs = _Recorded()
    session = MonitorSession(monitor, outputs, "gallop_monitor", "anemometer", 0.5)
    theta = evaluator.theta_from_direction(math.radians(45.0))
    onset = evaluator.evaluate(theta, 1.0).critical_speed
    change_times = []
    for k in range(400):
        t = k * 50 * MS
        session.on_direction(t, 45.0)
        (update,) = session.on_speed(t, onset * (0.5 + 0.7 * k / 400))
        if update.changes:
            change_times.append(t)
    assert len(change_times) >= 3  # STALE -> OK, then WARN and ERROR of stay a
    assert set(change_times) <= set(outputs.updates)
    assert [t for t, _ in outputs.alerts] == change_times
    assert set(change_times) <= set(outputs.diagnostics)
    grid = range(0, 400 * 50 * MS, 2 * NS_PER_S)
    assert [t for t in outputs.updates if t not in change_times] == [
        t for t in grid if t not in change_times]
    assert len(outputs.updates) == len(set(grid) | set(change_times))


def test_fleet_values_are_the_per_stay_topics_and_the_level(seed_only_model):
    """One row per stay: each per-stay topic's value where it is published, nan where
    it is not (unassessed), then the level code; the labels name rows and columns."""
    evaluator = MarginEvaluator(seed_only_model)
    stays = [StaySpec(f"s{k}", evaluator.oriented(math.radians(30.0 * k))) for k in range(24)]
    for batch_min in (1, 100):  # arrays and one by one
        monitor = WindMonitor(stays, MonitorSettings(window=0.0), batch_min=batch_min)
        t_ns = 1_767_225_600_123_456_789  # its sample time leads the data, exactly
        monitor.on_direction(t_ns, 45.0)
        (update,) = monitor.on_speed(t_ns, 14.0)
        values = fleet_values(update)
        assert fleet_time_ns(values) == t_ns and FLEET_DATA_OFFSET == 2
        rows = values[FLEET_DATA_OFFSET:].reshape(len(stays), len(FLEET_FIELDS))
        assessed = 0
        for row, result in zip(rows, update.stays, strict=True):
            shown = dict(published_values(result))
            for topic in OUTPUT_TOPICS:
                value = row[FLEET_FIELDS.index(topic)]
                if topic in shown:
                    assert value == shown[topic] or (math.isnan(value)
                                                     and math.isnan(shown[topic]))
                else:
                    assert math.isnan(value)
            assert row[FLEET_FIELDS.index("level")] == int(result.level)
            assessed += result.assessed
        assert 0 < assessed < len(stays)
    names = tuple(s.name for s in stays)
    (rows_label, count, stride), (columns_label, width, step) = fleet_layout(names)
    assert rows_label.split(": ")[1].split(",") == list(names) and count == len(stays)
    assert columns_label.split(": ")[1].split(",") == list(FLEET_FIELDS)
    assert (stride, width, step) == (len(stays) * len(FLEET_FIELDS), len(FLEET_FIELDS),
                                     len(FLEET_FIELDS))


def test_a_status_array_says_what_the_monitor_said_when_it_was_made(seed_model):
    """A /diagnostics array formats its stays' statuses when they are read (the node does
    it in slices), from the monitor's state when the array was made: the pairs and level
    changes that came after do not leak into it."""
    evaluator = MarginEvaluator(seed_model)
    monitor = WindMonitor([StaySpec("a", evaluator), StaySpec("b", evaluator.oriented(1.0))],
                          MonitorSettings(window=0.0))
    monitor.on_direction(0, 45.0)
    monitor.on_speed(0, 8.0)
    read_at_once = StatusArray(monitor, 0, "gallop_monitor", "anemometer")
    read_later = StatusArray(monitor, 0, "gallop_monitor", "anemometer")
    then = list(read_at_once)
    assert [s.values[0] for s in then[:2]] == [("level", "OK")] * 2
    monitor.on_direction(50 * MS, 45.0)
    monitor.on_speed(50 * MS, 22.0)  # inside the window from V_cr: stay a goes to ERROR
    assert monitor.levels["a"].name == "ERROR"
    assert list(read_later) == then
    assert read_later[-1] == then[-1] and read_later[0:2] == then[0:2]
    now = list(StatusArray(monitor, 50 * MS, "gallop_monitor", "anemometer"))
    assert now[0].values[0] == ("level", "ERROR") and now != then
    with pytest.raises(IndexError):
        read_later[len(then)]
