"""The one parameter schema of the gallop_monitor node, and the params files that use it.

Every parameter is defined here once: name, type, default, range or choices, unit,
description, and whether it can change after start. From this schema

- the node declares its parameters (descriptors with ranges) and validates changes,
- the monitor settings are validated (:class:`monitor.MonitorSettings`),
- the offline replay reads a node params file and applies ``--set NAME=VALUE``,
- the parameter table of the documentation is rendered (doc/node.md) and
  ``config/monitor.yaml`` is checked (a test fails when it drifts from the schema).

Values are checked the same way everywhere by :func:`problems`: a real-valued
parameter accepts a whole number (``window: 5`` is 5.0), never a bool or a string.
The entries of a stay's sensors (``stays.<stay>.accelerometer.*``, ``load_cell.*`` ...) are
their kinds' (:mod:`sensors`), gathered here after the stay's own.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from .files import FileInputError, load_yaml, shown
from .parameter_schema import Parameter, ParameterError
from .parameter_schema import entry as _p
from .sensors import SensorKind
from .sensors.kinds import KINDS
from .yaml_fields import ConfigError, read_yaml_mapping

NODE_NAME = "gallop_monitor"
STAY_PREFIX = "stays."


#: Parameters of the node in the parameter table's order. "monitor" ones are the fields of
#: MonitorSettings of the same name (speed_factor comes from the conversion).
SCHEMA: tuple[Parameter, ...] = (
    _p("stay_names", list, [""], "names of the monitored stays", read_only=True,
       section="node"),
    _p("speed_topic", str, "wind/speed", "wind speed topic [m/s]", read_only=True,
       section="node"),
    _p("direction_topic", str, "wind/direction", "wind direction topic", read_only=True,
       section="node"),
    _p("input_type", str, "Float64", "message type of both inputs",
       choices=("Float64", "Float32"), read_only=True, section="node"),
    _p("input_queue_depth", int, 50, "history of the best-effort inputs (the sensor-data "
       "default of 5 drops samples when the executor takes messages in batches)",
       low=1, high=10000, read_only=True, section="node"),
    _p("sensor_poll_period", float, 0.02, "how often the sensor inputs (accelerometers, "
       "load cells) are taken from their queues, all together; a sensor may publish up to "
       "input_queue_depth messages in between (50 at 100 Hz: 0.5 s), more are dropped by "
       "the queue and counted as lost", "s", 0.001, 1.0, read_only=True, section="node"),
    _p("output_rate", float, 2.0, "rate of the per-stay topics and the fleet message "
       "(levels, alerts and /diagnostics react at once whatever it is); 0 = every wind "
       "pair", "Hz", 0.0, 1000.0, read_only=True, section="node"),
    _p("diagnostics_period", float, 1.0, "/diagnostics period", "s", 0.05, 60.0,
       read_only=True, section="node"),
    _p("diagnostics_use_fqn", bool, False, "name statuses by the node's fully qualified "
       "name (/ns/gallop_monitor: stay), so monitors in different namespaces differ",
       read_only=True, section="node"),
    _p("hardware_id", str, "anemometer", "hardware_id of the anemometer status",
       read_only=True, section="node"),
    _p("health_queue_depth", int, 16, "accelerometer windows waiting for the analysis "
       "thread; a window cut while it is full is dropped and counted (stays.<name>."
       "accelerometer.*)", low=1, high=10000, read_only=True, section="node"),
    _p("record_path", str, "", "MCAP file to record inputs and outputs to; '' = off",
       read_only=True, section="node"),
    _p("record_flush_interval", float, 1.0, "longest time recorded data wait in memory "
       "before reaching the disk", "s", 0.05, 60.0, read_only=True, section="node"),
    _p("direction_units", str, "deg", "units of the direction topic", choices=("deg", "rad")),
    _p("direction_convention", str, "from", "meteorological (blowing from) or where the "
       "air goes", choices=("from", "to")),
    _p("heading_offset_deg", float, 0.0, "added to every reading (sensor alignment)", "deg",
       -360.0, 360.0),
    _p("max_skew", float, 0.5, "largest age of the direction paired with a speed", "s",
       0.001, 60.0),
    _p("window", float, 10.0, "averaging window; 0 = latest pair only", "s", 0.0, 3600.0),
    _p("spread_factor", float, 1.0, "spread = mean ± factor × circular std", "", 0.0, 5.0),
    _p("level_source", str, "least", "which utilisation drives the levels: least over the "
       "spread or at the mean direction", choices=("least", "mean")),
    _p("warn_utilization", float, 0.8, "WARN threshold of V/V_cr", "", 0.01, 0.99),
    _p("hysteresis", float, 0.05, "band below a threshold before a level falls "
       "(less than warn_utilization)", "", 0.0, 0.5),
    _p("stale_timeout", float, 5.0, "STALE after this long without accepted wind", "s",
       0.01, 3600.0),
    _p("max_input_rate", float, 200.0, "largest sustained rate of one sensor", "Hz",
       0.1, 10000.0),
    _p("speed_limit", float, 100.0, "readings above are rejected", "m/s", 1.0, 200.0),
    _p("not_assessed_level", str, "OK", "diagnostic level shown for NOT_ASSESSED (visible "
       "in the status message either way)", choices=("OK", "WARN")),
    _p("speed_conversion", str, "factor", "how V is obtained from the reading (model: "
       "by the wind profile the stays' models were precomputed with)",
       choices=("factor", "profile", "model"), section="conversion"),
    _p("speed_factor", float, 1.0, "V / reading with speed_conversion factor", "",
       0.01, 10.0),
    _p("anemometer_height", float, 10.0, "anemometer height above ground, with profile "
       "or model",
       "m", 0.5, 1000.0, section="conversion"),
    _p("terrain_category", str, "II", "terrain category, with profile",
       choices=("0", "I", "II", "III", "IV", "V"), section="conversion"),
    _p("wind_code", str, "NTC2018", "wind profile code, with profile",
       choices=("NTC2018", "EN1991"), section="conversion"),
)

#: Parameters of each stay, declared as ``stays.<stay>.<name>``.
STAY_SCHEMA: tuple[Parameter, ...] = (
    _p("model_file", str, "", "model file from `cable-gallop precompute`; '' = build the "
       "model from cable_file", read_only=True, section="stay"),
    _p("cable_file", str, "", "cable description (YAML) whose model is built at start and "
       "cached, used when model_file is ''", read_only=True, section="stay"),
    _p("chord_bearing_deg", float, -1.0, "plan bearing of the chord from its first to its "
       "second end; -1 = the model file's", "deg", -1.0, 360.0, read_only=True,
       section="stay"),
    _p("lower_end", str, "first", "which end of that chord is the lower anchorage",
       choices=("first", "second"), read_only=True, section="stay"),
)
# Then each sensor kind's entries: the first sensor's, then the further ones (their keys and
# defaults are the first one's).
STAY_SCHEMA += tuple(spec for kind in KINDS for prefix in kind.prefixes
                     for spec in kind.entries(prefix))

BY_NAME: dict[str, Parameter] = {p.name: p for p in SCHEMA}
STAY_BY_NAME: dict[str, Parameter] = {p.name: p for p in STAY_SCHEMA}
#: Parameters that a change at run time passes to the monitor.
SETTINGS_NAMES = tuple(p.name for p in SCHEMA if p.section in ("monitor", "conversion"))


def defaults() -> dict:
    """Every node parameter (not per stay) at its default."""
    return {p.name: p.default for p in SCHEMA}


def stay_defaults() -> dict:
    """The parameters of one stay at their defaults."""
    return {p.name: p.default for p in STAY_SCHEMA}


def parameter(name: str) -> Parameter:
    """The schema entry of a node parameter or of ``stays.<stay>.<key>``.

    Raises:
        ParameterError: unknown name.
    """
    if name in BY_NAME:
        return BY_NAME[name]
    if name.startswith(STAY_PREFIX):
        stay, key = split_stay_name(name)
        if stay and key in STAY_BY_NAME:
            return STAY_BY_NAME[key]
    raise ParameterError(f"unknown parameter {name}")


def split_stay_name(name: str) -> tuple[str, str]:
    """(stay, key) of ``stays.<stay>.<key>``; a key may hold dots (``accelerometer.rate``),
    a stay name never does (a ROS name token)."""
    stay, _, key = name[len(STAY_PREFIX):].partition(".")
    return stay, key


def stay_problems(stay: str, values: dict) -> list[str]:
    """The problems of one stay's parameters that tie values together (each value is
    checked by its schema entry already): per sensor its kind's checks
    (:attr:`sensors.SensorKind.problems`); between them, a further sensor without the one
    before it, a sensor whose kind needs another kind's that is not set, and two sensors
    on the same topic. The node and the replay (its params file) both check here."""
    found = []
    topics: dict[str, str] = {}
    for kind in KINDS:
        for number, prefix in enumerate(kind.prefixes):
            a = kind.values(values, prefix)
            label = f"{STAY_PREFIX}{stay}.{prefix}"
            if not a.get("topic"):
                continue
            if number and not values.get(f"{kind.prefixes[number - 1]}topic"):
                found.append(f"{label}topic is set but {STAY_PREFIX}{stay}."
                             f"{kind.prefixes[number - 1]}topic is not (number the "
                             f"{kind.title}s of a stay from the first, without gaps)")
            if kind.needs and not values.get(f"{kind.needs}.topic"):
                found.append(f"{label}topic is set but {STAY_PREFIX}{stay}.{kind.needs}."
                             f"topic is not (a {kind.title} is read over the {kind.needs}'s "
                             "windows)")
            if a["topic"] in topics:
                found.append(f"{label}topic = {shown(a['topic'])} is also "
                             f"{topics[a['topic']]}topic: each {kind.title} needs its own "
                             "topic")
            topics.setdefault(a["topic"], label)
            found += kind.problems(label, a)
    return found


def problems(values: dict) -> list[str]:
    """Every problem of the node parameters in ``values`` (names as in the schema).

    Checks each given value against its schema entry and the rules that tie
    parameters together (hysteresis below warn_utilization). Unknown names are
    problems too. Empty when all is well.
    """
    found = []
    for name, value in values.items():
        spec = BY_NAME.get(name)
        if spec is None:
            found.append(f"unknown parameter {name}")
            continue
        text = spec.problem(value)
        if text:
            found.append(text)
    hysteresis, warn = values.get("hysteresis"), values.get("warn_utilization")
    numbers = [x for x in (hysteresis, warn)
               if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)]
    if len(numbers) == 2 and not hysteresis < warn:
        found.append(f"hysteresis = {shown(hysteresis)} must be less than warn_utilization "
                     f"= {shown(warn)}")
    return found


def check(values: dict) -> dict:
    """``values`` validated and coerced (whole numbers to floats where real-valued).

    Raises:
        ParameterError: naming every problem.
    """
    found = problems(values)
    if found:
        raise ParameterError("; ".join(found))
    return {name: BY_NAME[name].coerce(value) for name, value in values.items()}


def parse_text(name: str, text: str):
    """The value of parameter ``name`` written as command-line text (``--set``).

    Numbers, true/false and strings as YAML reads them; the result is checked.

    Raises:
        ParameterError: unknown parameter or invalid value, naming the parameter.
    """
    spec = parameter(name)
    try:
        # The bounded loader: a 5000-digit number or an alias bomb is text, not a crash.
        value = load_yaml(text, f"--set {name}") if text.strip() else ""
    except FileInputError:
        value = text
    if spec.kind is str and not isinstance(value, str):
        value = text  # "II" or "0" stay text for a string parameter
    problem = spec.problem(value, name)
    if problem:
        raise ParameterError(problem)
    return spec.coerce(value)


# ---------------------------------------------------------------------------
# Params files (ros__parameters YAML)


@dataclass(frozen=True)
class NodeParameters:
    """The node's parameters as read from a params file, defaults filled in.

    Attributes:
        values: every node parameter (not per stay), validated.
        stays: stay name -> its parameters (model_file, cable_file, chord_bearing_deg,
            lower_end).
        source: the params file.
    """

    values: dict
    stays: dict[str, dict]
    source: str = ""

    def with_values(self, changes: dict) -> NodeParameters:
        """A copy with ``changes`` applied (validated together with the rest)."""
        merged = dict(self.values) | dict(changes)
        return NodeParameters(check(merged), self.stays, self.source)

    @property
    def stay_names(self) -> list[str]:
        """The monitored stays in order (empty names dropped)."""
        return [name for name in self.values["stay_names"] if name]


def load_parameters_file(path: str | Path) -> NodeParameters:
    """The parameters of this node in a ros__parameters YAML file, defaults filled in.

    The node section is ``gallop_monitor``, ``/**/gallop_monitor`` or any key naming
    the node; there must be exactly one. Every key must be a known parameter of the
    right type (a misspelt name is refused, not ignored).

    Raises:
        ParameterError: unreadable file, no or several node sections, unknown or
            invalid parameter, a stay without its parameters block.
    """
    try:
        data = read_yaml_mapping(Path(path), "parameters")
    except ConfigError as exc:
        raise ParameterError(str(exc)) from None
    sections = [v["ros__parameters"] for v in data.values()
                if isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict)]
    if len(sections) != 1:
        raise ParameterError(f"{path}: expected one node section with ros__parameters, "
                             f"found {len(sections)}")
    flat: dict = {}

    def walk(prefix: str, node: dict) -> None:
        for key, value in node.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(f"{name}.", value)
            else:
                flat[name] = value

    walk("", sections[0])
    values = defaults()
    stays: dict[str, dict] = {}
    for name, value in flat.items():
        if name == "use_sim_time":
            continue
        try:
            spec = parameter(name)
        except ParameterError:
            raise ParameterError(f"{path}: unknown parameter {name}") from None
        problem = spec.problem(value, name)
        if problem:
            raise ParameterError(f"{path}: {problem}")
        if spec.section == "stay":
            stay, key = split_stay_name(name)
            stays.setdefault(stay, stay_defaults())[key] = spec.coerce(value)
        else:
            values[name] = spec.coerce(value)
    try:
        values = check(values)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    result = NodeParameters(values, stays, str(path))
    for name, stay_values in stays.items():
        found = stay_problems(name, stay_values)
        if found:
            raise ParameterError(f"{path}: {'; '.join(found)}")
    for name in result.stay_names:
        if name not in stays:
            raise ParameterError(f"{path}: stay {name} has no parameters (set "
                                 f"stays.{name}.model_file or stays.{name}.cable_file)")
    return result


# ---------------------------------------------------------------------------
# Documentation


def _default_text(spec: Parameter) -> str:
    if spec.kind is list:
        return "—"
    if spec.kind is bool:
        return "true" if spec.default else "false"
    return str(spec.default) if spec.default != "" else "''"


def _cell(text: str) -> str:
    """``text`` safe in a Markdown table cell: ``|`` escaped, ``<`` outside code spans
    written ``&lt;`` (a description's "stays.<name>..." is no HTML tag)."""
    parts = re.split(r"(`[^`]*`)", text.replace("|", "\\|"))
    return "".join(p if p.startswith("`") else p.replace("<", "&lt;") for p in parts)


def readme_table() -> str:
    """The parameter table (Markdown) of doc/node.md, rendered from the schema when the
    site is built. The further sensors of a kind (``accelerometer_2.*`` ...) have the first
    one's keys and defaults: one row says so."""
    rows = ["| parameter | default | range | unit | meaning |", "|---|---|---|---|---|"]
    further = further_prefixes()
    for spec, name in [(p, p.name) for p in SCHEMA] + [
            (p, f"stays.<name>.{p.name}") for p in STAY_SCHEMA
            if not p.name.startswith(further)]:
        start = " *start*" if spec.read_only else ""
        rows.append(f"| `{name}`{start} | {_cell(_default_text(spec))} | "
                    f"{_cell(spec.range_text())} | {_cell(spec.unit)} | "
                    f"{_cell(spec.description)} |")
    rows += [_further_row(kind) for kind in KINDS if kind.max_count > 1]
    return "\n".join(rows)


def further_prefixes() -> tuple[str, ...]:
    """The prefixes of every kind's further sensors (``accelerometer_2.`` ...)."""
    return tuple(p for kind in KINDS for p in kind.prefixes[1:])


def _further_row(kind: SensorKind) -> str:
    """The table row of a kind's further sensors."""
    further = kind.prefixes[1:]
    return (f"| `stays.<name>.{further[0]}*` ... `{further[-1]}*` *start* | as "
            f"`{kind.prefix}*` |  |  | further {kind.title}s of the stay, each with every key "
            f"of `{kind.prefix}*` (topic '' = none); a further one needs the one before it "
            "and its own topic |")
