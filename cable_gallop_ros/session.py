"""A monitoring session: the monitor plus the decision of what to publish, and when.

The node and the offline replay both run a :class:`MonitorSession`; they differ
only in the :class:`Outputs` they hand it (the node publishes on ROS topics and
records, the replay writes files and a summary). So the moments at which margins,
alerts and /diagnostics are produced, and their content, are decided once:

- every pair is evaluated when it is made (a speed may wait for the direction of its own
  time: :mod:`pairing`); its stay values (the per-stay topics and the
  fleet message) are published at the output rate, once every ``1 / output_rate`` s
  of sample time (every pair when the rate is 0), and at once with a level change;
- on a level change: the alert (logged to rosout by the node) and a /diagnostics
  array at once, whatever the output rate;
- every timer tick: the STALE check; the alert if levels changed, and a
  /diagnostics array.

The output times follow the samples' own times (the node's clock when they arrived,
the log times in a bag), not a timer, so a replay of the node's recording publishes
at the same moments.

With accelerometers (:class:`.vibration.fleet.FleetHealth`) every accepted wind pair
also goes into the one wind history of the stays' health monitors; a sensor's sample
goes in through :meth:`MonitorSession.feed` (a load cell's is kept for the windows), and
an accelerometer sample that completes a window *cuts* it (samples and mean wind fixed
there); the window's analysis may run anywhere (the node: a worker thread; the replay: at
once, :meth:`MonitorSession.on_sensor`), and :meth:`MonitorSession.finish`
publishes its health values stamped with the log time of the cutting sample, and the
alert and /diagnostics when the stay's vibration level changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from .monitor import NS_PER_S, LevelChange, Update, WindMonitor
from .status import Status, StatusArray, alert_json
from .vibration.fleet import FleetHealth, StayHealth, combined_values

if TYPE_CHECKING:  # the analysis (scipy) is imported only where a stay has an accelerometer
    from .sensors.load_cell import LoadCell
    from .vibration.health import HealthResult, WindowJob


class Outputs(Protocol):
    """Where a session's results go."""

    def publish_update(self, update: Update) -> None:
        """The stay values of an accepted wind pair that is due for publishing."""

    def publish_alert(self, text: str, changes: list[LevelChange], t_ns: int) -> None:
        """The alerts message (JSON ``text``) for ``changes`` at ``t_ns``."""

    def publish_diagnostics(self, array: Sequence[Status], t_ns: int) -> None:
        """One /diagnostics array stamped ``t_ns`` (its statuses fixed at that time,
        formatted when read: :class:`status.StatusArray`)."""

    def publish_health(self, stay: str, values: list[tuple[str, float]], t_ns: int) -> None:
        """The health values (topic suffix under ``<stay>/``, value) of one analysed
        window, stamped with the log time ``t_ns`` of the sample that cut it."""


class OutputSchedule:
    """When the stay values of an update go out: on a grid of ``1 / rate`` s of sample
    time (the first update, then the first at or after each grid time; after a gap
    longer than a period the grid restarts there), and at once with a level change.

    Args:
        rate: output rate [Hz]; 0 publishes every update.
    """

    def __init__(self, rate: float) -> None:
        self.period_ns = int(round(NS_PER_S / rate)) if rate > 0.0 else 0
        self._next_ns: int | None = None

    def due(self, t_ns: int, changed: bool) -> bool:
        """Whether the update at ``t_ns`` [ns] is published (``changed``: it carries level
        changes)."""
        if self._next_ns is not None and t_ns < self._next_ns:
            return changed
        self._next_ns = (t_ns if self._next_ns is None or t_ns >= self._next_ns
                         + self.period_ns else self._next_ns) + self.period_ns
        return True


class MonitorSession:
    """The monitor and its outputs.

    Args:
        monitor: the wind monitor.
        outputs: where results go.
        node_label: the name statuses carry before the colon (node name or fqn).
        hardware_id: hardware_id of the anemometer status.
        output_rate: rate [Hz] of the stay values (parameter ``output_rate``; 0: every
            accepted pair).
        health: the stays' accelerometers (None or empty: none).
    """

    def __init__(self, monitor: WindMonitor, outputs: Outputs, node_label: str,
                 hardware_id: str, output_rate: float,
                 health: FleetHealth | None = None) -> None:
        self.monitor = monitor
        self.outputs = outputs
        self.node_label = node_label
        self.hardware_id = hardware_id
        self.schedule = OutputSchedule(output_rate)
        self.health = health

    def start(self, t_ns: int) -> None:
        """Publish the initial state (an alert with no changes, for late subscribers)."""
        self.outputs.publish_alert(alert_json([], self.monitor, self.health), [], t_ns)

    def on_direction(self, t_ns: int, value: float) -> list[Update]:
        """Feed a direction reading; the updates of the pairs it completes (published
        as :meth:`on_speed` says)."""
        return self._published(self.monitor.on_direction(t_ns, value))

    def on_speed(self, t_ns: int, value: float) -> list[Update]:
        """Feed a speed reading; the updates of the pairs it completes (see
        :mod:`pairing`), after publishing each one's stay values if they are due, and the
        alert on a level change."""
        return self._published(self.monitor.on_speed(t_ns, value))

    def resolve(self, now_ns: int) -> list[Update]:
        """The clock is at ``now_ns``: a speed older than that which waited for the
        direction of its time is paired now (published as :meth:`on_speed` says). The
        node calls it after each batch of wind messages and before other inputs; the
        replay before other inputs; :meth:`tick` first."""
        if self.monitor.pairing.pending is None:  # the common case, once per sensor sample
            return []
        return self._published(self.monitor.resolve(now_ns))

    def flush(self) -> list[Update]:
        """The end of the input: a speed still waiting for its direction is paired."""
        return self._published(self.monitor.flush())

    def _published(self, updates: list[Update]) -> list[Update]:
        for update in updates:
            wind = update.wind
            t_ns = wind.time_ns
            if self.health and math.isfinite(wind.reference_speed):
                self.health.on_wind(t_ns, wind.reference_speed,
                                    math.degrees(wind.direction_from))
            if self.schedule.due(t_ns, bool(update.changes)):
                if self.health:
                    update.fleet_health = self.health.fleet_column(t_ns)
                self.outputs.publish_update(update)
            if update.changes:
                self._announce(update.changes, t_ns)
        return updates

    def tick(self, now_ns: int) -> list[LevelChange]:
        """The periodic step at ``now_ns``: a waiting speed resolved (:meth:`resolve`),
        STALE check, alert if due, /diagnostics."""
        self.resolve(now_ns)
        changes = self.monitor.check_stale(now_ns)
        if changes:
            self._announce(changes, now_ns)
        else:
            self.publish_diagnostics(now_ns)
        return changes

    def feed(self, entry: StayHealth | LoadCell, sample: tuple) -> WindowJob | None:
        """Feed one decoded sample of the sensor ``entry`` (its kind's decode: header
        stamp [ns] first); the window an accelerometer sample completes (samples and mean
        wind fixed now), else None."""
        return self.health.feed(entry, sample)

    def finish(self, entry: StayHealth, result: HealthResult, t_ns: int
               ) -> LevelChange | None:
        """Publish an analysed window of the accelerometer ``entry`` cut by the sample
        logged at ``t_ns``: its stay's health values (the stay's accelerometers combined);
        the alert and /diagnostics if the stay's vibration level changed (returned)."""
        stay, combined, change = self.health.apply(entry, result, t_ns)
        self.outputs.publish_health(
            entry.name, combined_values(combined, stay.labels, len(stay.sensors) > 1), t_ns)
        if change is not None:
            self._announce([change], t_ns)
        return change

    def on_sensor(self, entry: StayHealth | LoadCell, t_ns: int, sample: tuple
                  ) -> LevelChange | None:
        """:meth:`resolve` at the sample's log time ``t_ns``, :meth:`feed`, and a window
        that falls due analysed and published at once (the replay); the vibration level
        change, if any."""
        self.resolve(t_ns)
        job = self.feed(entry, sample)
        if job is None:
            return None
        return self.finish(entry, self.health.analyse(entry, job), t_ns)

    def publish_diagnostics(self, now_ns: int) -> None:
        """A /diagnostics array of every status at ``now_ns``."""
        self.outputs.publish_diagnostics(
            StatusArray(self.monitor, now_ns, self.node_label, self.hardware_id, self.health),
            now_ns)

    def _announce(self, changes: list[LevelChange], t_ns: int) -> None:
        self.outputs.publish_alert(alert_json(changes, self.monitor, self.health), changes,
                                   t_ns)
        self.publish_diagnostics(t_ns)
