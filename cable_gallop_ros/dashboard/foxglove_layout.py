"""The Foxglove layout of a bridge: plots and tables of the node's topics, built with the
Foxglove SDK's layout types (``foxglove.layouts``) from the topic names of :mod:`.topics`.

``config/foxglove/bridge.json`` is this layout for the shipped params (the paper's stay)
under ``/bridge``, the demo's namespace; ``cable-gallop dashboard --write-foxglove-layout
FILE --params P --namespace NS`` writes the one of another bridge. The same layout shows a
recording (an MCAP of the node or of a replay under that namespace) and the live bridge
(``cable-gallop dashboard --foxglove PORT``, or a foxglove_bridge on the ROS graph).
"""

from __future__ import annotations

import json
from pathlib import Path

from .. import outputs
from ..files import write_text_file
from . import topics as names
from .rose import params_stays

#: Colours of the levels (Foxglove takes CSS colours).
LEVEL_COLOURS = {"OK": "#2e8b3c", "WARN": "#d29b00", "ERROR": "#c0261a", "STALE": "#888888",
                 "NOT_ASSESSED": "#6c86a8"}


def _modes(params: str | Path | None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    stays = params_stays(params)
    modes: list[str] = []
    for stay in stays:
        for label in stay.evaluator.model.modes:
            if label != "nodes" and label not in modes:
                modes.append(label)
    return tuple(s.name for s in stays), tuple(modes)


def bridge_layout(namespace: str, stays: tuple[str, ...], modes: tuple[str, ...]) -> dict:
    """The layout (a JSON-ready dict) of a node in ``namespace`` monitoring ``stays``
    whose models have ``modes``.

    Raises:
        UserError: the Foxglove SDK is not installed.
    """
    try:
        import foxglove.layouts as fl
    except ImportError:
        from .foxglove_live import FoxgloveError

        raise FoxgloveError("writing a Foxglove layout needs the Foxglove SDK: pip install "
                            "'cable_gallop_ros[foxglove]'") from None

    def topic(name: str) -> str:
        return outputs.output_topic(namespace, name)

    def plot(title: str, series: list[tuple[str, str]], y_label: str, **config) -> object:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f"{path}.data", label=label, enabled=True,
                                 timestamp_method="receiveTime") for path, label in series],
            y_axis_label=y_label, show_legend=True, legend_display="top", **config))

    def split(direction: str, *panels) -> object:
        return fl.SplitContainer(direction=direction,
                                 items=[fl.SplitItem(content=p) for p in panels])

    width = len(outputs.FLEET_FIELDS)
    level_column = outputs.FLEET_FIELDS.index("level")
    states = fl.StateTransitionsDiscreteCustomStates(states=[
        fl.StateTransitionsDiscreteCustomState(value=str(code), label=word,
                                               color=LEVEL_COLOURS[word])
        for code, word in names.LEVEL_WORDS.items()])
    fleet = topic(outputs.FLEET_TOPIC)
    first = outputs.FLEET_DATA_OFFSET + level_column  # the table starts after the time
    levels = fl.StateTransitionsPanel(title="level of each stay (fleet message)",
                                      config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(
            value=f"{fleet}.data[{first + k * width}]", label=stay,
            timestamp_method="receiveTime", custom_states=states)
            for k, stay in enumerate(stays)], show_legend=True))
    overview = split(
        "column",
        split("row",
              plot("margin V_cr - V [m/s]", [(topic(f"{s}/margin"), s) for s in stays],
                   "m/s"),
              plot("utilization V / V_cr [-]", [(topic(f"{s}/utilization"), s)
                                                for s in stays], "-", min_y_value=0.0)),
        split("row", levels,
              fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig(
                  topic_to_render=outputs.DIAGNOSTICS_TOPIC, sort_by_level=True))),
        split("row",
              fl.RawMessagesPanel(title="alerts (latched JSON)", config=fl.RawMessagesConfig(
                  topic_path=f"{topic(outputs.ALERTS_TOPIC)}.data")),
              fl.TablePanel(title="fleet message", config=fl.TableConfig(topic_path=fleet))))
    tabs = [fl.TabItem(title="Bridge", content=overview)]
    for stay in stays:
        tabs.append(fl.TabItem(title=stay, content=split(
            "column",
            split("row",
                  plot(f"{stay}: margins [m/s]", [(topic(f"{stay}/margin"), "margin"),
                                                 (topic(f"{stay}/least_margin"),
                                                  "least margin over the spread")], "m/s"),
                  plot(f"{stay}: speeds", [(topic(f"{stay}/critical_speed"), "V_cr [m/s]")],
                       "m/s")),
            split("row",
                  plot(f"{stay}: wind angles [rad]", [(topic(f"{stay}/alpha"), "alpha"),
                                                     (topic(f"{stay}/beta"), "beta")],
                       "rad"),
                  fl.DiagnosticsDetailPanel(config=fl.DiagnosticsDetailConfig(
                      topic_to_render=outputs.DIAGNOSTICS_TOPIC, selected_hardware_id=stay,
                      selected_name=f"gallop_monitor: {stay}"))))))
        health = {pattern: [(topic(f"{stay}/{pattern.format(label=m)}"), m) for m in modes]
                  for pattern in outputs.HEALTH_TOPICS if "{label}" in pattern}
        frequency, damping, onset, demand, reserve = (health[p] for p in outputs.HEALTH_TOPICS
                                                      if "{label}" in p)
        tabs.append(fl.TabItem(title=f"{stay} vibration", content=split(
            "column",
            split("row", plot(f"{stay}: identified frequencies [Hz]", frequency, "Hz"),
                  plot(f"{stay}: damping ratio [-], measured by mode and the model's least",
                       [*damping, (topic(f"{stay}/damping_ratio"), "model (least, at V)")],
                       "-")),
            split("row",
                  plot(f"{stay}: tension / design - 1 [-]",
                       [(topic(f"{stay}/tension_change"), "tension change")], "-"),
                  plot(f"{stay}: largest modal amplitude / b [-]",
                       [(topic(f"{stay}/amplitude_ratio"), "amplitude ratio")], "-"),
                  plot(f"{stay}: onset from the damping trend [m/s]",
                       [*onset, (topic(f"{stay}/critical_speed"), "model V_cr")], "m/s")),
            split("row",
                  plot(f"{stay}: damping demand for V_design [-] (with a design speed)",
                       demand, "-"),
                  plot(f"{stay}: measured structural damping - demand [-]", reserve, "-")))))
    layout = fl.Layout(content=fl.TabContainer(tabs=tabs))
    return json.loads(layout.to_json())


def layout_topics(layout: dict) -> set[str]:
    """Every topic a layout names (its message paths and topic settings)."""
    found: set[str] = set()

    def visit(node) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("value", "topicPath", "topicToRender") and isinstance(value, str) \
                        and value.startswith("/"):
                    found.add(value.split(".", 1)[0])
                else:
                    visit(value)
        elif isinstance(node, list):
            for item in node:
                visit(item)

    visit(layout)
    return found


def layout_text(namespace: str = "/bridge", params: str | Path | None = None) -> str:
    """The layout file's text for the stays of ``params`` under ``namespace``."""
    stays, modes = _modes(params)
    return json.dumps(bridge_layout(namespace, stays, modes), indent=2) + "\n"


def write_layout(path: str | Path, namespace: str = "/bridge",
                 params: str | Path | None = None) -> Path:
    """Write :func:`layout_text` to ``path`` (replaced atomically); returns the path."""
    write_text_file(path, layout_text(namespace, params), "Foxglove layout")
    return Path(path)
